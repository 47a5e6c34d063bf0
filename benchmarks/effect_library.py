"""Build an effect library of the gap diagnosis.

As shipped (graincal/data/effect_library.nc, the defaults ``--preset standard --sample 2``):
the default preset's model on its identified rig, maize sample 2, at the point its main job
calibrated (the restitution and friction solutions in ``--calibration``, default
``benchmarks/calibrate_runs/standard/maize-2``), three runs a signature, at the paper's
funnel loads (0.45, 0.60, 0.90 kg). Another preset or sample is written to
``graincal/data/effect_library_P_maize-N.nc`` unless ``--out`` names the file.

Every configuration of ``graincal.twin.library_configs()`` runs on both drop plates and at
every funnel load; the campaigns go to ``--results`` (resumable: rerun the same command
after a kill).

    python benchmarks/effect_library.py --results benchmarks/effect_library_runs/standard_maize-2
    python benchmarks/effect_library.py --sample 1 --workers 1 --results results/lib_standard_1

A build started with another count of Jacobian or signature replicates resumes only with that
count (``--jacobian-replicates 1`` for the shipped library's first build and sample 1's); the
extra replicates are then built with ``--only`` into a folder of their own, on seeds of their
own (``--seed``), and merged.

prints the wall time and writes the summary. A run that
blows up twice is repeated from another seed (``graincal.twin.LibraryRun``); rerunning the same
command re-evaluates runs recorded as failed. ``--only NAMES --results OTHER_FOLDER`` builds
some configurations again (e.g. after a reference strength changed in ``graincal.EFFECTS``)
and merges them into the ``--out`` file in place of the same-named ones (when there is none
yet, it writes them alone, for ``graincal.twin.merge_libraries`` later).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import graincal
from graincal.calibrated import saved_point
from graincal.twin import build_library, library_configs, load_library, merge_libraries

HERE = Path(__file__).resolve().parent
#: The paper's funnel loads [kg]: the calibration's 0.45 and the validation's 0.60 and 0.90.
PAPER_MASSES = (0.45, 0.60, 0.90)
#: The shipped library's preset and sample (graincal/data/effect_library.nc).
SHIPPED_PRESET, SHIPPED_SAMPLE = "standard", 2


def calibrated_point(folder: Path) -> dict[str, float]:
    """The four calibrated parameters of a main job's sample folder
    (:func:`graincal.calibrated.saved_point`).

    Raises SystemExit naming the missing file."""
    point, missing = saved_point(folder)
    if missing:
        raise SystemExit(f"{missing[0]}: no {missing[0].stem} solution; run `graincal "
                         "calibrate` for this sample and preset first, or name its folder "
                         "with --calibration")
    return point


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="/tmp/effect_library")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--preset", default=SHIPPED_PRESET,
                    help="build on this preset's model and identified rig at its main job's "
                         "calibration (default: standard, the shipped library's)")
    ap.add_argument("--sample", type=int, default=2, choices=(1, 2, 3))
    ap.add_argument("--calibration", type=Path, default=None,
                    help="the main job's sample folder with restitution.nc and friction.nc "
                         "(default: benchmarks/calibrate_runs/PRESET/maize-SAMPLE)")
    ap.add_argument("--signature-replicates", type=int, default=3,
                    help="runs of each signature (default: 3)")
    ap.add_argument("--jacobian-replicates", type=int, default=3,
                    help="runs of each Jacobian step (default: 3; the shipped library's first "
                         "build had 1, and a build resumes only with the count it started with)")
    ap.add_argument("--seed", type=int, default=0,
                    help="base seed of the campaigns (run k of the drop campaign gets seed + k, "
                         "of the funnel campaign seed + 100000 + k); an --only build into "
                         "another folder needs seeds the first build did not use")
    ap.add_argument("--effects", default=None,
                    help="comma-separated effects the library covers (default: every "
                         "registered one); a build resumes only with the list it started with")
    ap.add_argument("--out", default=None,
                    help="the library file (default: graincal/data/effect_library.nc for the "
                         "shipped preset and sample, else effect_library_PRESET_maize-SAMPLE.nc)")
    ap.add_argument("--tests", default="drop,funnel")
    ap.add_argument("--pairs", default="",
                    help="more twins of two effects, both at their reference strengths "
                         "('a+b,c+d'; built with --only twin:a+b into a folder of their own)")
    ap.add_argument("--only", help="comma-separated configuration names to build (e.g. an "
                                   "effect rerun at a new reference strength), merged into "
                                   "--out in place of the same-named ones")
    a = ap.parse_args()
    data = Path(graincal.__file__).parent / "data"
    effects = a.effects.split(",") if a.effects else None
    if a.preset not in graincal.PRESETS:
        raise SystemExit(f"--preset {a.preset!r}: expected one of {sorted(graincal.PRESETS)}")
    setup = graincal.maize_setup(a.sample, a.preset)
    folder = a.calibration or HERE / "calibrate_runs" / a.preset / f"maize-{a.sample}"
    point, masses = calibrated_point(folder), PAPER_MASSES
    try:
        configs = library_configs(signature_replicates=a.signature_replicates,
                                  jacobian_replicates=a.jacobian_replicates,
                                  point=point, effects=effects,
                                  pairs=[tuple(x.split("+")) for x in a.pairs.split(",") if x])
    except ValueError as e:
        raise SystemExit(str(e)) from None
    shipped = (a.preset, a.sample) == (SHIPPED_PRESET, SHIPPED_SAMPLE)
    out = a.out or str(data / ("effect_library.nc" if shipped else
                               f"effect_library_{a.preset}_maize-{a.sample}.nc"))
    if a.only:
        names = a.only.split(",")
        configs = [c for c in configs if c["name"] in names]
        if len(configs) != len(names):
            raise SystemExit(f"unknown configurations in --only: {names}")
    print(f"effect library of {setup.name} at preset {setup.preset.name}: point "
          + ", ".join(f"{k} {v:.3f}" for k, v in point.items())
          + f"; loads {', '.join(f'{m:g}' for m in masses)} kg; {len(configs)} configurations")
    t0 = time.perf_counter()
    lib = build_library(setup, point, a.results, configs=configs, executor=a.workers,
                        tests=a.tests.split(","), masses=masses, seed=a.seed)
    wall = time.perf_counter() - t0
    lib.attrs["build_wall_s"] = wall
    lib.attrs["build_command"] = (f"python benchmarks/effect_library.py --preset {a.preset} "
                                  f"--sample {a.sample}")
    if a.only and Path(out).exists():   # else the configurations alone, merged later
        base = load_library(out)
        lib = merge_libraries(base, lib)
        lib.attrs["build_wall_s"] = float(base.attrs.get("build_wall_s", 0)) + wall
        lib.attrs["build_command"] = (str(base.attrs.get("build_command", "")) +
                                      f"; python benchmarks/effect_library.py --only {a.only}")
    tmp = Path(out).with_suffix(".tmp.nc")
    lib.to_netcdf(tmp)
    tmp.replace(out)
    print(f"effect library: {lib.sizes['config']} configurations x {lib.sizes['key']} "
          f"observables in {wall:.0f} s of wall time ({a.workers} workers) -> {out}")


if __name__ == "__main__":
    main()
