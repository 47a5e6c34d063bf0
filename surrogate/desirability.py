"""Derringer-Suich desirability and the multistart bounded solve.

Each response gets a goal that maps its predicted value to an individual
desirability d in [0, 1]; the overall desirability is the weighted geometric
mean D = (prod d_i^r_i)^(1 / sum r_i), with r_i the importance of goal i.

References
----------
Derringer, G. & Suich, R., Simultaneous optimization of several response
variables, J. Qual. Technol. 12 (1980) 214-219,
doi:10.1080/00224065.1980.11980968.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np
import pandas as pd
from scipy.optimize import minimize
from scipy.stats import qmc

from .response_surface import ResponseSurface

__all__ = [
    "DesirabilityResult",
    "Maximize",
    "Minimize",
    "Target",
    "overall_desirability",
    "solve_desirability",
]


def _check_goal(goal, where: str) -> None:
    for name in ("weight", "importance"):
        v = getattr(goal, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(
                f"The {name!r} parameter of {where} must be a float in the range (0, inf). "
                f"Got {v!r} instead."
            )
    for name in ("low", "high"):
        v = getattr(goal, name)
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ValueError(
                f"The {name!r} parameter of {where} must be a finite number or None. Got {v!r} instead."
            )
    if goal.low is not None and goal.high is not None and not goal.low < goal.high:
        raise ValueError(
            f"The 'high' parameter of {where} must be greater than low={goal.low}. "
            f"Got {goal.high!r} instead."
        )


@dataclass(frozen=True)
class Target:
    """Aim a response at ``value``; d falls to 0 at ``low`` and ``high``.

    Parameters
    ----------
    value : float
        Target [response units].
    low, high : float, optional
        Limits where d = 0. Default: the observed response range of the
        surface (as Design-Expert does), widened to include ``value`` so that
        an unreachable target gives d < 1 instead of an error.
    weight : float
        Shape exponent (1 = linear ramps).
    importance : float
        Exponent r of this goal in the overall geometric mean (Design-Expert:
        1 to 5, default 3).
    """

    value: float
    low: float | None = None
    high: float | None = None
    weight: float = 1.0
    importance: float = 3.0

    def __post_init__(self) -> None:
        if not (isinstance(self.value, (int, float)) and math.isfinite(self.value)):
            raise ValueError(
                f"The 'value' parameter of Target must be a finite number. Got {self.value!r} instead."
            )
        _check_goal(self, "Target")
        if (self.low is not None and self.value < self.low) or (
            self.high is not None and self.value > self.high
        ):
            raise ValueError(
                f"The 'value' parameter of Target must lie within [low, high] = "
                f"[{self.low}, {self.high}]. Got {self.value!r} instead."
            )

    def resolve(self, y_range: tuple[float, float]) -> "Target":
        """Fill default limits from the observed range ``(min, max)``."""
        lo = self.low if self.low is not None else min(y_range[0], self.value)
        hi = self.high if self.high is not None else max(y_range[1], self.value)
        return replace(self, low=lo, high=hi)

    def __call__(self, y: np.ndarray) -> np.ndarray:
        return _target_desirability(y, self.low, self.value, self.high, self.weight)

    def violation(self, y: np.ndarray) -> np.ndarray:
        """Normalised distance outside [low, high] (0 inside)."""
        return _limit_violation(y, self.low, self.high)


def _target_desirability(y, low, value, high, weight: float = 1.0) -> np.ndarray:
    """d of a :class:`Target`: ((y - low) / (value - low))^weight up to ``value``,
    ((high - y) / (high - value))^weight above it, 0 outside [low, high]. The limits
    and the value broadcast against ``y`` (one target per row, for instance)."""
    y = np.asarray(y, dtype=float)
    lo, t, hi = (np.asarray(v, dtype=float) for v in (low, value, high))
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(t > lo, (y - lo) / (t - lo), np.where(y == t, 1.0, 0.0))
        down = np.where(hi > t, (hi - y) / (hi - t), np.where(y == t, 1.0, 0.0))
    d = np.where((y >= lo) & (y <= t), up, np.where((y > t) & (y <= hi), down, 0.0))
    return np.clip(d, 0.0, 1.0) ** weight


def _limit_violation(y, low, high) -> np.ndarray:
    """Distance of ``y`` outside [low, high] over the range's width (0 inside); broadcasts."""
    return (np.maximum(low - y, 0) + np.maximum(y - high, 0)) / (high - low)


