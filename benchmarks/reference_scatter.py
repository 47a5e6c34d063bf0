"""How well does Rocky's own Table 8 fix the paper's Table 10? A parametric bootstrap.

The paper's calibrated frictions (Table 10) come from one simulation per design point of its
Table 8, and a DEM run scatters. Here each sample's nine Table 8 runs are replaced by the
paper's fitted response surface plus a normal draw of one run's scatter, and the main job's
friction solve (``graincal.protocol.solve_friction``, the same call as the main job's and
``rocky_parity.py``'s) is run on each replicate against the sample's measured AoR and discharge
time (Table 2). The spread of the replicate solutions is how far a rerun of Rocky's own
calibration with other seeds would move Table 10; it bounds how closely any model, Rocky
included, can be expected to reproduce Table 10 from one seed a run.

The run scatter is taken from Table 8's own residuals about the surface the solve fits
(the quadratic surface, 3 residual degrees of freedom: ``--noise quadratic``) or about the
plane in ppd and pbd (6 degrees of freedom, curvature counted as scatter: ``--noise linear``);
``--noise AOR_DEG,DISCHARGE_S`` gives it directly (e.g. our own `fidelity` screening's
residual, 1.29 deg and 0.061 s).

Run: ``python benchmarks/reference_scatter.py [--draws 200] [--noise quadratic|linear|A,D]
[--samples 1,2,3]`` (about 1 s a replicate).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import rocky_parity  # noqa: E402


def coded_quadratic(ppd: np.ndarray, pbd: np.ndarray) -> np.ndarray:
    """The full quadratic model matrix in the coded factors of Table 4's levels."""
    x1, x2 = (ppd - 0.25) / 0.15, (pbd - 0.35) / 0.15
    return np.column_stack([np.ones_like(x1), x1, x2, x1 * x2, x1 ** 2, x2 ** 2])


def residual_sd(X: np.ndarray, y: np.ndarray) -> float:
    """Residual standard deviation of the least-squares fit of y on X."""
    b, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ b
    return float(np.sqrt(r @ r / (len(y) - X.shape[1])))


def bootstrap(sample: int, draws: int, noise: str, seed: int = 0) -> dict:
    """Replicate solutions for one sample: {'ppd', 'pbd', 'desirability'} arrays, the
    noise used and Table 10's values."""
    from graincal import data, experiments
    from graincal.protocol import solve_friction

    design, targets = rocky_parity.parity_design(8, None, 1, sample=sample)
    aor = targets["angle_of_repose"].values.astype(float)
    dis = 1e-3 * targets["discharge_time"].values.astype(float)
    X = coded_quadratic(design["dynamic_friction_pp"].values, design["dynamic_friction_pw"].values)
    fit_a = X @ np.linalg.lstsq(X, aor, rcond=None)[0]
    fit_d = X @ np.linalg.lstsq(X, dis, rcond=None)[0]
    if noise == "quadratic":
        sa, sd = residual_sd(X, aor), residual_sd(X, dis)
    elif noise == "linear":
        sa, sd = residual_sd(X[:, :3], aor), residual_sd(X[:, :3], dis)
    else:
        sa, sd = (float(v) for v in noise.split(","))
    measured = experiments.embedded_funnel_experiment()
    table10 = data.load_table("table10")
    rng = np.random.default_rng(seed)
    out = {"ppd": [], "pbd": [], "desirability": []}

    def solve(a, d):
        camp = design.assign(aor_deg=("run", a), discharge_s=("run", d))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds, _ = solve_friction(camp, measured, sample, rig_mass=0.45, n_draws=50,
                                   reference=table10)
        sym = ds["symbol"].values.tolist()
        return (float(ds["value"].values[sym.index("ppd")]),
                float(ds["value"].values[sym.index("pbd")]),
                float(ds["overall_desirability"]), ds)

    p0, b0, d0, ds0 = solve(aor, dis)
    sym = ds0["symbol"].values.tolist()
    paper = {k: float(ds0["paper"].values[sym.index(k)]) for k in ("ppd", "pbd")}
    for _ in range(draws):
        p, b, d, _ = solve(fit_a + rng.normal(0, sa, 9), fit_d + rng.normal(0, sd, 9))
        out["ppd"].append(p)
        out["pbd"].append(b)
        out["desirability"].append(d)
    return {k: np.array(v) for k, v in out.items()} | {
        "noise": (sa, sd), "paper": paper, "on_table8": (p0, b0, d0)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--noise", default="quadratic")
    ap.add_argument("--samples", default="1,2,3")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    print("| sample | run scatter (AoR, discharge) | on Table 8 itself | ppd: mean +- sd (5-95%) "
          "| pbd: mean +- sd (5-95%) | ppd within 0.04 of Table 10 | both within 0.04 | desirability "
          ">= 0.95 |")
    print("|---|---|---|---|---|---|---|---|")
    for s in (int(v) for v in a.samples.split(",")):
        r = bootstrap(s, a.draws, a.noise, a.seed)
        p, b, d = r["ppd"], r["pbd"], r["desirability"]
        near_p = abs(p - r["paper"]["ppd"]) <= 0.04
        near = np.mean(near_p & (abs(b - r["paper"]["pbd"]) <= 0.04))
        p0, b0, d0 = r["on_table8"]
        print(f"| {s} | {r['noise'][0]:.2f} deg, {1e3 * r['noise'][1]:.0f} ms | ppd {p0:.3f}, "
              f"pbd {b0:.3f}, D {d0:.2f} (Table 10: {r['paper']['ppd']:.3f}, "
              f"{r['paper']['pbd']:.3f}) | {p.mean():.3f} +- {p.std(ddof=1):.3f} "
              f"({np.percentile(p, 5):.3f}-{np.percentile(p, 95):.3f}) | {b.mean():.3f} +- "
              f"{b.std(ddof=1):.3f} ({np.percentile(b, 5):.3f}-{np.percentile(b, 95):.3f}) | "
              f"{100 * near_p.mean():.0f}% | {100 * near:.0f}% | {100 * np.mean(d >= 0.95):.0f}% |")
    print(f"({a.draws} replicates a sample, noise {a.noise}, seed {a.seed})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
