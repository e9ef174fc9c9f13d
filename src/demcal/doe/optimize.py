"""Response optimizer: Derringer–Suich desirability inside the factor box.

Each response ``y_i`` gets an individual desirability ``d_i ∈ [0, 1]`` (Derringer & Suich
1980, J. Quality Technology 12, 214-219):

- maximize:  ``d = 0`` for ``y ≤ L``, ``((y − L)/(U − L))^s`` for ``L < y < U``, 1 above;
- minimize:  ``d = 1`` for ``y ≤ L``, ``((U − y)/(U − L))^s``, 0 above ``U``;
- target T:  ``((y − L)/(T − L))^s`` for ``L ≤ y ≤ T``, ``((U − y)/(U − T))^t`` for
  ``T ≤ y ≤ U``, 0 outside ``[L, U]``;

and the composite is the weighted geometric mean ``D = (∏ d_i^r_i)^(1/Σ r_i)`` with
importances ``r_i``. Bounds ``L, U`` default to the reachable range of the model over the
box (widened to include a target outside it, so that the closest point is still found).

One response cannot pin down several factors: the points with ``ŷ(x) = T`` form a
(k − 1)-dimensional set. The optimizer then returns several distinct solutions and, on
request, a one-parameter family (:class:`SolutionFamily`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import minimize

from demcal.doe.designs import check_seed
from demcal.doe.model import ResponseModel
from demcal.errors import InputError
from demcal.resources import check_memory, format_seconds

GOALS = ("target", "minimize", "maximize")
#: Default time budget of the multi-start search, s (``--force`` lifts it).
MAX_SECONDS = 600.0


@dataclass(frozen=True)
class Goal:
    """What one response should do.

    Parameters
    ----------
    response : str
        The response (a model's ``response``).
    goal : {"target", "minimize", "maximize"}
    target : float, optional
        Required for ``goal="target"``.
    lower, upper : float, optional
        Desirability bounds ``L, U``; default the reachable range over the box.
    weight, weight_upper : float
        Shape exponents ``s`` (below the target, or the only one) and ``t`` (above the
        target; default ``weight``). 1 = linear; > 1 puts emphasis near the target.
    importance : float
        Relative importance ``r`` in the composite desirability.
    """

    response: str
    goal: str = "target"
    target: float | None = None
    lower: float | None = None
    upper: float | None = None
    weight: float = 1.0
    weight_upper: float | None = None
    importance: float = 1.0

    def __post_init__(self) -> None:
        if self.goal not in GOALS:
            raise InputError(f"goal must be one of {', '.join(GOALS)}, got {self.goal!r}")
        if self.goal == "target" and self.target is None:
            raise InputError(f"response {self.response}: a target goal needs a target value")
        if self.target is not None and not math.isfinite(self.target):
            raise InputError(f"response {self.response}: target must be a finite number")
        if not self.weight > 0 or (self.weight_upper is not None and not self.weight_upper > 0):
            raise InputError(f"response {self.response}: weights must be > 0")
        if not self.importance > 0:
            raise InputError(f"response {self.response}: importance must be > 0")
        if self.lower is not None and self.upper is not None and not self.lower < self.upper:
            raise InputError(f"response {self.response}: lower bound must be below upper bound")


def desirability(y, goal: Goal) -> np.ndarray:
    """Individual Derringer–Suich desirability of response values ``y`` (bounds resolved)."""
    y = np.asarray(y, dtype=float)
    L, U, s = goal.lower, goal.upper, goal.weight
    t = goal.weight if goal.weight_upper is None else goal.weight_upper
    if L is None or U is None:
        raise InputError(f"response {goal.response}: desirability bounds are not set")
    d = np.zeros_like(y)
    if goal.goal == "maximize":
        d = np.clip((y - L) / (U - L), 0.0, 1.0) ** s
    elif goal.goal == "minimize":
        d = np.clip((U - y) / (U - L), 0.0, 1.0) ** s
    else:
        T = goal.target
        lo = (y >= L) & (y <= T)
        hi = (y > T) & (y <= U)
        d[lo] = 1.0 if T == L else ((y[lo] - L) / (T - L)) ** s
        d[hi] = ((U - y[hi]) / (U - T)) ** t if U > T else 0.0
        d[y == T] = 1.0
    return d


@dataclass
class Solution:
    """One optimum: factor settings (actual units), predictions, desirabilities."""

    factors: dict[str, float]
    coded: dict[str, float]
    predicted: dict[str, float]
    desirability: float
    individual: dict[str, float]

    def to_dict(self, single: str | None = None) -> dict:
        d = {"factors": self.factors, "coded": self.coded,
             "predicted": self.predicted[single] if single else self.predicted,
             "desirability": self.desirability, "individual_desirability": self.individual}
        if single:
            d["predicted_all"] = self.predicted
        return d


@dataclass
class SolutionFamily:
    """A one-parameter family of exact solutions of one target.

    ``sweep`` is stepped across its range; at each value the other factors are those closest
    to the box centre (coded units) that still give ``ŷ = target``. Values of ``sweep`` for
    which no setting reaches the target are left out.
    """

    sweep: str
    target: float
    points: list[dict[str, float]]        # factor values (actual) and "predicted"
    note: str

    def to_dict(self) -> dict:
        return {"sweep": self.sweep, "target": self.target, "points": self.points, "note": self.note}


@dataclass
class OptimizationResult:
    solutions: list[Solution]
    goals: list[Goal]
    reachable: dict[str, tuple[float, float]]
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    family: SolutionFamily | None = None

    @property
    def best(self) -> Solution:
        return self.solutions[0]

    def to_dict(self) -> dict:
        single = self.goals[0].response if len(self.goals) == 1 else None
        return {
            "solutions": [s.to_dict(single) for s in self.solutions],
            "goals": [g.__dict__ for g in self.goals],
            "reachable": {k: list(v) for k, v in self.reachable.items()},
            "warnings": self.warnings,
            "notes": self.notes,
            "family": self.family.to_dict() if self.family else None,
        }


def _goals_from(models: list[ResponseModel], targets) -> list[Goal]:
    by_name = {m.response: m for m in models}
    if isinstance(targets, (int, float)) and not isinstance(targets, bool):
        if len(models) != 1:
            raise InputError("a single target value needs a single model; give one goal per response")
        return [Goal(response=models[0].response, goal="target", target=float(targets))]
    if isinstance(targets, Goal):
        targets = [targets]
    if isinstance(targets, Mapping):
        goals = [v if isinstance(v, Goal) else Goal(response=k, goal="target", target=float(v))
                 for k, v in targets.items()]
    else:
        goals = list(targets)
    if not goals:
        raise InputError("no goals given")
    for g in goals:
        if g.response not in by_name:
            raise InputError(f"goal for {g.response!r} but no model of that response "
                             f"(models: {', '.join(by_name)})")
    return goals


def _check_same_box(models: list[ResponseModel]) -> None:
    ref = [(f.name, f.low, f.high) for f in models[0].factors]
    for m in models[1:]:
        if [(f.name, f.low, f.high) for f in m.factors] != ref:
            raise InputError("all models must share the same factors and factor box")


def optimize(models: ResponseModel | Sequence[ResponseModel], targets, *, n_starts: int = 24,
             n_solutions: int = 5, min_distance: float = 0.25, seed: int = 0,
             fixed: Mapping[str, float] | None = None, family: bool | None = None,
             sweep: str | None = None, family_points: int = 11,
             max_seconds: float | None = MAX_SECONDS) -> OptimizationResult:
    """Find factor settings that best meet the goals, by multi-start search in the box.

    Parameters
    ----------
    models : ResponseModel or sequence of them
        One fitted model per response, all over the same factor box.
    targets : float, mapping or sequence of Goal
        A number (target of the single model's response), ``{response: target}``, or
        :class:`Goal` objects for minimize/maximize, bounds, weights and importance.
    n_starts : int
        Starting points (a Latin hypercube in coded units, plus the centre).
    n_solutions : int
        At most this many distinct solutions, best desirability first (ties: nearest the
        box centre first).
    min_distance : float
        Solutions closer than this (Euclidean, coded units) count as the same.
    seed : int
        Seed of the starting points.
    fixed : mapping, optional
        Factors held at given actual values.
    family : bool, optional
        Compute a :class:`SolutionFamily`; default: when there is one target goal and more
        than one free factor.
    sweep : str, optional
        Factor stepped along in the family; default the free factor with the smallest
        first-order influence (the one most likely to reach the target over its whole range).
    family_points : int
        Points of the family.
    max_seconds : float or None
        Time budget of the multi-start search: the time of the first starts, measured, is
        extrapolated to all of them and a search projected to take longer is refused
        (:class:`InputError` naming the estimate); ``None`` (``--force``) lifts the limit and
        the memory check of the starting points.

    Returns
    -------
    OptimizationResult
        ``warnings`` says when a target is outside the reachable range (the solutions are
        then the closest points); ``notes`` says when the goals do not pin down the factors.
    """
    models = [models] if isinstance(models, ResponseModel) else list(models)
    if not models:
        raise InputError("no model given")
    for what, v in (("number of starts", n_starts), ("number of solutions", n_solutions),
                    ("family points", family_points)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise InputError(f"{what} must be an integer >= 1, got {v!r}")
    check_seed(seed)
    _check_same_box(models)
    goals = _goals_from(models, targets)
    by_name = {m.response: m for m in models}
    factors = models[0].factors
    names = [f.name for f in factors]
    k = len(factors)
    fixed = dict(fixed or {})
    for nm, v in fixed.items():
        if nm not in names:
            raise InputError(f"cannot fix {nm!r}: not a factor of the model ({', '.join(names)})")
        f = factors[names.index(nm)]
        if not f.low <= float(v) <= f.high:
            raise InputError(f"fixed value {nm} = {v} is outside the factor box [{f.low}, {f.high}]")
    free = [j for j in range(k) if names[j] not in fixed]
    if not free:
        raise InputError("every factor is fixed: nothing to optimize")
    base = np.zeros(k)
    for nm, v in fixed.items():
        base[names.index(nm)] = float(factors[names.index(nm)].to_coded(float(v)))

    def full(z: np.ndarray) -> np.ndarray:
        c = base.copy()
        c[free] = z
        return c

    # Guards before allocating: the Latin hypercube (a few n_starts × free arrays) and the
    # model matrix of the starts; then a lower bound of the search time, from one local
    # search timed here (each start does at least one).
    n_terms = max(len(m.terms) + 1 for m in models)
    check_memory(8.0 * n_starts * (4 * len(free) + n_terms + 2), f"{n_starts} optimizer starts",
                 force=max_seconds is None, hint="use fewer --starts (or --force)")
    if max_seconds is not None:
        t0 = time.perf_counter()
        g0 = by_name[goals[0].response]
        minimize(lambda z: float(g0.predict_coded(full(z))[0]), np.zeros(len(free)),
                 bounds=[(-1.0, 1.0)] * len(free), method="L-BFGS-B")
        _check_time(time.perf_counter() - t0, n_starts, max_seconds, "at least ")
    rng = np.random.default_rng(seed)
    starts = _latin_hypercube(max(n_starts - 1, 1), len(free), rng)
    starts = np.vstack([np.zeros(len(free)), starts])
    bounds = [(-1.0, 1.0)] * len(free)

    def pred(g: Goal, z) -> float:
        return float(by_name[g.response].predict_coded(full(np.asarray(z)))[0])

    # reachable range of each response over the (free part of the) box
    reachable: dict[str, tuple[float, float]] = {}
    for g in goals:
        lo = min(minimize(lambda z: pred(g, z), s0, bounds=bounds, method="L-BFGS-B").fun for s0 in starts[:6])
        hi = -min(minimize(lambda z: -pred(g, z), s0, bounds=bounds, method="L-BFGS-B").fun for s0 in starts[:6])
        grid = by_name[g.response].predict_coded(_embed(base, free, starts))
        reachable[g.response] = (float(min(lo, grid.min())), float(max(hi, grid.max())))

    warnings: list[str] = []
    notes: list[str] = []
    resolved = []
    for g in goals:
        ymin, ymax = reachable[g.response]
        if g.goal == "target":
            L = min(ymin, g.target) if g.lower is None else g.lower
            U = max(ymax, g.target) if g.upper is None else g.upper
            if not L <= g.target <= U:
                raise InputError(f"response {g.response}: target {g.target} is outside its bounds [{L}, {U}]")
            if g.target < ymin or g.target > ymax:
                near = ymin if g.target < ymin else ymax
                warnings.append(
                    f"target {g.target:g} of {g.response} is outside the reachable range "
                    f"[{ymin:.4g}, {ymax:.4g}] over the factor box; the closest solution gives {near:.4g}")
        else:
            L = ymin if g.lower is None else g.lower
            U = ymax if g.upper is None else g.upper
        if not U > L:
            U = L + max(abs(L), 1.0) * 1e-9  # a flat response: every point is as good
        resolved.append(replace(g, lower=float(L), upper=float(U)))
    goals = resolved
    r = np.array([g.importance for g in goals])

    def composite(z) -> tuple[float, dict[str, float], dict[str, float]]:
        yv = {g.response: pred(g, z) for g in goals}
        d = {g.response: float(desirability(np.array([yv[g.response]]), g)[0]) for g in goals}
        dv = np.array([d[g.response] for g in goals])
        D = float(np.exp((r * np.log(np.maximum(dv, 1e-300))).sum() / r.sum())) if np.all(dv > 0) else 0.0
        return D, yv, d

    def objective(z) -> float:
        # smooth surrogate of 1 − D: Σ r (1 − d)² plus a pull back into [L, U] where d = 0
        total = 0.0
        for g, ri in zip(goals, r):
            y = pred(g, z)
            span = g.upper - g.lower
            d = float(desirability(np.array([y]), g)[0])
            total += ri * (1.0 - d) ** 2
            if d == 0.0:
                out = (g.lower - y) if y < g.lower else (y - g.upper) if y > g.upper else 0.0
                if g.goal == "target":
                    out = abs(y - g.target)
                total += ri * (1.0 + (out / span) ** 2)
        return total / r.sum()

    n_target = sum(g.goal == "target" for g in goals)
    found = []
    t0 = time.perf_counter()
    for i, s0 in enumerate(starts):
        if max_seconds is not None and i in (4, 32):   # extrapolate the measured time per start
            _check_time((time.perf_counter() - t0) / i, len(starts), max_seconds, "about ")
        res = minimize(objective, s0, bounds=bounds, method="L-BFGS-B")
        z = np.clip(res.x, -1.0, 1.0)
        z = _polish(z, goals, pred)
        D, yv, d = composite(z)
        if 0.0 < D < 1.0 and n_target == 0:
            # the surrogate is flat near an optimum of a minimize/maximize goal: refine on D itself
            ref = minimize(lambda w: -composite(w)[0], z, bounds=bounds, method="L-BFGS-B")
            z2 = np.clip(ref.x, -1.0, 1.0)
            if composite(z2)[0] > D:
                z = z2
                D, yv, d = composite(z)
        found.append((D, z, yv, d))
    found.sort(key=lambda t: (-round(t[0], 9), float(np.linalg.norm(t[1]))))
    solutions: list[Solution] = []
    kept: list[np.ndarray] = []
    for D, z, yv, d in found:
        if any(np.linalg.norm(z - o) < min_distance for o in kept):
            continue
        kept.append(z)
        c = full(z)
        solutions.append(Solution(
            factors={nm: float(factors[j].to_actual(c[j])) for j, nm in enumerate(names)},
            coded={nm: float(c[j]) for j, nm in enumerate(names)},
            predicted=yv, desirability=D, individual=d))
        if len(solutions) >= n_solutions:
            break

    if n_target == len(goals) and len(goals) < len(free):
        notes.append(
            f"{len(goals)} response(s) cannot pin down {len(free)} free factors: the best settings form a "
            f"{len(free) - len(goals)}-dimensional set; the solutions listed are distinct points of it")
    fam = None
    if family is None:
        family = len(goals) == 1 and n_target == 1 and len(free) >= 2
    if family:
        if len(goals) != 1 or goals[0].goal != "target":
            raise InputError("a family of solutions needs exactly one target goal")
        fam = _family(by_name[goals[0].response], goals[0], factors, free, base, sweep, family_points)
        notes.append(fam.note)
    return OptimizationResult(solutions=solutions, goals=goals, reachable=reachable,
                              warnings=warnings, notes=notes, family=fam)


def _check_time(per_start: float, n_starts: int, max_seconds: float, about: str) -> None:
    """Refuse a multi-start search projected (``per_start`` s, measured) beyond ``max_seconds``."""
    if per_start * n_starts > max_seconds:
        raise InputError(
            f"{n_starts} optimizer starts would take {about}{format_seconds(per_start * n_starts)} "
            f"({per_start * 1e3:.3g} ms each, measured), more than the limit "
            f"{format_seconds(max_seconds)}; use fewer --starts (or --force)")


def _embed(base: np.ndarray, free: list[int], z: np.ndarray) -> np.ndarray:
    """Full coded points: ``base`` (the fixed factors) with the free columns set from ``z``."""
    c = np.tile(base, (len(z), 1))
    c[:, free] = z
    return c


def _latin_hypercube(n: int, k: int, rng: np.random.Generator) -> np.ndarray:
    cut = (np.arange(n)[:, None] + rng.random((n, k))) / n
    for j in range(k):
        cut[:, j] = rng.permutation(cut[:, j])
    return 2 * cut - 1


def _polish(z: np.ndarray, goals: Sequence[Goal], pred) -> np.ndarray:
    """Newton steps onto ``ŷ = T`` for a single target goal (L-BFGS-B stops a little short)."""
    if len(goals) != 1 or goals[0].goal != "target":
        return z
    g = goals[0]
    for _ in range(20):
        y = pred(g, z)
        err = y - g.target
        if abs(err) < 1e-10 * max(1.0, abs(g.target)):
            break
        h = 1e-6
        grad = np.array([(pred(g, z + h * e) - pred(g, z - h * e)) / (2 * h) for e in np.eye(len(z))])
        # only move factors that are not pinned against the box in the direction of the step
        step_dir = -err * grad
        free = ~(((z >= 1.0) & (step_dir > 0)) | ((z <= -1.0) & (step_dir < 0)))
        gg = grad * free
        nrm = float(gg @ gg)
        if nrm == 0:
            break
        z_new = np.clip(z - err * gg / nrm, -1.0, 1.0)
        if abs(pred(g, z_new) - g.target) >= abs(err):
            break
        z = z_new
    return z


def _family(model: ResponseModel, goal: Goal, factors, free: list[int], base: np.ndarray,
            sweep: str | None, n_points: int) -> SolutionFamily:
    names = [f.name for f in factors]
    if sweep is None:
        # the free factor with the smallest first-order coefficient
        lin = {nm: abs(model.coded_coefficients.get(nm, 0.0)) for nm in names}
        sweep = min((names[j] for j in free), key=lambda nm: lin[nm])
    if sweep not in names:
        raise InputError(f"sweep factor {sweep!r} is not a factor of the model")
    js = names.index(sweep)
    if js not in free:
        raise InputError(f"sweep factor {sweep!r} is fixed")
    others = [j for j in free if j != js]
    T = goal.target
    span = goal.upper - goal.lower
    points = []
    prev = np.zeros(len(others))
    for v in np.linspace(-1.0, 1.0, n_points):
        def full(w, v=v):
            c = base.copy()
            c[js] = v
            c[others] = w
            return c

        def resid(w):
            return float(model.predict_coded(full(w))[0]) - T

        best = None
        for w0 in (prev, np.zeros(len(others))):
            res = minimize(lambda w: float(w @ w), w0, method="SLSQP", bounds=[(-1, 1)] * len(others),
                           constraints=[{"type": "eq", "fun": resid}], options={"ftol": 1e-12, "maxiter": 200})
            if abs(resid(res.x)) < 1e-6 * max(span, 1e-12) and (best is None or res.x @ res.x < best @ best):
                best = np.clip(res.x, -1, 1)
        if best is None:
            continue
        prev = best
        c = full(best)
        pt = {nm: float(factors[j].to_actual(c[j])) for j, nm in enumerate(names)}
        pt["predicted"] = float(model.predict_coded(c)[0])
        points.append(pt)
    kdim = len(free) - 1
    note = (f"one target fixes one combination of the factors: the exact solutions form a "
            f"{kdim}-dimensional set in the box. Family shown: {sweep} stepped across its range, "
            f"the other free factors nearest the box centre ({len(points)} of {n_points} steps reach the target)")
    return SolutionFamily(sweep=sweep, target=float(T), points=points, note=note)
