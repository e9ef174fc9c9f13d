"""Which test each target of a campaign is measured in, and what of a run it compares.

A campaign calibrates one parameter set against one or several targets (docs/calibrate.md,
"Several tests"). Each target names its *scene* (the test: ``repose``, ``cylinder``,
``command``; default the campaign's ``scene``), its *response* and its condition (``set``).
A *condition* is a (scene, set) pair: every point of a design is run once per distinct
condition, and one run gives every response of its scene, so two targets of the same
heap (its angle and its bulk density) cost one run. Runs of different scenes at the same
factors share nothing but the factor values (their run configs differ, and the run key
names the scene: :func:`demcal.calibrate.store.runstore.run_key`).

A scene's settings come from ``[scenes.NAME]`` (validated by the scene's own
``config_model``), else from the scene's own table when the campaign file has one
(``[base]`` for ``repose``, ``[command]`` for ``command``), else from the model's defaults.

The response ``profile_rms_mm`` is derived here, not by a scene: the RMS vertical distance
(mm) between a run's measured heap profile (``profile`` of its result) and the target's mean
profile of replicate photos, by :func:`demcal.aor.profile_compare.profile_rms_mm`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demcal.config.campaign import PROFILE_RESPONSE, CampaignConfig, factor_centres
from demcal.errors import InputError

#: Responses the campaign derives from a run's outputs (any scene that writes them).
DERIVED_RESPONSES = (PROFILE_RESPONSE,)


def target_scene(cfg: CampaignConfig, t) -> str:
    """The scene a target is measured in: its own, else the campaign's."""
    return t.scene or cfg.scene


def used_scenes(cfg: CampaignConfig) -> list[str]:
    """Every scene the campaign runs, the campaign's own first."""
    out = [cfg.scene] if any(target_scene(cfg, t) == cfg.scene for t in cfg.all_targets) else []
    for t in cfg.all_targets:
        s = target_scene(cfg, t)
        if s not in out:
            out.append(s)
    return out


def settings_for(cfg: CampaignConfig, name: str) -> Any:
    """The settings of scene ``name`` in this campaign (see the module docstring)."""
    from demcal.config.base import validate
    from demcal.scenes.base import get_scene

    scene = get_scene(name)
    if name in cfg.scenes:
        raw = cfg.scenes[name]
        if not isinstance(raw, dict):
            raise InputError(f"[scenes.{name}]: expected a table")
        return validate(scene.config_model, raw, f"campaign [scenes.{name}]")
    if scene.table in type(cfg).model_fields:
        got = getattr(cfg, scene.table, None)
        if got is not None:
            return got
    try:
        return scene.config_model()
    except Exception:   # a model with required keys: the table must be given
        raise InputError(f"scene {name!r} needs a [scenes.{name}] table "
                         f"(or [{scene.table}])") from None


def responses_for(cfg: CampaignConfig, name: str) -> tuple[str, ...]:
    """The named responses scene ``name`` gives with this campaign's settings."""
    from demcal.scenes.base import get_scene

    scene = get_scene(name)
    return tuple(getattr(scene, "responses_of", lambda s: scene.responses)(settings_for(cfg, name)))


def response_for(cfg: CampaignConfig, t) -> str:
    """The response a target is compared with: its own, else the campaign's (for a target of
    the campaign's scene), else its scene's default."""
    from demcal.scenes.base import get_scene

    name = target_scene(cfg, t)
    if t.response:
        return t.response
    if cfg.response and name == cfg.scene:
        return cfg.response
    return get_scene(name).default_response


@dataclass(frozen=True)
class ScenePlan:
    """One test a campaign runs: its registry name, its validated settings and the named
    responses it gives with them."""

    name: str
    settings: Any
    responses: tuple[str, ...]


@dataclass(frozen=True)
class CampaignPlan:
    """A campaign's conditions resolved once: every scene it runs (the campaign's own
    first) with its settings and responses, and each target's scene and response, in the
    order of ``cfg.all_targets``. The strategies and the run helpers read this instead of
    resolving a scene's settings again (the :class:`~demcal.calibrate.context.Context`
    holds it)."""

    scenes: tuple[ScenePlan, ...]
    target_scenes: tuple[str, ...]
    target_responses: tuple[str, ...]

    def get(self, name: str) -> ScenePlan | None:
        """The plan of scene ``name``; None when no target is measured in it."""
        return next((s for s in self.scenes if s.name == name), None)


def plan_campaign(cfg: CampaignConfig) -> CampaignPlan:
    """The :class:`CampaignPlan` of a schema-valid campaign (its scenes' settings validated
    by each scene's own model)."""
    scenes = tuple(ScenePlan(n, settings_for(cfg, n), responses_for(cfg, n)) for n in used_scenes(cfg))
    return CampaignPlan(scenes=scenes,
                        target_scenes=tuple(target_scene(cfg, t) for t in cfg.all_targets),
                        target_responses=tuple(response_for(cfg, t) for t in cfg.all_targets))


def condition_of(target: dict) -> tuple[str, tuple[str, ...]]:
    """A measured target's condition: (scene, set)."""
    return (target.get("scene") or "repose", tuple(target.get("set") or ()))


def conditions(targets: list[dict]) -> tuple[list[tuple[str, tuple[str, ...]]], list[int]]:
    """The distinct conditions of the targets, in order, and each target's index into them."""
    conds: list[tuple[str, tuple[str, ...]]] = []
    which = []
    for t in targets:
        c = condition_of(t)
        if c not in conds:
            conds.append(c)
        which.append(conds.index(c))
    return conds, which


