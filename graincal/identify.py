"""Identify the paper's unknown rig dimensions from its own tables.

The paper does not give the dimensions of its funnel (only the 100 mm upper
diameter), but it publishes what its simulated funnel gave at known contact
parameters: Table 8 (a 3 x 3 design in ppd and pbd, sample 2 here) and Table 6
(16 runs over all six contact parameters). Those are observations of the
paper's rig. :func:`identification_campaign` runs our engine over a design that
crosses the unknown dimensions (:data:`RIG_FACTORS`) with Table 8's frictions;
:func:`identify_rig` fits a response surface of each response over
(frictions, dimensions) and solves for the dimensions that best reproduce the
paper's Table 8, with their uncertainty and the residual that remains (how far
our engine differs from Rocky at equal inputs). :func:`rig_check_campaign`
then runs the paper's Table 6 settings on the identified rig, which the
identification never saw, and :func:`table6_check` tabulates the error.
:func:`drop_identification_campaign` and :func:`identify_drop` do the same for
the drop rig's height and bin origin from Table 1's bin numbers at Table 5's
restitutions.

The identified rig is stored in ``graincal/data/rig_paper.csv`` (identified on the
``quick`` preset's model) and ``rig_paper_<preset>.csv`` (on another preset's model;
:func:`graincal.data.paper_rig`, also importable from here); :func:`graincal.maize_setup`
uses the one of its preset, else ``quick``'s, by default (``rig="paper"``), and
``rig="chosen"`` keeps the hand-chosen dimensions of ``graincal/data/rigs.md``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd
import xarray as xr

from scipy.optimize import least_squares, minimize_scalar

import doe
from dem.rigs import DropRig, FunnelRig, Plate
from dem.rigs.drop import bin_numbers
from surrogate import ResponseSurface

from . import data
from .data import RIG_FACTORS, contact_factor, paper_rig
from .experiments import embedded_drop_experiment
from .protocol import FunnelTest, run_step_campaign, simulate_point, usable_runs
from .report import markdown_table
from .setup import CONTACT_NAMES, LEAST_WINDOW_PER_KG, CalibrationSetup
from .twin import reseeding

__all__ = ["RIG_FACTORS", "DEFAULT_FIXED", "RigFunnelTest",
           "identification_campaign",
           "identify_rig", "RigIdentification", "rig_check_campaign", "table6_check", "paper_rig",
           "paper_targets", "save_paper_rig", "RigDropTest", "drop_identification_campaign",
           "identify_drop", "DropIdentification", "DROP_HEIGHTS", "identification_report",
           "shipped_campaign", "has_shipped_campaign", "slim_campaign", "CAMPAIGN_FILES",
           "campaign_file"]

#: Dimensions held by default, and why: in our campaign the outlet diameter and the cone
#: angle move the discharge time together (its surface, on the logarithm, selects the linear
#: model: no dimension interacts with the frictions), so Table 8's discharge times fix one
#: combination of the two, not each. The AoR, which could separate them, is where our engine
#: and Rocky differ most (8 deg lower on average at the solution); letting it vote drags the
#: cone to whichever end of its range (36 deg by its level, 24 deg by its pattern alone), which
#: is the engine gap, not the rig. So the cone stays at a common 60 deg funnel's 30 deg and the
#: outlet is identified; ``RigIdentification.ridge`` gives the outlet at 24 and 36 deg.
DEFAULT_FIXED: dict[str, float] = {"cone_half_angle": 30.0}

#: Responses compared with the paper: campaign variable -> (paper variable, factor to the
#: paper's units).
_RESPONSES: dict[str, tuple[str, float]] = {"aor_deg": ("angle_of_repose", 1.0),
                                            "discharge_s": ("discharge_time", 1e3)}
#: Responses fitted on their logarithm: the discharge time is a power law of the outlet
#: diameter (Beverloo's (D - k d)^-2.5) and a product of the factors' effects, which the
#: logarithm makes near-additive, so a low-order surface fits it.
_LOG = ("discharge_s",)


@dataclass
class RigFunnelTest:
    """Campaign evaluator: a funnel run whose design point may also set rig dimensions.

    A point's entries named like :class:`dem.rigs.FunnelRig` fields
    (``outlet_diameter`` [m], ``cone_half_angle`` [deg], ...) replace the
    setup's funnel dimensions; the others are contact parameters, as for
    :class:`graincal.FunnelTest`. The measurement's attrs record the rig's
    dimensions (``rig_<field>``).
    """

    setup: CalibrationSetup
    backend: str = "numba"

    def rig_for(self, point: Mapping[str, float]) -> tuple[CalibrationSetup, dict[str, float]]:
        """The setup with ``point``'s rig dimensions, and the remaining contact point."""
        fields = set(self.setup.funnel.__dataclass_fields__)
        dims = {k: float(v) for k, v in point.items() if k in fields}
        rest = {k: float(v) for k, v in point.items() if k not in fields}
        return replace(self.setup, funnel=replace(self.setup.funnel, **dims)), rest

    def __call__(self, point: Mapping[str, float], seed: int) -> xr.Dataset:
        """Run the point; a run that blows up even at half the step fraction (the
        evaluators' own retry; the blow-up of ``benchmarks/funnel_blowup.py``, now fixed, hit
        11 of the 26 identification runs)
        is run once more from another seed (another random fill, an equally valid sample of
        the same point), and its attrs say so (``reseeded_from``)."""
        setup, rest = self.rig_for(point)
        out = reseeding(lambda sd: FunnelTest(setup, self.backend)(rest, sd), seed)
        for k in RIG_FACTORS:
            out.attrs[f"rig_{k}"] = float(getattr(setup.funnel, k))
        return out


def _rig_factor(name: str, ranges: Mapping[str, tuple[float, float]] | None) -> doe.Factor:
    symbol, lo, hi, units = RIG_FACTORS[name]
    if ranges and name in ranges:
        lo, hi = ranges[name]
    return doe.Factor(name, lo, hi, units=units, symbol=symbol, limits=(0.0, math.inf))


def _friction_factors() -> list[doe.Factor]:
    t8 = paper_targets()
    return [contact_factor(CONTACT_NAMES[n], float(t8[n].min()), float(t8[n].max()))
            for n in ("dynamic_friction_pp", "dynamic_friction_pw")]


