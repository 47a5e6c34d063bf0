"""Uncertainty of calibrated parameters.

A calibration solves surfaces(x) = targets. Two things make x uncertain: the
experimental scatter of the targets, and the surrogate's own error (its
coefficients are estimated from a finite, noisy design). Both are propagated
by Monte Carlo: each draw perturbs the targets with their standard deviations
and the coefficients of every surface with their OLS covariance, then solves
the calibration again within the bounds, by the estimator that gave the
nominal value: weighted least squares by default, or the desirability
optimum when ``goals`` are given (the two agree where every target can be
met; where one cannot, they trade the targets off differently, and draws of
the other estimator would give an interval that need not contain the value).
The result gives an interval and a correlation for each calibrated
parameter, and the linearised (delta-method, least-squares) covariance
beside it as a check.

References
----------
Kennedy, M. C. & O'Hagan, A., Bayesian calibration of computer models,
J. R. Stat. Soc. B 63 (2001) 425-464, doi:10.1111/1467-9868.00294 (sources of
calibration uncertainty). JCGM 101:2008, Evaluation of measurement data -
Supplement 1: propagation of distributions using a Monte Carlo method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd
import xarray as xr
from scipy.optimize import least_squares

from ._terms import model_matrix, model_matrix_jacobian
from .desirability import Target, _limit_violation, _target_desirability
from .response_surface import ResponseSurface

__all__ = ["CalibrationUncertainty", "calibration_uncertainty"]


@dataclass
class CalibrationUncertainty:
    """Monte Carlo uncertainty of calibrated factor values.

    Attributes
    ----------
    value : dict
        Nominal calibrated values by factor name [natural units].
    std : dict
        Standard deviation of the draws.
    interval : dict
        Central interval at ``level`` (percentiles of the draws).
    correlation : pandas.DataFrame
        Correlation matrix of the calibrated parameters (NaN for one that every
        draw puts on the same bound).
    linearised_std : dict
        Delta-method standard deviation at the nominal solution (targets'
        scatter plus surrogate variance), for comparison.
    at_bound : dict
        Fraction of draws whose solution sits on a bound (a large fraction
        means the interval is truncated by the bounds).
    draws : xarray.Dataset
        The solutions of every draw (dimension ``draw``).
    level : float
        Confidence level of ``interval``.
    symbols : dict
        Factor name -> symbol.
    objective : str
        What each draw solved: ``"least_squares"`` or ``"desirability"``.
    """

    value: dict[str, float]
    std: dict[str, float]
    interval: dict[str, tuple[float, float]]
    correlation: pd.DataFrame
    linearised_std: dict[str, float]
    at_bound: dict[str, float]
    draws: xr.Dataset
    level: float
    symbols: dict[str, str]
    objective: str = "least_squares"

    def to_frame(self) -> pd.DataFrame:
        """One row per parameter: value, std, interval, linearised std, at-bound fraction."""
        pct = round(100 * self.level)
        return pd.DataFrame(
            {
                "symbol": [self.symbols[k] for k in self.value],
                "value": list(self.value.values()),
                "std": [self.std[k] for k in self.value],
                f"low_{pct}": [self.interval[k][0] for k in self.value],
                f"high_{pct}": [self.interval[k][1] for k in self.value],
                "linearised_std": [self.linearised_std[k] for k in self.value],
                "at_bound": [self.at_bound[k] for k in self.value],
            },
            index=list(self.value),
        )


def _err(name: str, constraint: str, value: object) -> ValueError:
    return ValueError(
        f"The {name!r} parameter of calibration_uncertainty must be {constraint}. Got {value!r} instead."
    )


def _desirability_optima(box: np.ndarray, powers: list, betas: list[np.ndarray],
                         goals: list[Target], y_ranges: list[tuple[float, float]],
                         t: np.ndarray, *, chunk: int = 1024) -> np.ndarray:
    """Coded desirability optimum of each draw, by a coarse grid and local refinement.

    ``betas[j]`` is (n, p_j) (the coefficients of response j in every draw) and
    ``t`` is (n, n_responses) (the drawn target values). Each draw's ``Target``
    takes its drawn value, with the goal's limits, or the surface's observed
    range widened to the value where a limit is not set (``Target.resolve``).
    The objective is that of :func:`surrogate.solve_desirability`: -D where
    D > 0, else the summed normalised violation of the limits. A grid of about
    4000 points finds the best region of every draw at once (global, as the
    multistart solve is); Nelder-Mead, run on all draws at once with the restarts
    of the multistart solve, then refines it to 1e-8 of the coded range.
    """
    k = box.shape[0]
    n = t.shape[0]
    m = max(3, int(round(4000 ** (1.0 / k))))
    axes = [np.linspace(lo, hi, m) for lo, hi in box]
    coarse = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, k)
    X0 = [model_matrix(coarse, P) for P in powers]
    lo_, hi_ = [], []
    for j, (g, (ylo, yhi)) in enumerate(zip(goals, y_ranges)):
        lo_.append(np.full(n, g.low) if g.low is not None else np.minimum(ylo, t[:, j]))
        hi_.append(np.full(n, g.high) if g.high is not None else np.maximum(yhi, t[:, j]))
    r = np.array([g.importance for g in goals], dtype=float)

    def objective(pred: list[np.ndarray], rows: np.ndarray) -> np.ndarray:
        # pred[j]: (len(rows), points) predictions of response j for draws ``rows``
        logd = np.zeros_like(pred[0])
        alive = np.ones(pred[0].shape, dtype=bool)
        viol = np.zeros_like(pred[0])
        for j, g in enumerate(goals):
            y = pred[j]
            lo, hi, tv = lo_[j][rows, None], hi_[j][rows, None], t[rows, j][:, None]
            d = _target_desirability(y, lo, tv, hi, g.weight)
            alive &= d > 0
            logd += r[j] * np.log(np.where(d > 0, d, 1.0))
            viol += _limit_violation(y, lo, hi)
        D = np.exp(logd / r.sum())
        return np.where(alive, -D, viol + 1e-12)

    best = np.empty((n, k))
    f_best = np.empty(n)
    for s0 in range(0, n, chunk):
        rows = np.arange(s0, min(n, s0 + chunk))
        f = objective([(X @ b[rows].T).T for X, b in zip(X0, betas)], rows)
        pick = np.argmin(f, axis=1)
        best[rows] = coarse[pick]
        f_best[rows] = f[np.arange(len(rows)), pick]
    # Nelder-Mead on every draw at once (the local search of solve_desirability, whose
    # simplex follows a ridge that runs obliquely to the axes, such as the kink of a
    # Target the optimum sits on: a fixed-pattern search stalls there), restarted from
    # its result with a fresh simplex of 10% of the box until it stops improving.
    width = box[:, 1] - box[:, 0]
    lo_box, hi_box = box[:, 0], box[:, 1]

    def f_at(pts: np.ndarray, rows: np.ndarray) -> np.ndarray:
        # pts: (len(rows), q, k) -> objective (len(rows), q)
        flat = pts.reshape(-1, k)
        pred = [np.einsum("rpt,rt->rp", model_matrix(flat, P).reshape(len(rows), -1, len(b[0])),
                          b[rows]) for P, b in zip(powers, betas)]
        return objective(pred, rows)

    todo = np.arange(n)
    for _restart in range(6):  # only the draws that the last round improved start again
        improved_rows = []
        for s0 in range(0, todo.size, chunk):
            rows = todo[s0:s0 + chunk]
            x = best[rows]
            step = np.where(x + 0.1 * width > hi_box, -0.1, 0.1) * width       # (r, k)
            S = np.concatenate([x[:, None, :], x[:, None, :] + np.eye(k)[None] * step[:, None, :]],
                               axis=1)
            S = np.clip(S, lo_box, hi_box)
            F = f_at(S, rows)
            _nelder_mead(S, F, lambda pts, rows=rows: f_at(pts, rows), lo_box, hi_box, 200 * k,
                         1e-8 * width.max())
            o = np.argmin(F, axis=1)
            f_new = F[np.arange(len(rows)), o]
            better = f_new < f_best[rows] - 1e-12
            best[rows[better]] = S[np.arange(len(rows))[better], o[better]]
            f_best[rows[better]] = f_new[better]
            improved_rows.append(rows[better])
        todo = np.concatenate(improved_rows)
        if todo.size == 0:
            break
    return best


def _nelder_mead(S: np.ndarray, F: np.ndarray, f, lo: np.ndarray, hi: np.ndarray,
                 iterations: int, xtol: float) -> None:
    """Nelder-Mead (reflection 1, expansion 2, contraction and shrink 1/2) on many
    problems at once, in place: ``S`` (r, k+1, k) simplices and ``F`` (r, k+1) their
    values; ``f`` maps (r, q, k) points to (r, q) values; points are clipped to
    [lo, hi], as SciPy's bounded Nelder-Mead does. A problem stops moving once its
    simplex is within ``xtol`` in every coordinate."""
    r = S.shape[0]
    idx = np.arange(r)
    for _ in range(iterations):
        order = np.argsort(F, axis=1)
        S[:] = np.take_along_axis(S, order[:, :, None], axis=1)
        F[:] = np.take_along_axis(F, order, axis=1)
        active = (np.abs(S - S[:, :1]).max(axis=(1, 2)) > xtol)
        if not active.any():
            return
        c = S[:, :-1].mean(axis=1)
        worst = S[:, -1]
        xr = np.clip(2.0 * c - worst, lo, hi)
        xe = np.clip(3.0 * c - 2.0 * worst, lo, hi)
        xo = np.clip(1.5 * c - 0.5 * worst, lo, hi)
        xi = np.clip(0.5 * (c + worst), lo, hi)
        fr, fe, fo, fi = f(np.stack([xr, xe, xo, xi], axis=1)).T
        f0, fs, fw = F[:, 0], F[:, -2], F[:, -1]
        new_x = worst.copy()
        new_f = fw.copy()
        expand = fr < f0
        take_e = expand & (fe < fr)
        new_x[take_e], new_f[take_e] = xe[take_e], fe[take_e]
        take_r = (expand & ~take_e) | ((fr >= f0) & (fr < fs))
        new_x[take_r], new_f[take_r] = xr[take_r], fr[take_r]
        outside = (fr >= fs) & (fr < fw)
        ok_o = outside & (fo <= fr)
        new_x[ok_o], new_f[ok_o] = xo[ok_o], fo[ok_o]
        inside = fr >= fw
        ok_i = inside & (fi < fw)
        new_x[ok_i], new_f[ok_i] = xi[ok_i], fi[ok_i]
        shrink = (outside & ~ok_o) | (inside & ~ok_i)
        keep = active & ~shrink
        S[idx[keep], -1] = new_x[keep]
        F[idx[keep], -1] = new_f[keep]
        sh = np.flatnonzero(active & shrink)
        if sh.size:  # evaluated for every problem (f takes them all), kept where shrinking
            Sh = np.clip(S[:, :1] + 0.5 * (S[:, 1:] - S[:, :1]), lo, hi)
            Fh = f(Sh)
            S[sh, 1:] = Sh[sh]
            F[sh, 1:] = Fh[sh]


def calibration_uncertainty(
    surfaces: Mapping[str, ResponseSurface],
    targets: Mapping[str, tuple[float, float]],
    *,
    solution: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    n_draws: int = 2000,
    include_surrogate: bool = True,
    level: float = 0.95,
    seed: int | None = 0,
    goals: Mapping[str, Target] | None = None,
) -> CalibrationUncertainty:
    """Propagate target scatter and surrogate error into the calibrated values.

    Parameters
    ----------
    surfaces : dict of str to ResponseSurface
        Fitted surfaces on the same factors, keyed by response.
    targets : dict of str to (mean, std)
        Measured target and its standard uncertainty per response (e.g.
        Table 2's mean and std; divide the std by sqrt(repeats) for the
        uncertainty of a mean). At least as many targets as factors.
    solution : dict, optional
        Nominal calibrated values by factor name (e.g.
        ``solve_desirability(...).params``); default: the weighted
        least-squares solution from the box centre.
    bounds : dict, optional
        ``{factor name or symbol: (low, high)}``; default: factor low/high.
    n_draws : int
        Monte Carlo draws.
    include_surrogate : bool
        Also draw the surface coefficients from their covariance.
    level : float
        Confidence level of the intervals.
    seed : int, optional
        Seed (``numpy.random.default_rng``).
    goals : dict of str to Target, optional
        The desirability goals that gave ``solution`` (one ``Target`` per
        target, as passed to :func:`surrogate.solve_desirability`). When given,
        every draw maximises the desirability, its ``Target`` values drawn from
        ``targets``, instead of solving weighted least squares, so that the
        interval is that of the desirability estimator; the draws' solver is a
        grid and a Nelder-Mead polish, run on all draws at once. Where the
        targets can all be met both give the same solutions; where one
        cannot, only this keeps the value inside its interval.
    """
    if not surfaces or any(not hasattr(s, "coef_") for s in surfaces.values()):
        raise _err("surfaces", "a non-empty dict of fitted ResponseSurface", surfaces)
    unknown = [k for k in targets if k not in surfaces]
    if unknown:
        raise KeyError(f"Targets {unknown} have no surface. Surfaces: {list(surfaces)}")
    for k, t in targets.items():
        try:
            mean, std = (float(v) for v in t)
        except (TypeError, ValueError):
            raise _err(f"targets[{k!r}]", "a (mean, std) pair", t) from None
        if not (math.isfinite(mean) and math.isfinite(std) and std > 0):
            raise _err(f"targets[{k!r}]", "a finite mean and a std > 0", t)
    if not (isinstance(n_draws, int) and n_draws >= 10):
        raise _err("n_draws", "an int in the range [10, inf)", n_draws)
    keys = list(targets)
    if goals is not None:
        missing = [k for k in keys if not isinstance(goals.get(k), Target)]
        extra = [k for k in goals if k not in targets]
        if missing or extra:
            raise _err("goals", f"a Target for each of the targets {keys} and nothing else",
                       goals)
    space = surfaces[keys[0]].space_
    for k in keys:
        if surfaces[k].space_.names != space.names:
            raise ValueError(f"Surface {k!r} is on factors {surfaces[k].space_.names}, not {space.names}.")
    if len(keys) < len(space):
        raise ValueError(
            f"{len(keys)} target(s) cannot determine {len(space)} parameters {space.labels}: the "
            "calibration is not unique, so it has no interval. Add targets or fix parameters."
        )

    box = np.array([[-1.0, 1.0]] * len(space))
    for key, (lo, hi) in (bounds or {}).items():
        i = space.index(key)
        box[i] = np.sort(space[i].to_coded(np.array([lo, hi], dtype=float)))
    mean = np.array([float(targets[k][0]) for k in keys])
    sd = np.array([float(targets[k][1]) for k in keys])
    coefs = [surfaces[k].coef_.to_numpy() for k in keys]

    powers = [surfaces[k].powers_ for k in keys]

    def residual(c: np.ndarray, t: np.ndarray, betas) -> np.ndarray:
        """Standardised misfit of every target at coded point c."""
        pred = np.array([model_matrix(c[None, :], P)[0] @ b for P, b in zip(powers, betas)])
        return (pred - t) / sd

    def jacobian(c: np.ndarray, t: np.ndarray, betas) -> np.ndarray:
        """d residual / d c, analytic from the polynomial terms."""
        return np.array([model_matrix_jacobian(c, P).T @ b for P, b in zip(powers, betas)]) / sd[:, None]

    def solve(t, betas, x0):
        # Gauss-Newton from x0 (exact in one step for linear surfaces); if it
        # leaves the box or stalls, the bounded trust-region solver takes over.
        c = np.array(x0, dtype=float)
        for _ in range(30):
            step, *_ = np.linalg.lstsq(jacobian(c, t, betas), -residual(c, t, betas), rcond=None)
            c = c + step
            if np.max(np.abs(step)) < 1e-12:
                break
        if np.all(np.isfinite(c)) and np.all(c >= box[:, 0]) and np.all(c <= box[:, 1]) \
                and np.max(np.abs(step)) < 1e-9:
            return c
        r = least_squares(residual, np.clip(x0, box[:, 0], box[:, 1]), jac=jacobian,
                          bounds=(box[:, 0], box[:, 1]), args=(t, betas),
                          xtol=1e-12, ftol=1e-12, gtol=1e-12, method="trf")
        return r.x

    if solution is None and goals is not None:
        c0 = _desirability_optima(box, powers, [b[None, :] for b in coefs],
                                  [goals[k] for k in keys],
                                  [surfaces[k].y_range_ for k in keys], mean[None, :])[0]
    elif solution is None:
        c0 = solve(mean, coefs, box.mean(axis=1))
    else:
        c0 = space.to_coded(np.array([[float(solution[f.name]) for f in space]]))[0]
        c0 = np.clip(c0, box[:, 0], box[:, 1])

    rng = np.random.default_rng(seed)
    t_draws = mean + sd * rng.standard_normal((n_draws, len(keys)))
    beta_draws = [
        rng.multivariate_normal(b, surfaces[k].cov_, size=n_draws, method="eigh")
        if include_surrogate else np.broadcast_to(b, (n_draws, b.size))
        for k, b in zip(keys, coefs)
    ]
    if goals is None:
        sols = np.array([solve(t_draws[n], [bd[n] for bd in beta_draws], c0)
                         for n in range(n_draws)])
    else:
        sols = _desirability_optima(box, powers, [np.asarray(b) for b in beta_draws],
                                    [goals[k] for k in keys],
                                    [surfaces[k].y_range_ for k in keys], t_draws)
    natural = space.to_natural(sols)
    on_bound = (np.isclose(sols, box[:, 0], atol=1e-7) | np.isclose(sols, box[:, 1], atol=1e-7))

    # Delta method at the nominal solution: J dx = dy, Var(y) = sd^2 + var(prediction).
    J = jacobian(c0, mean, coefs) * sd[:, None]
    rows_c0 = [model_matrix(c0[None, :], P)[0] for P in powers]
    var_pred = np.array([
        row @ surfaces[k].cov_ @ row for k, row in zip(keys, rows_c0)
    ]) if include_surrogate else np.zeros(len(keys))
    W = np.diag(1.0 / (sd**2 + var_pred))
    cov_c = np.linalg.pinv(J.T @ W @ J)
    half = np.array([f.half_range for f in space])
    lin_std = np.sqrt(np.diag(cov_c)) * half

    alpha = (1 - level) / 2
    nat0 = space.to_natural(c0[None, :])[0]
    names = space.names
    with np.errstate(invalid="ignore", divide="ignore"):  # NaN for a parameter pinned on a bound
        corr = np.corrcoef(natural.T) if len(space) > 1 else np.ones((1, 1))
    draws = xr.Dataset(
        {f.name: ("draw", natural[:, i], {"units": f.units, "symbol": f.label}) for i, f in enumerate(space)},
        coords={"draw": np.arange(n_draws)},
        attrs={"n_draws": n_draws, "include_surrogate": int(include_surrogate),
               "seed": -1 if seed is None else int(seed)},
    )
    return CalibrationUncertainty(
        value={n: float(v) for n, v in zip(names, nat0)},
        std={n: float(natural[:, i].std(ddof=1)) for i, n in enumerate(names)},
        interval={n: (float(np.quantile(natural[:, i], alpha)), float(np.quantile(natural[:, i], 1 - alpha)))
                  for i, n in enumerate(names)},
        correlation=pd.DataFrame(corr, index=space.labels, columns=space.labels),
        linearised_std={n: float(s) for n, s in zip(names, lin_std)},
        at_bound={n: float(on_bound[:, i].mean()) for i, n in enumerate(names)},
        draws=draws,
        level=level,
        symbols={f.name: f.label for f in space},
        objective="least_squares" if goals is None else "desirability",
    )
