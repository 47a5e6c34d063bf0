"""Time the statistics layer on the paper's tables (fit, solve, uncertainty).

Run: python benchmarks/statistics.py
Prints the wall time of each step for one sample and the share of the main job it is.
"""

import time

from graincal import data
from surrogate import ResponseSurface, Target, calibration_uncertainty, solve_desirability


def main() -> None:
    t8 = data.paper_rsm_design().sel(sample=2)
    t = time.perf_counter()
    for _ in range(20):
        surfaces = {r: ResponseSurface().fit(t8, r) for r in ("angle_of_repose", "discharge_time")}
    fit = (time.perf_counter() - t) / 20
    t = time.perf_counter()
    goals = {"angle_of_repose": Target(28.52), "discharge_time": Target(2382.0)}
    sol = solve_desirability(surfaces, goals)
    solve = time.perf_counter() - t
    targets = {"angle_of_repose": (28.52, 0.727), "discharge_time": (2382.0, 16.9)}
    t = time.perf_counter()
    calibration_uncertainty(surfaces, targets, solution=sol.params, n_draws=2000)
    ls = time.perf_counter() - t
    t = time.perf_counter()
    calibration_uncertainty(surfaces, targets, solution=sol.params, n_draws=2000, goals=goals)
    mc = time.perf_counter() - t
    total = fit + solve + mc
    print(f"fit two auto-order surfaces: {fit * 1e3:8.1f} ms")
    print(f"desirability multistart:     {solve * 1e3:8.1f} ms")
    print(f"uncertainty, 2000 draws:     {mc * 1e3:8.1f} ms (desirability draws, as protocol)")
    print(f"  least-squares draws:       {ls * 1e3:8.1f} ms (ratio {ls / mc:.2f})")
    print(f"share of one sample: fit {fit / total:.0%}, solve {solve / total:.0%}, uncertainty {mc / total:.0%}")


if __name__ == "__main__":
    main()