@dataclass(frozen=True)
class Minimize:
    """d = 1 at or below ``low``, 0 at or above ``high`` (defaults: observed range)."""

    low: float | None = None
    high: float | None = None
    weight: float = 1.0
    importance: float = 3.0

    def __post_init__(self) -> None:
        _check_goal(self, type(self).__name__)

    def resolve(self, y_range: tuple[float, float]):
        return replace(
            self,
            low=self.low if self.low is not None else y_range[0],
            high=self.high if self.high is not None else y_range[1],
        )

    def __call__(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        z = np.clip((self.high - y) / (self.high - self.low), 0.0, 1.0)
        return z**self.weight

    def violation(self, y: np.ndarray) -> np.ndarray:
        return np.maximum(y - self.high, 0) / (self.high - self.low)


@dataclass(frozen=True)
class Maximize(Minimize):
    """d = 0 at or below ``low``, 1 at or above ``high`` (defaults: observed range)."""

    def __call__(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        z = np.clip((y - self.low) / (self.high - self.low), 0.0, 1.0)
        return z**self.weight

    def violation(self, y: np.ndarray) -> np.ndarray:
        return np.maximum(self.low - y, 0) / (self.high - self.low)


def overall_desirability(d: Mapping[str, np.ndarray], goals: Mapping[str, object]) -> np.ndarray:
    """Weighted geometric mean of individual desirabilities (importance as weights)."""
    r = np.array([goals[k].importance for k in d], dtype=float)
    stack = np.vstack([np.asarray(d[k], dtype=float) for k in d])
    with np.errstate(divide="ignore"):
        logd = np.log(stack)
    out = np.exp((r[:, None] * logd).sum(axis=0) / r.sum())
    return np.where((stack > 0).all(axis=0), out, 0.0)


@dataclass
class DesirabilityResult:
    """The best factor setting found by :func:`solve_desirability`.

    Attributes
    ----------
    params : dict
        Factor values by name, natural units.
    symbols : dict
        Factor name -> symbol (``{"dynamic_friction_pp": "ppd"}``).
    desirability : float
        Overall desirability D in [0, 1].
    individual : dict
        Individual desirability per response.
    predicted : dict
        Predicted response values at ``params`` [response units].
    goals : dict
        The goals with their resolved limits.
    alternatives : list of DesirabilityResult
        Other distinct local optima, best first; a non-empty list with D close
        to the best one means the calibration is not unique.
    message : str
        What the solution means (target reached or not, ties).
    """

    params: dict[str, float]
    symbols: dict[str, str]
    desirability: float
    individual: dict[str, float]
    predicted: dict[str, float]
    goals: dict[str, object]
    alternatives: list["DesirabilityResult"] = field(default_factory=list)
    message: str = ""

    @property
    def by_symbol(self) -> dict[str, float]:
        """``params`` keyed by factor symbol (``{"ppd": 0.377, ...}``)."""
        return {self.symbols[k]: v for k, v in self.params.items()}

    @property
    def reached(self) -> bool:
        """True when every goal is fully met (D >= 0.999)."""
        return self.desirability >= 0.999

    @property
    def unique(self) -> bool:
        """False when another distinct optimum is (nearly) as desirable."""
        return not any(a.desirability >= self.desirability - 1e-3 for a in self.alternatives)

    def to_frame(self) -> pd.DataFrame:
        """Best solution and alternatives as one table (one row each)."""
        rows = []
        for i, r in enumerate([self, *self.alternatives]):
            row = {"solution": i + 1, **r.by_symbol, **r.predicted, "desirability": r.desirability}
            rows.append(row)
        return pd.DataFrame(rows).set_index("solution")


def _validate(surfaces, goals):
    if not surfaces:
        raise ValueError("The 'surfaces' parameter of solve_desirability must be a non-empty dict.")
    for k, s in surfaces.items():
        if not isinstance(s, ResponseSurface) or not hasattr(s, "coef_"):
            raise ValueError(
                f"The surfaces[{k!r}] parameter of solve_desirability must be a fitted "
                f"ResponseSurface. Got {type(s).__name__} instead."
            )
    unknown = [k for k in goals if k not in surfaces]
    if unknown:
        raise KeyError(f"Goals {unknown} have no surface. Surfaces: {list(surfaces)}")
    if not goals:
        raise ValueError("The 'goals' parameter of solve_desirability must name at least one response.")
    for k, g in goals.items():
        if not isinstance(g, (Target, Minimize)):
            raise ValueError(
                f"The goals[{k!r}] parameter of solve_desirability must be a Target, Minimize or "
                f"Maximize. Got {g!r} instead."
            )
    spaces = [s.space_ for s in surfaces.values()]
    names = spaces[0].names
    for k, s in surfaces.items():
        if s.space_.names != names:
            raise ValueError(
                f"All surfaces must share the same factors in the same order; {k!r} has "
                f"{s.space_.names}, the first has {names}."
            )
    return spaces[0]


def solve_desirability(
    surfaces: Mapping[str, ResponseSurface],
    goals: Mapping[str, Target | Minimize | Maximize],
    bounds: Mapping[str, tuple[float, float]] | None = None,
    *,
    n_starts: int = 24,
    seed: int | None = 0,
    distinct_tol: float = 0.05,
) -> DesirabilityResult:
    """Maximise the overall desirability over a box of factor values.

    Parameters
    ----------
    surfaces : dict of str to ResponseSurface
        Fitted surfaces, keyed by response name; all on the same factors.
    goals : dict of str to Target, Minimize or Maximize
        A goal per response to optimise (a subset of ``surfaces``).
    bounds : dict, optional
        ``{factor name or symbol: (low, high)}`` in natural units. Default:
        each factor's low/high. Bounds beyond the fitted region are refused.
    n_starts : int
        Number of Latin-hypercube starts of the local (bounded Nelder-Mead)
        searches, plus the centre of the box.
    seed : int, optional
        Seed of the starts (``numpy.random.default_rng`` semantics).
    distinct_tol : float
        Two optima closer than this in every coded factor are the same.

    Returns
    -------
    DesirabilityResult
    """
    space = _validate(surfaces, goals)
    if not (isinstance(n_starts, int) and n_starts >= 1):
        raise ValueError(
            f"The 'n_starts' parameter of solve_desirability must be an int in the range [1, inf). "
            f"Got {n_starts!r} instead."
        )
    # The region every surface was fitted on (intersection of their extents).
    extent = np.column_stack([
        np.max([s.coded_extent_[:, 0] for s in surfaces.values()], axis=0),
        np.min([s.coded_extent_[:, 1] for s in surfaces.values()], axis=0),
    ])
    box = np.array([[-1.0, 1.0]] * len(space))
    box = np.clip(box, extent[:, 0], extent[:, 1])
    for key, (lo, hi) in (bounds or {}).items():
        i = space.index(key)
        f = space[i]
        c = np.sort(f.to_coded(np.array([lo, hi], dtype=float)))
        if c[0] < extent[i, 0] - 1e-9 or c[1] > extent[i, 1] + 1e-9 or not lo < hi:
            lo_n, hi_n = f.to_natural(extent[i])
            raise ValueError(
                f"The bounds[{key!r}] parameter of solve_desirability must be an increasing range "
                f"within the fitted region [{lo_n:g}, {hi_n:g}] {f.units}. Got {(lo, hi)!r} instead."
            )
        box[i] = c
    resolved = {k: g.resolve(surfaces[k].y_range_) for k, g in goals.items()}
    coefs = {k: surfaces[k].coef_.to_numpy() for k in goals}

    def evaluate(c: np.ndarray):
        pred = {k: float((surfaces[k].model_rows(c[None, :]) @ coefs[k])[0]) for k in goals}
        d = {k: float(resolved[k](np.array([pred[k]]))[0]) for k in goals}
        D = float(overall_desirability({k: np.array([v]) for k, v in d.items()}, resolved)[0])
        return pred, d, D

    def objective(c: np.ndarray) -> float:
        pred, d, D = evaluate(c)
        if D > 0:
            return -D
        return float(sum(resolved[k].violation(np.array([pred[k]]))[0] for k in goals)) + 1e-12

    rng = np.random.default_rng(seed)
    k = len(space)
    unit = qmc.LatinHypercube(d=k, seed=rng).random(n_starts)
    starts = np.vstack([box.mean(axis=1), box[:, 0] + unit * (box[:, 1] - box[:, 0])])
    width = box[:, 1] - box[:, 0]

    def local(x0: np.ndarray) -> tuple[float, np.ndarray]:
        # Bounded Nelder-Mead restarted from its own result with a fresh simplex of
        # 10% of the box, until it stops improving: a single run can stall on the
        # kink of a Target or against a bound.
        x, f_best = x0, np.inf
        for _ in range(6):
            simplex = np.vstack([x, x + np.diag(0.1 * width * np.where(x + 0.1 * width > box[:, 1], -1, 1))])
            r = minimize(objective, x, method="Nelder-Mead", bounds=box,
                         options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 4000 * k,
                                  "initial_simplex": simplex})
            x = np.clip(r.x, box[:, 0], box[:, 1])
            if r.fun > f_best - 1e-12:
                break
            f_best = float(r.fun)
        return (-f_best if f_best <= 0 else 0.0), x

    sols = [local(x0) for x0 in starts]
    sols.sort(key=lambda t: -t[0])
    distinct: list[tuple[float, np.ndarray]] = []
    for D, c in sols:
        if all(np.max(np.abs(c - c2)) > distinct_tol for _, c2 in distinct):
            distinct.append((D, c))

    def build(c: np.ndarray) -> DesirabilityResult:
        pred, d, D = evaluate(c)
        nat = space.to_natural(c[None, :])[0]
        return DesirabilityResult(
            params={f.name: float(v) for f, v in zip(space, nat)},
            symbols={f.name: f.label for f in space},
            desirability=D, individual=d, predicted=pred, goals=dict(resolved),
        )

    results = [build(c) for _, c in distinct]
    best, alternatives = results[0], [r for r in results[1:] if r.desirability > 0]
    best.alternatives = alternatives
    best.message = _message(best, surfaces)
    return best


def _message(best: DesirabilityResult, surfaces) -> str:
    parts = []
    if best.reached:
        parts.append("all goals met (desirability 1)")
    else:
        for k, g in best.goals.items():
            if best.individual[k] < 0.999:
                u = surfaces[k].response_units_
                aim = f"target {g.value:g}" if isinstance(g, Target) else type(g).__name__.lower()
                parts.append(
                    f"{k}: best predicted {best.predicted[k]:.4g} {u} against {aim} "
                    f"(d = {best.individual[k]:.3f}); the target is not reachable within the bounds"
                    if isinstance(g, Target) else f"{k}: d = {best.individual[k]:.3f} ({aim})"
                )
    ties = [a for a in best.alternatives if a.desirability >= best.desirability - 1e-3]
    if ties:
        parts.append(
            f"NOT UNIQUE: {len(ties)} other distinct setting(s) reach the same desirability; "
            "add a response that separates them"
        )
    return "; ".join(parts)
