"""The ``graincal`` command line.

``graincal calibrate`` (no arguments) calibrates sample 2 of the embedded
maize data on our DEM engine at the default ``standard`` preset: the restitution sweeps
on the drop rig, the screening and the response surface on the funnel, and
the joint AoR + discharge-time solve, then writes the report. ``graincal
validate`` runs a calibrated model at the conditions of the user's
experiments; ``graincal report`` rewrites the report from a results folder;
``graincal published`` reruns the paper's statistics from its own tables;
``graincal diagnose`` diagnoses the gap between the calibrated model and
observations; ``graincal twin`` makes synthetic observations with hidden
effects to test it on; ``graincal rig`` runs one drop or funnel test on any backend
(``--backend lammps`` runs it in LAMMPS with sphere-clump kernels) and writes it to a new
file unless told ``--overwrite``. A command that simulates on the Numba engine says so
on stderr, before its first run, when the engine has not been compiled yet.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

import dem
from dem import SimulationError
from dem.lammps import LammpsRunError, LammpsUnavailableError
from dem.rigs import Plate
from doe import CampaignError

from . import (_engine_cache, data, diagnosis, diagnosis_report, experiments, identify,
               preflight, protocol, published, report, twin)
from ._netcdf import save_netcdf
from .calibrated import saved_point
from .effects import EFFECTS
from .setup import DEFAULT_PRESET, PRESETS, get_preset, maize_setup

__all__ = ["main", "build_parser"]


def _check_material(args: argparse.Namespace) -> None:
    """Refuse a material other than the embedded maize."""
    if args.material != "maize":
        raise ValueError(f"The '--material' option must be 'maize' (the embedded material; a "
                         f"new material goes through the Python API, see the README). "
                         f"Got {args.material!r} instead.")


COMPILING = "compiling the DEM engine (first run only, about 2 minutes)"


def _compile_note(where: str, backend: str, setups: list) -> None:
    """Print :data:`COMPILING` on stderr when ``backend`` is the Numba engine and its
    cache holds no build of the main loop that ``setups``' kernels need."""
    if backend.split(":")[0] != "numba":
        return
    polyhedral = any(not isinstance(s.template, dem.Sphere) for s in setups)
    if _engine_cache.engine_cache_cold(polyhedral):
        print(f"{where}: {COMPILING}", file=sys.stderr, flush=True)


def _free_path(path: Path) -> Path:
    """``path``, or when a file is there the first free ``<stem>_2<suffix>``,
    ``<stem>_3<suffix>``...; the name returned is reserved by creating it empty, so that
    two commands running at once never pick the same one."""
    candidate, k = path, 1
    while True:
        try:
            with open(candidate, "x"):
                return candidate
        except FileExistsError:
            k += 1
            candidate = path.with_name(f"{path.stem}_{k}{path.suffix}")


def _setup(args: argparse.Namespace) -> list:
    """The setup of each sample of ``--samples`` (material, preset and density from
    ``args``)."""
    return [maize_setup(s, args.preset, density=args.density) for s in args.samples]


def _setups_and_executor(args: argparse.Namespace, command: str):
    """The setups of the samples named, checked against the backend, and the executor;
    says once that the engine compiles when its cache is cold."""
    preflight.backend(args.backend)
    setups = _setup(args)
    for setup in setups:
        preflight.backend_laws(args.backend, setup)
    executor = preflight.executor(args.executor)
    _compile_note(command, args.backend, setups)
    return setups, executor


