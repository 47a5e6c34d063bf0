"""The virtual rigs on both backends: our engine against the LAMMPS backend, side by side.

The same scenes (the ``quick`` preset's sample-2 setup at its fixed contact parameters) run
on ``numba`` (polyhedral kernels), ``lammps`` (1 MPI rank) and ``lammps:2`` (2 ranks), with
the kernel replaced by a clump of 12 spheres on LAMMPS. Printed per run: wall time, the
LAMMPS loop time, and the responses (average bin number; discharge time and angle of
repose), then the ratios of wall times.

- drop test: the rig's 150 kernels onto the steel plate;
- funnel test: a 0.1 kg load (about 260 kernels).

Run: ``pip install -e '.[lammps]'`` then ``python benchmarks/lammps_rigs.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dem.lammps import lammps_available  # noqa: E402
from graincal.protocol import DropTest, FunnelTest  # noqa: E402
from graincal.setup import maize_setup  # noqa: E402

BACKENDS = ("numba", "lammps", "lammps:2")


def main() -> int:
    reason = lammps_available()
    if reason is not None:
        print(f"LAMMPS is not available: {reason}")
        return 1
    setup = maize_setup(2, rig="chosen")  # the rig the table below was measured on
    tests = {"drop (150 kernels)": lambda be: DropTest(setup, "steel", be),
             "funnel (0.1 kg)": lambda be: FunnelTest(setup, be, 0.1)}
    walls: dict[tuple[str, str], float] = {}
    for name, make in tests.items():
        for be in BACKENDS:
            t0 = time.perf_counter()
            out = make(be)({}, 1)
            wall = time.perf_counter() - t0
            walls[name, be] = wall
            if "avg_bin" in out:
                resp = (f"avg_bin {float(out['avg_bin']):.3f} of "
                        f"{int(out['n_counted'])} kernels")
            else:
                resp = (f"discharge {1e3 * float(out['discharge_s']):.0f} ms, AoR "
                        f"{float(out['aor_deg']):.2f} deg, status {out.attrs.get('status')}")
            print(f"{name:20s} {be:9s} wall {wall:7.1f} s   {resp}", flush=True)
    print()
    for name in tests:
        base = walls[name, "numba"]
        print(f"{name:20s} " + "   ".join(f"{be}/numba {walls[name, be] / base:5.2f}"
                                          for be in BACKENDS[1:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