def paper_targets(table: int = 8, sample: int = 2) -> xr.Dataset:
    """The paper's simulated funnel results at its inputs: Table 8 (one sample) or Table 6.

    Returns a Dataset along ``run`` with the contact parameters of each run
    (physics names) and ``angle_of_repose`` [deg], ``discharge_time`` [ms].
    """
    if table == 8:
        ds = data.paper_rsm_design().sel(sample=sample)
    elif table == 6:
        if sample != 2:
            raise ValueError(f"The paper's Table 6 was simulated with sample 2 only. Got "
                             f"sample={sample!r} instead.")
        ds = data.paper_screening_design()
    else:
        raise ValueError(f"The 'table' parameter of paper_targets must be 6 or 8. Got "
                         f"{table!r} instead.")
    return ds.drop_vars("sample", errors="ignore")


def identification_campaign(setup: CalibrationSetup, results: str | os.PathLike, *,
                            ranges: Mapping[str, tuple[float, float]] | None = None,
                            hold: Mapping[str, float] | None = None,
                            center_points: int = 2, discharge_window: float | None = None,
                            executor: Any = None, backend: str = "numba",
                            progress: bool = True) -> xr.Dataset:
    """Run the identification design: a face-centred central composite over Table 8's
    frictions (ppd 0.1-0.4, pbd 0.2-0.5) and the rig dimensions of :data:`RIG_FACTORS`.

    Every run's frictions lie on Table 8's 3 x 3 grid, so the design is a
    25-run subset (plus ``center_points - 1`` repeats of the centre) of
    Table 8 crossed with a 3 x 3 grid of dimensions. The other
    contact parameters are the setup's fixed ones (Table 8's pps = 0.31,
    pbs = 0.40 and Table 5's restitutions for :func:`graincal.maize_setup`).

    Parameters
    ----------
    ranges : dict, optional
        ``{dimension: (low, high)}`` overriding :data:`RIG_FACTORS` [m, deg].
    hold : dict, optional
        ``{dimension: value}`` held in every run instead of varied [m, deg], e.g.
        :data:`DEFAULT_FIXED` (the cone, which the fit holds anyway): the design is then
        a face-centred central composite over the frictions and the other dimensions
        (16 runs instead of 26 with the outlet alone), saved under
        ``identify_funnel_held_<names>/``. :func:`identify_rig` reads the held values
        from the campaign's attrs.
    center_points : int
        Runs at the centre of the design (two: one repeat, for pure error).
    discharge_window : float or None
        Least discharge window of the runs [s]; None: :data:`LEAST_WINDOW_PER_KG`
        times the funnel's load (2.4 s at 0.25 kg, 4.3 s at 0.45 kg). The quick
        preset's 1.9 s would not time a slow corner of the design (0.25 kg through
        a 34 mm outlet at ppd 0.4, pbd 0.5).

    Returns
    -------
    xarray.Dataset
        The campaign, saved under ``results/<material>/identify_funnel/``.
    """
    hold = {} if hold is None else dict(hold)
    for what, names in (("ranges", ranges or {}), ("hold", hold)):
        unknown = sorted(set(names) - set(RIG_FACTORS))
        if unknown:
            raise ValueError(f"The '{what}' parameter of identification_campaign names unknown "
                             f"dimensions {unknown}; known: {list(RIG_FACTORS)}.")
    varied = [n for n in RIG_FACTORS if n not in hold]
    if not varied:
        raise ValueError(f"The 'hold' parameter of identification_campaign must leave a "
                         f"dimension of {list(RIG_FACTORS)} to vary. Got {sorted(hold)}.")
    for n, v in hold.items():
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                and v > 0):
            raise ValueError(f"The 'hold' parameter of identification_campaign: {n} must be a "
                             f"positive number [{RIG_FACTORS[n][3]}]. Got {v!r} instead.")
    space = _friction_factors() + [_rig_factor(n, ranges) for n in varied]
    design = doe.central_composite(space, "face_centred", center_points=(center_points, 0))
    # Every run sets the varied dimensions; the base rig records the hand-chosen ones (the
    # held ones their held value), so that the campaign (and its resumption) does not depend
    # on which rig the setup came with.
    setup = _windowed(replace(setup, funnel=replace(setup.funnel, **{
        n: float(hold[n]) if n in hold else _chosen_value(n) for n in RIG_FACTORS})),
        discharge_window)
    name = "identify_funnel" + ("_held_" + "_".join(sorted(hold)) if hold else "")
    folder = Path(results) / setup.name / name
    return run_step_campaign(design, RigFunnelTest(setup, backend), folder, setup, executor,
                             progress, {"step": "identify_funnel"})


# ---------------------------------------------------------------- the fit
@dataclass
class RigIdentification:
    """What :func:`identify_rig` found.

    Attributes
    ----------
    dimensions : pandas.DataFrame
        One row per identified dimension (index: name): ``symbol``, ``value``,
        ``std``, ``low``, ``high`` (the ``level`` interval), ``at_bound``
        (fraction of the uncertainty draws on a bound of the searched range),
        ``range_low``, ``range_high``, ``chosen`` (the hand-chosen value of
        ``graincal/data/rigs.md``), ``units``.
    residuals : pandas.DataFrame
        Table 8 at the paper's inputs: ``paper_aor_deg``, ``ours_aor_deg``,
        ``paper_discharge_ms``, ``ours_discharge_ms`` and their differences
        (ours - paper), ours from the surfaces at the identified dimensions.
    summary : pandas.DataFrame
        Per response: ``rms`` and ``bias`` of the residuals, ``weight_sigma``
        (the residual scale that weighted it), the surface's order, R^2 and
        residual std, and the runs it left out.
    surfaces : dict
        The fitted :class:`surrogate.ResponseSurface` per campaign response.
    discharge_scale : float
        Factor from our run's discharge time to the paper's load (mass ratio).
    n_draws, level : int, float
    ridge : pandas.DataFrame or None
        With a held dimension: the free dimensions solved with it held at its
        low, centre and high value instead, and the residual there (how the answer
        trades along the ridge the data cannot resolve).
    """

    dimensions: pd.DataFrame
    residuals: pd.DataFrame
    summary: pd.DataFrame
    surfaces: dict
    discharge_scale: float
    n_draws: int
    level: float
    ridge: pd.DataFrame | None = None

    @property
    def values(self) -> dict[str, float]:
        """The identified dimensions, ``{FunnelRig field: value}`` [m, deg]."""
        return {k: float(v) for k, v in self.dimensions["value"].items()}