def _key_hint(keys) -> str:
    keys = sorted(keys)
    return ", ".join(keys[:8]) + (f", ... ({len(keys)} keys)" if len(keys) > 8 else "")


def check_campaign_scenes(cfg: CampaignConfig, here: Path) -> None:
    """The scene-specific checks of a schema-valid campaign, for every scene it runs: the
    scene exists, every response named is one it gives (or a derived one), every factor key
    is a physical parameter of every scene (a factor is one parameter of the material, set
    alike in every test), the scene's ``check`` passes, and every target's condition gives a
    run config. Called before anything is created."""
    from demcal.scenes.base import get_scene

    unknown = sorted(set(cfg.scenes) - set(used_scenes(cfg)))
    if unknown:
        raise InputError(f"[scenes.{unknown[0]}]: no target is measured in the {unknown[0]} scene")
    if cfg.response is not None and cfg.response not in responses_for(cfg, cfg.scene) + DERIVED_RESPONSES:
        raise InputError(f"response {cfg.response!r}: the {cfg.scene} scene gives "
                         f"{', '.join(responses_for(cfg, cfg.scene))}")
    for name in used_scenes(cfg):
        scene = get_scene(name)
        settings = settings_for(cfg, name)
        responses = responses_for(cfg, name)
        for t in cfg.all_targets:
            if target_scene(cfg, t) != name:
                continue
            r = response_for(cfg, t)
            if r not in responses and r not in DERIVED_RESPONSES:
                raise InputError(f"response {r!r}: the {name} scene gives {', '.join(responses)}")
        allowed = scene.parameter_keys(settings)
        for f in cfg.factors:
            if f.key not in allowed:
                raise InputError(f"factor {f.name}: key {f.key!r} is not a physical parameter of the "
                                 f"{name} scene (factors may set: {_key_hint(allowed)})")
        scene.check(settings, here, cfg.factors)
        mids = factor_centres(cfg.factors)
        for t in cfg.all_targets:
            if target_scene(cfg, t) == name and t.set:
                scene.run_config(settings, here, mids, 0, t.set)


def rolling_model_lines(cfg: CampaignConfig, here: Path) -> list[str]:
    """A warning when the campaign's tests run different rolling models: a factor on
    ``rolling_friction`` then sets the coefficient of a different law in each (EDEM's type A
    brakes a body's own spin, type C the spin relative to its partner; a drum's cohesive bed
    needs C, docs/drum.md). Scenes whose configs have no ``run.rolling_model`` (external
    simulators) are left out."""
    from demcal.scenes.base import get_scene

    mids = factor_centres(cfg.factors)
    models: dict[str, str] = {}
    for name in used_scenes(cfg):
        try:
            run = get_scene(name).run_config(settings_for(cfg, name), here, mids, 0).get("run") or {}
        except (InputError, NotImplementedError, AttributeError):
            continue
        if isinstance(run, dict) and run.get("rolling_model") in ("A", "C"):
            models[name] = run["rolling_model"]
    if len(set(models.values())) < 2:
        return []
    said = ", ".join(f"{n} {m}" for n, m in models.items())
    return [f"warning: the tests run different rolling models ({said}): rolling_friction is the "
            "coefficient of a different law in each; set run.rolling_model alike in every "
            "test's set (docs/drum.md, \"Cohesion and rolling type A\")"]


# ------------------------------------------------------------------ a run's value for a target

def _named_response(summary: dict, which: str) -> float:
    """A named response of a run's summary, NaN when missing (as
    :func:`demcal.calibrate.runs.response_of`, which imports this module)."""
    got = summary.get("responses")
    v = got.get(which) if isinstance(got, dict) else None
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    return float(v) if ok else math.nan


def _run_profile(summary: dict, run_dir: Path | None) -> dict | None:
    prof = summary.get("profile")
    if not isinstance(prof, dict) and run_dir is not None:
        p = Path(run_dir) / "result.json"
        try:
            if p.is_file() and p.stat().st_size < 16_000_000:
                prof = json.loads(p.read_text()).get("profile")
        except (OSError, ValueError, AttributeError):
            prof = None
    if not isinstance(prof, dict) or not isinstance(prof.get("x_mm"), list) or not isinstance(prof.get("y_mm"), list):
        return None
    return prof


def profile_rms(summary: dict, target: dict, run_dir: Path | None = None) -> tuple[float, str | None]:
    """``profile_rms_mm`` of a run against a target's mean profile, and why it has none."""
    prof = _run_profile(summary, run_dir)
    if prof is None:
        return math.nan, "the run gives no heap profile (result.json has no 'profile')"
    from demcal.aor.profile_compare import profile_rms_mm

    try:
        v = float(profile_rms_mm(prof, target["profile"]))
    except (ValueError, InputError) as exc:
        return math.nan, f"profile comparison refused: {exc}"
    return (v, None) if math.isfinite(v) else (math.nan, "profile comparison gave no number")


def value_of(summary: dict | None, target: dict, run_dir: Path | None = None) -> tuple[float, str | None]:
    """A run's value of a target's response (NaN when missing) and why it is missing (None
    when it is not, or when the run itself is missing: the caller knows why)."""
    if summary is None:
        return math.nan, None
    if target["response"] == PROFILE_RESPONSE:
        return profile_rms(summary, target, run_dir)
    v = _named_response(summary, target["response"])
    if math.isfinite(v):
        return v, None
    refused = summary.get("refused") if isinstance(summary.get("refused"), dict) else {}
    return math.nan, str(refused.get(target["response"]) or f"no {target['response']}")
