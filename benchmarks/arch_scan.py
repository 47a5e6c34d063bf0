"""How often a funnel run goes through a transient arch, over saved funnel runs.

A run "stalls" when its outflow rate, taken over 0.1 s, stays below ``--fraction`` (0.4) of the
run's median rate for ``--stall`` (0.2 s) or more while between 10% and 97% of its load is still
in the funnel. Reads every ``run_*.nc`` with a ``funnel_mass`` curve and status ``ok`` under the
given folders (default: ``benchmarks/``) and prints the count and each stalled run.

    python benchmarks/arch_scan.py [FOLDER ...] [--fraction 0.4] [--stall 0.2]
"""

from __future__ import annotations

import argparse
import glob
from pathlib import Path

import numpy as np
import xarray as xr

HERE = Path(__file__).resolve().parent
#: Resampling step of the outflow curve and the window of its rate [s].
GRID, WINDOW = 0.02, 0.1


def longest_stall(t: np.ndarray, mass: np.ndarray, fraction: float) -> float:
    """Longest time [s] the outflow rate stays below ``fraction`` of the run's median rate
    while between 10% and 97% of the load is left (0 when the run never flows so)."""
    g = np.arange(t[0], t[-1], GRID)
    mg = np.interp(g, t, mass)
    k = int(round(WINDOW / GRID))
    if mg.size <= k:
        return 0.0
    rate = -(mg[k:] - mg[:-k]) / (g[k:] - g[:-k])
    flowing = (mg[:-k] > 0.1 * mass[0]) & (mg[:-k] < 0.97 * mass[0])
    if flowing.sum() < 10:
        return 0.0
    slow = flowing & (rate < fraction * np.median(rate[flowing]))
    best = cur = 0
    for s in slow:
        cur = cur + 1 if s else 0
        best = max(best, cur)
    return best * GRID


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", default=[str(HERE)])
    ap.add_argument("--fraction", type=float, default=0.4)
    ap.add_argument("--stall", type=float, default=0.2)
    a = ap.parse_args()
    if not 0 < a.fraction < 1 or a.stall <= 0:
        raise SystemExit(f"--fraction must lie in (0, 1) and --stall be > 0; got "
                         f"{a.fraction:g} and {a.stall:g}.")
    n = 0
    hits = []
    for folder in a.folders:
        for f in sorted(glob.glob(f"{folder}/**/run_*.nc", recursive=True)):
            with xr.open_dataset(f) as ds:
                if "funnel_mass" not in ds or ds.attrs.get("status") != "ok":
                    continue
                t = ds[ds["funnel_mass"].dims[0]].values
                stall = longest_stall(t, ds["funnel_mass"].values, a.fraction)
                n += 1
                if stall >= a.stall:
                    hits.append((f, stall, float(ds["discharge_s"])))
    print(f"{len(hits)} of {n} funnel runs stall for {a.stall:g} s or more "
          f"(rate below {a.fraction:g} of the run's median)")
    for f, stall, dis in hits:
        print(f"  {f}: {stall:.2f} s stalled, discharge {dis:.3f} s")


if __name__ == "__main__":
    main()
