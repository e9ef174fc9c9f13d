"""``demcal calibrate CAMPAIGN.toml --out DIR``: the whole calibration campaign (docs/calibrate.md)."""

from __future__ import annotations

from pathlib import Path

import typer


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is: the campaign stops, its workers end, status.json says
    "interrupted" and the store resumes (a ``kill PID`` or a batch system's stop)."""


def _stop_on_sigterm() -> None:
    import signal

    def handler(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)   # a second SIGTERM ends it outright
        raise Terminated()

    signal.signal(signal.SIGTERM, handler)


#: Exit status of a campaign stopped by SIGUSR1 once its runs in flight finished (128 + 10,
#: the shell's convention for a signal, as 130 for Ctrl-C and 143 for SIGTERM).
EXIT_STOPPED = 138


def _stop_on_sigusr1(switch) -> None:
    """SIGUSR1: finish the runs in flight, start no other, then stop (resumable). Slurm sends
    it ahead of a job's time limit with ``--signal=USR1@600``; by hand, ``kill -USR1 PID``."""
    import signal

    if not hasattr(signal, "SIGUSR1"):   # not on Windows
        return

    def handler(signum, frame):
        if not switch.requested:
            typer.echo("SIGUSR1: stopping once the runs in flight have finished (no new run starts); "
                       "SIGTERM stops now", err=True)
        switch.request("SIGUSR1")

    signal.signal(signal.SIGUSR1, handler)


def calibrate(
    campaign: Path = typer.Argument(..., help="Campaign file (TOML); see examples/campaign_demo.toml."),
    out: Path = typer.Option(..., "--out", help="Campaign folder: run store, runs, report (resumes if it exists)."),
    scheduler: str | None = typer.Option(None, "--scheduler",
                                         help="Dask scheduler address (tcp://host:8786); default: local processes."),
    json_out: bool = typer.Option(False, "--json", help="Print calibration.json on stdout."),
    adopt: bool = typer.Option(False, "--adopt-runs",
                               help="Reuse the store's runs of an older code version once the cheapest "
                                    "of each scene and preset is reproduced bit for bit."),
) -> None:
    """Run (or resume) a calibration campaign: target AoR → the study's pipeline (screening →
    Box-Behnken → response surface → optimizer → replicated verification → refinement rounds)
    or a sequential Bayesian design → report. The last line is the verdict; exit 0 verified,
    1 completed but not verified or undecided (the verdict line says which), 2 bad input or a simulator that could not run; stopped
    early, 130 (Ctrl-C) or 143 (SIGTERM: runs in flight lost) or 138 (SIGUSR1: runs in flight
    finished first), all resumable."""
    from demcal.calibrate.bond import bond_number_lines
    from demcal.calibrate.campaign import run_campaign
    from demcal.calibrate.runner import StopRequested, StopSwitch
    from demcal.calibrate.verdict.uncertainty import per_target
    from demcal.calibrate.verdict.verification import homogeneity_warning
    from demcal.cli._paths import out_dir
    from demcal.errors import SimulationError

    out_dir(out, "--out")
    _stop_on_sigterm()
    switch = StopSwitch()
    _stop_on_sigusr1(switch)

    def bond_numbers(cfg, here) -> None:   # stderr: --json keeps stdout clean
        from demcal.calibrate.conditions import rolling_model_lines

        for line in bond_number_lines(cfg, here) + rolling_model_lines(cfg, here):
            typer.echo(line, err=True)

    def warn(line: str, info: bool = False) -> None:   # said before the stage it concerns runs
        typer.echo(line if info else f"warning: {line}", err=True)

    try:
        res = run_campaign(campaign, out, scheduler=scheduler, progress=True, on_checked=bond_numbers,
                           on_warning=warn, stop=switch, adopt=adopt)
    except SimulationError as exc:   # e.g. a worker process died: resumable, not a user mistake
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    except StopRequested as exc:
        typer.echo(f"stopped ({exc}) after the runs in flight: the finished runs are in "
                   f"{out / 'runs.sqlite'}; run the same command again to resume", err=True)
        raise typer.Exit(EXIT_STOPPED) from None
    except KeyboardInterrupt as exc:
        why = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        typer.echo(f"{why}: the finished runs are in {out / 'runs.sqlite'}; "
                   "run the same command again to resume", err=True)
        raise typer.Exit(143 if isinstance(exc, Terminated) else 130) from None
    cal = res.calibration
    verdict = cal.get("verdict")
    code = {"verified": 0, "not_verified": 1, "undecided": 1}.get(verdict, 2)
    if res.failure is not None:   # the simulator failed: its own words, then the verdict
        f = res.failure
        typer.echo(f"error: {f['message']}", err=True)
        if f.get("stderr_tail"):
            typer.echo("stderr of the first failed run (its last lines):", err=True)
            for line in f["stderr_tail"].splitlines():
                typer.echo(f"  {line}", err=True)
    if json_out:
        from demcal.jsonio import dumps

        typer.echo(dumps(cal))
        raise typer.Exit(code)
    if res.failure is not None:
        typer.echo(f"verdict: failed ({cal.get('next_step')})")
        raise typer.Exit(2)
    from rich.console import Console
    from rich.table import Table

    console = Console()
    for t in res.targets:
        label = "" if len(res.targets) == 1 else f"{t['name']}: "
        unit = t.get("unit", "°")
        if unit == "°":
            value = f"AoR [bold]{t['angle_deg']:.2f}°[/bold]"
        else:
            value = f"[bold]{t['value']:.4g} {unit}[/bold]"
        scene = f"{t['scene']} scene, " if len(res.targets) > 1 and t.get("scene") else ""
        console.print(f"{label}target {value} ({scene}{t['source']}, response {t['response']}"
                      + (f", tolerance ±{t['tolerance']:g}" + ("°" if unit == "°" else f" {unit}")
                         if len(res.targets) > 1 else "") + ")")
    if res.bayes is not None:
        o = res.bayes
        b = o.best
        if b:
            vals = ", ".join(f"{k} = {v:.4g}" for k, v in b["factors"].items())
            units = {t["name"]: ("°" if t.get("unit", "°") == "°" else " " + t["unit"]) for t in res.targets}
            got = ", ".join(f"{b['response'][k]:.2f}{units.get(k, '°')} ({b['error'][k]:+.2f}{units.get(k, '°')})"
                            for k in b["response"])
            console.print(f"best ({'verified' if o.verified else 'NOT verified'}): {vals} → {got}")
        console.print(f"bayes: {o.runs_used} runs, {o.stop_reason}; posterior set: "
                      f"{len(o.posterior)} samples ({100 * o.posterior_fraction:.1f} % of the box)")
    if res.screening_result is not None:
        console.print("significant (screening): " + (", ".join(res.screening_result.significant) or "none"))
    if res.rsm_result is not None:
        console.print(f"response surface on {', '.join(res.rsm_factors)}: R² {res.rsm_result.r_squared:.3f}")
    if res.multifidelity is not None:
        _print_multifidelity(console, cal)
    elif res.solutions:
        table = Table(title="calibrated parameter sets")
        table.add_column("#", justify="right")
        for n in res.solutions[0]["varied"]:
            table.add_column(n, justify="right")
        for c in ("predicted", "verified (mean ± 90 % CI)", "error", "decision"):
            table.add_column(c, justify="right")

        def f(x):
            return "n/a" if x is None else f"{x:.2f}°"

        def mean_ci(s):
            if s.get("verified_deg") is None:
                return "n/a"
            h = s.get("half_width_deg")
            n = len(s.get("verified_runs") or [])
            return f"{s['verified_deg']:.2f}°" + (f" ± {h:.2f}°" if h is not None else "") + f" (n={n})"

        for s in res.solutions:
            table.add_row(str(s["rank"]), *[f"{s['factors'][n]:.4g}" for n in s["varied"]],
                          f(s["predicted_deg"]), mean_ci(s), f(s["error_deg"]),
                          s.get("decision") or ("yes" if s.get("verified") else "no"))
        console.print(table)
    b = res.runs
    console.print(f"runs: {b['ran']} run now, {b['reused']} reused, {b['failed']} failed; "
                  f"report: {out / 'report.html'}")
    for note in res.notes:
        console.print(f"[yellow]note:[/yellow] {note}")
    n = cal.get("noise") or {}
    if n.get("sd") is not None:
        console.print(f"noise: sd {n['sd']:.2f}° ({n['dof']} dof, {n['runs']} runs in {n['groups']} "
                      f"replicate groups: {n['source']})")
        if (w := homogeneity_warning(n)) is not None:
            console.print(f"  [yellow]{w}[/yellow]")
    else:
        console.print("noise: not measured (no replicated runs)")
    for name, nb in (cal.get("noise_by_target") or {}).items():
        if nb.get("sd") is not None:
            console.print(f"  {name}: noise sd {nb['sd']:.3g} ({nb['dof']} dof)")
    for name, rec in per_target(cal.get("identifiability")):
        sv = ", ".join(f"{v:.3g}" for v in rec["singular_values"])
        words = "; ".join(u["words"] for u in rec["unresolved"])
        console.print(f"identifiability{f' ({name})' if name else ''}: {rec['n_unresolved']} unresolved "
                      f"direction(s) of {len(rec['factors'])} (singular values {sv})"
                      + (f": {words}" if words else ""), soft_wrap=True)
    for name, rec in per_target(cal.get("intervals")):
        if rec.get("factors"):
            console.print(f"{100 * rec['level']:.0f} % credible intervals{f' ({name})' if name else ''}: "
                          + "; ".join(f"{n} {f['low']:.4g}–{f['high']:.4g}" for n, f in rec["factors"].items()),
                          soft_wrap=True)
    rounds = cal.get("rounds") or []
    if rounds and cal.get("strategy") == "study":
        console.print(f"rounds: {len(rounds)} (" + "; ".join(
            f"{r['round']}: {_round_word(r)}" for r in rounds) + ")")
    elif rounds and cal.get("strategy") == "bayes":
        console.print(f"verifications: {len(rounds)} (" + "; ".join(
            f"point {r['candidate']}: {r.get('decision') or ('verified' if r['verified'] else 'not verified')}"
            f" ({len(r.get('runs') or [])} runs)" for r in rounds) + ")")
    colour = {"verified": "green", "not_verified": "yellow", "undecided": "yellow"}.get(verdict, "red")
    console.print(f"[bold {colour}]verdict: {verdict}[/bold {colour}] — {cal.get('verdict_reason')}; "
                  f"next step: {cal.get('next_step')}", soft_wrap=True)
    if code:
        raise typer.Exit(code)


def _round_word(r: dict) -> str:
    """A study round's outcome in the verdict's words."""
    if r.get("verified"):
        return "verified"
    if r.get("undecided"):
        return "undecided"
    return "not verified"


def _print_multifidelity(console, cal: dict) -> None:
    """The multi-fidelity summary: runs and CPU time per level, ρ, each target's answer."""
    from rich.table import Table

    mf = cal["multifidelity"]
    levels = [lv["name"] for lv in mf["levels"]]
    console.print("levels: " + "; ".join(f"{n} {mf['runs_per_level'].get(n, 0)} runs, "
                                         f"{mf['cpu_s_per_level'].get(n, 0.0):.0f} CPU-s" for n in levels)
                  + (f"; ρ {mf['rho'][-1]['rho']:.3g}" if mf.get("rho") else "")
                  + (f"; {levels[0]} fit Q² {mf['cheap_fit']['loo_q2']:.2f} (leave-one-out)"
                     if (mf.get("cheap_fit") or {}).get("loo_q2") is not None else "")
                  + f"; {mf['stop_reason']}")
    sols = mf.get("solutions") or []
    if not sols or all(s.get("factors") is None for s in sols):
        return
    names = list(next(s["factors"] for s in sols if s.get("factors")))
    table = Table(title=f"calibrated parameter sets (verified at the {levels[1]} level)")
    for c in ["target", *names, "predicted", "verified (mean ± 90 % CI)", f"{levels[1]} runs", "ok"]:
        table.add_column(c, justify="right")
    for s in sols:
        v = s.get("verification") or {}
        f = s.get("factors") or {}
        h = v.get("half_width_deg")
        mean = ("n/a" if v.get("mean_deg") is None else f"{v['mean_deg']:.2f}°"
                + (f" ± {h:.2f}°" if h is not None else "") + f" (n={v.get('n')})")
        pred = s.get("predicted_deg")
        table.add_row(f"{s['target']} {s['target_deg']:.2f}°", *[f"{f[n]:.4g}" if n in f else "n/a" for n in names],
                      "n/a" if pred is None else f"{pred:.2f}°", mean, str(s.get("top_runs")),
                      "yes" if s.get("verified") else "no")
    console.print(table)


def register(app: typer.Typer) -> None:
    """Add ``demcal calibrate`` to the root app."""
    app.command("calibrate")(calibrate)
