"""The paper's statistical calibration, rerun from its published simulation tables.

Until the DEM rigs exist this is graincal's main job: it takes the paper's
own Rocky DEM results (Table 6: two-level screening of six contact
parameters; Table 8: 3x3 response surface of ppd and pbd per sample) and the
measured targets (Table 2), and redoes the statistics: screening ANOVA
(Table 7), model-order selection and ANOVA (Table 9), the joint AoR +
discharge-time desirability solve (Table 10), plus what the paper does not
give: the uncertainty of each calibrated value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pandas as pd
import xarray as xr

from surrogate import (
    CalibrationUncertainty,
    DesirabilityResult,
    ResponseSurface,
    ScreeningResult,
    Target,
    calibration_uncertainty,
    screen,
    solve_desirability,
)

from . import data

__all__ = ["PublishedCalibration", "SampleCalibration", "calibrate_published"]

RESPONSES = ("angle_of_repose", "discharge_time")


@dataclass
class SampleCalibration:
    """Calibration of ppd and pbd for one sample."""

    sample: int
    surfaces: dict[str, ResponseSurface]
    solution: DesirabilityResult
    uncertainty: CalibrationUncertainty
    targets: dict[str, tuple[float, float]]


@dataclass
class PublishedCalibration:
    """Screening, response surfaces, solutions and uncertainties of the rerun."""

    screening: dict[str, ScreeningResult]
    samples: dict[int, SampleCalibration] = field(default_factory=dict)
    level: float = 0.95

    def table(self) -> pd.DataFrame:
        """Calibrated ppd and pbd per sample with intervals, beside Table 10."""
        t10 = data.load_table("table10")
        pct = round(100 * self.level)
        rows = []
        for s, c in self.samples.items():
            for name in c.solution.params:
                sym = c.solution.symbols[name]
                lo, hi = c.uncertainty.interval[name]
                rows.append({
                    "sample": s, "parameter": sym, "value": c.solution.params[name],
                    "std": c.uncertainty.std[name], f"low_{pct}": lo, f"high_{pct}": hi,
                    "at_bound": c.uncertainty.at_bound[name],
                    "paper_table10": float(t10[name].sel(sample=s)),
                    "desirability": c.solution.desirability,
                })
        return pd.DataFrame(rows).set_index(["sample", "parameter"])

    def to_dataset(self) -> xr.Dataset:
        """The calibration table as a self-describing Dataset (for netCDF)."""
        from doe import SCHEMA_VERSION, __version__

        t = self.table().reset_index()
        samples = sorted(self.samples)
        params = list(dict.fromkeys(t["parameter"]))
        ds = xr.Dataset(coords={"sample": samples, "parameter": params})
        for col in t.columns.drop(["sample", "parameter"]):
            ds[col] = (("sample", "parameter"),
                       t.pivot(index="sample", columns="parameter", values=col).loc[samples, params].to_numpy())
        ds["value"].attrs.update(units="1", long_name="calibrated dynamic friction coefficient")
        ds.attrs.update(schema_version=SCHEMA_VERSION, package_version=__version__,
                        method="published tables 6, 8 + Table 2 targets; linear/auto RSM; "
                               "Derringer-Suich desirability; Monte Carlo uncertainty",
                        level=self.level)
        return ds

    def report(self) -> str:
        """Plain-text report: screening verdicts, model orders, calibrated table."""
        lines = ["graincal: the paper's statistical calibration rerun from its Tables 6 and 8", ""]
        for r, sc in self.screening.items():
            lines.append(
                f"Screening (Table 6, sample 2) of {r}: significant at alpha = {sc.alpha}: "
                + ", ".join(f"{s} (F = {sc.table.loc[s, 'F']:.2f})" for s in sc.significant)
            )
        lines.append("")
        for s, c in self.samples.items():
            for r, rs in c.surfaces.items():
                lines.append(
                    f"Sample {s} {r}: {rs.order_} model, F = {rs.anova_.loc['model', 'F']:.2f}, "
                    f"adj R2 = {rs.adj_r2_:.3f}, pred R2 = {rs.pred_r2_:.3f} ({rs.order_reason_})"
                )
        lines.append("")
        pct = round(100 * self.level)
        lines.append(
            f"Calibrated dynamic friction (targets: Table 2 means; uncertainty: Table 2 std of the "
            f"mean of 3 repeats + surrogate error, Monte Carlo, {pct}% intervals):"
        )
        t = self.table()
        lines.append(
            f"{'sample':>6} {'param':>5} {'value':>7} {'std':>7} {f'{pct}% interval':>17} "
            f"{'at bound':>8} {'Table 10':>8} {'D':>6}"
        )
        for (s, p), row in t.iterrows():
            lines.append(
                f"{s:>6} {p:>5} {row['value']:7.3f} {row['std']:7.3f} "
                f"[{row[f'low_{pct}']:6.3f}, {row[f'high_{pct}']:6.3f}] {row['at_bound']:8.0%} "
                f"{row['paper_table10']:8.3f} {row['desirability']:6.3f}"
            )
        for s, c in self.samples.items():
            corr = c.uncertainty.correlation.iloc[0, 1] if len(c.uncertainty.correlation) > 1 else math.nan
            lines.append(f"sample {s}: corr(ppd, pbd) = {corr:+.2f}; {c.solution.message}")
        return "\n".join(lines)


def calibrate_published(
    samples: Sequence[int] = (1, 2, 3),
    *,
    alpha: float = 0.05,
    n_repeats: int = 3,
    n_draws: int = 2000,
    level: float = 0.95,
    seed: int | None = 0,
) -> PublishedCalibration:
    """Rerun the paper's screening, response surfaces and desirability solve.

    Parameters
    ----------
    samples : sequence of int
        Samples of Table 8 to calibrate (1, 2, 3).
    alpha : float
        Significance level of screening and order selection.
    n_repeats : int
        Repeats behind each Table 2 mean: the target uncertainty is
        std / sqrt(n_repeats) (the paper: 3).
    n_draws : int
        Monte Carlo draws of the uncertainty propagation.
    level : float
        Confidence level of the intervals.
    seed : int, optional
        Seed of the multistart and the Monte Carlo draws.
    """
    t6 = data.paper_screening_design()
    screening = {r: screen(t6, r, alpha=alpha) for r in RESPONSES}
    t8 = data.paper_rsm_design()
    t2 = data.load_table("table2")
    known = t8["sample"].values.tolist()
    bad = [s for s in samples if s not in known]
    if bad:
        raise ValueError(
            f"The 'samples' parameter of calibrate_published must list samples of Table 8 "
            f"{known}. Got {list(samples)!r} instead."
        )
    if not (isinstance(n_repeats, int) and n_repeats >= 1):
        raise ValueError(
            f"The 'n_repeats' parameter of calibrate_published must be an int >= 1. "
            f"Got {n_repeats!r} instead."
        )
    out = PublishedCalibration(screening=screening, level=level)
    for s in samples:
        d = t8.sel(sample=s)
        surfaces = {r: ResponseSurface(order="auto", alpha=alpha).fit(d, r) for r in RESPONSES}
        targets = {
            r: (float(t2[r].sel(sample=s)), float(t2[f"{r}_std"].sel(sample=s)) / np.sqrt(n_repeats))
            for r in RESPONSES
        }
        goals = {r: Target(m) for r, (m, _) in targets.items()}
        sol = solve_desirability(surfaces, goals, seed=seed)
        unc = calibration_uncertainty(surfaces, targets, solution=sol.params, n_draws=n_draws,
                                      level=level, seed=seed, goals=goals)
        out.samples[int(s)] = SampleCalibration(int(s), surfaces, sol, unc, targets)
    return out
