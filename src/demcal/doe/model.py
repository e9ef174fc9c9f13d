"""Polynomial response models: terms, coded ↔ actual coefficients, prediction, JSON.

A term is a monomial in the factors, written with the factor names: ``A`` (linear), ``A^2``
(square), ``A*B`` (two-way interaction). A fitted model keeps its coefficients in coded
units (the fit is done there: well conditioned) and, derived exactly by expanding
``c = (x - m)/h``, in actual units — the form a paper prints, e.g. θ = b0 + b1·A + ... .
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field
from itertools import combinations
from math import comb
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from demcal.doe.factors import Factor, factors_from_dicts
from demcal.config.base import check_readable_file
from demcal.errors import InputError
from demcal.jsonio import read_json, write_json

INTERCEPT = "Intercept"
MODEL_KIND = "demcal.response_model"

Exponents = tuple[int, ...]


def term_name(exps: Exponents, names: Sequence[str]) -> str:
    """Name of a monomial from its exponents: ``(1, 0)`` → ``A``, ``(2, 0)`` → ``A^2``, ``(1, 1)`` → ``A*B``."""
    parts = []
    for e, n in zip(exps, names):
        if e == 1:
            parts.append(n)
        elif e > 1:
            parts.append(f"{n}^{e}")
    return "*".join(parts) if parts else INTERCEPT


def parse_term(name: str, names: Sequence[str]) -> Exponents:
    """Exponents of a term name (inverse of :func:`term_name`)."""
    exps = [0] * len(names)
    if name == INTERCEPT:
        return tuple(exps)
    index = {n: i for i, n in enumerate(names)}
    for part in name.split("*"):
        base, _, power = part.partition("^")
        if base not in index:
            raise InputError(f"term {name!r} names an unknown factor {base!r}")
        try:
            p = int(power) if power else 1
        except ValueError:
            raise InputError(f"term {name!r}: bad power {power!r}") from None
        exps[index[base]] += p
    return tuple(exps)


def linear_terms(k: int) -> list[Exponents]:
    return [tuple(int(i == j) for i in range(k)) for j in range(k)]


def quadratic_terms(k: int) -> list[Exponents]:
    """Full quadratic in Minitab's order: linear, squares, two-way interactions."""
    sq = [tuple(2 * int(i == j) for i in range(k)) for j in range(k)]
    inter = [tuple(int(i in (a, b)) for i in range(k)) for a, b in combinations(range(k), 2)]
    return linear_terms(k) + sq + inter


def term_kind(exps: Exponents) -> str:
    """``"linear"``, ``"square"``, ``"interaction"`` or ``"other"``."""
    nz = [e for e in exps if e]
    if nz == [1]:
        return "linear"
    if nz == [2]:
        return "square"
    if nz == [1, 1]:
        return "interaction"
    return "other"


