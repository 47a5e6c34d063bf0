"""Sim-to-real gap diagnosis: where the gap lies, which unmodelled effect causes it, how far
it shrinks once that effect is added.

Inputs
------
- **Observations**: a table with one row per measured observable and
  condition (:func:`load_observations`, :func:`maize_observations`,
  :func:`graincal.twin.twin_observations`): ``test`` (``drop`` or ``funnel``),
  ``condition`` (the plate ``p-w``/``p-p``, or the load ``"0.2 kg"``),
  ``mass_kg`` (funnel load [kg]), ``quantity`` (``avg_bin``, ``bin_std``,
  ``aor_deg``, ``discharge_s``, ``t50_s``, ``heap_radius``; and test ``sample``,
  condition ``all``: ``kernel_mass`` [kg], the mean mass of one kernel), ``mean``,
  ``std`` (of one repeat) and ``repeats``; optionally ``hist``, the bin
  counts of a drop test.
- **The calibrated model and its effect library**
  (:mod:`graincal.twin`): the calibrated model's observables (mean of several
  seeds, and their run-to-run scatter), its Jacobian with respect to the four
  calibrated parameters, and each registered effect's signature at its
  reference strength, all at the library's conditions. Conditions between
  library loads are interpolated linearly in the load (a line through all of
  them). Beyond them (flagged ``extrapolated``), times are extrapolated on that
  line (a constant discharge rate) and the AoR and heap radius keep the
  nearest load's value (a heap's angle saturates with its size).

The model (:class:`SignatureModel`) is linear around the calibrated point:
``y(c) = y0(c) + J(c) dtheta + S_k(c) s_k``, with bounds on the calibrated
parameters (the calibration's own ranges) and on each effect's strength.

What it reports (:func:`diagnose`, a :class:`Diagnosis`)
------------------------------------------------------
1. **Where**: every observable's residual at the calibrated point against the
   experimental scatter and the model's own uncertainty, as a standardised
   residual z with a two-sided p-value (Holm-adjusted over all observables);
   per quantity, the trend of the residual along the funnel load (weighted
   linear regression, t-test of the slope); a chi-square homogeneity test of
   each drop histogram against the simulated one.
2. **Which**: the base model (the four calibrated parameters refitted) and one
   model per effect (the same plus the effect's strength) are fitted by
   weighted least squares; the criterion is BIC (Schwarz 1978): dBIC = BIC(base)
   - BIC(effect), 2 ln(Bayes factor) to first order. An effect is *supported*
   when dBIC > 6 ("strong" on the Kass & Raftery 1995 scale: a likelihood-ratio
   chi-square above 6 + ln n, p < 0.004 for n = 12) and it is *distinguished*
   from the runner-up when its BIC is more than 2 lower. The base model's
   chi-square (its p-value: is a significant gap left at all?) is reported
   beside it; a gap concentrated in a few observables can be significant by BIC
   and not by the global chi-square, which spreads its power over all of them.
   **Which, jointly**: every subset of up to :data:`MAX_EFFECTS` effects is fitted
   together, the base model included (the empty subset), and weighted by Bayesian model
   averaging (Raftery 1995; Hoeting et al. 1999): posterior(S) proportional to
   exp(dBIC(S) / 2) times a prior that includes each effect independently with
   probability :data:`PRIOR_INCLUSION`. dBIC(S) is BIC(base) - BIC(S) on the observations
   where every signature of S is known, so exp(dBIC / 2) is the subset's Bayes factor
   against the base model to first order, and the signatures' own uncertainty enters
   each fit's variance. Each effect's posterior probability is the sum over the subsets
   that contain it; an effect is *found* when that probability exceeds 1/2 (the median
   probability model, Barbieri & Berger 2004). The prior odds of one effect,
   PRIOR_INCLUSION / (1 - PRIOR_INCLUSION) = 1/19, make a single effect found when its
   dBIC exceeds 2 ln 19 = 5.9, the support threshold above.
3. **How far**: each funnel load is left out in turn; the base and the top effect's model
   are refitted on the other conditions and predict it (|z| per observable, before and after:
   ``Diagnosis.crossval``). Conditions may also be held out of everything, the ranking
   included (``holdout``): then the base and the top effect's model, fitted without them,
   predict them as a true test.

**The likelihood.** Each observation's variance is the experiment's (std^2 / repeats) plus
the model's (the library's run-to-run scatter at that condition,
:func:`graincal.twin.simulation_scatter`, over its replicates, and the Jacobian's and the
signatures' own variances times the fitted moves). Heap angles, radii and bin numbers are
Gaussian; the times (:data:`TAIL_DOF`) follow Student's t with 4 degrees of freedom, fitted
by iteratively reweighted least squares: a funnel run through a transient arch discharges
20-30% slower than its siblings, which a Gaussian would take for a gap that some effect must
explain.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd
import xarray as xr
from scipy import special, stats
from scipy.optimize import lsq_linear

from .effects import EFFECTS
from .experiments import embedded_drop_experiment, embedded_funnel_experiment
from .parameters import contact_parameter
from .twin import (BASE_STEPS, QUANTITIES, _replicate_mean, bin_std, load_library,
                   simulation_scatter)

__all__ = ["SignatureModel", "Diagnosis", "diagnose", "load_observations",
           "maize_observations", "simulation_scatter", "BASE_BOUNDS", "SUPPORT_DBIC",
           "DISTINCT_DBIC", "ALPHA", "PRIOR_INCLUSION", "MAX_EFFECTS", "FOUND_PROBABILITY", "TAIL_DOF"]

#: Ranges the recalibration may move the calibrated parameters (the library's base
#: parameters) in: the protocol's own
#: (:attr:`graincal.parameters.ContactParameter.calibration_range`: the restitution sweeps
#: 0.1-0.9, the response surface ppd 0.1-0.4, pbd 0.2-0.5).
BASE_BOUNDS: dict[str, tuple[float, float]] = {
    k: contact_parameter(k).calibration_range for k in BASE_STEPS}
#: dBIC above which an effect is supported (strong evidence, Kass & Raftery 1995).
SUPPORT_DBIC = 6.0
#: BIC margin by which the top effect must beat the runner-up to be distinguished.
DISTINCT_DBIC = 2.0
#: Significance level of the residual and gap tests.
ALPHA = 0.05
#: Prior probability that any one registered effect is present, independently of the others
#: (the model averaging's prior: prior odds 1/19 per effect).
PRIOR_INCLUSION = 0.05
#: Most effects fitted together in one subset of the model averaging.
MAX_EFFECTS = 2
#: Posterior probability above which an effect is found (the median probability model).
FOUND_PROBABILITY = 0.5
#: Quantities whose fits use a Student-t likelihood, with its degrees of freedom (the others
#: are Gaussian): see :func:`diagnose`'s ``tails``.
TAIL_DOF: dict[str, float] = {"discharge_s": 4.0, "t50_s": 4.0}
#: Quantities that grow with the funnel load (a constant discharge rate, Beverloo's law):
#: extrapolated linearly in the load beyond the library's loads; the others keep the
#: nearest load's value there.
_EXTENSIVE = {"discharge_s", "t50_s"}
_COLUMNS = ("test", "condition", "mass_kg", "quantity", "mean", "std", "repeats")


# ------------------------------------------------------------------ observations
def _check_observations(obs: pd.DataFrame, where: str) -> pd.DataFrame:
    missing = [c for c in _COLUMNS if c not in obs.columns]
    if missing:
        raise ValueError(f"{where}: the observation table lacks the columns {missing} "
                         f"(it needs {list(_COLUMNS)}, optionally 'hist').")
    out = obs.copy().reset_index(drop=True)
    known = {q: t for t, qs in QUANTITIES.items() for q in qs}
    for i, r in out.iterrows():
        row = f"{where}: row {i + 1}"
        if r["test"] not in QUANTITIES:
            raise ValueError(f"{row}: unknown test {r['test']!r}; known: {list(QUANTITIES)}.")
        if r["quantity"] not in known or known[r["quantity"]] != r["test"]:
            raise ValueError(f"{row}: {r['quantity']!r} is not a {r['test']} observable; "
                             f"known: {list(QUANTITIES[r['test']])}.")
        for c in ("mean", "std", "repeats"):
            v = r[c]
            if not (isinstance(v, (int, float, np.number)) and math.isfinite(float(v))):
                raise ValueError(f"{row}: column {c!r} must be a finite number. Got {v!r}.")
        if float(r["std"]) <= 0 or float(r["repeats"]) < 1:
            raise ValueError(f"{row}: 'std' must be > 0 and 'repeats' >= 1. "
                             f"Got std={r['std']!r}, repeats={r['repeats']!r}.")
        if r["test"] == "funnel":
            m = float(r["mass_kg"])
            if not (math.isfinite(m) and m > 0):
                raise ValueError(f"{row}: a funnel observation needs a positive 'mass_kg'. "
                                 f"Got {r['mass_kg']!r}.")
            out.loc[i, "condition"] = f"{m:g} kg"
        elif r["test"] == "sample":
            out.loc[i, "condition"] = "all"
        elif r["condition"] not in ("p-w", "p-p"):
            raise ValueError(f"{row}: a drop observation's condition must be 'p-w' or 'p-p'. "
                             f"Got {r['condition']!r}.")
    dup = out.duplicated(["test", "condition", "quantity"])
    if dup.any():
        i = int(np.flatnonzero(dup.values)[0])
        raise ValueError(f"{where}: row {i + 1} repeats the observable "
                         f"{tuple(out.loc[i, ['test', 'condition', 'quantity']])}.")
    if "hist" not in out.columns:
        out["hist"] = None
    return out


def load_observations(path: str | Path) -> pd.DataFrame:
    """Read an observation table from CSV (columns of the module docstring; ``hist`` as
    space-separated bin counts, or empty)."""
    df = pd.read_csv(path, comment="#")
    if "hist" in df.columns:
        df["hist"] = [None if (not isinstance(h, str) or not h.strip())
                      else [float(x) for x in h.split()] for h in df["hist"]]
    return _check_observations(df, f"load_observations({str(path)!r})")


def save_observations(obs: pd.DataFrame, path: str | Path) -> Path:
    """Write an observation table as CSV (the format :func:`load_observations` reads)."""
    df = obs.copy()
    df["hist"] = ["" if h is None or (isinstance(h, float) and math.isnan(h))
                  else " ".join(f"{x:g}" for x in h) for h in df["hist"]]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False)
    return path


def maize_observations(sample: int = 2) -> pd.DataFrame:
    """The embedded maize measurements of one sample as an observation table (Table 1: the
    average bin numbers on both plates; Table 2: AoR and discharge time at 0.45 kg; for
    sample 2 also the kernel mass of the paper's drop test, 0.383 g)."""
    drop = embedded_drop_experiment()
    fun = embedded_funnel_experiment()
    rows = []
    for i in range(drop.sizes["condition"]):
        r = drop.isel(condition=i)
        if int(r["sample"]) != sample:
            continue
        rows.append({"test": "drop", "condition": str(r["contact"].values), "mass_kg": math.nan,
                     "quantity": "avg_bin", "mean": float(r["avg_bin_mean"]),
                     "std": float(r["avg_bin_std"]), "repeats": int(r["repeats"])})
    for i in range(fun.sizes["condition"]):
        r = fun.isel(condition=i)
        if int(r["sample"]) != sample:
            continue
        m = float(r["mass_kg"])
        rows.append({"test": "funnel", "condition": f"{m:g} kg", "mass_kg": m,
                     "quantity": "aor_deg", "mean": float(r["aor_deg_mean"]),
                     "std": float(r["aor_deg_std"]), "repeats": int(r["repeats"])})
        rows.append({"test": "funnel", "condition": f"{m:g} kg", "mass_kg": m,
                     "quantity": "discharge_s", "mean": float(r["discharge_s_mean"]),
                     "std": float(r["discharge_s_std"]), "repeats": int(r["repeats"])})
    if not rows:
        raise ValueError(f"maize_observations: no embedded measurement of sample {sample!r}.")
    if sample == 2:
        # the paper's drop test feeds 300 kernels at 0.005 kg/s for 23 s: 0.383 g a kernel
        # (the mass our particle density comes from; 1% std, as for any weighed kernel mass)
        rows.append({"test": "sample", "condition": "all", "mass_kg": math.nan,
                     "quantity": "kernel_mass", "mean": 0.005 * 23 / 300,
                     "std": 0.01 * 0.005 * 23 / 300, "repeats": 1})
    return _check_observations(pd.DataFrame(rows), "maize_observations")


# ------------------------------------------------------------------ the model
@dataclass
class SignatureModel:
    """The calibrated model, linear around its calibrated point, from an effect library.

    Attributes
    ----------
    keys : list of str
        Library observables ``"<test>|<condition>|<quantity>"``.
    y0 : ndarray
        Calibrated model (mean of the base replicates), per key.
    var_y0 : ndarray
        Variance of ``y0`` (scatter^2 / replicates).
    sim_sd : ndarray
        Run-to-run std of one run.
    jacobian : DataFrame
        d y / d theta per key (columns: the calibrated parameters) [unit per unit].
    signatures : DataFrame
        d y / d s per key (columns: effects) at the reference strengths.
    point : dict
        The calibrated point.
    effects : dict
        Effect name -> dict(parameter, unit, reference, bounds).
    """

    keys: list[str]
    test: np.ndarray
    condition: np.ndarray
    quantity: np.ndarray
    mass: np.ndarray
    y0: np.ndarray
    var_y0: np.ndarray
    sim_sd: np.ndarray
    jacobian: pd.DataFrame
    var_jacobian: pd.DataFrame
    signatures: pd.DataFrame
    var_signatures: pd.DataFrame
    point: dict[str, float]
    effects: dict[str, dict[str, Any]]
    base_hist: dict[str, np.ndarray] = field(default_factory=dict)
    material: str = ""
    preset: str = ""

    @classmethod
    def from_library(cls, library: xr.Dataset) -> "SignatureModel":
        """Build the model from :func:`graincal.twin.load_library`'s Dataset."""
        role = library["role"].values.astype(str)
        names = library["config"].values.astype(str)
        val = library["value"].values.astype(float)
        is_base = role == "base"
        nb = int(is_base.sum())
        if nb < 2:
            raise ValueError("SignatureModel: the library needs at least two base replicates.")
        y0 = np.nanmean(val[is_base], axis=0)
        sd = simulation_scatter(library)
        var0 = sd**2 / nb
        steps = json.loads(library.attrs["base_steps"])
        effects = json.loads(library.attrs["effects"])
        keys = list(library["key"].values.astype(str))
        jac, vjac = {}, {}
        for p, step in steps.items():
            # the step's runs: d:<parameter> and its replicates d:<parameter>#k, averaged
            rows = [i for i, n in enumerate(names)
                    if role[i] == "jacobian" and n.split("#")[0] == f"d:{p}"]
            if not rows:
                continue
            n_ok, d = _replicate_mean(val[rows])
            stepped = n_ok > 0
            jac[p] = np.where(stepped, (d - y0) / step, 0.0)
            vjac[p] = np.where(stepped, (sd**2 / np.maximum(n_ok, 1) + var0) / step**2, 0.0)
        sig, vsig = {}, {}
        cfgs = {c["name"]: c for c in json.loads(library.attrs["configs"])}
        for e, info in effects.items():
            # the signature runs: s:<effect> and its replicates s:<effect>#k, averaged
            rows = [i for i, n in enumerate(names)
                    if role[i] == "signature" and n.split("#")[0] == f"s:{e}"]
            if not rows:
                continue
            n_ok, d = _replicate_mean(val[rows])
            # the strength the signature runs were made at (the registry's reference when
            # built)
            first = names[rows[0]]
            ref = float(cfgs.get(first, {}).get("effects", {}).get(e, info["reference"]))
            info["reference"] = ref
            info["replicates"] = int(len(rows))
            sig[e] = (d - y0) / ref
            vsig[e] = (sd**2 / np.maximum(n_ok, 1) + var0) / ref**2
            # tests the effect cannot change: exactly zero (libraries written before the
            # effects recorded their tests take them from the registry)
            tests = info.get("tests") or (list(EFFECTS[e].tests) if e in EFFECTS
                                          else ["drop", "funnel"])
            info["tests"] = list(tests)
            tk = library["test"].values.astype(str)
            off = ~np.isin(tk, tests) & (tk != "sample")   # the kernels themselves: any
            sig[e] = np.where(off, 0.0, sig[e])
            vsig[e] = np.where(off, 0.0, vsig[e])
        hist = {}
        if "hist" in library:
            h = library["hist"].values[is_base]
            for k, plate in enumerate(library["plate"].values.astype(str)):
                hist[plate] = np.nansum(h[:, k, :], axis=0)
        return cls(keys=keys, test=library["test"].values.astype(str),
                   condition=library["condition"].values.astype(str),
                   quantity=library["quantity"].values.astype(str),
                   mass=library["mass_kg"].values.astype(float), y0=y0, var_y0=var0,
                   sim_sd=sd, jacobian=pd.DataFrame(jac, index=keys),
                   var_jacobian=pd.DataFrame(vjac, index=keys),
                   signatures=pd.DataFrame(sig, index=keys),
                   var_signatures=pd.DataFrame(vsig, index=keys),
                   point=json.loads(library.attrs["point"]), effects=effects, base_hist=hist,
                   material=str(library.attrs.get("material", "")),
                   preset=str(library.attrs.get("preset", "")))

    # ---- mapping observations onto library keys
    def weights(self, obs: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """Rows of weights over library keys that give each observation's prediction (one-hot
        at a library condition, a linear fit in the load between or beyond library loads),
        and a flag per observation: extrapolated beyond the library's loads."""
        W = np.zeros((len(obs), len(self.keys)))
        extra = np.zeros(len(obs), bool)
        for i, r in enumerate(obs.itertuples(index=False)):
            same = (self.test == r.test) & (self.quantity == r.quantity)
            if r.test in ("drop", "sample"):
                hit = np.flatnonzero(same & (self.condition == r.condition))
                if hit.size != 1:
                    raise ValueError(f"The effect library has no {r.test} observable "
                                     f"{r.quantity!r} at condition {r.condition!r}.")
                W[i, hit[0]] = 1.0
                continue
            idx = np.flatnonzero(same & np.isfinite(self.y0))
            m = self.mass[idx]
            exact = idx[np.isclose(m, float(r.mass_kg), rtol=0, atol=1e-9)]
            if exact.size:
                W[i, exact[0]] = 1.0
                continue
            if idx.size < 2:
                raise ValueError(f"The effect library has {idx.size} funnel loads for "
                                 f"{r.quantity!r}; two are needed to reach {r.mass_kg:g} kg.")
            mk = float(r.mass_kg)
            extra[i] = not (m.min() <= mk <= m.max())
            if extra[i] and r.quantity not in _EXTENSIVE:
                # an intensive quantity (the AoR of a heap, the heap's radius) saturates
                # with the load: beyond the library's loads it keeps the nearest one's value
                W[i, idx[np.argmin(np.abs(m - mk))]] = 1.0
                continue
            X = np.column_stack([np.ones_like(m), m])
            x = np.array([1.0, mk])
            W[i, idx] = x @ np.linalg.pinv(X)
        return W, extra

    def design(self, obs: pd.DataFrame, effect: str | Sequence[str] | None = None
               ) -> dict[str, Any]:
        """The linear model mapped onto ``obs``: prediction at the calibrated point, base
        Jacobian, the effects' signatures (columns of ``S``) and the variances of each;
        ``known`` flags the observations where every signature asked for is known."""
        W, extra = self.weights(obs)
        nan0 = lambda a: np.nan_to_num(a, nan=0.0)  # noqa: E731
        if np.any(W[:, ~np.isfinite(self.y0)] != 0):
            raise ValueError("The effect library has no calibrated-model value for an "
                             "observable the observations need (all its base runs failed).")
        out = {"y0": W @ nan0(self.y0), "var0": (W**2) @ nan0(self.var_y0),
               "J": W @ nan0(self.jacobian.to_numpy()),
               "varJ": (W**2) @ nan0(self.var_jacobian.to_numpy()),
               "params": list(self.jacobian.columns), "extrapolated": extra, "W": W}
        names = _effects_tuple(effect)
        # observations where every requested signature is known (a signature run that
        # clogged or failed leaves its observables unknown)
        out["known"] = np.ones(len(obs), bool)
        out["S"] = np.zeros((len(obs), len(names)))
        out["varS"] = np.zeros((len(obs), len(names)))
        for k, e in enumerate(names):
            s = self.signatures[e].to_numpy()
            out["known"] &= ~np.any((W != 0) & ~np.isfinite(s)[None, :], axis=1)
            out["S"][:, k] = W @ nan0(s)
            out["varS"][:, k] = (W**2) @ nan0(self.var_signatures[e].to_numpy())
        return out


def _effects_tuple(effect: str | Sequence[str] | None) -> tuple[str, ...]:
    if effect is None:
        return ()
    return (effect,) if isinstance(effect, str) else tuple(effect)


# ------------------------------------------------------------------ fitting
@dataclass
class Fit:
    """A weighted least-squares fit of the linear model to observations.

    ``effect`` is the effect's name (a tuple of names for several), ``strength`` the
    first effect's fitted strength and ``strengths`` all of them; ``used`` flags the
    observations it was fitted to (those where its signatures are known);
    ``prediction`` and ``sigma`` are at those."""

    effect: str | tuple[str, ...] | None
    dtheta: dict[str, float]
    strength: float
    chi2: float
    loglik: float
    n: int
    k: int
    prediction: np.ndarray
    sigma: np.ndarray
    strengths: dict[str, float] = field(default_factory=dict)
    used: np.ndarray | None = None

    @property
    def bic(self) -> float:
        return -2.0 * self.loglik + self.k * math.log(self.n)


def _variance(d: dict, var_exp: np.ndarray, used: list[int], dth: np.ndarray,
              s: np.ndarray) -> np.ndarray:
    return (var_exp + d["var0"] + (d["varJ"][:, used] * dth**2).sum(axis=1)
            + (d["varS"] * s**2).sum(axis=1))


def _loglik(r: np.ndarray, var: np.ndarray, nu: np.ndarray) -> float:
    """Log-likelihood of residuals ``r`` of variances ``var``: Gaussian where ``nu`` is
    infinite, else Student's t with ``nu`` degrees of freedom and scale sqrt(var)."""
    t = np.isfinite(nu)
    out = float(-0.5 * np.sum(r[~t]**2 / var[~t] + np.log(2 * math.pi * var[~t])))
    if t.any():
        n, v = nu[t], var[t]
        out += float(np.sum(special.gammaln((n + 1) / 2) - special.gammaln(n / 2)
                            - 0.5 * np.log(n * math.pi * v)
                            - (n + 1) / 2 * np.log1p(r[t]**2 / (n * v))))
    return out


def _tail_dof(obs: pd.DataFrame) -> np.ndarray:
    """Degrees of freedom of each observation's likelihood (``obs["tail_dof"]``, set by
    :func:`diagnose`; infinite, i.e. Gaussian, without it)."""
    if "tail_dof" in obs:
        return obs["tail_dof"].to_numpy(float)
    return np.full(len(obs), math.inf)


def _fit(model: SignatureModel, obs: pd.DataFrame,
         effect: str | Sequence[str] | None) -> Fit:
    names = _effects_tuple(effect)
    known = model.design(obs, names)["known"]
    obs = obs[known].reset_index(drop=True)
    d = model.design(obs, names)
    y = obs["mean"].to_numpy(float)
    nu = _tail_dof(obs)
    heavy = np.isfinite(nu)
    var_exp = obs["std"].to_numpy(float) ** 2 / obs["repeats"].to_numpy(float)
    params = d["params"]
    used = [j for j, p in enumerate(params) if np.any(d["J"][:, j] != 0)]
    A = np.column_stack([d["J"][:, used], d["S"]])
    lo = [BASE_BOUNDS[params[j]][0] - model.point[params[j]] for j in used]
    hi = [BASE_BOUNDS[params[j]][1] - model.point[params[j]] for j in used]
    for e in names:
        b = model.effects[e]["bounds"]
        lo.append(float(b[0]))
        hi.append(float(b[1]))
    lo_a, hi_a = np.array(lo, float), np.array(hi, float)
    npar = len(used)
    x = np.zeros(A.shape[1])
    # the variance depends on the fitted values, and a Student-t observation's weight on its
    # residual (iteratively reweighted least squares): iterate
    for _ in range(8 if heavy.any() else 4):
        var = _variance(d, var_exp, used, x[:npar], x[npar:])
        u = np.ones(len(y))
        if heavy.any():
            r = y - d["y0"] - (A @ x if A.shape[1] else 0.0)
            u[heavy] = (nu[heavy] + 1) / (nu[heavy] + r[heavy]**2 / var[heavy])
        w = np.sqrt(u / var)
        if A.shape[1]:
            x = lsq_linear(A * w[:, None], (y - d["y0"]) * w, bounds=(lo_a, hi_a)).x
    var = _variance(d, var_exp, used, x[:npar], x[npar:])
    pred = d["y0"] + (A @ x if A.shape[1] else 0.0)
    r = y - pred
    chi2 = float(np.sum(r**2 / var))
    ll = _loglik(r, var, nu)
    dth = {params[j]: float(x[i]) for i, j in enumerate(used)}
    st = {e: float(x[npar + k]) for k, e in enumerate(names)}
    label = names[0] if len(names) == 1 else (names or None)
    return Fit(label, dth, float(x[npar]) if names else 0.0, chi2, ll, len(y), A.shape[1],
               pred, np.sqrt(var), st, known)


def _predict(model: SignatureModel, obs: pd.DataFrame, f: Fit) -> tuple[np.ndarray, np.ndarray]:
    """Prediction and its combined sigma (with the observations' own error) of fit ``f`` at
    ``obs``, which may be conditions the fit never saw."""
    names = tuple(f.strengths)
    d = model.design(obs, names)
    params = d["params"]
    used = [params.index(k) for k in f.dtheta]
    dth = np.array([f.dtheta[params[j]] for j in used])
    s = np.array([f.strengths[e] for e in names])
    pred = d["y0"] + (d["J"][:, used] @ dth if used else 0.0) + (d["S"] @ s if names else 0.0)
    var_exp = obs["std"].to_numpy(float) ** 2 / obs["repeats"].to_numpy(float)
    sd = np.sqrt(_variance(d, var_exp, used, dth, s))
    return np.where(d["known"], pred, np.nan), np.where(d["known"], sd, np.nan)


# ------------------------------------------------------------------ the diagnosis
@dataclass
class Diagnosis:
    """What :func:`diagnose` found. Every table is a pandas DataFrame.

    Attributes
    ----------
    residuals : per observable at the calibrated point: ``residual`` (obs - model),
        ``sigma`` (combined uncertainty), ``z``, ``p``, ``p_holm``, ``significant``,
        ``relative`` (residual / model), ``extrapolated``, ``held_out``.
    trends : per funnel quantity observed at >= 3 loads: slope of the relative residual
        along the load [1/kg], its std, t, p and ``significant``.
    distributions : per drop histogram: chi-square homogeneity test against the
        simulated histogram.
    ranking : per effect (fitted on the non-held-out conditions): fitted strength,
        chi2, BIC, ``dbic`` (BIC(base) - BIC(effect)), ``bayes_factor``, likelihood-ratio
        p, ``supported``, ``rank``.
    holdout : per held-out observable: z before (base refit) and after (top effect, and the
        second one when it is supported).
    crossval : leave-one-load-out check of the top effect (or the best-ranked one): per
        funnel load, the base model and the base model plus that effect refitted without
        it, and their z on it (``z_before``, ``z_after``).
    second : a second effect, supported when added to the top one (dBIC over the top
        effect's model above SUPPORT_DBIC), else None; ``second_dbic`` is that gain for the
        best candidate.
    posterior : per subset of effects (``effects``: names joined by "+", "" for none; ``k``,
        ``dbic`` against the base model, ``n_used``, ``probability``), most probable first:
        the model averaging over every subset of up to MAX_EFFECTS effects.
    inclusion : per effect: ``probability`` that it is present (the sum over the subsets
        that contain it), ``found`` (above FOUND_PROBABILITY), ``strength`` (its posterior
        mean strength over the subsets that contain it), most probable first.
    verdict : one paragraph in words.
    """

    residuals: pd.DataFrame
    trends: pd.DataFrame
    distributions: pd.DataFrame
    ranking: pd.DataFrame
    holdout: pd.DataFrame
    gap_chi2: float
    gap_dof: int
    gap_p: float
    top: str | None
    distinguished: bool
    held_out: list[str]
    base_fit: Fit
    fits: dict[str, Fit]
    verdict: str
    observations: pd.DataFrame
    model: SignatureModel
    second: str | None = None
    second_dbic: float = math.nan
    pair_fit: Fit | None = None
    crossval: pd.DataFrame | None = None
    posterior: pd.DataFrame | None = None
    inclusion: pd.DataFrame | None = None

    @property
    def significant_gap(self) -> bool:
        """The base model (recalibrated) leaves a significant gap (p < ALPHA)."""
        return self.gap_p < ALPHA

    @property
    def found(self) -> list[str]:
        """Effects whose posterior probability exceeds FOUND_PROBABILITY, most probable
        first (the model averaging)."""
        if self.inclusion is None:
            return []
        return list(self.inclusion.loc[self.inclusion["found"], "effect"])

    @property
    def probability_none(self) -> float:
        """Posterior probability that no registered effect is present."""
        if self.posterior is None:
            return math.nan
        return float(self.posterior.loc[self.posterior["effects"] == "", "probability"].sum())

    @property
    def crossval_chi2(self) -> tuple[float, float, int]:
        """Sum of z^2 of the leave-one-load-out predictions before and after the top effect
        is added, and the number of predictions both are known at (NaN, NaN, 0: none)."""
        return _crossval_chi2(self.crossval)

    @property
    def supported(self) -> list[str]:
        """Effects with dBIC > SUPPORT_DBIC, best first."""
        return list(self.ranking.loc[self.ranking["supported"], "effect"])

    def summary(self) -> str:
        """A short text report."""
        fitted = ("every condition" if not self.held_out else
                  f"fitted without {', '.join(self.held_out)}")
        lines = [self.verdict, "", f"Effect ranking ({fitted}):",
                 self.ranking[["rank", "effect", "strength", "dbic", "bayes_factor",
                               "supported"]].to_string(index=False)]
        if self.inclusion is not None and len(self.inclusion):
            lines += ["", "Posterior probability of each effect (model averaging; none: "
                      f"{self.probability_none:.3g}):",
                      self.inclusion[["effect", "probability", "strength", "found"]]
                      .to_string(index=False)]
        if len(self.holdout):
            lines += ["", f"Held out: {', '.join(self.held_out)}",
                      self.holdout[["observable", "z_before", "z_after"]].to_string(index=False)]
        return "\n".join(lines)


def _unit_suffix(unit: str) -> str:
    """`` <unit>`` after a number, nothing for a dimensionless one ("1")."""
    return "" if unit in ("1", "") else f" {unit}"


def _label(r) -> str:
    return f"{r.test}|{r.condition}|{r.quantity}"


def diagnose(observations: pd.DataFrame, library: xr.Dataset | SignatureModel | None = None, *,
             holdout: Sequence[str] | str | None = None,
             effects: Sequence[str] | None = None,
             tails: dict[str, float] | None = None) -> Diagnosis:
    """Diagnose the gap between a calibrated model and observations.

    Parameters
    ----------
    observations : DataFrame
        The observation table (module docstring).
    library : Dataset or SignatureModel, optional
        The effect library (default: the shipped one, ``graincal.twin.load_library()``).
    holdout : None, "auto", str or list of str
        Conditions held out of the ranking and recalibration (e.g. ``"funnel|0.9 kg"``):
        None (default) holds out nothing, and "how far" is the leave-one-load-out
        ``crossval``; "auto" holds out the largest funnel load when at least two are
        observed.
    effects : list of str, optional
        Effects to consider (default: every effect of the library).
    tails : dict, optional
        Quantity -> degrees of freedom of a Student-t likelihood for that quantity's
        observations in the fits (default :data:`TAIL_DOF`; ``{}``: Gaussian throughout).

    Returns
    -------
    Diagnosis
    """
    if library is None:
        library = load_library()
    model = library if isinstance(library, SignatureModel) else \
        SignatureModel.from_library(library)
    obs = _check_observations(observations, "diagnose")
    tails = dict(TAIL_DOF if tails is None else tails)
    bad = {q: v for q, v in tails.items() if not (isinstance(v, (int, float)) and v > 0)}
    if bad:
        raise ValueError(f"diagnose: tails must map quantities to degrees of freedom > 0 "
                         f"(math.inf: Gaussian); got {bad}.")
    obs = obs.assign(tail_dof=[float(tails.get(q, math.inf)) for q in obs["quantity"]])
    names = list(effects) if effects is not None else list(model.signatures.columns)
    unknown = [e for e in names if e not in model.signatures.columns]
    if unknown:
        raise ValueError(f"diagnose: the library has no signature of {unknown}; it has "
                         f"{list(model.signatures.columns)}.")
    cond = (obs["test"] + "|" + obs["condition"]).to_numpy()
    loads = sorted({float(m) for m, t in zip(obs["mass_kg"], obs["test"]) if t == "funnel"})
    if holdout == "auto":
        held = [f"funnel|{loads[-1]:g} kg"] if len(loads) >= 2 else []
    elif holdout is None:
        held = []
    else:
        held = [holdout] if isinstance(holdout, str) else list(holdout)
        bad = [h for h in held if h not in set(cond)]
        if bad:
            raise ValueError(f"diagnose: held-out conditions {bad} are not observed; observed: "
                             f"{sorted(set(cond))}.")
    is_held = np.isin(cond, held)
    fit_obs = obs[~is_held].reset_index(drop=True)
    test_obs = obs[is_held].reset_index(drop=True)
    if len(fit_obs) == 0:
        raise ValueError("diagnose: every observation is held out; nothing is left to fit.")

    # 1. where: residuals at the calibrated point
    d = model.design(obs)
    var = obs["std"].to_numpy(float) ** 2 / obs["repeats"].to_numpy(float) + d["var0"]
    res = obs["mean"].to_numpy(float) - d["y0"]
    z = res / np.sqrt(var)
    p = 2 * stats.norm.sf(np.abs(z))
    p_holm = _holm(p)
    residuals = pd.DataFrame({
        "observable": [_label(r) for r in obs.itertuples(index=False)],
        "test": obs["test"], "condition": obs["condition"], "quantity": obs["quantity"],
        "mass_kg": obs["mass_kg"], "observed": obs["mean"], "model": d["y0"],
        "residual": res, "relative": res / d["y0"], "sigma": np.sqrt(var), "z": z, "p": p,
        "p_holm": p_holm, "significant": p_holm < ALPHA, "extrapolated": d["extrapolated"],
        "held_out": is_held})
    trends = _trends(residuals)
    distributions = _histograms(obs, model)

    # 2. which: base and per-effect fits on the fit conditions
    base = _fit(model, fit_obs, None)
    dof = max(base.n - base.k, 1)
    gap_p = float(stats.chi2.sf(base.chi2, dof))
    fits = {e: _fit(model, fit_obs, e) for e in names}
    bases = {np.ones(len(fit_obs), bool).tobytes(): base}   # the base refit per known set
    rows = []
    for e, f in fits.items():
        # compared with the base model on the same observations (all of them unless the
        # effect's signature is unknown somewhere)
        b = _base_on(model, fit_obs, f.used, bases)
        dbic = b.bic - f.bic
        lr = max(2 * (f.loglik - b.loglik), 0.0)
        rows.append({"effect": e, "parameter": model.effects[e]["parameter"],
                     "unit": model.effects[e]["unit"], "strength": f.strength,
                     "reference": float(model.effects[e]["reference"]), "chi2": f.chi2,
                     "bic": f.bic, "dbic": dbic,
                     "bayes_factor": math.exp(min(dbic / 2, 700)),
                     "lr_p": float(stats.chi2.sf(lr, 1)), "n_used": int(f.used.sum()),
                     **{f"d_{k}": v for k, v in f.dtheta.items()}})
    ranking = pd.DataFrame(rows).sort_values("dbic", ascending=False).reset_index(drop=True)
    ranking.insert(0, "rank", np.arange(1, len(ranking) + 1))
    ranking["supported"] = ranking["dbic"] > SUPPORT_DBIC
    top = str(ranking.loc[0, "effect"]) if bool(ranking.loc[0, "supported"]) else None
    distinguished = bool(top is not None and (len(ranking) < 2 or
                         ranking.loc[0, "dbic"] - ranking.loc[1, "dbic"] > DISTINCT_DBIC))

    # a second effect: added to the top one when that improves BIC by SUPPORT_DBIC again
    second, pair_fit, second_dbic = None, None, math.nan
    if top is not None and len(names) > 1:
        best = None
        for e in names:
            if e == top:
                continue
            f2 = _fit(model, fit_obs, (top, e))
            f1 = fits[top] if f2.used.sum() == fits[top].used.sum() else \
                _fit(model, fit_obs[f2.used].reset_index(drop=True), top)
            gain = f1.bic - f2.bic
            if best is None or gain > best[0]:
                best = (gain, e, f2)
        second_dbic = best[0]
        if best[0] > SUPPORT_DBIC:
            second, pair_fit = best[1], best[2]

    # which, jointly: model averaging over every subset of up to MAX_EFFECTS effects
    posterior, inclusion = _model_average(model, fit_obs, names, base, fits, bases)

    # 3. how far: predictions of the held-out conditions
    hold_rows = []
    if len(test_obs):
        after_effect = top if top is not None else str(ranking.loc[0, "effect"])
        after = fits[after_effect] if second is None else pair_fit
        for label, f in (("before", base), ("after", after)):
            pred, sd = _predict(model, test_obs, f)
            for i, r in enumerate(test_obs.itertuples(index=False)):
                if label == "before":
                    hold_rows.append({"observable": _label(r), "observed": r.mean})
                row = hold_rows[i]
                row[f"pred_{label}"] = float(pred[i])
                row[f"sigma_{label}"] = float(sd[i])
                row[f"z_{label}"] = float((r.mean - pred[i]) / sd[i])
        if second is not None:
            after_effect = f"{after_effect}+{second}"
        for row in hold_rows:
            row["effect"] = after_effect
    holdout_df = pd.DataFrame(hold_rows)
    crossval = _crossval(model, obs, cond, top if top is not None
                         else str(ranking.loc[0, "effect"]))
    verdict = _verdict(residuals, trends, ranking, top, distinguished, gap_p, holdout_df, held,
                       second, second_dbic, pair_fit, inclusion, posterior, crossval)
    return Diagnosis(residuals, trends, distributions, ranking, holdout_df, base.chi2, dof,
                     gap_p, top, distinguished, held, base, fits, verdict, obs, model, second,
                     second_dbic, pair_fit, crossval, posterior, inclusion)


def _base_on(model: SignatureModel, obs: pd.DataFrame, used: np.ndarray,
             bases: dict[bytes, Fit]) -> Fit:
    """The base model fitted on the observations ``used`` flags (those where an effect's
    signature is known), from ``bases`` (keyed by the flags) or fitted once and kept there."""
    key = np.asarray(used, bool).tobytes()
    if key not in bases:
        bases[key] = _fit(model, obs[used].reset_index(drop=True), None)
    return bases[key]


def _model_average(model: SignatureModel, obs: pd.DataFrame, names: Sequence[str], base: Fit,
                   fits: dict[str, Fit], bases: dict[bytes, Fit]
                   ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The posterior over every subset of up to MAX_EFFECTS of ``names`` (the empty one
    included) and each effect's posterior probability (module docstring, "Which, jointly").
    ``base`` and ``fits`` are the base and single-effect fits on ``obs``; ``bases`` the base
    refits on its subsets (:func:`_base_on`)."""
    prior_log_odds = math.log(PRIOR_INCLUSION / (1.0 - PRIOR_INCLUSION))
    rows = [{"effects": "", "k": 0, "dbic": 0.0, "n_used": base.n, "strengths": {}}]
    for size in range(1, min(MAX_EFFECTS, len(names)) + 1):
        for subset in itertools.combinations(names, size):
            f = fits[subset[0]] if size == 1 else _fit(model, obs, subset)
            b = _base_on(model, obs, f.used, bases)
            rows.append({"effects": "+".join(subset), "k": size, "dbic": b.bic - f.bic,
                         "n_used": f.n, "strengths": dict(f.strengths)})
    post = pd.DataFrame(rows)
    logw = post["dbic"].to_numpy(float) / 2.0 + post["k"].to_numpy(float) * prior_log_odds
    logw = np.where(np.isfinite(logw), logw, -np.inf)
    w = np.exp(logw - logw.max())
    post["probability"] = w / w.sum()
    inc = []
    for e in names:
        has = np.array([e in str(x).split("+") for x in post["effects"]])
        pe = float(post.loc[has, "probability"].sum())
        st = np.array([r[e] for r in post.loc[has, "strengths"]], float)
        pw = post.loc[has, "probability"].to_numpy(float)
        strength = float(np.sum(pw * st) / pe) if pe > 0 else math.nan
        inc.append({"effect": e, "parameter": model.effects[e]["parameter"],
                    "unit": model.effects[e]["unit"], "probability": pe,
                    "strength": strength, "found": pe > FOUND_PROBABILITY})
    inclusion = pd.DataFrame(inc, columns=["effect", "parameter", "unit", "probability",
                                           "strength", "found"])
    inclusion = inclusion.sort_values("probability", ascending=False).reset_index(drop=True)
    post = post.drop(columns="strengths").sort_values("probability", ascending=False)
    return post.reset_index(drop=True), inclusion


def _crossval(model: SignatureModel, obs: pd.DataFrame, cond: np.ndarray,
              effect: str) -> pd.DataFrame:
    """Leave one funnel load out: the base model and the base model plus ``effect`` are
    refitted on every other condition and predict the load left out (the effect chosen
    once, by the main ranking). NaN where the effect's signature is unknown."""
    rows = []
    loads = [c for c in dict.fromkeys(cond) if c.startswith("funnel|")]
    if len(loads) < 2:
        return pd.DataFrame(columns=["held_out", "observable", "observed", "z_before",
                                     "z_after", "effect"])
    for c in loads:
        tr = obs[cond != c].reset_index(drop=True)
        te = obs[cond == c].reset_index(drop=True)
        pb, sb = _predict(model, te, _fit(model, tr, None))
        pa, sa = _predict(model, te, _fit(model, tr, effect))
        for i, r in enumerate(te.itertuples(index=False)):
            rows.append({"held_out": c, "observable": _label(r), "observed": r.mean,
                         "z_before": (r.mean - pb[i]) / sb[i],
                         "z_after": (r.mean - pa[i]) / sa[i], "effect": effect})
    return pd.DataFrame(rows)


def _crossval_chi2(cv: pd.DataFrame | None) -> tuple[float, float, int]:
    if cv is None or not len(cv):
        return math.nan, math.nan, 0
    ok = np.isfinite(cv["z_after"].to_numpy(float))
    if not ok.any():
        return math.nan, math.nan, 0
    return (float(np.sum(cv["z_before"].to_numpy(float)[ok] ** 2)),
            float(np.sum(cv["z_after"].to_numpy(float)[ok] ** 2)), int(ok.sum()))


def _holm(p: np.ndarray) -> np.ndarray:
    n = p.size
    order = np.argsort(p)
    adj = np.empty(n)
    run = 0.0
    for rank, i in enumerate(order):
        run = max(run, min(1.0, (n - rank) * p[i]))
        adj[i] = run
    return adj


def _trends(res: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for q, g in res[res["test"] == "funnel"].groupby("quantity"):
        if g["mass_kg"].nunique() < 3:
            continue
        x = g["mass_kg"].to_numpy(float)
        y = g["relative"].to_numpy(float)
        s = (g["sigma"] / np.abs(g["model"])).to_numpy(float)
        w = 1 / s**2
        X = np.column_stack([np.ones_like(x), x])
        cov = np.linalg.inv(X.T @ (X * w[:, None]))
        beta = cov @ X.T @ (w * y)
        se = math.sqrt(cov[1, 1])
        t = beta[1] / se
        pv = float(2 * stats.norm.sf(abs(t)))     # known variances: a z test
        rows.append({"quantity": q, "slope_per_kg": float(beta[1]), "slope_std": se,
                     "t": float(t), "p": pv, "significant": pv < ALPHA,
                     "n_loads": int(x.size)})
    return pd.DataFrame(rows, columns=["quantity", "slope_per_kg", "slope_std", "t", "p",
                                       "significant", "n_loads"])


def _histograms(obs: pd.DataFrame, model: SignatureModel) -> pd.DataFrame:
    rows = []
    for r in obs.itertuples(index=False):
        h = getattr(r, "hist", None)
        if r.test != "drop" or h is None or r.condition not in model.base_hist:
            continue
        o = np.asarray(h, float)
        s = np.asarray(model.base_hist[r.condition], float)[:o.size]
        keep = (o + s) > 0
        table = np.vstack([o[keep], s[keep]])
        # pool sparse bins from the ends inward until every expected count is >= 5
        table = _pool(table)
        if table.shape[1] < 2:
            continue
        chi2, pv, dof, _ = stats.chi2_contingency(table)
        rows.append({"observable": f"drop|{r.condition}|bin histogram", "chi2": float(chi2),
                     "dof": int(dof), "p": float(pv), "significant": pv < ALPHA,
                     "observed_std": bin_std(o), "model_std": bin_std(s)})
    return pd.DataFrame(rows, columns=["observable", "chi2", "dof", "p", "significant",
                                       "observed_std", "model_std"])


def _pool(table: np.ndarray) -> np.ndarray:
    cols = [table[:, j].copy() for j in range(table.shape[1])]

    def expected_ok(cs):
        t = np.column_stack(cs)
        e = t.sum(1, keepdims=True) * t.sum(0, keepdims=True) / t.sum()
        return np.all(e >= 5)

    while len(cols) > 2 and not expected_ok(cols):
        # merge the smaller end column into its neighbour
        if cols[0].sum() <= cols[-1].sum():
            first = cols.pop(0)
            cols[0] = cols[0] + first
        else:
            last = cols.pop()
            cols[-1] = cols[-1] + last
    return np.column_stack(cols)


def _verdict(res, trends, ranking, top, distinguished, gap_p, hold, held, second=None,
             second_dbic=math.nan, pair_fit=None, inclusion=None, posterior=None,
             crossval=None) -> str:
    sig = res[res["significant"]]
    parts = []
    if len(sig):
        worst = sig.iloc[np.argsort(-np.abs(sig["z"].to_numpy()))]
        items = ", ".join(f"{r.observable} (z = {r.z:+.1f})" for r in worst.head(4).itertuples())
        parts.append(f"Where: {len(sig)} of {len(res)} observables differ significantly from "
                     f"the calibrated model (Holm-adjusted p < {ALPHA:g}): {items}.")
    else:
        parts.append(f"Where: no observable differs significantly from the calibrated model "
                     f"(Holm-adjusted p < {ALPHA:g}; {len(res)} observables).")
    tr = trends[trends["significant"]] if len(trends) else trends
    for r in tr.itertuples():
        parts.append(f"The relative residual of {r.quantity} changes with the load by "
                     f"{100 * r.slope_per_kg:+.1f}% per kg (p = {r.p:.2g}).")
    if top is None and gap_p >= ALPHA:
        parts.append(f"Which: after recalibrating the four parameters nothing significant "
                     f"remains (chi-square p = {gap_p:.2g}; best effect dBIC "
                     f"{ranking.loc[0, 'dbic']:.1f} <= {SUPPORT_DBIC:g}); no unmodelled effect "
                     f"is needed.")
    elif top is None:
        parts.append(f"Which: a significant gap remains after recalibration (p = {gap_p:.2g}) "
                     f"but no registered effect explains it (best dBIC "
                     f"{ranking.loc[0, 'dbic']:.1f} <= {SUPPORT_DBIC:g}).")
    else:
        r0 = ranking.loc[0]
        tie = "" if distinguished else (f"; not distinguished from {ranking.loc[1, 'effect']} "
                                        f"(dBIC {ranking.loc[1, 'dbic']:.1f})")
        left = ("a significant gap remains" if gap_p < ALPHA else
                "no significant gap remains by the chi-square")
        parts.append(f"Which: after recalibrating the four parameters {left} (p = "
                     f"{gap_p:.2g}); by BIC, {top} explains the data best ({r0['parameter']} = "
                     f"{r0['strength']:.3g}{_unit_suffix(r0['unit'])}, dBIC = {r0['dbic']:.1f}, Bayes factor "
                     f"{r0['bayes_factor']:.3g}){tie}.")
        if second is not None:
            parts.append(f"A second effect adds to it: {second} (strength "
                         f"{pair_fit.strengths[second]:.3g}, dBIC {second_dbic:.1f} over "
                         f"{top} alone).")
    if inclusion is not None and len(inclusion):
        none = float(posterior.loc[posterior["effects"] == "", "probability"].sum())
        shown = inclusion[(inclusion["probability"] > 0.05) | inclusion["found"]]
        probs = ", ".join(f"{r.effect} {r.probability:.2f}" for r in shown.itertuples())
        found = list(inclusion.loc[inclusion["found"], "effect"])
        what = (f"found: {' and '.join(found)}" if found else "no effect is more likely "
                "present than not")
        parts.append(f"Jointly (every subset of up to {MAX_EFFECTS} effects, prior "
                     f"{PRIOR_INCLUSION:g} per effect), {what}; posterior probabilities "
                     + (f"{probs}, " if probs else "") + f"none {none:.2f}.")
    if len(hold):
        b = np.abs(hold["z_before"]).max()
        a = np.abs(hold["z_after"]).max()
        parts.append(f"How far, on the held-out {', '.join(held)}: the largest |z| goes from "
                     f"{b:.1f} to {a:.1f} with {hold['effect'].iloc[0]} added.")
    elif _crossval_chi2(crossval)[2]:
        b, a, n = _crossval_chi2(crossval)
        parts.append(f"How far, each funnel load left out in turn and predicted from the "
                     f"others: sum z^2 goes from {b:.1f} to {a:.1f} with "
                     f"{crossval['effect'].iloc[0]} added ({n} observables).")
    return " ".join(parts)
