"""Server-rendered HTML of the web app (plain strings; every value escaped).

The pages are built from the dicts of :mod:`demcal.serve.campaigns`, so the page and the
JSON API always agree. The campaign page's live part (:func:`campaign_live`) is the same
fragment the browser fetches again every few seconds.
"""

from __future__ import annotations

import datetime as _dt
import html
import math
from typing import Any
from urllib.parse import quote

__all__ = ["layout", "campaigns_page", "campaign_page", "campaign_live", "photos_page",
           "error_page"]

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:0;color:#1d232a;background:#f7f8fa}
header{background:#1f3a5f;color:#fff;padding:.6em 1.2em;display:flex;gap:1.5em;align-items:baseline}
header a{color:#dfe9f5;text-decoration:none}header a:hover{text-decoration:underline}
header .brand{font-weight:700;font-size:1.15em;color:#fff}
main{padding:1em 1.4em;max-width:1400px}
table{border-collapse:collapse;background:#fff;font-size:.9em;margin:.4em 0 1em}
th,td{border:1px solid #d5dae1;padding:.25em .55em;text-align:right;white-space:nowrap}
th{background:#eef1f5}td.l,th.l{text-align:left}
.state{font-weight:600;padding:.05em .45em;border-radius:.3em}
.state-running{background:#fff3c4}.state-finished{background:#d4f3dc}
.state-interrupted,.state-failed{background:#f9d6d5}.state-unknown{background:#e6e6e6}
.verdict-verified{color:#137a31;font-weight:700}.verdict-not_verified,.verdict-failed{color:#b3261e;font-weight:700}
.run-failed td{color:#b3261e}.run-running td{color:#8a6d00}
.figs img{max-width:560px;margin:.3em;vertical-align:top;border:1px solid #d5dae1;background:#fff}
.muted{color:#69727d}.err{color:#b3261e}
.card{background:#fff;border:1px solid #d5dae1;padding:.6em .9em;margin:.5em 0 1em;display:inline-block}
#drop{border:2px dashed #8da2bb;padding:1em;background:#fff;text-align:center;margin-bottom:.6em}
#drop.over{background:#e8f0fb}
#stage{position:relative;display:inline-block;user-select:none}
#stage canvas{position:absolute;left:0;top:0;cursor:crosshair}
#photo{max-width:900px;max-height:620px;display:block}
.thumbs img{height:60px;margin:2px;border:2px solid transparent;cursor:pointer}
.thumbs img.sel{border-color:#1f6feb}
form.opts label{margin-right:1em;white-space:nowrap}
#fitplot{max-width:900px;border:1px solid #d5dae1;background:#fff}
"""


def _e(v: Any) -> str:
    return html.escape("" if v is None else str(v), quote=True)


def _fmt(v: Any) -> str:
    """A number for a table cell: 4 significant digits; None and non-finite as "—"."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else "—"
    return _e(v)


def _time(ts: Any) -> str:
    if not isinstance(ts, (int, float)):
        return "—"
    return _dt.datetime.fromtimestamp(ts, _dt.timezone.utc).strftime("%H:%M:%S")


def file_url(campaign: str, rel: str) -> str:
    """URL of the file ``rel`` of ``campaign`` (served by ``/file/…``)."""
    return "/file/" + quote(f"{campaign}/{rel}")


def layout(title: str, body: str, *, scripts: tuple[str, ...] = ()) -> str:
    """A whole page: header with the three links, ``body`` (HTML) and ``scripts`` (URLs)."""
    tags = "".join(f'<script src="{_e(s)}" defer></script>' for s in scripts)
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8>"
            f"<meta name=viewport content='width=device-width,initial-scale=1'>"
            f"<title>{_e(title)} · demcal</title><style>{CSS}</style>{tags}</head><body>"
            f"<header><span class=brand>demcal</span><a href='/'>Campaigns</a>"
            f"<a href='/photos'>Photos</a><a href='/api/campaigns'>API</a></header>"
            f"<main>{body}</main></body></html>")


def error_page(status: int, message: str) -> str:
    return layout(f"{status}", f"<h1>{status}</h1><p class=err>{_e(message)}</p>"
                               "<p><a href='/'>back to the campaigns</a></p>")


def _state(s: dict) -> str:
    st = s.get("state") or "unknown"
    return (f"<span class='state state-{_e(st)}' id=state title='{_e(s.get('state_reason'))}'>"
            f"{_e(st)}</span>")


def _verdict(s: dict) -> str:
    v = s.get("verdict")
    if not v:
        return "<span class=muted id=verdict>—</span>"
    extra = " <span class=muted>(from best.verified)</span>" if s.get("derived") else ""
    return f"<span class='verdict-{_e(v)}' id=verdict>{_e(v.replace('_', ' '))}</span>{extra}"


def _best(best: Any) -> str:
    if not isinstance(best, dict):
        return "—"
    factors = best.get("factors") if isinstance(best.get("factors"), dict) else {}
    txt = ", ".join(f"{_e(k)} = {_fmt(v)}" for k, v in factors.items())
    resp = best.get("response") if isinstance(best.get("response"), dict) else None
    if resp:
        txt += " → " + ", ".join(_fmt(v) for v in resp.values())
    elif best.get("predicted") is not None:
        txt += f" → {_fmt(best.get('predicted'))}"
    return txt or "—"


def _progress(s: dict) -> str:
    done, planned = s.get("done"), s.get("planned")
    failed = s.get("failed") or 0
    txt = f"<span id=done>{_e(done if done is not None else 0)}</span>"
    if planned:
        txt += f" / <span id=planned>{_e(planned)}</span>"
    if failed:
        txt += f" <span class=err>({_e(failed)} failed)</span>"
    return txt


def campaigns_page(root: str, summaries: list[dict]) -> str:
    """``/``: one row per campaign."""
    if not summaries:
        body = (f"<h1>Campaigns</h1><p class=muted>No campaign under <code>{_e(root)}</code> yet "
                "(a folder written by <code>demcal calibrate … --out DIR</code>). "
                "This page reloads every 5 s.</p>")
    else:
        rows = "".join(
            f"<tr><td class=l><a href='/campaign/{quote(s['name'])}'>{_e(s['name'])}</a></td>"
            f"<td class=l>{_e(s.get('title'))}</td><td class=l>{_e(s.get('scene'))}</td>"
            f"<td class=l>{_e(s.get('strategy'))}</td><td class=l>{_state(s)}</td>"
            f"<td>{_progress(s)}</td><td class=l>{_best(s.get('best'))}</td>"
            f"<td class=l>{_verdict(s)}</td></tr>" for s in summaries)
        body = (f"<h1>Campaigns</h1><p class=muted>under <code>{_e(root)}</code>; "
                "this page reloads every 5 s.</p>"
                "<table id=campaigns><tr><th class=l>folder</th><th class=l>name</th>"
                "<th class=l>scene</th><th class=l>strategy</th><th class=l>state</th>"
                "<th>runs done / planned</th><th class=l>best so far</th><th class=l>verdict</th>"
                f"</tr>{rows}</table>")
    body += "<script>setTimeout(()=>location.reload(),5000)</script>"
    return layout("Campaigns", body)


def campaign_live(d: dict) -> str:
    """The live part of a campaign page (re-fetched while the campaign runs)."""
    name = d["name"]
    out = [f"<div id=live data-state='{_e(d.get('state'))}'>"]
    stage = d.get("stage")
    rnd = d.get("round")
    where = " · ".join(x for x in (f"stage {_e(stage)}" if stage else "",
                                   f"round {_e(rnd)}" if rnd is not None else "") if x)
    out.append(f"<div class=card><b>State</b> {_state(d)} {where} &nbsp; <b>Runs</b> "
               f"{_progress(d)} &nbsp; <b>Verdict</b> {_verdict(d)}")
    if d.get("reason") and not d.get("derived"):
        out.append(f"<br><span class=muted>{_e(d['reason'])}</span>")
    if d.get("next_step"):
        out.append(f"<br>next step: {_e(d['next_step'])}")
    if d.get("report"):
        out.append(f"<br><a id=report href='{file_url(name, 'report.html')}'>report.html</a>")
    if d.get("updated_utc"):
        out.append(f" <span class=muted>updated {_e(d['updated_utc'])}</span>")
    out.append("</div>")
    target = d.get("target") if isinstance(d.get("target"), dict) else None
    if target:
        resp = target.get("response") or "angle_deg"
        out.append(f"<p><b>Target</b> {_e(resp)} = {_fmt(target.get('angle_deg'))}"
                   + (f" ± {_fmt(target.get('tolerance_deg'))}" if target.get("tolerance_deg")
                      is not None else "") + f" ({_e(target.get('source'))})</p>")
    best = d.get("best")
    if isinstance(best, dict):
        ver = best.get("verified")
        vtxt = "" if ver is None else (" — verified" if ver else " — not verified")
        out.append(f"<p id=best><b>Best so far</b> {_best(best)}{_e(vtxt)}</p>")
    if d.get("stages"):
        rows = "".join(f"<tr><td class=l>{_e(s['stage'])}</td><td>{s['done']}</td>"
                       f"<td>{s['failed']}</td><td>{s['running']}</td>"
                       f"<td>{s['wall_time_s']:.1f}</td></tr>" for s in d["stages"])
        out.append("<h2>Stages</h2><table id=stages><tr><th class=l>stage / round</th>"
                   "<th>done</th><th>failed</th><th>running</th><th>wall s</th></tr>"
                   f"{rows}</table>")
    if d.get("figures"):
        imgs = "".join(f"<a href='{file_url(name, f)}'><img alt='{_e(f)}' "
                       f"src='{file_url(name, f)}?t={int(d.get('read_at', 0))}'></a>"
                       for f in d["figures"])
        out.append(f"<h2>Figures</h2><div class=figs id=figures>{imgs}</div>")
    if d.get("store_error"):
        out.append(f"<p class=err>{_e(d['store_error'])}</p>")
    runs = d.get("runs") or []
    fn, rn = d.get("factor_names") or [], d.get("response_names") or []
    head = ("<tr><th>#</th><th class=l>stage</th><th class=l>state</th>"
            + "".join(f"<th>{_e(f)}</th>" for f in fn) + "".join(f"<th>{_e(r)}</th>" for r in rn)
            + "<th>wall s</th><th>seed</th><th class=l>started</th><th class=l>heap</th>"
            "<th class=l>error</th></tr>")
    body = []
    for i, r in enumerate(runs, 1):
        resp = r.get("responses") or {}
        img = (f"<a href='{file_url(name, r['heap_side'])}'>heap_side.png</a>"
               if r.get("heap_side") else "")
        body.append(f"<tr class='run-{_e(r['status'])}'><td>{i}</td><td class=l>{_e(r['stage'])}</td>"
                    f"<td class=l>{_e(r['status'])}</td>"
                    + "".join(f"<td>{_fmt(r['factors'].get(f))}</td>" for f in fn)
                    + "".join(f"<td>{_fmt(resp.get(k))}</td>" for k in rn)
                    + f"<td>{_fmt(r.get('wall_time_s'))}</td><td>{_e(r.get('seed'))}</td>"
                    f"<td class=l>{_time(r.get('started_at'))}</td><td class=l>{img}</td>"
                    f"<td class=l>{_e(r.get('error'))}</td></tr>")
    out.append(f"<h2>Runs (<span id=nruns>{len(runs)}</span>)</h2>")
    if runs:
        out.append(f"<table id=runs>{head}{''.join(body)}</table>")
    else:
        out.append("<p class=muted>no run stored yet</p>")
    out.append("</div>")
    return "".join(out)


def campaign_page(d: dict) -> str:
    """``/campaign/<name>``: the live part, re-fetched by ``campaign.js``."""
    name = d["name"]
    title = d.get("title") or name
    body = (f"<h1>{_e(title)}</h1><p class=muted>folder <code>{_e(name)}</code> · scene "
            f"{_e(d.get('scene') or '—')} · strategy {_e(d.get('strategy') or '—')} · "
            f"<a href='/api/campaign/{quote(name)}'>JSON</a> · "
            f"<span id=poll>live: refreshed every 2 s while running</span></p>"
            f"<div id=livebox data-src='/campaign/{quote(name)}/live'>{campaign_live(d)}</div>")
    return layout(title, body, scripts=("/static/campaign.js",))


def photos_page(max_mb: float, max_photos: int, max_mpx: float, force: bool = False) -> str:
    """``/photos``: upload, draw the ROI, measure (``photos.js`` does the browser side)."""
    body = f"""
<h1>Angle of repose from photos</h1>
<p class=muted>The same measurement as <code>demcal aor image --json</code> (Gaussian
inflection method), from the same code. Up to {max_photos} photos, {max_mb:.0f} MB and
{max_mpx:.0f} megapixels each; several photos are replicates (mean ± sd).</p>
<div id=drop>Drop photos here, or <input type=file id=files accept="image/*" multiple></div>
<form class=opts id=opts onsubmit="return false">
<label>flank <select name=flank id=flank><option>both</option><option>left</option>
<option>right</option><option>auto</option></select></label>
<label>scale <select id=scalekind><option value=mm-per-px>mm per pixel</option>
<option value=base-diameter-mm>base diameter (mm)</option></select>
<input id=scale type=number step=any min=0 value=0.1 style="width:7em"></label>
<label><input type=checkbox name=per-flank id=perflank> per flank</label>
<label>heap <select name=heap id=heap><option>auto</option><option>dark</option>
<option>light</option></select></label>
<label>segmentation <select name=segmentation id=segmentation><option>auto</option>
<option>gray</option><option>background</option></select></label>
{"<label title='measure even when no segmentation found a plausible mask'><input type=checkbox id=force> force</label>" if force else ""}
<button id=measure type=button disabled>Measure</button>
<button id=clearroi type=button>Clear ROI</button>
<button id=download type=button disabled>Download JSON</button>
</form>
<p>ROI: <code id=roi>none (drag on the photo)</code></p>
<div class=thumbs id=thumbs></div>
<div id=stage><img id=photo alt=""><canvas id=overlay></canvas></div>
<div id=status class=muted></div>
<div id=results></div>
<img id=fitplot alt="fit plot" hidden>
"""
    return layout("Photos", body, scripts=("/static/photos.js",))
