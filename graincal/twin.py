"""The effect library and twin experiments: DEM runs with unmodelled effects switched on.

The **library** is what the gap diagnosis knows about each effect: the
virtual tests run at the calibrated point with nothing switched on (several
seeds: the model and its run-to-run scatter), with each calibrated parameter
stepped (the base Jacobian), and with each registered effect at its reference
strength (its signature), at every condition: the two drop plates and
several funnel loads.

A **twin experiment** is synthetic "experimental" data made with the same
engine, with one effect (or two, or none) switched on at a chosen strength,
from seeds the library never used, plus noise at the paper's measured
scatter (Tables 1-2). The diagnosis is run blind on it: it sees only the
observation table.

:func:`build_library` runs both in one pair of campaigns (``drop`` and
``funnel`` under ``results``, resumable: a killed build loses no finished
run) and :func:`summarise_library` turns the campaigns into a Dataset of
observables per configuration. The library shipped with the package
(``graincal/data/effect_library.nc``) was built by
``python benchmarks/effect_library.py`` (the default ``standard`` preset on its identified
rig, sample 2 at its main job's calibration, three runs a signature, the paper's loads), which
records how long its runs took.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd
import xarray as xr

import dem
import doe
from dem.rigs import Plate, outflow_time

from .effects import EFFECTS, apply_effects
from .parameters import contact_parameter
from .protocol import DropTest, FunnelTest, backend_identity
from .setup import CalibrationSetup

__all__ = ["LIBRARY_MASSES", "PLATES", "QUANTITIES", "base_steps", "library_configs",
           "build_library", "library_masses", "library_setup",
           "summarise_library", "load_library", "merge_libraries", "twin_observations", "LibraryRun",
           "leave_one_run_out", "pair_folds",
           "PAPER_SCATTER", "bin_std", "simulation_scatter"]

#: Funnel loads of the library [kg].
LIBRARY_MASSES: tuple[float, ...] = (0.1, 0.2, 0.3)
#: Drop plates of the library, by contact (:attr:`dem.rigs.Plate.contact`), in the order of
#: :class:`dem.rigs.Plate` (the library's ``plate`` index).
PLATES: tuple[str, ...] = tuple(p.contact for p in Plate)
#: Observables of each test (name: unit, long name).
QUANTITIES: dict[str, dict[str, tuple[str, str]]] = {
    "drop": {"avg_bin": ("1", "average bin number (Eq. 1)"),
             "bin_std": ("1", "spread (std) of the bin number of the counted kernels")},
    "funnel": {"aor_deg": ("deg", "angle of repose"),
               "discharge_s": ("s", "time until 99% of the mass left the funnel"),
               "t50_s": ("s", "time until 50% of the mass left the funnel"),
               "heap_radius": ("m", "95th-percentile radius of the heap")},
    "sample": {"kernel_mass": ("kg", "mean mass of one kernel (a load over its count)")},
}
#: The paper's scatter (std of 3 repeats) of sample 2 (Tables 1-2); the twin's noise.
#: The spreads of bin number, half-discharge time and heap radius are not
#: measured in the paper: they get the relative scatter of the nearest
#: measured quantity (avg_bin's 0.9%, discharge time's 1.2%); the kernel mass gets 1%
#: (weighing a thousand kernels of an 8.6% volume spread: 0.3%, rounded up).
PAPER_SCATTER: dict[str, tuple[float, str]] = {
    "avg_bin": (0.030, "abs"), "bin_std": (0.009, "rel"),
    "aor_deg": (1.26, "abs"), "discharge_s": (29.33 / 2382, "rel"),
    "t50_s": (29.33 / 2382, "rel"), "heap_radius": (29.33 / 2382, "rel"),
    "kernel_mass": (0.01, "rel"),
}
#: Quantities whose run-to-run scatter is pooled relative to their mean (simulation_scatter).
_REL = {"discharge_s", "t50_s", "heap_radius", "kernel_mass"}

#: Step of each base parameter for the Jacobian where a library does not record its own (a
#: point whose pbd sits at its upper bound 0.5, as the quick calibration's did: hence -0.1);
#: :func:`base_steps` chooses the signs for a given point (the shipped library: pbd +0.1 from
#: the standard calibration's 0.200).
BASE_STEPS: dict[str, float] = {"restitution_pw": 0.1, "restitution_pp": 0.1,
                                "dynamic_friction_pp": 0.1, "dynamic_friction_pw": -0.1}
#: Which tests a base parameter is stepped on (the restitutions' effect on the funnel was
#: not significant in the screening, ours and the paper's Table 7, so it is taken as 0).
_BASE_TESTS: dict[str, tuple[str, ...]] = {
    k: ("drop",) if contact_parameter(k).is_restitution else ("drop", "funnel")
    for k in BASE_STEPS}


def base_steps(point: Mapping[str, float] | None = None) -> dict[str, float]:
    """The Jacobian's step of each base parameter at ``point``: the size of
    :data:`BASE_STEPS`, upward unless that leaves the parameter's calibration range
    (:attr:`graincal.parameters.ContactParameter.calibration_range`), then downward.
    None: :data:`BASE_STEPS` itself.

    Raises ValueError when ``point`` lacks a base parameter or a step fits neither way.
    """
    if point is None:
        return dict(BASE_STEPS)
    out = {}
    for k, d in BASE_STEPS.items():
        if k not in point:
            raise ValueError(f"base_steps: the point has no {k!r}; it has {sorted(point)}.")
        lo, hi = contact_parameter(k).calibration_range
        x, size = float(point[k]), abs(d)
        if x + size <= hi + 1e-12:
            out[k] = size
        elif x - size >= lo - 1e-12:
            out[k] = -size
        else:
            raise ValueError(f"base_steps: a step of {size:g} in {k} from {x:g} leaves its "
                             f"calibration range [{lo:g}, {hi:g}] both ways.")
    return out


def library_configs(*, replicates: int = 3, twins: bool = True,
                    pair: tuple[str, str] | None = ("rolling_resistance", "outlet_diameter"),
                    signature_replicates: int = 1, point: Mapping[str, float] | None = None,
                    effects: Sequence[str] | None = None,
                    jacobian_replicates: int = 1,
                    pairs: Sequence[tuple[str, str]] = ()) -> list[dict[str, Any]]:
    """The configurations of a library build.

    Returns dicts with ``name``, ``role`` (``base``, ``jacobian``, ``signature``,
    ``twin``), ``effects`` (name -> strength), ``delta`` (base parameter -> step)
    and ``tests`` (which tests it runs on). Twins are the base model and each
    effect at its reference strength again on other seeds, and ``pair``: its
    first effect at the reference strength with the second at half of its own; ``pairs``
    more twins of two effects, both at their reference strengths (``twin:<a>+<b>``).
    ``signature_replicates`` runs each signature that many times on other seeds
    (``s:<effect>``, ``s:<effect>#1``, ...; the diagnosis averages them),
    ``jacobian_replicates`` each Jacobian step the same way (``d:<parameter>``,
    ``d:<parameter>#1``, ...), and ``point``
    (the calibrated point) sets the Jacobian steps' signs (:func:`base_steps`); ``effects``
    (default: every registered one, in the registry's order) the effects it covers.
    """
    names = list(EFFECTS) if effects is None else list(effects)
    unknown = [e for e in names if e not in EFFECTS]
    if unknown:
        raise ValueError(f"library_configs: unknown effects {unknown}; registered: "
                         f"{list(EFFECTS)}.")
    chosen = [EFFECTS[e] for e in names]
    bad = [p for p in pairs if len(p) != 2 or p[0] == p[1] or not set(p) <= set(names)]
    if bad:
        raise ValueError(f"library_configs: pairs {bad} are not two different effects of "
                         f"{names}.")
    if pair and tuple(pair) in {tuple(p) for p in pairs}:
        raise ValueError(f"library_configs: {pair} is the half-strength pair already; name "
                         f"another pair in pairs.")
    if replicates < 2 or signature_replicates < 1 or jacobian_replicates < 1:
        raise ValueError(f"library_configs: replicates must be >= 2 (the run-to-run scatter), "
                         f"signature_replicates and jacobian_replicates >= 1; got "
                         f"{replicates}, {signature_replicates} and {jacobian_replicates}.")
    out: list[dict[str, Any]] = []
    both = ("drop", "funnel")
    for r in range(replicates):
        out.append(dict(name=f"base#{r}", role="base", effects={}, delta={}, tests=both))
    for k, d in base_steps(point).items():
        for r in range(jacobian_replicates):
            out.append(dict(name=f"d:{k}" + (f"#{r}" if r else ""), role="jacobian",
                            effects={}, delta={k: d}, tests=_BASE_TESTS[k]))
    for e in chosen:
        for r in range(signature_replicates):
            out.append(dict(name=f"s:{e.name}" + (f"#{r}" if r else ""), role="signature",
                            effects={e.name: e.reference}, delta={}, tests=both))
    if twins:
        out.append(dict(name="twin:none", role="twin", effects={}, delta={}, tests=both))
        for e in chosen:
            out.append(dict(name=f"twin:{e.name}", role="twin", effects={e.name: e.reference},
                            delta={}, tests=both))
        if pair and all(x in names for x in pair):
            a, b = pair
            out.append(dict(name=f"twin:{a}+{b}", role="twin",
                            effects={a: EFFECTS[a].reference, b: EFFECTS[b].reference / 2},
                            delta={}, tests=both))
        for a, b in pairs:
            out.append(dict(name=f"twin:{a}+{b}", role="twin",
                            effects={a: EFFECTS[a].reference, b: EFFECTS[b].reference},
                            delta={}, tests=both))
    return out


#: Seed offset of a run repeated after a blow-up.
_RESEED = 104729


def reseeding(run, seed: int) -> xr.Dataset:
    """``run(seed)``; if that blows up (``dem.SimulationError``), ``run(seed + _RESEED)``
    once, its attrs saying so (``reseeded_from``)."""
    try:
        return run(seed)
    except dem.SimulationError as exc:
        first = str(exc).split(";")[0]
    out = run(seed + _RESEED)
    out.attrs["reseeded_from"] = f"seed {seed}: {first}"
    return out


@dataclass
class LibraryRun:
    """Campaign evaluator of a library build: the point's ``config`` picks the
    configuration, ``plate`` (0: p-w, 1: p-p) or ``mass_kg`` the condition."""

    setup: CalibrationSetup
    point: Mapping[str, float]
    configs: Sequence[Mapping[str, Any]]
    test: str
    backend: str = "numba"

    def __call__(self, point: Mapping[str, float], seed: int) -> xr.Dataset:
        """Run the point; a run that blows up even at half the step fraction (the
        evaluators' own retry) is run once more from another seed (another random fill or
        release sequence: an equally valid sample of the same configuration), and its attrs
        say so (``reseeded_from``)."""
        return reseeding(lambda sd: self._run(point, sd), seed)

    def _run(self, point: Mapping[str, float], seed: int) -> xr.Dataset:
        cfg = self.configs[int(round(point["config"]))]
        base = {k: float(v) for k, v in self.point.items()}
        for k, d in cfg["delta"].items():
            base[k] = base[k] + d
        setup = apply_effects(self.setup, cfg["effects"])
        if self.test == "drop":
            plate = tuple(Plate)[int(round(point["plate"]))]
            out = DropTest(setup, plate.value, self.backend)(base, seed)
            return out
        out = FunnelTest(setup, self.backend, float(point["mass_kg"]))(base, seed)
        return out


def _design(configs, test: str, masses: Sequence[float]) -> xr.Dataset:
    rows = []
    for i, c in enumerate(configs):
        if test not in c["tests"]:
            continue
        for j in (range(len(PLATES)) if test == "drop" else masses):
            rows.append({"config": i, ("plate" if test == "drop" else "mass_kg"): j})
    df = pd.DataFrame(rows)
    ds = xr.Dataset({k: ("run", df[k].to_numpy(float), {"role": "factor"}) for k in df},
                    coords={"run": np.arange(1, len(df) + 1)})
    return ds


def build_library(setup: CalibrationSetup, point: Mapping[str, float],
                  results: str | Path, *, configs: Sequence[Mapping[str, Any]] | None = None,
                  masses: Sequence[float] = LIBRARY_MASSES, executor: Any = None,
                  backend: str = "numba", progress: bool = True, seed: int = 0,
                  tests: Sequence[str] = ("drop", "funnel"),
                  retry_failed: bool = True) -> xr.Dataset:
    """Run the library's configurations on the drop rig and the funnel.

    Parameters
    ----------
    setup : CalibrationSetup
    point : dict
        The calibrated contact parameters (physics names, e.g. from
        ``Calibration.parameters``); the other ones come from ``setup.fixed``.
    results : path
        Folder of the two campaigns (``drop/`` and ``funnel/``), each tied to ``backend`` and
        its options (a folder built on another backend is refused, not mixed).
    configs : list, optional
        Default :func:`library_configs`.
    masses : sequence of float
        Funnel loads [kg].
    retry_failed : bool
        Evaluate again the runs a previous build recorded as failed (a library with a
        missing signature value cannot diagnose at that condition).

    Returns
    -------
    xarray.Dataset
        :func:`summarise_library` of the campaigns.
    """
    cfgs = list(configs if configs is not None else library_configs())
    folder = Path(results)
    attrs = {**{k: (int(v) if isinstance(v, bool) else v) for k, v in setup.attrs().items()
                if v is not None},
             "library_point": json.dumps({k: float(v) for k, v in point.items()}),
             "library_configs": json.dumps(cfgs)}
    camps = {}
    for test in tests:
        design = _design(cfgs, test, masses)
        if design.sizes["run"] == 0:
            continue
        run = LibraryRun(setup, dict(point), cfgs, test, backend)
        camps[test] = doe.run_campaign(design, run, folder / test, executor=executor,
                                       progress=progress, retry_failed=retry_failed,
                                       fingerprint_extra=backend_identity(run),
                                       seed=seed + (0 if test == "drop" else 100000),
                                       attrs={**attrs, "library_test": test},
                                       label=f"{setup.name} effect library {test}")
    return summarise_library(camps.get("drop"), camps.get("funnel"), cfgs, point, setup)


def bin_std(counts: np.ndarray) -> float:
    """The spread (std, ddof 1) of the bin number of a drop run from its bin counts
    (bins numbered from 1); NaN under two counted kernels."""
    c = np.nan_to_num(np.asarray(counts, float))
    n = c.sum()
    if n < 2:
        return math.nan
    b = np.arange(1, c.size + 1)
    mean = (b * c).sum() / n
    return float(math.sqrt(((b - mean) ** 2 * c).sum() / (n - 1)))


def _rows(drop: xr.Dataset | None, funnel: xr.Dataset | None):
    """One row per (config, test, condition) with the observables of that run."""
    rows = []
    if drop is not None:
        for i in range(drop.sizes["run"]):
            r = drop.isel(run=i)
            ok = str(r["status"].values) == "ok"
            rows.append({"config": int(r["config"]), "test": "drop",
                         "condition": PLATES[int(r["plate"])], "mass_kg": math.nan,
                         "avg_bin": float(r["avg_bin"]) if ok else math.nan,
                         "bin_std": bin_std(r["bin_count"].values) if ok else math.nan,
                         "status": str(r["status"].values), "seed": int(r["seed"]),
                         "hist": r["bin_count"].values.astype(float) if ok else None})
    if funnel is not None:
        tdim = [d for d in funnel["funnel_mass"].dims if d != "run"][0]
        for i in range(funnel.sizes["run"]):
            r = funnel.isel(run=i)
            st = str(r["status"].values)
            ok = st in ("ok", "no_heap")
            if "outflow_time_values" in r:
                t = np.asarray(r["outflow_time_values"].values, float)
            else:
                t = np.asarray(r[tdim].values, float)
            m = np.asarray(r["funnel_mass"].values, float)
            rows.append({"config": int(r["config"]), "test": "funnel",
                         "condition": f"{float(r['mass_kg']):g} kg",
                         "mass_kg": float(r["mass_kg"]),
                         "aor_deg": float(r["aor_deg"]) if st == "ok" else math.nan,
                         "discharge_s": float(r["discharge_s"]) if ok else math.nan,
                         "t50_s": outflow_time(t - t[0], m, 0.5) if ok else math.nan,
                         "heap_radius": float(r["heap_radius"]) if st == "ok" else math.nan,
                         "status": st, "seed": int(r["seed"]), "hist": None})
        # the mean kernel mass of each configuration: its loads over their kernel counts
        # (the count is the load over the template's mass, rounded: within 0.2%)
        per: dict[int, list[float]] = {}
        seeds: dict[int, int] = {}
        for i in range(funnel.sizes["run"]):
            r = funnel.isel(run=i)
            n = float(r["n_kernels"]) if "n_kernels" in r else math.nan
            if math.isfinite(n) and n > 0:
                per.setdefault(int(r["config"]), []).append(float(r["mass_kg"]) / n)
                seeds.setdefault(int(r["config"]), int(r["seed"]))
        for c, v in per.items():
            rows.append({"config": c, "test": "sample", "condition": "all",
                         "mass_kg": math.nan, "kernel_mass": float(np.mean(v)),
                         "status": "ok", "seed": seeds[c], "hist": None})
    return rows


def _steps_of(configs: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """The Jacobian steps of a library's configurations (base parameter -> step)."""
    steps = {k: float(d) for c in configs if c["role"] == "jacobian"
             for k, d in c["delta"].items()}
    return steps or dict(BASE_STEPS)


def summarise_library(drop: xr.Dataset | None, funnel: xr.Dataset | None,
                      configs: Sequence[Mapping[str, Any]], point: Mapping[str, float],
                      setup: CalibrationSetup | None = None) -> xr.Dataset:
    """The observables of every configuration at every condition.

    Returns
    -------
    xarray.Dataset
        ``value`` (config, key) where a key is ``"<test>|<condition>|<quantity>"``,
        ``status`` and ``seed`` of the run behind each value, ``hist`` (config, plate,
        bin) of the drop runs, coordinates ``config``
        (names), ``role``, ``test``, ``condition``, ``quantity``, ``mass_kg`` and
        attrs ``configs`` (JSON) and ``point`` (JSON).
    """
    rows = _rows(drop, funnel)
    keys = []
    for test, qs in QUANTITIES.items():
        conds = sorted({(r["mass_kg"], r["condition"]) for r in rows if r["test"] == test},
                       key=lambda x: (np.nan_to_num(x[0]), x[1]))
        for m, c in conds:
            for q in qs:
                keys.append((test, c, q, m))
    val = np.full((len(configs), len(keys)), np.nan)
    index = {(k[0], k[1], k[2]): j for j, k in enumerate(keys)}
    n_bins = max([r["hist"].size for r in rows if r["hist"] is not None], default=1)
    hist = np.full((len(configs), len(PLATES), n_bins), np.nan)
    status = np.full((len(configs), len(keys)), "missing", dtype=object)
    seeds = np.full((len(configs), len(keys)), -1, dtype=np.int64)
    for r in rows:
        for q in QUANTITIES[r["test"]]:
            j = index[(r["test"], r["condition"], q)]
            val[r["config"], j] = r[q]
            status[r["config"], j] = r["status"]
            seeds[r["config"], j] = r["seed"]
        if r["hist"] is not None:
            hist[r["config"], PLATES.index(r["condition"]), :r["hist"].size] = r["hist"]
    ds = xr.Dataset(
        {"value": (("config", "key"), val), "status": (("config", "key"), status.astype(str)),
         "seed": (("config", "key"), seeds, {"long_name": "seed of the run (-1: none)"}),
         "hist": (("config", "plate", "bin"), hist, {"long_name": "drop bin counts"})},
        coords={"config": [c["name"] for c in configs],
                "role": ("config", [c["role"] for c in configs]),
                "key": ["|".join(k[:3]) for k in keys],
                "test": ("key", [k[0] for k in keys]),
                "condition": ("key", [k[1] for k in keys]),
                "quantity": ("key", [k[2] for k in keys]),
                "mass_kg": ("key", [float(k[3]) for k in keys]),
                "plate": list(PLATES), "bin": np.arange(1, n_bins + 1)},
        attrs={"configs": json.dumps(list(configs)), "point": json.dumps(dict(point)),
               "effects": json.dumps({e.name: {"parameter": e.parameter, "unit": e.unit,
                                               "reference": e.reference,
                                               "bounds": list(e.bounds),
                                               "tests": list(e.tests)}
                                      for e in EFFECTS.values()}),
               "base_steps": json.dumps(_steps_of(configs))})
    if setup is not None:
        ds.attrs["material"] = setup.name
        ds.attrs["preset"] = setup.preset.name
        ds.attrs["setup"] = json.dumps(setup.attrs(), default=_json_value)
    for test, qs in QUANTITIES.items():
        for q, (u, ln) in qs.items():
            ds.attrs[f"unit_{q}"] = u
    return ds


def _json_value(v: Any) -> Any:
    """A numpy scalar as a plain number (for the library's setup record)."""
    return v.item() if hasattr(v, "item") else str(v)


def library_masses(library: xr.Dataset) -> tuple[float, ...]:
    """The funnel loads of a library [kg], in increasing order."""
    m = library["mass_kg"].values[library["test"].values.astype(str) == "funnel"]
    return tuple(sorted({float(x) for x in m if np.isfinite(x)}))


def library_setup(library: xr.Dataset) -> CalibrationSetup:
    """The calibration setup a library of an embedded maize sample was built on: its sample,
    preset and rig (the identified one or the hand-chosen one, whichever has the library's
    recorded funnel outlet and drop height), with one thread. A library that does not record
    its setup (those built before libraries recorded it) was built on sample 2's hand-chosen
    rig.

    Raises ValueError when the library's setup is not one that ``maize_setup`` makes."""
    from .setup import PRESETS, maize_setup

    preset = str(library.attrs.get("preset", "quick"))
    if preset not in PRESETS:
        raise ValueError(f"library_setup: the library's preset {preset!r} is not a named "
                         f"preset ({sorted(PRESETS)}); build its twins with "
                         f"graincal.build_library and the setup it was built with.")
    if "setup" not in library.attrs:
        return maize_setup(2, preset, rig="chosen")
    rec = json.loads(library.attrs["setup"])
    name = str(rec.get("material", library.attrs.get("material", "")))
    sample = name.removeprefix("maize-")
    if not (name.startswith("maize-") and sample.isdigit()):
        raise ValueError(f"library_setup: the library was built for {name!r}, not an embedded "
                         f"maize sample; build its twins with graincal.build_library.")
    keys = ("funnel_outlet_diameter", "drop_drop_height", "drop_bin_origin")
    for rig in ("paper", "chosen"):
        setup = maize_setup(int(sample), preset, rig=rig)
        mine = setup.attrs()
        if all(math.isclose(float(mine[k]), float(rec[k]), rel_tol=1e-9) for k in keys
               if k in rec):
            return setup
    raise ValueError(f"library_setup: no rig of maize_setup({sample}, {preset!r}) has the "
                     f"library's " + ", ".join(f"{k} {rec.get(k)}" for k in keys) + ".")


def merge_libraries(base: xr.Dataset, extra: xr.Dataset) -> xr.Dataset:
    """``base`` with the configurations of ``extra`` added; a configuration of the same name
    is replaced by ``extra``'s (e.g. an effect rerun at a larger reference strength). Both
    must come from the same calibrated point and observables."""
    if json.loads(base.attrs["point"]) != json.loads(extra.attrs["point"]):
        raise ValueError("merge_libraries: the libraries were built at different calibrated "
                         "points.")
    missing = [k for k in extra["key"].values if k not in set(base["key"].values)]
    if missing:
        raise ValueError(f"merge_libraries: the extra library has observables {missing} that "
                         f"the base one has not.")
    new = set(extra["config"].values.tolist())
    keep = [c for c in base["config"].values.tolist() if c not in new]
    a = base.sel(config=keep)
    b = extra.reindex(key=base["key"])
    for c in ("test", "condition", "quantity", "mass_kg"):
        b = b.assign_coords({c: base[c]})
    nb = max(a.sizes["bin"], b.sizes["bin"])
    a = a.reindex(bin=np.arange(1, nb + 1))
    b = b.reindex(bin=np.arange(1, nb + 1))
    out = xr.concat([a, b], dim="config", data_vars="minimal", coords="minimal",
                    compat="override", combine_attrs="override")
    cfg_a = [c for c in json.loads(base.attrs["configs"]) if c["name"] not in new]
    out.attrs["configs"] = json.dumps(cfg_a + json.loads(extra.attrs["configs"]))
    eff = json.loads(base.attrs["effects"])
    eff.update(json.loads(extra.attrs["effects"]))
    out.attrs["effects"] = json.dumps(eff)
    return out


def load_library(path: str | Path | None = None) -> xr.Dataset:
    """The effect library at ``path`` (default: the one shipped in ``graincal/data``)."""
    if path is None:
        path = Path(str(files("graincal.data") / "effect_library.nc"))
    ds = xr.load_dataset(path)
    for name in ("config", "role", "key", "test", "condition", "quantity", "plate", "status"):
        if name in ds.variables and ds[name].dtype.kind in "OS":
            ds[name] = ds[name].astype(str)
    return ds


#: Fewest degrees of freedom of a per-condition scatter estimate (:func:`simulation_scatter`);
#: below it, the quantity's scatter pooled over its conditions is taken.
SCATTER_MIN_DOF = 6


def _replicate_mean(runs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column, the number of replicate runs (rows) with a value and their mean (NaN where
    none has one)."""
    n_ok = np.isfinite(runs).sum(axis=0)
    total = np.where(np.isfinite(runs), runs, 0.0).sum(axis=0)
    return n_ok, np.where(n_ok > 0, total / np.maximum(n_ok, 1), np.nan)


def _pooled_scatter(groups: Sequence[np.ndarray], rel: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Per column, the within-group sum of squared deviations and its degrees of freedom over
    ``groups`` (arrays of replicate runs x columns; relative to each group's mean where
    ``rel``)."""
    ss = np.zeros(rel.size)
    dof = np.zeros(rel.size)
    for x in groups:
        if x.shape[0] < 2:
            continue
        ok = np.isfinite(x)
        n, m = _replicate_mean(x)
        with np.errstate(invalid="ignore", divide="ignore"):
            x = np.where(rel, x / m, x)
            dev = x - np.where(rel, 1.0, m)
        ss += (np.where(ok & (n > 1), dev, 0.0) ** 2).sum(axis=0)
        dof += np.maximum(n - 1, 0)
    return ss, dof


def simulation_scatter(library: xr.Dataset) -> np.ndarray:
    """Run-to-run std of one simulated run, per library key.

    At each key (test, condition, quantity) the scatter is pooled over every group of
    replicate runs of one configuration: the base replicates, and each signature's and each
    Jacobian step's replicates (``s:<effect>#k``, ``d:<parameter>#k``); twins take no part.
    Heap angles scatter several times more at a light load than at a heavy one, so one
    scatter for every load would misjudge both. Where a key has fewer than
    :data:`SCATTER_MIN_DOF` degrees of freedom (a library with one run a signature), the base
    replicates pooled over the conditions of its quantity are taken instead. Absolute for
    bin numbers and angles, relative to the group's mean for times, radii and masses (which
    scale with the load), and then scaled by the base mean."""
    val = library["value"].values.astype(float)
    role = library["role"].values.astype(str)
    names = library["config"].values.astype(str)
    base = val[role == "base"]
    if base.shape[0] < 2:
        raise ValueError("simulation_scatter: the library needs at least two base replicates.")
    q = library["quantity"].values.astype(str)
    rel = np.isin(q, list(_REL))
    mean = np.nanmean(base, axis=0)
    groups: dict[tuple[str, str], list[int]] = {}
    for i, (n, r) in enumerate(zip(names, role)):
        if r in ("base", "signature", "jacobian"):
            groups.setdefault((r, n.split("#")[0]), []).append(i)
    ss, dof = _pooled_scatter([val[rows] for rows in groups.values()], rel)
    with np.errstate(invalid="ignore", divide="ignore"):
        per_key = np.sqrt(ss / dof)
    # the fallback: the base replicates pooled over each quantity's conditions
    bss, bdof = _pooled_scatter([base], rel)
    pooled = np.full(q.size, np.nan)
    for name in np.unique(q):
        sel = q == name
        d = float(bdof[sel].sum())
        pooled[sel] = math.sqrt(float(bss[sel].sum()) / d) if d > 0 else math.nan
    s = np.where(dof >= SCATTER_MIN_DOF, per_key, pooled)
    return np.where(rel, s * np.abs(mean), s)


def _twin_groups(library: xr.Dataset) -> dict[str, list[str]]:
    """Per twin configuration, the DEM runs that can stand as it: the twin as built first,
    then its effect's signature runs (``s:<effect>``, ``s:<effect>#1``, ...; for ``twin:none``
    the base replicates). A twin with no signature of its own (a pair) has itself only."""
    names = [str(c) for c in library["config"].values]
    role = [str(r) for r in library["role"].values]
    out: dict[str, list[str]] = {}
    for twin_name in [n for n, r in zip(names, role) if r == "twin"]:
        hidden = twin_name.split(":", 1)[1]
        if hidden == "none":
            group = [n for n, r in zip(names, role) if r == "base"]
        else:
            group = [n for n, r in zip(names, role)
                     if r == "signature" and n.split("#")[0] == f"s:{hidden}"]
        out[twin_name] = [twin_name] + group
    return out


def _rotated(library: xr.Dataset, choice: Mapping[str, int],
             groups: Mapping[str, list[str]]) -> xr.Dataset:
    """``library`` relabelled so that run ``choice[twin]`` of each chosen twin's group stands
    as that twin and the group's other runs as its signature (or base) replicates."""
    names = [str(c) for c in library["config"].values]
    role = [str(r) for r in library["role"].values]
    cfgs = {c["name"]: c for c in json.loads(library.attrs["configs"])}
    rename: dict[str, str] = {}
    new_role: dict[str, str] = {}
    for twin_name, k in choice.items():
        runs = groups[twin_name]
        model_role = "base" if twin_name == "twin:none" else "signature"
        order = [runs[k]] + runs[:k] + runs[k + 1:]   # the twin first, then the model's
        for old, new in zip(order, runs):
            rename[old] = new
            new_role[old] = "twin" if new == twin_name else model_role
    lib = library.assign_coords(config=[rename.get(n, n) for n in names],
                                role=("config", [new_role.get(n, r)
                                                 for n, r in zip(names, role)]))
    moved = [dict(cfgs.get(n, {"name": n}), **({"name": rename[n], "role": new_role[n]}
                                               if n in rename else {}))
             for n in names]
    lib.attrs = dict(library.attrs, configs=json.dumps(moved))
    return lib


def leave_one_run_out(library: xr.Dataset) -> list[tuple[str, int, xr.Dataset]]:
    """Every run of the library that can stand as a twin, with the library left without it.

    An effect with signature runs (``s:<effect>``, ``s:<effect>#1``, ...) and a twin run
    (``twin:<effect>``) has one DEM run more than its signature needs: each of them in turn
    becomes the twin and the others the signature replicates, so the twin's seed is never one
    the model saw. The base replicates (``base#k``) and ``twin:none`` are rotated the same
    way. Twins with no signature of their own (a pair) are kept once, as built.

    Returns
    -------
    list of (twin, fold, library)
        ``twin`` is the twin configuration's name in ``library`` (``twin:<effect>``,
        ``twin:none``, ...), ``fold`` the index of the run that stands as the twin in its
        group (0: the built twin), and ``library`` the relabelled Dataset, whose
        ``twin_observations(library, twin)`` is that run.
    """
    groups = _twin_groups(library)
    out: list[tuple[str, int, xr.Dataset]] = []
    for twin_name, runs in groups.items():
        if len(runs) == 1:
            out.append((twin_name, 0, library))
            continue
        for k in range(len(runs)):
            out.append((twin_name, k, _rotated(library, {twin_name: k}, groups)))
    return out


def pair_folds(library: xr.Dataset, a: str, b: str) -> list[tuple[int, xr.Dataset]]:
    """Folds for a semi-synthetic twin of two effects ``a`` and ``b``: in fold k, run k of
    ``twin:a``'s group, of ``twin:b``'s and of ``twin:none``'s (:func:`leave_one_run_out`'s
    groups) stand as those twins, so that
    ``twin_observations(lib, f"twin:{a}", plus={f"twin:{b}": 1})`` is made of three DEM runs
    the fold's model never saw.

    Returns
    -------
    list of (fold, library)
        As many folds as the smallest of the three groups has runs.
    """
    groups = _twin_groups(library)
    chosen = [f"twin:{a}", f"twin:{b}", "twin:none"]
    missing = [t for t in chosen if t not in groups]
    if missing or a == b:
        raise ValueError(f"pair_folds: needs two different effects with twins and twin:none; "
                         f"missing {missing}; twins: {sorted(groups)}.")
    n = min(len(groups[t]) for t in chosen)
    return [(k, _rotated(library, {t: k for t in chosen}, groups)) for k in range(n)]


def twin_observations(library: xr.Dataset, config: str, *, seed: int = 0,
                      repeats: int = 3, scatter: Mapping[str, tuple[float, str]] | None = None,
                      strength_scale: float = 1.0,
                      plus: Mapping[str, float] | None = None) -> pd.DataFrame:
    """Synthetic "experimental" observations from a twin configuration of the library.

    Each observable's mean is the twin run's value plus Gaussian noise of the
    paper's scatter over ``repeats`` repeats (std / sqrt(repeats)); its
    reported std is that scatter combined with the engine's run-to-run scatter
    of the twin's value, so that ``std / sqrt(repeats)`` is the whole uncertainty
    of the twin's mean.

    ``strength_scale`` != 1 interpolates between the twin's base run and the
    effect twin (``twin:none`` + scale x (twin - twin:none)): a semi-synthetic
    twin at another strength, for sweeps where no DEM run exists at that strength.
    ``plus`` (other twin configuration -> scale) adds each one's change from ``twin:none``
    times its scale: a semi-synthetic twin of several effects at once, on the assumption
    that their changes add. Such a value is a sum of DEM runs with coefficients c_i (for a
    pair at scale 1: +1, +1 and -1 for ``twin:none``), so its run-to-run variance is
    sum(c_i^2) times one run's, and the reported std carries that; the drop histograms are
    combined with the same coefficients (clipped at zero).

    Returns
    -------
    pandas.DataFrame
        The diagnosis's observation table: ``test``, ``condition``, ``mass_kg``,
        ``quantity``, ``mean``, ``std``, ``repeats``, and ``hist`` (bin counts of
        the drop runs, a list) where known.
    """
    sc = dict(PAPER_SCATTER if scatter is None else scatter)
    plus = dict(plus or {})
    configs = list(library["config"].values)
    for c in [config, *plus]:
        if c not in configs:
            raise ValueError(f"twin_observations: the library has no configuration {c!r}; "
                             f"twins: {[x for x in configs if str(x).startswith('twin')]}.")
    if config in plus:
        raise ValueError(f"twin_observations: {config!r} is the twin and in plus as well.")
    v = library["value"].sel(config=config).values.astype(float)
    h = library["hist"].sel(config=config).values.astype(float)
    coef_none = 1.0
    var_factor = 1.0
    if strength_scale != 1.0 or plus:
        if "twin:none" not in configs or "twin:none" in plus:
            raise ValueError("twin_observations: a scaled or combined twin is built on "
                             "twin:none, which the library lacks or plus names.")
        v0 = library["value"].sel(config="twin:none").values.astype(float)
        h0 = library["hist"].sel(config="twin:none").values.astype(float)
        v = v0 + strength_scale * (v - v0)
        h = h0 + strength_scale * (h - h0)
        coef_none -= strength_scale
        var_factor = strength_scale**2
        for other, t in plus.items():
            v = v + t * (library["value"].sel(config=other).values.astype(float) - v0)
            h = h + t * (library["hist"].sel(config=other).values.astype(float) - h0)
            coef_none -= t
            var_factor += t**2
        var_factor += coef_none**2
        h = np.clip(h, 0.0, None)
    sim_sd = simulation_scatter(library) * math.sqrt(var_factor)
    rng = np.random.default_rng(seed)
    rows = []
    for j, key in enumerate(library["key"].values):
        q = str(library["quantity"].values[j])
        if not math.isfinite(v[j]):
            continue
        s, kind = sc[q]
        s_exp = s * abs(v[j]) if kind == "rel" else s
        mean = v[j] + rng.normal(0.0, s_exp / math.sqrt(repeats))
        std = math.sqrt(s_exp**2 + repeats * sim_sd[j] ** 2)
        test = str(library["test"].values[j])
        cond = str(library["condition"].values[j])
        row = {"test": test, "condition": cond, "mass_kg": float(library["mass_kg"].values[j]),
               "quantity": q, "mean": float(mean), "std": float(std), "repeats": repeats,
               "hist": None}
        if test == "drop" and q == "avg_bin":
            counts = h[list(library["plate"].values).index(cond)]
            row["hist"] = [float(x) for x in np.nan_to_num(counts)]
        rows.append(row)
    return pd.DataFrame(rows)