def model_matrix(x: np.ndarray, terms: Sequence[Exponents]) -> np.ndarray:
    """Columns ``[1, term_1(x), ...]`` for rows of ``x`` (shape ``(n, k)``)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    if not len(terms):
        return np.ones((x.shape[0], 1))
    e = np.asarray(terms, dtype=float)                      # (p, k)
    return np.column_stack([np.ones(x.shape[0]), np.prod(x[:, None, :] ** e[None], axis=2)])


def coded_to_actual(coded: Mapping[Exponents, float], factors: Sequence[Factor]) -> dict[Exponents, float]:
    """Expand a polynomial in coded units into one in actual units.

    Each coded monomial ``∏ c_j^e_j`` with ``c_j = (x_j - m_j)/h_j`` becomes
    ``∏_j h_j^-e_j Σ_i C(e_j, i) x_j^i (-m_j)^(e_j - i)``; like monomials are summed.
    Exact: no refit, so no loss from the poor conditioning of actual units (G ~ 1e8 Pa).
    """
    k = len(factors)
    out: dict[Exponents, float] = {}
    for exps, b in coded.items():
        # expansion factor by factor: list of (partial exponents, coefficient)
        partial: list[tuple[list[int], float]] = [([0] * k, float(b))]
        for j, e in enumerate(exps):
            if e == 0:
                continue
            m, h = factors[j].mid, factors[j].half_range
            new = []
            for ex, c in partial:
                for i in range(e + 1):
                    ex2 = ex.copy()
                    ex2[j] = i
                    new.append((ex2, c * comb(e, i) * (-m) ** (e - i) / h**e))
            partial = new
        for ex, c in partial:
            key = tuple(ex)
            out[key] = out.get(key, 0.0) + c
    return out


@dataclass
class ResponseModel:
    """A fitted polynomial model of one response over a factor box.

    Attributes
    ----------
    response : str
        Response name (column of the results table).
    factors : list of Factor
        The factor box; predictions outside it are extrapolation.
    terms : list of str
        Model terms (without the intercept), names as in :func:`term_name`.
    coded_coefficients : dict
        ``Intercept`` and one coefficient per term, coded units.
    coefficients : dict
        The same polynomial in actual units (may hold a lower-order monomial that a
        non-hierarchical coded model implies).
    statistics : dict
        Fit summary (``r_squared`` ...), informative only.
    """

    response: str
    factors: list[Factor]
    terms: list[str]
    coded_coefficients: dict[str, float]
    coefficients: dict[str, float] = field(default_factory=dict)
    statistics: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = self.factor_names
        self._exps = [parse_term(t, names) for t in self.terms]
        missing = [t for t in [INTERCEPT, *self.terms] if t not in self.coded_coefficients]
        if missing:
            raise InputError(f"model has no coefficient for term(s) {', '.join(missing)}")
        self._b = np.array([self.coded_coefficients[t] for t in [INTERCEPT, *self.terms]], dtype=float)
        if not self.coefficients:
            actual = coded_to_actual(
                {parse_term(t, names): float(self.coded_coefficients[t]) for t in [INTERCEPT, *self.terms]},
                self.factors)
            order = [tuple([0] * len(names))] + [e for e in self._exps]
            keys = order + sorted(set(actual) - set(order), key=lambda e: (sum(e), e))
            self.coefficients = {term_name(e, names): float(actual[e]) for e in keys if e in actual}

    @property
    def factor_names(self) -> list[str]:
        return [f.name for f in self.factors]

    # -- prediction
    def _as_coded(self, x) -> np.ndarray:
        if isinstance(x, pd.DataFrame):
            missing = [n for n in self.factor_names if n not in x.columns]
            if missing:
                raise InputError(f"missing factor column(s): {', '.join(missing)}")
            x = x[self.factor_names].to_numpy(float)
        elif isinstance(x, Mapping):
            missing = [n for n in self.factor_names if n not in x]
            if missing:
                raise InputError(f"missing factor value(s): {', '.join(missing)}")
            x = np.array([[float(x[n]) for n in self.factor_names]])
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[1] != len(self.factors):
            raise InputError(f"expected {len(self.factors)} factor values per point, got {x.shape[1]}")
        return np.column_stack([f.to_coded(x[:, j]) for j, f in enumerate(self.factors)])

    def predict(self, x) -> np.ndarray:
        """Predicted response at points in actual units (DataFrame, mapping or ``(n, k)`` array)."""
        return self.predict_coded(self._as_coded(x))

    def predict_coded(self, c) -> np.ndarray:
        """Predicted response at points in coded units, shape ``(n, k)``."""
        return model_matrix(np.atleast_2d(c), self._exps) @ self._b

    def equation(self, *, digits: int = 6, coded: bool = False) -> str:
        """The model as ``response = b0 + b1·A + ...`` text."""
        coefs = self.coded_coefficients if coded else self.coefficients
        s = f"{self.response} = {coefs[INTERCEPT]:.{digits}g}"
        for t, b in coefs.items():
            if t == INTERCEPT:
                continue
            s += f" {'-' if b < 0 else '+'} {abs(b):.{digits}g}*{t}" if "*" not in t else \
                f" {'-' if b < 0 else '+'} {abs(b):.{digits}g}*({t})"
        return s

    # -- persistence
    def to_dict(self) -> dict:
        return {
            "kind": MODEL_KIND,
            "version": 1,
            "response": self.response,
            "factors": [f.to_dict() for f in self.factors],
            "terms": list(self.terms),
            "coded_coefficients": {k: float(v) for k, v in self.coded_coefficients.items()},
            "coefficients": {k: float(v) for k, v in self.coefficients.items()},
            "statistics": self.statistics,
        }

    def save(self, path: str | Path) -> None:
        """Write the model as JSON (terms, coefficients, factor box)."""
        write_json(path, self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping, source: str = "model") -> "ResponseModel":
        if not isinstance(d, Mapping) or d.get("kind") != MODEL_KIND:
            raise InputError(f"{source}: not a demcal response model (kind != {MODEL_KIND!r})")
        try:
            factors = factors_from_dicts(d["factors"])
            coefs = d["coded_coefficients"]
            if not isinstance(coefs, Mapping):
                raise InputError("coded_coefficients: expected a table of term: number")
            coded = {}
            for k, v in coefs.items():
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise InputError(f"coded_coefficients.{k}: expected a number, got {v!r:.40}")
                if not math.isfinite(float(v)):
                    raise InputError(f"coded_coefficients.{k}: must be finite")
                coded[str(k)] = float(v)
            terms = d["terms"]
            if not isinstance(terms, list) or not all(isinstance(t, str) for t in terms):
                raise InputError("terms: expected a list of term names")
            stats = d.get("statistics", {})
            return cls(response=str(d["response"]), factors=factors, terms=list(terms),
                       coded_coefficients=coded,
                       statistics=dict(stats) if isinstance(stats, Mapping) else {})
        except KeyError as exc:
            raise InputError(f"{source}: missing key {exc.args[0]!r}") from None
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None
        except (TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"{source}: malformed model ({str(exc)[:100]})") from None

    @classmethod
    def load(cls, path: str | Path) -> "ResponseModel":
        """Read a model written by :meth:`save`."""
        p = Path(path)
        check_readable_file(p, "model JSON file")
        return cls.from_dict(read_json(p, "model JSON file"), str(p))
