"""The gap diagnosis report: Markdown with three PNG figures.

- ``<name>_residuals.png``: the residual map, z of every observable at every
  condition (rows: quantities, columns: conditions), significant cells marked.
- ``<name>_signatures.png``: the residual pattern (z per observable, on the
  fitted conditions) beside what the three best-ranked effects, fitted, would
  add to the recalibrated base model.
- ``<name>_holdout.png``: |z| of each held-out observable before (base model
  recalibrated) and after (top effect added), with the |z| = 2 noise line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .diagnosis import (ALPHA, DISTINCT_DBIC, FOUND_PROBABILITY, MAX_EFFECTS, PRIOR_INCLUSION,
                        SUPPORT_DBIC, Diagnosis)
from .report import agg_pyplot, markdown_table, save_figure

__all__ = ["write_diagnosis_report", "plot_residual_map", "plot_signatures", "plot_holdout"]


def plot_residual_map(diag: Diagnosis, path: Path) -> Path:
    """z of every observable (quantity x condition) at the calibrated point."""
    plt = agg_pyplot()
    r = diag.residuals
    conds = list(dict.fromkeys(r["test"] + " " + r["condition"]))
    qs = list(dict.fromkeys(r["quantity"]))
    z = np.full((len(qs), len(conds)), np.nan)
    sig = np.zeros_like(z, bool)
    for row in r.itertuples():
        i, j = qs.index(row.quantity), conds.index(f"{row.test} {row.condition}")
        z[i, j] = row.z
        sig[i, j] = row.significant
    lim = max(3.0, float(np.nanmax(np.abs(z))) if np.isfinite(z).any() else 3.0)
    fig, ax = plt.subplots(figsize=(1.2 * len(conds) + 3, 0.6 * len(qs) + 2))
    im = ax.imshow(z, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
    for i in range(len(qs)):
        for j in range(len(conds)):
            if np.isfinite(z[i, j]):
                ax.text(j, i, f"{z[i, j]:+.1f}" + ("*" if sig[i, j] else ""), ha="center",
                        va="center", fontsize=8)
    ax.set_xticks(range(len(conds)), conds, rotation=30, ha="right")
    ax.set_yticks(range(len(qs)), qs)
    fig.colorbar(im, ax=ax, label="z = (observed - model) / sigma")
    ax.set_title(f"Residuals at the calibrated point (* Holm p < {ALPHA:g})")
    return save_figure(fig, path)


def plot_signatures(diag: Diagnosis, path: Path, n_effects: int = 3) -> Path:
    """The residual left by the recalibrated base model and each top effect's fitted share."""
    plt = agg_pyplot()
    obs = diag.observations[~diag.residuals["held_out"].to_numpy()].reset_index(drop=True)
    labels = [f"{r.condition} {r.quantity}" for r in obs.itertuples()]
    base = diag.base_fit
    resid = (obs["mean"].to_numpy(float) - base.prediction) / base.sigma
    x = np.arange(len(labels))
    fig, ax = plt.subplots(figsize=(max(6, 0.5 * len(labels) + 2), 4))
    w = 0.8 / (1 + n_effects)
    ax.bar(x - 0.4 + w / 2, resid, w, color="k", label="residual, base model recalibrated")
    for k, e in enumerate(diag.ranking["effect"].head(n_effects)):
        f = diag.fits[e]
        pred = np.full(len(obs), np.nan)
        pred[f.used] = f.prediction       # unknown where the effect's signature is unknown
        ax.bar(x - 0.4 + w * (k + 1.5), (pred - base.prediction) / base.sigma, w,
               label=f"{e} (dBIC {diag.ranking.set_index('effect').loc[e, 'dbic']:.1f})")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_xticks(x, labels, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("standardised (z)")
    ax.set_title("Residual pattern against the effects' fitted signatures")
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def plot_holdout(diag: Diagnosis, path: Path) -> Path | None:
    """|z| of the held-out observables before and after the top effect is added."""
    if not len(diag.holdout):
        return None
    plt = agg_pyplot()
    h = diag.holdout
    x = np.arange(len(h))
    fig, ax = plt.subplots(figsize=(max(5, 0.9 * len(h) + 2), 3.5))
    ax.bar(x - 0.2, np.abs(h["z_before"]), 0.4, label="before (base recalibrated)")
    ax.bar(x + 0.2, np.abs(h["z_after"]), 0.4, label=f"after (+ {h['effect'].iloc[0]})")
    ax.axhline(2, color="C3", ls="--", label="|z| = 2 (noise, 95%)")
    ax.set_xticks(x, h["observable"], rotation=30, ha="right", fontsize=7)
    ax.set_ylabel("|z| on held-out conditions")
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def _md(df: pd.DataFrame) -> str:
    return markdown_table(df, floatfmt=".3g", flags=("yes", ""))


def write_diagnosis_report(diag: Diagnosis, folder: str | Path, name: str = "diagnosis",
                           title: str = "Sim-to-real gap diagnosis") -> Path:
    """Write ``<folder>/<name>.md``, its figures and ``<name>_*.csv`` tables; returns the
    Markdown path."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    figs = [plot_residual_map(diag, out / f"{name}_residuals.png"),
            plot_signatures(diag, out / f"{name}_signatures.png"),
            plot_holdout(diag, out / f"{name}_holdout.png")]
    for t in ("residuals", "trends", "distributions", "ranking", "holdout", "crossval",
              "posterior", "inclusion"):
        table = getattr(diag, t)
        if table is not None:
            table.to_csv(out / f"{name}_{t}.csv", index=False)
    m = diag.model
    res = diag.residuals[["observable", "observed", "model", "residual", "sigma", "z",
                          "p_holm", "significant", "extrapolated", "held_out"]]
    rank = diag.ranking[["rank", "effect", "parameter", "strength", "unit", "dbic",
                         "bayes_factor", "lr_p", "supported"]]
    lines = [f"# {title}", "",
             f"Model: {m.material or 'calibrated model'} at preset {m.preset or '?'}, "
             f"calibrated point " + ", ".join(f"{k} = {v:.3g}" for k, v in m.point.items())
             + ".", "", "## Verdict", "", diag.verdict, "",
             "## 1. Where", "",
             "Residual of every observable at the calibrated point; sigma combines the "
             "experiment's standard error and the model's own (run-to-run scatter of the "
             "library's base replicates).", "", _md(res), "",
             f"![residual map]({figs[0].name})", ""]
    if len(diag.trends):
        lines += ["Trend of the relative residual along the funnel load:", "",
                  _md(diag.trends), ""]
    if len(diag.distributions):
        lines += ["Bin histograms against the simulated ones (chi-square homogeneity):", "",
                  _md(diag.distributions), ""]
    lines += ["## 2. Which", "",
              f"Base model refitted (chi-square {diag.gap_chi2:.1f} on {diag.gap_dof} dof, "
              f"p = {diag.gap_p:.3g}). Each effect adds its strength to the refit; "
              f"dBIC = BIC(base) - BIC(effect); supported: dBIC > {SUPPORT_DBIC:g} and a "
              f"significant base gap; the top effect is distinguished when it beats the "
              f"runner-up by more than {DISTINCT_DBIC:g}.", "", _md(rank), "",
              f"![signatures]({figs[1].name})", ""]
    if diag.inclusion is not None and len(diag.inclusion):
        lines += [f"Jointly: every subset of up to {MAX_EFFECTS} effects fitted together and "
                  f"weighted by exp(dBIC / 2) times a prior of {PRIOR_INCLUSION:g} per effect "
                  "(Bayesian model averaging). The posterior probability that each effect is "
                  f"present (found above {FOUND_PROBABILITY:g}), and its strength averaged over "
                  f"the subsets that contain it; no effect: {diag.probability_none:.3g}.", "",
                  _md(diag.inclusion[["effect", "parameter", "probability", "strength", "unit",
                                      "found"]]), "",
                  "The most probable subsets:", "",
                  _md(diag.posterior.head(5)), ""]
    cross = diag.crossval is not None and len(diag.crossval)
    if len(diag.holdout) or cross:
        lines += ["## 3. How far", ""]
    if len(diag.holdout):
        lines += [f"Held out of every fit: {', '.join(diag.held_out)}.",
                  "", _md(diag.holdout), "", f"![held out]({figs[2].name})", ""]
    if cross:
        before, after, n = diag.crossval_chi2
        lines += ["Leave one funnel load out (the effect chosen once, refitted per fold): "
                  f"sum z^2 {before:.1f} before and {after:.1f} after, on {n} held-out "
                  "observables.", "", _md(diag.crossval), ""]
    path = out / f"{name}.md"
    path.write_text("\n".join(lines))
    return path
