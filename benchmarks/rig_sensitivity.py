"""How much the funnel rig's unknown dimensions move its responses (a pilot for issue 8).

The paper does not give its funnel's outlet diameter, cone angle or outlet height. Before
identifying them from its Tables 6 and 8, this sweeps each one alone about our reading
(``graincal/data/rigs.md``) at Table 8's centre point for sample 2 (ppd 0.25, pbd 0.35,
pps 0.31, pbs 0.40, Table 5's restitutions), on the ``quick`` preset, one run per level, and
prints the AoR and the discharge time with the paper's simulated values for that point
(Table 8 run 4: 24.01 deg, 2231 ms at 0.45 kg).

Run: ``python benchmarks/rig_sensitivity.py [WORKERS]``.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

LEVELS = {
    "outlet_diameter": (0.030, 0.036, 0.042),      # m
    "cone_half_angle": (25.0, 30.0, 35.0),          # deg from the vertical
    "outlet_height": (0.090, 0.120, 0.150),         # m above the base plate
}
POINT = {"dynamic_friction_pp": 0.25, "dynamic_friction_pw": 0.35}


def one(job: tuple[str, float]) -> tuple[str, float, float, float, str, float]:
    from graincal.protocol import FunnelTest
    from graincal.setup import maize_setup

    name, value = job
    setup = maize_setup(2, rig="chosen")  # the pilot sweeps about our reading
    setup = replace(setup, funnel=replace(setup.funnel, **{name: value}))
    t0 = time.perf_counter()
    out = FunnelTest(setup)(POINT, 1)
    return (name, value, float(out["aor_deg"]), 1e3 * float(out["discharge_s"]),
            str(out.attrs.get("status")), time.perf_counter() - t0)


def main() -> int:
    workers = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    jobs = [(name, v) for name, levels in LEVELS.items() for v in levels
            if not (name != "outlet_diameter" and v == levels[1])]
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(one, jobs))
    print(f"{'dimension':18s} {'value':>8s} {'AoR deg':>8s} {'discharge ms':>13s} status  wall")
    for name, value, aor, dis, status, wall in rows:
        print(f"{name:18s} {value:8.3f} {aor:8.2f} {dis:13.0f} {status:7s} {wall:5.0f} s")
    print("paper, Table 8 run 4 (sample 2, 0.45 kg): AoR 24.01 deg, discharge 2231 ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
