"""Build the effect library that the gap diagnosis ships with (graincal/data/effect_library.nc).

The quick preset, maize sample 2, at the quick main job's calibration
(CB 0.730, CP 0.486, ppd 0.250, pbd 0.500; static frictions and the rest
fixed as in ``graincal.maize_setup``). Every configuration of
``graincal.twin.library_configs()`` runs on both drop plates and at the
funnel loads of ``graincal.twin.LIBRARY_MASSES``; the campaigns go to
``--results`` (resumable: rerun the same command after a kill).

    python benchmarks/effect_library.py --results /tmp/effect_library --workers 2

prints the wall time and writes the summary to graincal/data/effect_library.nc. A run that
blows up twice is repeated from another seed (``graincal.twin.LibraryRun``); rerunning the same
command re-evaluates runs recorded as failed. ``--only NAMES --results OTHER_FOLDER`` builds
some configurations again (e.g. after a reference strength changed in ``graincal.EFFECTS``)
and merges them into the existing file in place of the same-named ones.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import graincal
from graincal.twin import build_library, library_configs, load_library, merge_libraries

#: The quick main job's calibrated point (results/maize-2 of a clean-clone run).
QUICK_POINT = {"restitution_pw": 0.730, "restitution_pp": 0.486,
               "dynamic_friction_pp": 0.250, "dynamic_friction_pw": 0.500}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="/tmp/effect_library")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(Path(graincal.__file__).parent / "data" /
                                         "effect_library.nc"))
    ap.add_argument("--tests", default="drop,funnel")
    ap.add_argument("--only", help="comma-separated configuration names to build (e.g. an "
                                   "effect rerun at a new reference strength), merged into "
                                   "--out in place of the same-named ones")
    a = ap.parse_args()
    setup = graincal.maize_setup(2, "quick", rig="chosen")  # the shipped library's rig
    configs = library_configs()
    if a.only:
        names = a.only.split(",")
        configs = [c for c in configs if c["name"] in names]
        if len(configs) != len(names):
            raise SystemExit(f"unknown configurations in --only: {names}")
    t0 = time.perf_counter()
    lib = build_library(setup, QUICK_POINT, a.results, configs=configs, executor=a.workers,
                        tests=a.tests.split(","))
    wall = time.perf_counter() - t0
    lib.attrs["build_wall_s"] = wall
    lib.attrs["build_command"] = "python benchmarks/effect_library.py"
    if a.only:
        base = load_library(a.out)
        lib = merge_libraries(base, lib)
        lib.attrs["build_wall_s"] = float(base.attrs.get("build_wall_s", 0)) + wall
        lib.attrs["build_command"] = (str(base.attrs.get("build_command", "")) +
                                      f"; python benchmarks/effect_library.py --only {a.only}")
    tmp = Path(a.out).with_suffix(".tmp.nc")
    lib.to_netcdf(tmp)
    tmp.replace(a.out)
    print(f"effect library: {lib.sizes['config']} configurations x {lib.sizes['key']} "
          f"observables in {wall:.0f} s of wall time ({a.workers} workers) -> {a.out}")


if __name__ == "__main__":
    main()