def _calibrate(args: argparse.Namespace) -> int:
    _check_material(args)
    md = preflight.drop_experiment("--drop", args.drop) if args.drop else None
    mf = preflight.funnel_experiment("--funnel", args.funnel) if args.funnel else None
    preflight.calibration_rows(
        md if md is not None else experiments.embedded_drop_experiment(),
        mf if mf is not None else experiments.embedded_funnel_experiment(), args.samples,
        drop_option="--drop" if args.drop else None,
        funnel_option="--funnel" if args.funnel else None)
    preflight.maize_samples(args.samples)
    preflight.draws(args.draws, 10, "the uncertainty of the calibrated values takes at least "
                                    "10 Monte Carlo draws")
    preflight.results_folder(args.results)
    setups, executor = _setups_and_executor(args, "graincal calibrate")
    t0 = time.perf_counter()
    ref = None
    if args.material == "maize":
        ref = {"restitution": data.load_table("table5"), "friction": data.load_table("table10")}
    cals = []
    for setup in setups:
        print(f"graincal calibrate: {setup.name}, preset {setup.preset.name}, backend "
              f"{args.backend}, results in {args.results}", flush=True)
        cal = protocol.calibrate(setup, args.results, measured_drop=md, measured_funnel=mf,
                                 executor=executor, backend=args.backend,
                                 n_draws=args.draws, seed=args.seed,
                                 progress=not args.no_progress, reference=ref,
                                 retry_failed=args.retry_failed)
        cals.append(cal)
        print(cal.table().round(3).to_string())
    path = report.write_report(cals, args.results)
    print(f"\nwrote {path} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _saved_parameters(folder: Path, required_by: str | None = None) -> dict[str, float]:
    """The calibrated parameters a ``graincal calibrate`` saved in ``folder`` (restitution.nc
    and friction.nc, :func:`graincal.calibrated.saved_point`). A missing file is an error
    naming ``required_by`` when given, else it is skipped."""
    found, missing = saved_point(folder)
    if missing and required_by:
        raise ValueError(f"The '--results' folder must hold the calibration that "
                         f"{required_by} runs. Got no {missing[0]} instead: run graincal "
                         f"calibrate with the same --results first.")
    return found


def _validate(args: argparse.Namespace) -> int:
    _check_material(args)
    if not (args.drop or args.funnel):
        raise ValueError("graincal validate needs --drop and/or --funnel experiment CSVs.")
    md = preflight.drop_experiment("--drop", args.drop) if args.drop else None
    mf = preflight.funnel_experiment("--funnel", args.funnel) if args.funnel else None
    preflight.validation_rows(md, mf, args.samples)
    preflight.maize_samples(args.samples)
    folder = preflight.results_folder(args.results)
    saved = {s: _saved_parameters(folder / f"maize-{s}", "graincal validate")
             for s in args.samples}
    setups, executor = _setups_and_executor(args, "graincal validate")
    for sample, setup in zip(args.samples, setups):
        params = {**setup.fixed, **saved[sample]}
        table = protocol.validate(setup, params, args.results, measured_drop=md,
                                  measured_funnel=mf, sample=sample, executor=executor,
                                  backend=args.backend, progress=not args.no_progress,
                                  retry_failed=args.retry_failed)
        print(table.round(4).to_string())
    return 0


def _report(args: argparse.Namespace) -> int:
    print(f"wrote {report.report_from_folder(args.results)}")
    return 0


def _published(args: argparse.Namespace) -> int:
    out = preflight.results_folder(args.results)
    t0 = time.perf_counter()
    result = published.calibrate_published(
        samples=args.samples, alpha=args.alpha, n_repeats=args.repeats, n_draws=args.draws,
        level=args.level, seed=args.seed,
    )
    print(result.report())
    path = save_netcdf(result.to_dataset(), out / "calibration_published.nc")
    print(f"\nwrote {path} ({time.perf_counter() - t0:.1f} s)")
    return 0


def _diagnose(args: argparse.Namespace) -> int:
    if args.observations:
        obs = preflight.observations_file("--observations", args.observations)
        name = Path(args.observations).stem
    else:
        obs = diagnosis.maize_observations(args.sample)
        name = f"maize-{args.sample}"
    own = Path(args.results) / f"maize-{args.sample}" / LIBRARY_FILE
    if args.library is None and not args.observations and own.is_file():
        print(f"graincal diagnose: the library of this calibration, {own}")
        lib = preflight.library_file("--library", own)
    else:
        lib = preflight.library_file("--library", args.library)
    hold = args.holdout
    if hold in (None, ["none"]):
        hold = None
    elif hold == ["auto"]:
        hold = "auto"
    diag = diagnosis.diagnose(obs, lib, holdout=hold, effects=args.effects)
    note = _point_note(lib, Path(args.results) / str(lib.attrs.get("material", "")))
    if note:
        print(note + "\n")
    print(diag.summary())
    path = diagnosis_report.write_diagnosis_report(
        diag, Path(args.results) / "diagnosis", name=name,
        title=f"Sim-to-real gap diagnosis: {name}")
    print(f"\nwrote {path}")
    return 0


#: The library file ``graincal library`` writes in a sample's results folder, which
#: ``graincal diagnose`` takes by default.
LIBRARY_FILE = "effect_library.nc"


def _library(args: argparse.Namespace) -> int:
    """Build the effect library at each sample's own calibration (``graincal calibrate``'s
    results), on its model and rig."""
    _check_material(args)
    preflight.maize_samples(args.samples)
    folder = preflight.results_folder(args.results)
    for opt in ("signature_replicates", "jacobian_replicates"):
        if getattr(args, opt) < 1:
            raise ValueError(f"The '--{opt.replace('_', '-')}' option must be a whole number "
                             f">= 1. Got {getattr(args, opt)} instead.")
    masses = tuple(sorted({preflight.funnel_mass(m, "--masses", "graincal library")
                           for m in args.masses}))
    if args.effects:
        unknown = [e for e in args.effects if e not in EFFECTS]
        if unknown:
            raise ValueError(f"The '--effects' option names unknown effects {unknown}; "
                             f"registered: {list(EFFECTS)}.")
    configs_for = {}
    for s in args.samples:
        sample = folder / f"maize-{s}"
        point = _saved_parameters(sample, required_by="graincal library")
        ran = _calibration_preset(sample)
        if ran and ran != data.base_preset(args.preset):
            raise ValueError(f"The calibration in {sample} ran at the {ran!r} preset; its "
                             f"library must be built on the same model: pass --preset {ran}.")
        configs_for[s] = (point, twin.library_configs(
            signature_replicates=args.signature_replicates,
            jacobian_replicates=args.jacobian_replicates, point=point, effects=args.effects))
    setups, executor = _setups_and_executor(args, "graincal library")
    for setup, s in zip(setups, args.samples):
        point, configs = configs_for[s]
        n_runs = sum(len(twin.PLATES) if "drop" in c["tests"] else 0 for c in configs) + \
            sum(len(masses) for c in configs if "funnel" in c["tests"])
        print(f"graincal library: {setup.name}, preset {setup.preset.name}, at "
              + ", ".join(f"{k} {v:.3g}" for k, v in point.items())
              + f"; {len(configs)} configurations, {n_runs} runs, loads "
              + ", ".join(f"{m:g}" for m in masses) + " kg", flush=True)
        t0 = time.perf_counter()
        lib = twin.build_library(setup, point, folder / f"maize-{s}" / "library",
                                 configs=configs, masses=masses, executor=executor,
                                 backend=args.backend, progress=not args.no_progress)
        lib.attrs["build_wall_s"] = time.perf_counter() - t0
        path = save_netcdf(lib, folder / f"maize-{s}" / LIBRARY_FILE)
        print(f"wrote {path} ({lib.attrs['build_wall_s']:.0f} s)")
    return 0


def _point_note(lib, folder: Path) -> str:
    """A note when a calibration in ``folder`` differs from the library's calibrated point
    by more than half the library's Jacobian step (the linear model's reach)."""
    point = json.loads(lib.attrs["point"])
    steps = json.loads(lib.attrs["base_steps"])
    found = _saved_parameters(folder)
    far = {k: (v, point[k]) for k, v in found.items()
           if k in point and abs(v - point[k]) > abs(steps.get(k, 0.1)) / 2}
    if not found:
        return ""
    ours, theirs = _calibration_preset(folder), data.base_preset(str(lib.attrs.get("preset", "")))
    model = ""
    if ours and theirs and ours != theirs:
        model = (f" The library was built at the {theirs!r} preset and the calibration ran at "
                 f"{ours!r}: its signatures are those of another model.")
    if not far:
        return (f"The calibration in {folder} is within half a Jacobian step of the library's "
                f"calibrated point: the library applies." if not model else
                f"Note: the calibration in {folder} is within half a Jacobian step of the "
                f"library's calibrated point.{model} Rebuild the library at it "
                f"(graincal.build_library) for a diagnosis of this model.")
    return ("Note: the calibration in " + str(folder) + " differs from the library's point by "
            "more than half a Jacobian step (" + ", ".join(f"{k} {v:.3g} vs {p:.3g}" for k, (v, p)
                                                         in far.items()) +
            ")." + model + " Rebuild the library at it (graincal.build_library) for a sharper "
            "diagnosis.")


def _calibration_preset(folder: Path) -> str:
    """The base preset that the funnel campaigns of the calibration in ``folder`` ran at
    (the response surface's, else the screening's campaign attrs); "" when neither says."""
    for step in ("response_surface", "screening"):
        f = folder / step / "campaign.nc"
        if f.is_file():
            try:
                with xr.open_dataset(f) as ds:
                    return data.base_preset(str(ds.attrs.get("preset", "")))
            except (OSError, ValueError):
                return ""
    return ""


def _twin(args: argparse.Namespace) -> int:
    effects: dict[str, float] = {}
    for spec in args.effect:
        if spec == "none":
            continue
        name, _, value = spec.partition("=")
        if name not in EFFECTS:
            raise ValueError(f"The '--effect' option names unknown effect {name!r}; registered: "
                             f"{list(EFFECTS)} (or 'none').")
        try:
            effects[name] = float(value) if value else EFFECTS[name].reference
        except ValueError:
            raise ValueError(f"The '--effect' option takes NAME or NAME=STRENGTH (a number). "
                             f"Got {spec!r} instead.") from None
    lib = preflight.library_file("--library", args.library)
    preflight.output_file(args.out)
    if args.simulate:
        preflight.results_folder(args.results)
        executor = preflight.executor(args.executor)
        point = json.loads(lib.attrs["point"])
        cfg = {"name": "twin:custom", "role": "twin", "effects": effects, "delta": {},
               "tests": ("drop", "funnel")}
        # the library's own model, rig and loads (the shipped one: standard, identified rig)
        setup = twin.library_setup(lib)
        _compile_note("graincal twin", "numba", [setup])
        one = twin.build_library(setup, point, Path(args.results) / "twin_runs",
                                 configs=[cfg], executor=executor, seed=args.seed + 500000,
                                 progress=not args.no_progress,
                                 masses=twin.library_masses(lib))
        lib = twin.merge_libraries(lib, one)
        config = "twin:custom"
    else:
        if not effects:
            config = "twin:none"
        else:
            config = "twin:" + "+".join(effects)
            stored = {c["name"]: c for c in json.loads(lib.attrs["configs"])}
            have = stored.get(config, {}).get("effects", {})
            if config not in stored or any(abs(have.get(e, math.nan) - v) > 1e-12
                                           for e, v in effects.items()):
                twins = {c: stored[c]["effects"] for c in stored if c.startswith("twin")}
                raise ValueError(f"The effect library has no twin run with {effects}; its "
                                 f"twins: {twins}. Pass --simulate to run one on the engine.")
    obs = twin.twin_observations(lib, config, seed=args.seed, strength_scale=args.strength_scale)
    path = diagnosis.save_observations(obs, args.out)
    print(f"wrote {path}: {len(obs)} observations of twin {config!r} "
          f"({', '.join(f'{k}={v:g}' for k, v in effects.items()) or 'no effect'})")
    return 0


def _rig(args: argparse.Namespace) -> int:
    """One drop or funnel test at the setup's fixed parameters (or --set ones)."""
    _check_material(args)
    if args.test == "drop":
        if args.mass is not None:
            raise ValueError(f"The '--mass' option is for graincal rig funnel (the funnel's "
                             f"load); graincal rig drop takes --count. Got --mass {args.mass!r} "
                             f"instead.")
        preflight.drop_count(args.count)
    else:
        if args.count is not None:
            raise ValueError(f"The '--count' option is for graincal rig drop (the kernels "
                             f"released); graincal rig funnel takes --mass. Got --count "
                             f"{args.count!r} instead.")
        preflight.funnel_mass(args.mass)
    point = preflight.contact_point(args.set)
    if len(args.samples) != 1:
        raise ValueError(f"The '--samples' option of graincal rig takes one sample. Got "
                         f"{args.samples} instead.")
    preflight.maize_samples(args.samples)
    preflight.results_folder(args.results)
    preflight.backend(args.backend)
    (setup,) = _setup(args)
    preflight.backend_laws(args.backend, setup)
    preflight.frictions(point, setup.fixed)
    _compile_note("graincal rig", args.backend, [setup])
    t0 = time.perf_counter()
    if args.test == "drop":
        out = protocol.DropTest(setup, args.plate, args.backend, args.count)(point, args.seed)
    else:
        out = protocol.FunnelTest(setup, args.backend, args.mass)(point, args.seed)
    wall = time.perf_counter() - t0
    folder = Path(args.results)
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"rig_{args.test}_{args.backend.replace(':', '_')}.nc"
    path = target if args.overwrite else _free_path(target)
    try:
        save_netcdf(out, path)
    except BaseException:
        if not args.overwrite and path.is_file() and path.stat().st_size == 0:
            path.unlink()  # the name reserved for this run
        raise
    print(f"graincal rig {args.test}: sample {args.samples[0]}, preset {setup.preset.name}, "
          f"backend {args.backend}, {wall:.1f} s wall")
    if args.test == "drop":
        counts = " ".join(str(int(c)) for c in out["bin_count"].values)
        print(f"  average bin number {float(out['avg_bin']):.3f} of {int(out['n_counted'])} "
              f"kernels; bins 1-{len(out['bin_count'])}: {counts}")
    else:
        print(f"  status {out.attrs.get('status')}"
              f"{': ' + out.attrs['status_reason'] if out.attrs.get('status_reason') else ''}")
        print(f"  discharge time {1e3 * float(out['discharge_s']):.0f} ms, angle of repose "
              f"{float(out['aor_deg']):.2f} deg (sector spread {float(out['aor_deg_std']):.2f}),"
              f" {int(out['n_kernels'])} kernels")
    if path != target:
        print(f"  {target.name} is kept (--overwrite replaces it)")
    print(f"wrote {path}")
    return 0


def _identify_rig(args: argparse.Namespace) -> int:
    """Identify the rigs' unknown dimensions from the paper's tables."""
    if len(args.samples) != 1:
        raise ValueError(f"The '--samples' option of identify-rig takes one Table 8 sample. "
                         f"Got {args.samples} instead.")
    if args.material != "maize":
        raise ValueError("The '--material' option of identify-rig must be 'maize': the "
                         "paper's tables are of maize.")
    if args.hold_cone and not args.simulate:
        raise ValueError("The '--hold-cone' option of identify-rig shapes the simulated "
                         "campaign: give it with '--simulate' (the shipped campaign varies "
                         "the cone).")
    get_preset(args.preset)
    sample = preflight.table8_sample(args.samples[0])
    preflight.draws(args.draws, 2, "the uncertainty of the identified dimensions is the spread "
                                   "of at least 2 draws", where="graincal identify-rig")
    folder = preflight.results_folder(args.results)
    t0 = time.perf_counter()
    if args.simulate:
        preflight.backend(args.backend)
        setup = maize_setup(2, args.preset, density=args.density, rig="chosen")
        preflight.backend_laws(args.backend, setup)
        run_kw = dict(executor=preflight.executor(args.executor), backend=args.backend,
                      progress=not args.no_progress)
        _compile_note("graincal identify-rig", args.backend, [setup])
        camp = identify.identification_campaign(
            setup, folder, hold=dict(identify.DEFAULT_FIXED) if args.hold_cone else None,
            **run_kw)
        drops = identify.drop_identification_campaign(
            {s: maize_setup(s, args.preset, density=args.density, rig="chosen")
             for s in (1, 2, 3)}, folder, **run_kw)
    else:
        # refit the campaigns behind the rig this preset runs on (its own, else quick's)
        rig_preset = data.rig_preset(args.preset)
        camp = identify.shipped_campaign("identify", rig_preset)
        drops = identify.shipped_campaign("drop", rig_preset)
    ident = identify.identify_rig(camp, identify.paper_targets(8, sample),
                                  n_draws=args.draws, seed=args.seed)
    drop = identify.identify_drop(drops, n_draws=args.draws, seed=args.seed)
    check = chk = None
    if not args.no_check:
        if args.simulate:
            chk = identify.rig_check_campaign(setup, folder, ident.values, **run_kw)
        elif identify.has_shipped_campaign("table6", rig_preset):
            chk = identify.shipped_campaign("table6", rig_preset)
        else:
            print("  no Table 6 check campaign is shipped; --simulate runs it")
        check = identify.table6_check(chk) if chk is not None else None
    folder.mkdir(parents=True, exist_ok=True)
    report_path = folder / "rig_identification.md"
    report_path.write_text(identify.identification_report(ident, check, drop=drop,
                                                          attrs=camp.attrs))
    identify.save_paper_rig(folder / "rig_identified.csv", funnel=ident, drop=drop)
    src = "simulated" if args.simulate else "the shipped campaigns"
    print(f"graincal identify-rig: {camp.sizes['run']} funnel and {drops.sizes['run']} drop "
          f"runs ({src}), Table 8 sample {sample}, {time.perf_counter() - t0:.1f} s")
    dims = {"funnel": ident.dimensions, "drop": drop.dimensions}
    for rig, table in dims.items():
        for n, row in table.iterrows():
            k, u = (1e3, "mm") if row["units"] == "m" else (1.0, row["units"])
            if row.get("identified", True) is False:
                print(f"  {rig:6s} {n:16s} {k * row['value']:8.2f} {u} (held: "
                      f"graincal.identify.DEFAULT_FIXED)")
                continue
            print(f"  {rig:6s} {n:16s} {k * row['value']:8.2f} {u} +- {k * row['std']:.2f} "
                  f"({100 * ident.level:g}%: {k * row['low']:.2f} to {k * row['high']:.2f}; "
                  f"hand-chosen {k * row['chosen']:.2f})")
    for r, row in ident.summary.iterrows():
        print(f"  Table 8 residual, {r}: rms {row['rms']:.3g}, bias {row['bias']:+.3g} "
              f"({'deg' if r == 'aor_deg' else 'ms'}, ours - paper)")
    print(f"  Table 1 residual at Table 5's restitutions: rms "
          f"{float(np.sqrt(np.mean(drop.residuals['diff'] ** 2))):.3f} bins, largest "
          f"{float(np.abs(drop.residuals['diff']).max()):.3f}")
    if check is not None:
        for r, row in check[1].iterrows():
            print(f"  Table 6 (held out), {r}: rms {row['rms']:.3g}, bias {row['bias']:+.3g}, "
                  f"mean |rel| {row['mean_abs_rel']:.3f}, r {row['corr']:.2f} "
                  f"({int(row['n'])} runs)")
    found = {**{("funnel", k): v for k, v in ident.values.items()},
             **{("drop", k): v for k, v in drop.values.items()}}
    # the rig this model's identification is, or would be, stored as
    own = args.preset if args.simulate else data.rig_preset(args.preset)
    rig_file = data.rig_file(own, shipped=False)
    if data.data_path(rig_file).is_file():
        stored = {("funnel", k): v for k, v in identify.paper_rig("funnel", own).items()}
        stored.update({("drop", k): v for k, v in identify.paper_rig("drop", own).items()})
        diff = max(abs(found[k] - v) / max(abs(v), 1e-3) for k, v in stored.items())
        print(f"  the stored rig (graincal/data/{rig_file}) "
              + ("is reproduced" if diff < 1e-4 else f"differs by up to {100 * diff:.2f}%")
              + f" (largest relative difference {diff:.1e})")
    else:
        print(f"  no rig is stored yet for the preset {own!r} (graincal/data/{rig_file})")
    if args.store:
        identify.save_paper_rig(Path(str(data.data_path(rig_file))), funnel=ident, drop=drop,
                                note=f"identified on the {own!r} preset's model")
        if args.simulate:
            for key, ds in (("identify", camp), ("drop", drops), ("table6", chk)):
                if ds is not None:
                    target = Path(str(data.data_path(identify.campaign_file(key, own))))
                    save_netcdf(identify.slim_campaign(ds), target)
        print(f"  stored as the paper rig of the preset {own!r} in graincal/data/{rig_file}")
    print(f"wrote {report_path}")
    return 0


def _common(p: argparse.ArgumentParser, samples_default) -> None:
    p.add_argument("--material", default="maize", help="embedded material (maize)")
    p.add_argument("--samples", type=int, nargs="+", default=samples_default,
                   help="samples of the material (maize: 1-3)")
    p.add_argument("--preset", default=DEFAULT_PRESET,
                   help=f"fidelity preset: {', '.join(sorted(PRESETS))} (default "
                        f"{DEFAULT_PRESET})")
    p.add_argument("--density", default="particle", choices=["particle", "bulk"],
                   help="kernel density: particle (1306 kg/m^3) or Table 3's bulk density")
    p.add_argument("--backend", default="numba",
                   help="DEM backend (dem.available_backends()); lammps:N runs LAMMPS on N "
                        "MPI ranks")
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
    c.add_argument("--retry-failed", action="store_true",
                   help="run again the runs recorded as failed (kept otherwise)")
    c.set_defaults(func=_calibrate)
    v = sub.add_parser("validate", help="run the calibrated model at the experiments' "
                                        "conditions (Eq. 3 table)")
    _common(v, [2])
    v.add_argument("--drop", help="drop experiment CSV with a count column")
    v.add_argument("--funnel", help="funnel experiment CSV with a mass_kg column")
    v.add_argument("--retry-failed", action="store_true",
                   help="run again the runs recorded as failed (kept otherwise)")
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
    d = sub.add_parser("diagnose", help="sim-to-real gap diagnosis: where, which effect, "
                                        "how far it shrinks")
    d.add_argument("--observations", help="observation table CSV (default: the embedded "
                                          "maize measurements of --sample)")
    d.add_argument("--sample", type=int, default=2, help="embedded maize sample (1-3)")
    d.add_argument("--library", help="effect library .nc (default: the one graincal library "
                                     "built in --results for --sample, else the shipped one)")
    d.add_argument("--holdout", nargs="+", help="conditions held out, e.g. 'funnel|0.3 kg' "
                                                "or 'auto' (the largest funnel load); "
                                                "default none: each load is left out in turn")
    d.add_argument("--effects", nargs="+", help="effects to consider (default: all)")
    d.add_argument("--results", default="results", help="results folder")
    d.set_defaults(func=_diagnose)
    b = sub.add_parser("library", help="build the effect library at the calibration in "
                                       "--results (hours: about 180 DEM runs a sample)")
    _common(b, [2])
    b.add_argument("--signature-replicates", type=int, default=3,
                   help="runs of each effect's signature (default 3)")
    b.add_argument("--jacobian-replicates", type=int, default=3,
                   help="runs of each calibrated parameter's Jacobian step (default 3)")
    b.add_argument("--masses", type=float, nargs="+", default=[0.45, 0.60, 0.90],
                   help="funnel loads [kg] (default: the paper's 0.45 0.60 0.90)")
    b.add_argument("--effects", nargs="+", help="effects to cover (default: all registered)")
    b.set_defaults(func=_library)
    t = sub.add_parser("twin", help="synthetic observations with hidden effects (twin "
                                    "experiment)")
    t.add_argument("--effect", nargs="+", default=["none"],
                   help="NAME or NAME=STRENGTH, or 'none' (default)")
    t.add_argument("--simulate", action="store_true",
                   help="run the twin on the engine (else take the library's twin runs)")
    t.add_argument("--strength-scale", type=float, default=1.0,
                   help="scale the library twin's effect (semi-synthetic)")
    t.add_argument("--seed", type=int, default=0, help="noise seed")
    t.add_argument("--library", help="effect library .nc (default: the shipped one)")
    t.add_argument("--out", default="results/twin.csv", help="observation CSV to write")
    t.add_argument("--results", default="results", help="results folder (--simulate runs)")
    t.add_argument("--executor", default="processes", help="as for calibrate")
    t.add_argument("--no-progress", action="store_true", help="no progress bars")
    t.set_defaults(func=_twin)
    g = sub.add_parser("rig", help="run one drop or funnel test on a backend "
                                   "(e.g. --backend lammps)")
    g.add_argument("test", choices=["drop", "funnel"], help="which virtual test")
    _common(g, [2])
    g.add_argument("--count", type=int, help="drop test: kernels released (default: the rig's)")
    g.add_argument("--plate", default=Plate.STEEL.value, choices=Plate.names(),
                   help="drop test: impact plate (steel or p-w: plate 1; kernel, p-p or "
                        "maize: plate 2, covered with kernels)")
    g.add_argument("--mass", type=float, help="funnel test: load [kg] (default: the rig's)")
    g.add_argument("--set", nargs="+", metavar="NAME=VALUE",
                   help="contact parameters by name or the paper's symbol, e.g. CB=0.73 "
                        "ppd=0.25 (default: the setup's fixed values)")
    g.add_argument("--seed", type=int, default=0, help="seed of the fill or the releases")
    g.add_argument("--overwrite", action="store_true",
                   help="replace the result file of an earlier run (default: write the next "
                        "free name, e.g. rig_funnel_numba_2.nc)")
    g.set_defaults(func=_rig)
    i = sub.add_parser("identify-rig", help="identify the rigs' unknown dimensions from the "
                                            "paper's Tables 8, 1 and 5; check on Table 6")
    _common(i, [2])
    i.add_argument("--simulate", action="store_true",
                   help="run the campaigns on the engine (else refit the shipped ones)")
    i.add_argument("--hold-cone", action="store_true",
                   help="with --simulate: hold the cone at the fit's 30 deg in every run "
                        "instead of varying it (16 funnel runs instead of 26)")
    i.add_argument("--no-check", action="store_true", help="skip the held-out Table 6 check")
    i.add_argument("--draws", type=int, default=300, help="uncertainty draws")
    i.add_argument("--seed", type=int, default=0, help="seed of the draws")
    i.add_argument("--store", action="store_true",
                   help="store the result as the paper rig in graincal/data (developers)")
    i.set_defaults(func=_identify_rig)
    return p


def _one_line(text: str) -> str:
    """``text`` with its lines joined, so that an error prints as one line."""
    return " ".join(part.strip() for part in text.splitlines() if part.strip())


def _os_error(exc: OSError) -> str:
    """An OSError as what it is and which path it concerns."""
    paths = [os.fspath(p) for p in (exc.filename, exc.filename2) if p is not None]
    reason = exc.strerror or _one_line(str(exc)) or type(exc).__name__
    if not paths:
        return reason
    return f"cannot use {' or '.join(repr(p) for p in paths)}: {reason}"


def _interrupted(args: argparse.Namespace) -> str:
    """What a Ctrl-C leaves: where the command's campaigns resume from, if it runs any."""
    resumes = args.command in ("calibrate", "validate") or (
        args.command in ("twin", "identify-rig") and getattr(args, "simulate", False))
    if not resumes:
        return "interrupted."
    return (f"interrupted; rerun the same command to resume: the runs that finished are kept "
            f"in {args.results!r} and are not run again.")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``graincal`` command.

    Returns the exit status: 0 on success, 2 for bad input or a failed command (one line
    on stderr, no traceback), 130 when interrupted with Ctrl-C.
    """
    args = build_parser().parse_args(argv)
    where = f"graincal {args.command}"
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"{where}: {_interrupted(args)}", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"{where}: error: {_os_error(exc)}", file=sys.stderr)
        return 2
    except (ValueError, KeyError, CampaignError, SimulationError, LammpsRunError,
            LammpsUnavailableError) as exc:
        print(f"{where}: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
