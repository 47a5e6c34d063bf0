"""The ``graincal`` command line.

``graincal calibrate`` (no arguments) calibrates sample 2 of the embedded
maize data on our DEM engine at the ``quick`` preset: the restitution sweeps
on the drop rig, the screening and the response surface on the funnel, and
the joint AoR + discharge-time solve, then writes the report. ``graincal
validate`` runs a calibrated model at the conditions of the user's
experiments; ``graincal report`` rewrites the report from a results folder;
``graincal published`` reruns the paper's statistics from its own tables.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

__all__ = ["main", "build_parser"]


def _executor(spec: str):
    """'processes', 'serial', 'threads', an int, or 'dask:<scheduler address>'."""
    if spec.startswith("dask:"):
        from distributed import Client

        return Client(spec[len("dask:"):])
    if spec.isdigit():
        return int(spec)
    return spec


def _setup(args):
    from .setup import maize_setup

    if args.material != "maize":
        raise ValueError(f"The '--material' option must be 'maize' (the embedded material; a "
                         f"new material goes through the Python API, see the README). "
                         f"Got {args.material!r} instead.")
    return [maize_setup(s, args.preset, density=args.density) for s in args.samples]


def _calibrate(args: argparse.Namespace) -> int:
    from . import experiments
    from .protocol import calibrate
    from .report import write_report

    md = experiments.load_drop_experiment(args.drop) if args.drop else None
    mf = experiments.load_funnel_experiment(args.funnel) if args.funnel else None
    known_d = (md if md is not None else experiments.embedded_drop_experiment())
    known = sorted(set(known_d["sample"].values.tolist()))
    bad = [s for s in args.samples if s not in known]
    if bad:
        raise ValueError(f"The '--samples' option must list samples of the drop experiment "
                         f"{known}. Got {args.samples} instead.")
    t0 = time.perf_counter()
    ref = None
    if args.material == "maize":
        from . import data

        ref = {"restitution": data.load_table("table5"), "friction": data.load_table("table10")}
    cals = []
    for setup in _setup(args):
        print(f"graincal calibrate: {setup.name}, preset {setup.preset.name}, backend "
              f"{args.backend}, results in {args.results}", flush=True)
        cal = calibrate(setup, args.results, measured_drop=md, measured_funnel=mf,
                        executor=_executor(args.executor), backend=args.backend,
                        n_draws=args.draws, seed=args.seed, progress=not args.no_progress,
                        reference=ref)
        cals.append(cal)
        print(cal.table().round(3).to_string())
    path = write_report(cals, args.results)
    print(f"\nwrote {path} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _validate(args: argparse.Namespace) -> int:
    import xarray as xr

    from . import experiments
    from .protocol import validate

    if not (args.drop or args.funnel):
        raise ValueError("graincal validate needs --drop and/or --funnel experiment CSVs.")
    md = experiments.load_drop_experiment(args.drop) if args.drop else None
    mf = experiments.load_funnel_experiment(args.funnel) if args.funnel else None
    for setup in _setup(args):
        sample = int(setup.name.rsplit("-", 1)[-1])
        params = dict(setup.fixed)
        # the parameter names: restitution.nc has a "factor" per contact, friction.nc
        # its "parameter" dimension
        for name, key in (("restitution", "factor"), ("friction", "parameter")):
            f = Path(args.results) / setup.name / f"{name}.nc"
            if not f.exists():
                raise ValueError(f"graincal validate: {f} is missing; run graincal calibrate "
                                 f"with the same --results first.")
            with xr.open_dataset(f) as ds:
                params.update({str(k): float(v) for k, v in
                               zip(ds[key].values, ds["value"].values)})
        table = validate(setup, params, args.results, measured_drop=md, measured_funnel=mf,
                         sample=sample, executor=_executor(args.executor),
                         backend=args.backend, progress=not args.no_progress)
        print(table.round(4).to_string())
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import report_from_folder

    print(f"wrote {report_from_folder(args.results)}")
    return 0


def _published(args: argparse.Namespace) -> int:
    from .published import calibrate_published

    t0 = time.perf_counter()
    result = calibrate_published(
        samples=args.samples, alpha=args.alpha, n_repeats=args.repeats, n_draws=args.draws,
        level=args.level, seed=args.seed,
    )
    print(result.report())
    out = Path(args.results)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "calibration_published.nc"
    tmp = path.with_suffix(".nc.tmp")
    result.to_dataset().to_netcdf(tmp)
    os.replace(tmp, path)
    print(f"\nwrote {path} ({time.perf_counter() - t0:.1f} s)")
    return 0


def _common(p: argparse.ArgumentParser, samples_default) -> None:
    p.add_argument("--material", default="maize", help="embedded material (maize)")
    p.add_argument("--samples", type=int, nargs="+", default=samples_default,
                   help="samples of the material (maize: 1-3)")
    p.add_argument("--preset", default="quick", help="fidelity preset: quick or paper")
    p.add_argument("--density", default="particle", choices=["particle", "bulk"],
                   help="kernel density: particle (1306 kg/m^3) or Table 3's bulk density")
    p.add_argument("--backend", default="numba", help="DEM backend (dem.available_backends())")
    p.add_argument("--executor", default="processes",
                   help="processes, threads, serial, a worker count, or dask:<address>")
    p.add_argument("--results", default="results", help="results folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="graincal", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("calibrate", help="calibrate restitutions and frictions on the DEM rigs")
    _common(c, [2])
    c.add_argument("--drop", help="drop experiment CSV (default: the embedded Table 1)")
    c.add_argument("--funnel", help="funnel experiment CSV (default: the embedded Table 2)")
    c.add_argument("--draws", type=int, default=2000, help="Monte Carlo draws")
    c.add_argument("--seed", type=int, default=0, help="random seed")
    c.set_defaults(func=_calibrate)
    v = sub.add_parser("validate", help="run the calibrated model at the experiments' "
                                        "conditions (Eq. 3 table)")
    _common(v, [2])
    v.add_argument("--drop", help="drop experiment CSV with a count column")
    v.add_argument("--funnel", help="funnel experiment CSV with a mass_kg column")
    v.set_defaults(func=_validate)
    r = sub.add_parser("report", help="write the report of a results folder")
    r.add_argument("--results", default="results", help="results folder")
    r.set_defaults(func=_report)
    q = sub.add_parser("published", help="rerun the paper's statistics from its Tables 6 and 8")
    q.add_argument("--samples", type=int, nargs="+", default=[1, 2, 3], help="samples (1-3)")
    q.add_argument("--alpha", type=float, default=0.05, help="significance level")
    q.add_argument("--repeats", type=int, default=3, help="repeats behind each Table 2 mean")
    q.add_argument("--draws", type=int, default=2000, help="Monte Carlo draws")
    q.add_argument("--level", type=float, default=0.95, help="confidence level of intervals")
    q.add_argument("--seed", type=int, default=0, help="random seed")
    q.add_argument("--results", default="results", help="results folder")
    q.set_defaults(func=_published)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``graincal`` command."""
    from doe import CampaignError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, KeyError, CampaignError) as exc:
        print(f"graincal {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