def _chosen_value(name: str) -> float:
    return float(FunnelRig.__dataclass_fields__[name].default)


def identify_rig(campaign: xr.Dataset, targets: xr.Dataset | None = None, *,
                 use: Sequence[str] = ("discharge_s",), offsets: Sequence[str] = (),
                 fixed: Mapping[str, float] | None = None,
                 paper_mass: float = 0.45, alpha: float = 0.05, n_draws: int = 300,
                 level: float = 0.95, seed: int = 0, _ridge: bool = True) -> RigIdentification:
    """Solve for the funnel dimensions that make our engine reproduce the paper's Table 8.

    Parameters
    ----------
    campaign : xarray.Dataset
        The :func:`identification_campaign` (factors: the two dynamic frictions
        and the dimensions of :data:`RIG_FACTORS` it varies). A dimension it held
        (``hold``) is read from its attrs (``funnel_<name>``) and reported at that
        value, not identified; ``fixed`` may name it only at that value.
    targets : xarray.Dataset, optional
        The paper's responses at its inputs (default: :func:`paper_targets` of
        Table 8, sample 2).
    paper_mass : float
        The load of the paper's simulations [kg]; our discharge times are scaled by
        ``paper_mass / campaign's funnel mass`` (a constant discharge rate, Beverloo).
    alpha : float
        Significance level of the surfaces' model-order selection.
    n_draws, level, seed
        Uncertainty draws, the interval's level and their seed.

    Method
    ------
    One :class:`surrogate.ResponseSurface` per response (AoR [deg], discharge
    time [ms]) over the four factors, order chosen by sequential F tests. The
    dimensions minimise sum_r sum_i ((f_r(x_i, d) - y_ri) / s_r)^2 over
    Table 8's runs i, within the searched ranges, where s_r is each
    response's own root-mean-square residual at the solution (iterated: the
    maximum-likelihood weighting when each response has its own unknown
    scatter, so a response our engine misses by a constant does not drown
    the other). The uncertainty draws refit nothing: each draws both
    surfaces' coefficients from their covariance and Table 8's responses as
    the fitted values plus normal residuals of scale s_r, and solves again.

    Returns
    -------
    RigIdentification
    """
    if isinstance(n_draws, bool) or not isinstance(n_draws, (int, np.integer)) or n_draws < 2:
        raise ValueError(f"The 'n_draws' parameter of identify_rig must be an int >= 2. Got "
                         f"{n_draws!r} instead.")
    if not (isinstance(level, float) and 0 < level < 1):
        raise ValueError(f"The 'level' parameter of identify_rig must be a float in (0, 1). "
                         f"Got {level!r} instead.")
    targets = paper_targets(8) if targets is None else targets
    fixed = {k: float(v) for k, v in (DEFAULT_FIXED if fixed is None else fixed).items()}
    unknown = [k for k in fixed if k not in RIG_FACTORS]
    if unknown or len(fixed) >= len(RIG_FACTORS):
        raise ValueError(f"The 'fixed' parameter of identify_rig must hold some, not all, of "
                         f"{list(RIG_FACTORS)}. Got {sorted(fixed)} instead.")
    use, offsets = tuple(use), tuple(offsets)
    bad = [r for r in (*use, *offsets) if r not in _RESPONSES]
    if bad or not use:
        raise ValueError(f"The 'use' and 'offsets' parameters of identify_rig name responses of "
                         f"{list(_RESPONSES)} ('use' at least one). Got {list(use)} and "
                         f"{list(offsets)} instead.")
    missing = [n for n in ("dynamic_friction_pp", "dynamic_friction_pw")
               if n not in campaign]
    held_by_campaign = {}  # {name: value} of the dimensions it held, from its attrs
    for n in RIG_FACTORS:
        if n not in campaign:
            v = campaign.attrs.get(f"funnel_{n}")
            if v is None:
                missing.append(n)
            else:
                held_by_campaign[n] = float(v)
    if missing:
        raise ValueError(f"identify_rig: the campaign lacks the factors {missing}; it must "
                         f"come from graincal.identify.identification_campaign.")
    for n, v in list(fixed.items()):
        if n in held_by_campaign:
            if not math.isclose(v, held_by_campaign[n], rel_tol=1e-9):
                raise ValueError(f"identify_rig: the campaign holds {n} at "
                                 f"{held_by_campaign[n]:g}, so it cannot be fixed at {v:g}.")
            del fixed[n]
    names = [n for n in RIG_FACTORS if n not in held_by_campaign]
    if len(fixed) >= len(names):
        raise ValueError(f"identify_rig: the campaign varies {names} and 'fixed' holds "
                         f"{sorted(fixed)}: nothing is left to identify.")
    run_mass = float(campaign.attrs.get("funnel_mass", math.nan))
    if not (run_mass > 0):
        raise ValueError("identify_rig: the campaign's attrs do not record its funnel mass "
                         "('funnel_mass'); it must come from identification_campaign.")
    scale = paper_mass / run_mass
    factors = ["dynamic_friction_pp", "dynamic_friction_pw", *names]
    surfaces, left = {}, {}
    for r in _RESPONSES:
        ok, left[r] = usable_runs(campaign, r)
        if ok.sizes["run"] < 2 * len(factors) + 2:
            raise ValueError(f"identify_rig: only {ok.sizes['run']} usable runs for {r} "
                             f"({left[r]} gave no response); too few for a surface in "
                             f"{len(factors)} factors.")
        var = r
        if r in _LOG:
            var = f"log_{r}"
            ok = ok.assign({var: ("run", np.log(ok[r].values), {"units": f"log({r})"})})
        surfaces[r] = ResponseSurface(factors=factors, order="auto", alpha=alpha).fit(ok, var)
    space = surfaces["aor_deg"].space_
    for n, v in fixed.items():
        if not space[n].low <= v <= space[n].high:
            raise ValueError(f"identify_rig: fixed {n} = {v:g} {space[n].units} is outside the "
                             f"campaign's range [{space[n].low:g}, {space[n].high:g}].")
    x_t = np.column_stack([targets["dynamic_friction_pp"].values,
                           targets["dynamic_friction_pw"].values])
    y = {r: np.asarray(targets[p].values, float) for r, (p, _) in _RESPONSES.items()}
    for r, v in y.items():
        if not np.isfinite(v).all():
            raise ValueError(f"identify_rig: the targets' {_RESPONSES[r][0]} has missing "
                             f"values.")
    # Our responses in the paper's units: AoR as is, discharge [s] -> [ms] at the paper's load.
    unit = {"aor_deg": 1.0, "discharge_s": _RESPONSES["discharge_s"][1] * scale}
    coefs = {r: s.coef_.to_numpy() for r, s in surfaces.items()}

    free = [n for n in names if n not in fixed]
    fixed_coded = {n: float(space[n].to_coded(v)) for n, v in fixed.items()}

    def full(d: np.ndarray) -> np.ndarray:
        """Coded dimensions (all of them) from the free ones."""
        it = iter(d)
        return np.array([fixed_coded[n] if n in fixed_coded else next(it) for n in names])

    def coded_at(d: np.ndarray) -> np.ndarray:
        nat = np.column_stack([x_t, np.broadcast_to(space.to_natural(
            np.r_[0.0, 0.0, full(d)][None, :])[0, 2:], (len(x_t), len(names)))])
        return space.to_coded(nat)

    def predict(d: np.ndarray, betas: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        c = coded_at(d)
        out = {}
        for r in surfaces:
            f = surfaces[r].model_rows(c) @ betas[r]
            out[r] = unit[r] * (np.exp(f) if r in _LOG else f)
        return out

    def resid(p, yy, r):
        e = p[r] - yy[r]
        return e - e.mean() if r in offsets else e

    starts = [np.zeros(len(free))] + [np.full(len(free), v) for v in (-0.6, 0.6)]
    if len(free) == 2:
        starts += [np.array([-0.6, 0.6]), np.array([0.6, -0.6])]

    def solve(yy, betas, sig):
        def res(d):
            p = predict(d, betas)
            return np.concatenate([resid(p, yy, r) / sig[r] for r in use])
        best = None
        for start in starts:
            s = least_squares(res, start, bounds=(-1.0, 1.0), method="trf")
            if best is None or s.cost < best.cost:
                best = s
        return best

    sig = {r: float(surfaces[r].resid_std_ * (float(np.median(y[r])) if r in _LOG else unit[r]))
           for r in surfaces}
    sol = None
    for _ in range(20):
        sol = solve(y, coefs, sig)
        p = predict(sol.x, coefs)
        new = {r: max(float(np.sqrt(np.mean(resid(p, y, r) ** 2))), 1e-9) for r in surfaces}
        done = all(abs(new[r] - sig[r]) <= 1e-4 * sig[r] for r in surfaces)
        sig = new
        if done:
            break
    d_hat = sol.x
    p_hat = predict(d_hat, coefs)

    rng = np.random.default_rng(seed)
    draws = np.empty((n_draws, len(names)))
    for k in range(n_draws):
        b = {r: rng.multivariate_normal(coefs[r], surfaces[r].cov_) for r in surfaces}
        yy = {r: p_hat[r] + rng.normal(0.0, sig[r], size=p_hat[r].size) for r in surfaces}
        draws[k] = full(solve(yy, b, sig).x)
    q = (1.0 - level) / 2.0
    nat_draws = space.to_natural(np.column_stack([np.zeros((n_draws, 2)), draws]))[:, 2:]
    value = space.to_natural(np.r_[0.0, 0.0, full(d_hat)][None, :])[0, 2:]
    rows = []
    for j, n in enumerate(names):
        f = space[n]
        held = n in fixed
        rows.append({"name": n, "symbol": f.symbol, "value": float(value[j]),
                     "std": math.nan if held else float(nat_draws[:, j].std(ddof=1)),
                     "low": math.nan if held else float(np.quantile(nat_draws[:, j], q)),
                     "high": math.nan if held else float(np.quantile(nat_draws[:, j], 1 - q)),
                     "at_bound": math.nan if held else
                     float(np.mean(np.abs(draws[:, j]) > 1 - 1e-6)),
                     "range_low": f.low, "range_high": f.high,
                     "chosen": _chosen_value(n), "units": f.units,
                     "identified": not held})
    for n, v in held_by_campaign.items():
        symbol, lo, hi, units = RIG_FACTORS[n]
        rows.append({"name": n, "symbol": symbol, "value": v, "std": math.nan,
                     "low": math.nan, "high": math.nan, "at_bound": math.nan,
                     "range_low": lo, "range_high": hi, "chosen": _chosen_value(n),
                     "units": units, "identified": False})
    dims = pd.DataFrame(rows).set_index("name").loc[list(RIG_FACTORS)]
    resid = pd.DataFrame({
        "ppd": x_t[:, 0], "pbd": x_t[:, 1],
        "paper_aor_deg": y["aor_deg"], "ours_aor_deg": p_hat["aor_deg"],
        "diff_aor_deg": p_hat["aor_deg"] - y["aor_deg"],
        "paper_discharge_ms": y["discharge_s"], "ours_discharge_ms": p_hat["discharge_s"],
        "diff_discharge_ms": p_hat["discharge_s"] - y["discharge_s"]},
        index=pd.Index(np.asarray(targets["run"].values).astype(int), name="run"))
    summ = pd.DataFrame([{
        "response": r, "rms": float(np.sqrt(np.mean((p_hat[r] - y[r]) ** 2))),
        "bias": float(np.mean(p_hat[r] - y[r])), "weight_sigma": sig[r],
        "fitted": surfaces[r].response_, "order": surfaces[r].order_, "r2": surfaces[r].r2_,
        "resid_std": surfaces[r].resid_std_ * (1.0 if r in _LOG else unit[r]),
        "left_out": left[r]}
        for r in surfaces]).set_index("response")
    ridge = None
    if fixed and _ridge:
        rows = []
        for n in fixed:
            f = space[n]
            for v in (f.low, f.center, f.high):
                sub = identify_rig(campaign, targets, use=use, offsets=offsets,
                                   fixed={**fixed, n: v}, paper_mass=paper_mass, alpha=alpha,
                                   n_draws=2, level=level, seed=seed, _ridge=False)
                rows.append({"held": n, "held_value": v,
                             **{f"{m}": sub.values[m] for m in free},
                             **{f"rms_{r}": float(sub.summary.loc[r, "rms"]) for r in use}})
        ridge = pd.DataFrame(rows)
    return RigIdentification(dims, resid, summ, surfaces, scale, n_draws, level, ridge)


# ---------------------------------------------------------------- the held-out check
def rig_check_campaign(setup: CalibrationSetup, results: str | os.PathLike,
                       dimensions: Mapping[str, float], *, discharge_window: float | None = None,
                       executor: Any = None, backend: str = "numba",
                       progress: bool = True) -> xr.Dataset:
    """Run the paper's Table 6 settings (all six contact parameters, 16 runs) on the rig
    with ``dimensions`` [m, deg]: predictions of runs the identification never saw.

    Saved under ``results/<material>/identify_table6/``.
    """
    unknown = sorted(set(dimensions) - set(setup.funnel.__dataclass_fields__))
    if unknown:
        raise ValueError(f"The 'dimensions' parameter of rig_check_campaign names {unknown}, "
                         f"which are not FunnelRig fields.")
    setup = _windowed(replace(setup, funnel=replace(setup.funnel, **{
        k: float(v) for k, v in dimensions.items()})), discharge_window)
    t6 = data.paper_screening_design()
    design = t6[t6.graincal.factors]
    folder = Path(results) / setup.name / "identify_table6"
    return run_step_campaign(design, RigFunnelTest(setup, backend), folder, setup, executor,
                             progress, {"step": "identify_table6"})


def _windowed(setup: CalibrationSetup, window: float | None) -> CalibrationSetup:
    """The setup with a discharge window of at least ``window`` [s] (None: at least
    :data:`LEAST_WINDOW_PER_KG` times its funnel's load)."""
    if window is None:
        window = LEAST_WINDOW_PER_KG * setup.funnel.mass
    if setup.funnel.discharge_window >= window:
        return setup
    return replace(setup, funnel=replace(setup.funnel, discharge_window=float(window)))


def table6_check(check: xr.Dataset, *, paper_mass: float = 0.45) -> tuple[pd.DataFrame,
                                                                          pd.DataFrame]:
    """Our Table 6 runs (:func:`rig_check_campaign`) against the paper's Table 6.

    Returns
    -------
    (pandas.DataFrame, pandas.DataFrame)
        Per run: the six inputs, paper and ours for AoR [deg] and discharge
        time [ms] (ours scaled to ``paper_mass`` by the mass ratio), the
        differences and our run's status; and per response: ``n``, ``rms``,
        ``bias``, ``mean_abs_rel`` (mean |ours - paper| / paper) and
        ``corr`` (Pearson correlation of ours with the paper's over the runs).
    """
    t6 = paper_targets(6)
    run_mass = float(check.attrs.get("funnel_mass", math.nan))
    if not (run_mass > 0):
        raise ValueError("table6_check: the campaign's attrs do not record its funnel mass.")
    scale = paper_mass / run_mass
    if check.sizes["run"] != t6.sizes["run"]:
        raise ValueError(f"table6_check: the campaign has {check.sizes['run']} runs; Table 6 "
                         f"has {t6.sizes['run']}.")
    for n in CONTACT_NAMES:
        if not np.allclose(check[n].values, t6[n].values):
            raise ValueError(f"table6_check: the campaign's {n} differs from Table 6's; it "
                             f"must come from rig_check_campaign.")
    df = pd.DataFrame({CONTACT_NAMES[n]: t6[n].values for n in CONTACT_NAMES},
                      index=pd.Index(t6["run"].values, name="run"))
    status = check["status"].values.astype(str)
    good = ~np.isin(status, ["failed", "missing"])
    summ = []
    for r, (p, u) in _RESPONSES.items():
        key = "aor_deg" if r == "aor_deg" else "discharge_ms"
        ours = np.where(good, check[r].values * u * (scale if r == "discharge_s" else 1.0),
                        np.nan)
        paper = t6[p].values.astype(float)
        df[f"paper_{key}"], df[f"ours_{key}"], df[f"diff_{key}"] = paper, ours, ours - paper
        ok = np.isfinite(ours)
        d = ours[ok] - paper[ok]
        summ.append({"response": key, "n": int(ok.sum()),
                     "rms": float(np.sqrt(np.mean(d ** 2))) if ok.any() else math.nan,
                     "bias": float(np.mean(d)) if ok.any() else math.nan,
                     "mean_abs_rel": float(np.mean(np.abs(d) / paper[ok])) if ok.any()
                     else math.nan,
                     "corr": float(np.corrcoef(ours[ok], paper[ok])[0, 1]) if ok.sum() > 2
                     else math.nan})
    df["status"] = status
    return df, pd.DataFrame(summ).set_index("response")


# ---------------------------------------------------------------- the stored rig
def save_paper_rig(path: str | os.PathLike, *, funnel: RigIdentification | None = None,
                   drop: "DropIdentification | None" = None, note: str = "") -> Path:
    """Write identified dimensions as a ``rig_paper.csv`` (the format :func:`paper_rig`
    reads), with the uncertainty and the hand-chosen value of each."""
    path = Path(path)
    parts = []
    for name, ident in (("funnel", funnel), ("drop", drop)):
        if ident is not None:
            d = ident.dimensions.reset_index().rename(columns={"name": "parameter"})
            d.insert(0, "rig", name)
            parts.append(d)
    if not parts:
        raise ValueError("save_paper_rig: give funnel= and/or drop= identifications.")
    level = (funnel or drop).level
    header = ("# Rig dimensions identified by graincal identify-rig: the funnel from the "
              "paper's Table 8 (sample 2), the drop rig from Tables 1 and 5; value, std and "
              f"the {100 * level:g}% interval [m, deg]; chosen = the hand-chosen default of "
              "rigs.md" + (f"; {note}" if note else "") + "\n")
    path.write_text(header + pd.concat(parts).to_csv(index=False, float_format="%.6g"))
    return path


# ---------------------------------------------------------------- shipped campaigns, report
#: The campaigns behind the stored rig identified on the ``quick`` preset, shipped so that
#: ``graincal identify-rig`` refits them; a preset's own are :func:`campaign_file`.
CAMPAIGN_FILES = {"identify": "identify_funnel_campaign.nc",
                  "table6": "identify_table6_campaign.nc", "drop": "identify_drop_campaign.nc"}
_KEEP = ("aor_deg", "aor_deg_std", "discharge_s", "status", "status_reason", "n_kernels",
         "landing_x", "n_counted")


def slim_campaign(campaign: xr.Dataset) -> xr.Dataset:
    """The factors, the funnel responses, the status and the attrs of a campaign (what the
    identification reads), without the heap profiles and run records."""
    keep = [v for v in campaign.data_vars
            if campaign[v].attrs.get("role") == "factor" or v in _KEEP]
    return campaign[keep]


def campaign_file(which: str, preset: Any = None) -> str:
    """The file in ``graincal/data`` of the shipped campaign ``which`` (a key of
    :data:`CAMPAIGN_FILES`) behind the rig identified on ``preset``'s model
    (:func:`graincal.data.base_preset`): the :data:`CAMPAIGN_FILES` name for ``quick`` or
    ``None``, else with ``_<preset>`` before ``.nc``."""
    if which not in CAMPAIGN_FILES:
        raise ValueError(f"No shipped campaign is named {which!r}; there are "
                         f"{sorted(CAMPAIGN_FILES)}.")
    name = data.base_preset(preset)
    base = CAMPAIGN_FILES[which]
    if name in (None, data.RIG_DEFAULT_PRESET):
        return base
    return f"{base[:-3]}_{name}.nc"


def has_shipped_campaign(which: str, preset: Any = None) -> bool:
    """Whether the campaign ``which`` of :data:`CAMPAIGN_FILES` identified on ``preset``'s
    model (:func:`campaign_file`) is in ``graincal/data``."""
    return which in CAMPAIGN_FILES and data.data_path(campaign_file(which, preset)).is_file()


def shipped_campaign(which: str, preset: Any = None) -> xr.Dataset:
    """A campaign shipped in ``graincal/data`` (:data:`CAMPAIGN_FILES`: ``"identify"``,
    ``"table6"`` or ``"drop"``) of the rig identified on ``preset``'s model
    (:func:`campaign_file`; default ``quick``'s), loaded into memory."""
    file = campaign_file(which, preset)
    if not data.data_path(file).is_file():
        raise ValueError(f"No {which!r} campaign is shipped for the preset {preset!r} "
                         f"(graincal/data/{file}).")
    return xr.load_dataset(str(data.data_path(file)))


def identification_report(ident: RigIdentification, check: tuple[pd.DataFrame, pd.DataFrame]
                          | None = None, *, drop: "DropIdentification | None" = None,
                          attrs: Mapping[str, Any] | None = None) -> str:
    """The identification as Markdown: the funnel's dimensions, the surfaces, the residual
    on Table 8 at the paper's inputs, with ``check`` (:func:`table6_check`) the error on
    the held-out Table 6, and with ``drop`` (:func:`identify_drop`) the drop rig's."""
    attrs = dict(attrs or {})
    d = ident.dimensions.copy()
    shown = pd.DataFrame(index=d.index)
    f = {n: (1e3, "mm") if d.loc[n, "units"] == "m" else (1.0, d.loc[n, "units"])
         for n in d.index}
    shown["dimension"] = [f"{n} ({d.loc[n, 'symbol']}) [{f[n][1]}]" for n in d.index]
    for c in ("value", "std", "low", "high", "range_low", "range_high", "chosen"):
        shown[c] = [d.loc[n, c] * f[n][0] for n in d.index]
    shown["draws on a bound"] = d["at_bound"]
    pct = f"{100 * ident.level:g}%"
    shown = shown.rename(columns={"low": f"{pct} low", "high": f"{pct} high",
                                  "range_low": "searched from", "range_high": "to",
                                  "chosen": "hand-chosen"})
    lines = ["# Funnel rig identified from the paper's Table 8", ""]
    if attrs:
        lines += [f"Our engine: preset `{attrs.get('preset', '?')}`, material "
                  f"`{attrs.get('material', '?')}`, {attrs.get('funnel_mass', '?')} kg per run "
                  f"(discharge times scaled by {ident.discharge_scale:.3g} to the paper's "
                  f"0.45 kg), backend `{attrs.get('backend', 'numba')}`.", ""]
    lines += [markdown_table(shown.reset_index(drop=True), 3), ""]
    lines += ["Each dimension's uncertainty comes from the campaign's scatter and the "
              "surfaces' coefficients; a surface's lack of fit is not in it (see its R^2).", ""]
    s = ident.summary.copy()
    s.index = ["AoR [deg]" if r == "aor_deg" else "discharge time [ms]" for r in s.index]
    lines += ["Surfaces over (ppd, pbd, dimensions) and the residual at the identified "
              "dimensions (ours - paper; `weight_sigma`: the residual scale that weighted "
              "each response; `resid_std`: the surface's own, in its fitted units):", "",
              markdown_table(s.reset_index().rename(columns={"index": "response"}), 3), ""]
    r = ident.residuals.reset_index()
    lines += ["## Table 8 (sample 2) at the paper's inputs: ours from the surfaces", "",
              markdown_table(r, 2), ""]
    if check is not None:
        rows, summ = check
        lines += ["## Table 6 (sample 2), held out: our runs on the identified rig", "",
                  "Identified on Table 8 alone; Table 6 varies all six contact parameters "
                  "(static frictions and restitutions included), which the identification "
                  "never saw.", "",
                  markdown_table(summ.reset_index(), 3), "",
                  markdown_table(rows.reset_index(), 2), ""]
    if drop is not None:
        dd = drop.dimensions
        t = pd.DataFrame({"dimension": [f"{n} ({dd.loc[n, 'symbol']}) [mm]" for n in dd.index],
                          **{c: 1e3 * dd[c].to_numpy() for c in ("value", "std", "low", "high",
                                                                 "chosen")},
                          "draws on a bound": dd["at_bound"].to_numpy()})
        lines += ["## Drop rig, from Table 1's bin numbers at Table 5's restitutions", "",
                  "Drop height (release disc to impact point) and the start of bin 1 past the "
                  "impact point; every sample on both plates at each run height.", "",
                  markdown_table(t.rename(columns={"low": f"{pct} low", "high": f"{pct} high",
                                                   "chosen": "hand-chosen"}), 1), "",
                  markdown_table(drop.residuals, 3), "",
                  "Weighted sum of squares per run height, with its best bin origin [m]:", "",
                  markdown_table(drop.cost, 3), ""]
    return "\n".join(lines)


# ---------------------------------------------------------------- the drop rig
#: Drop heights run by :func:`drop_identification_campaign` [m] (release disc to impact).
DROP_HEIGHTS: tuple[float, ...] = (0.10, 0.175, 0.25, 0.325, 0.40)
#: The drop plates by the campaign's ``plate`` index (0: steel, p-w; 1: kernel, p-p).
_PLATES: tuple[Plate, ...] = tuple(Plate)


@dataclass
class RigDropTest:
    """Campaign evaluator of the drop-rig identification: sample ``sample`` (its setup's
    fixed restitutions: Table 5's), plate ``plate`` (0: steel, p-w; 1: kernel, p-p), and
    ``drop_height`` [m]. Returns every kernel's landing x [m] (``landing_x``, NaN-padded
    to the rig's count), so that any bin origin can be applied afterwards."""

    setups: Mapping[int, CalibrationSetup]
    backend: str = "numba"

    def rig_for(self, point: Mapping[str, float]):
        s = self.setups[int(round(point["sample"]))]
        plate = _PLATES[int(round(point["plate"]))].value
        # Bins from the impact point and far enough that no kernel passes the last: the
        # identification applies its own bin origin to the landing points.
        rig = replace(s.drop, plate=plate, drop_height=float(point["drop_height"]),
                      bin_origin=0.0, n_bins=max(s.drop.n_bins, 20))
        return s, rig

    def __call__(self, point: Mapping[str, float], seed: int) -> xr.Dataset:
        s, rig = self.rig_for(point)
        out = simulate_point(s, rig, {}, seed, s.preset.softening_drop, self.backend)
        x = np.full(rig.count, np.nan)
        lx = out["landing_x"].values
        x[:lx.size] = lx
        res = xr.Dataset({"landing_x": ("kernel", x, {"units": "m"}),
                          "n_counted": ((), int(out["n_counted"]), {"units": "1"})})
        res.attrs.update({k: v for k, v in out.attrs.items() if not k.startswith("rig_")})
        res.attrs.update(status="ok" if lx.size else "no_landing",
                         restitution_pw=float(s.fixed["restitution_pw"]),
                         restitution_pp=float(s.fixed["restitution_pp"]))
        return res


def drop_identification_campaign(setups: Mapping[int, CalibrationSetup],
                                 results: str | os.PathLike, *,
                                 heights: Sequence[float] = DROP_HEIGHTS, executor: Any = None,
                                 backend: str = "numba", progress: bool = True) -> xr.Dataset:
    """Drop runs of each sample on each plate at its Table 5 restitution, at each of
    ``heights`` [m]: the paper's drop rig produced Table 1's bin numbers at those
    restitutions, which :func:`identify_drop` turns into its drop height and bin origin.

    ``setups`` maps sample number to its setup (:func:`graincal.maize_setup`, whose fixed
    restitutions are Table 5's). Saved under ``results/drop_identification/``.
    """
    if not setups:
        raise ValueError("drop_identification_campaign: 'setups' is empty.")
    hs = sorted(float(h) for h in heights)
    if len(hs) < 3 or hs[0] <= 0:
        raise ValueError(f"The 'heights' parameter of drop_identification_campaign must give "
                         f"at least three positive heights [m]. Got {list(heights)!r} instead.")
    rows = [(s, p, h) for s in sorted(setups) for p in range(len(_PLATES)) for h in hs]
    df = pd.DataFrame(rows, columns=["sample", "plate", "drop_height"])
    design = doe.from_table(df, {"sample": (min(setups) - 0.5, max(setups) + 0.5),
                                 "plate": (0.0, float(len(_PLATES) - 1)),
                                 "drop_height": (hs[0], hs[-1])},
                            units={"drop_height": "m"}, responses=[], design="table")
    first = setups[sorted(setups)[0]]
    folder = Path(results) / "drop_identification"
    attrs = {f"fixed_{k}_sample{s}": float(v) for s, st in setups.items()
             for k, v in st.fixed.items() if k.startswith("restitution")}
    return run_step_campaign(design, RigDropTest(dict(setups), backend), folder, first,
                             executor, progress,
                             {"step": "identify_drop", "samples": str(sorted(setups)), **attrs})


def _avg_bin(x: np.ndarray, origin: float, width: float, n_bins: int) -> float:
    x = x[np.isfinite(x)]
    idx = bin_numbers(x, origin, width, n_bins)
    return float(idx.mean()) if idx.size else math.nan


@dataclass
class DropIdentification:
    """What :func:`identify_drop` found: ``dimensions`` (drop_height, bin_origin; as
    :attr:`RigIdentification.dimensions`), ``residuals`` (per sample and contact: the
    restitution run, Table 1's bin number and its std, ours, the difference),
    ``cost`` (the weighted sum of squares at each height run, with its best origin)."""

    dimensions: pd.DataFrame
    residuals: pd.DataFrame
    cost: pd.DataFrame
    n_draws: int
    level: float

    @property
    def values(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.dimensions["value"].items()}


def identify_drop(campaign: xr.Dataset, measured: xr.Dataset | None = None, *,
                  bin_width: float = 0.030, n_bins: int = 12, repeats: int = 3,
                  n_draws: int = 200, level: float = 0.95, seed: int = 0) -> DropIdentification:
    """The drop height and bin origin [m] that make our drop rig give Table 1's average
    bin numbers at Table 5's restitutions.

    The height and the origin of bin 1 (its distance past the impact point) minimise
    sum ((ours - measured) / se)^2 over the samples and both plates, se being the
    standard errors of the measured mean and of our mean bin together. Our mean bin is
    (xbar(h) - origin) / width + 1/2, xbar(h) each (sample, plate)'s mean landing
    distance fitted as a quadratic in the height over the run heights: exact while no
    kernel lands short of bin 1 or past the last (``short_of_bin1`` in the residuals
    says how many did at the nearest run height, and ``exact_at_nearest`` is that run's
    exactly binned average there). ``cost`` also gives, per run height, the
    exact-binning cost at its own best origin.
    The uncertainty draws resample each run's kernels and Table 1's means (normal, with
    their standard errors) and solve again.

    Parameters
    ----------
    campaign : xarray.Dataset
        The :func:`drop_identification_campaign`.
    measured : xarray.Dataset, optional
        The drop experiment (default: the embedded Table 1).
    bin_width, n_bins : float, int
        The rig's bins [m] (the paper: 30 mm; our rig counts a kernel beyond the last
        bin in it).
    repeats : int
        Repeats behind each measured mean where the experiment does not say.
    """
    meas = embedded_drop_experiment() if measured is None else measured
    contact = {i: plate.contact for i, plate in enumerate(_PLATES)}
    ok = ~np.isin(campaign["status"].values.astype(str), ["failed", "missing"])
    camp = campaign.isel(run=np.flatnonzero(ok))
    hs = np.unique(camp["drop_height"].values)
    keys = sorted({(int(s), int(p)) for s, p in zip(camp["sample"].values,
                                                   camp["plate"].values)})

    def target(s, p):
        rows = meas.where((meas["sample"] == s) & (meas["contact"] == contact[p]), drop=True)
        if rows.sizes.get("condition", 0) == 0:
            raise ValueError(f"identify_drop: the drop experiment has no {contact[p]} row for "
                             f"sample {s}.")
        n = int(rows["repeats"].values[0]) if "repeats" in rows.coords else repeats
        return (float(rows["avg_bin_mean"].values[0]),
                float(rows["avg_bin_std"].values[0]) / math.sqrt(n))

    tg = {k: target(*k) for k in keys}
    xs = {}
    for h in hs:
        for k in keys:
            sel = np.flatnonzero((camp["drop_height"].values == h) &
                                 (camp["sample"].values == k[0]) & (camp["plate"].values == k[1]))
            if sel.size != 1:
                raise ValueError(f"identify_drop: {sel.size} usable runs at drop height {h:g} m "
                                 f"for sample {k[0]}, plate {k[1]}; need one.")
            x = camp["landing_x"].values[sel[0]]
            xs[(h, k)] = x[np.isfinite(x)]

    def level_cost(xs, tg, h, b):
        c = 0.0
        for k in keys:
            x = xs[(h, k)]
            idx = bin_numbers(x, b, bin_width, n_bins)
            c += (idx.mean() - tg[k][0]) ** 2 / (tg[k][1] ** 2 + idx.var() / max(idx.size, 1))
        return c

    h_fine = np.linspace(hs[0], hs[-1], 301)

    def solve(xs, tg):
        # Per run height: the exact-binning cost at its best origin (the cost table).
        costs, origins = [], []
        grid = np.linspace(-0.1, 0.4, 251)
        for h in hs:
            b0 = grid[int(np.argmin([level_cost(xs, tg, h, b) for b in grid]))]
            r = minimize_scalar(lambda b: level_cost(xs, tg, h, b),
                                bounds=(b0 - 0.004, b0 + 0.004), method="bounded")
            costs.append(float(r.fun))
            origins.append(float(r.x))
        # Between them: each run's mean landing distance as a quadratic in the height
        # (least squares over the run heights, which smooths the runs' scatter), and the
        # mean bin (xbar - b) / width + 1/2, linear in b: the best origin at each height
        # in closed form, the height by a fine scan.
        sols = []
        for k in keys:
            xb = np.array([xs[(h, k)].mean() for h in hs])
            se2 = np.array([xs[(h, k)].var() / max(xs[(h, k)].size, 1) for h in hs])
            sols.append((np.polyval(np.polyfit(hs, xb, 2), h_fine),
                         np.interp(h_fine, hs, se2) / bin_width ** 2))
        xbar = np.array([a for a, _ in sols])                        # (keys, heights)
        var_run = np.array([v for _, v in sols])
        m = np.array([tg[k][0] for k in keys])[:, None]
        w = 1.0 / (np.array([tg[k][1] for k in keys])[:, None] ** 2 + var_run)
        # b minimising sum w ((xbar - b)/width + 1/2 - m)^2
        b = (np.sum(w * (xbar - bin_width * (m - 0.5)), axis=0) / np.sum(w, axis=0))
        cost = np.sum(w * ((xbar - b) / bin_width + 0.5 - m) ** 2, axis=0)
        j = int(np.argmin(cost))
        return float(h_fine[j]), float(b[j]), np.array(costs), np.array(origins)

    h_star, b_star, costs, origins = solve(xs, tg)
    rng = np.random.default_rng(seed)
    draws = np.empty((n_draws, 2))
    for i in range(n_draws):
        xs_b = {key: x[rng.integers(0, x.size, x.size)] for key, x in xs.items()}
        tg_b = {k: (m + rng.normal(0, se), se) for k, (m, se) in tg.items()}
        draws[i, :2] = solve(xs_b, tg_b)[:2]
    q = (1 - level) / 2
    rows = []
    for j, (n, sym, lo_, hi_) in enumerate((("drop_height", "H", hs[0], hs[-1]),
                                            ("bin_origin", "x1", -0.1, 0.4))):
        v = h_star if j == 0 else b_star
        rows.append({"name": n, "symbol": sym, "value": v, "std": float(draws[:, j].std(ddof=1)),
                     "low": float(np.quantile(draws[:, j], q)),
                     "high": float(np.quantile(draws[:, j], 1 - q)),
                     "at_bound": float(np.mean((draws[:, j] <= lo_ + 1e-9) |
                                               (draws[:, j] >= hi_ - 1e-9))),
                     "range_low": float(lo_), "range_high": float(hi_),
                     "chosen": float(DropRig.__dataclass_fields__[n].default), "units": "m"})
    dims = pd.DataFrame(rows).set_index("name")
    # Ours at the solution: each run's mean bin at the origin, interpolated in height.
    res = []
    for k in keys:
        xb = np.array([xs[(h, k)].mean() for h in hs])
        ours = float((np.polyval(np.polyfit(hs, xb, 2), h_star) - b_star) / bin_width + 0.5)
        near = hs[int(np.argmin(np.abs(hs - h_star)))]
        before = float(np.mean(xs[(near, k)] < b_star))
        e = float(campaign.attrs.get(f"fixed_restitution_{_PLATES[k[1]].pair}"
                                     f"_sample{k[0]}", math.nan))
        res.append({"sample": k[0], "contact": contact[k[1]], "restitution": e,
                    "measured": tg[k][0], "measured_se": tg[k][1], "ours": ours,
                    "diff": ours - tg[k][0], "short_of_bin1": before,
                    "nearest_run_height": float(near),
                    "exact_at_nearest": _avg_bin(xs[(near, k)], b_star, bin_width, n_bins)})
    cost = pd.DataFrame({"drop_height": hs, "cost": costs, "best_bin_origin": origins})
    return DropIdentification(dims, pd.DataFrame(res), cost, n_draws, level)
