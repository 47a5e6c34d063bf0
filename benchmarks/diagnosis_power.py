"""How detectable each effect of the library is, before any noise draw: its expected chi-square.

For each registered effect of the library (and, with ``--pairs``, for the second effect of a
pair beside the first), the "Asimov" twin: observations whose means are exactly the model's
prediction at the calibrated point plus the effect's signature at its reference strength, and
whose stds are those a twin reports (``graincal.twin.twin_observations``: the paper's scatter
with the engine's run-to-run scatter). Fitted without noise, it gives:

- **chi2 without refit**: the signature's size in units of the base model's noise (the twin's
  and the library's base mean's), sum((S ref / sigma)^2);
- **chi2 with refit** (lambda): what the effect still improves on the base model once the four
  calibrated parameters are refitted, i.e. the part of its signature that no recalibration
  can mimic. The share of the first that the refit takes is **absorbed**;
- **power**: the chance that a noisy twin's improvement exceeds the support threshold,
  P(chi2_1(lambda) > SUPPORT_DBIC + ln n): the ceiling of the hit rate for that effect
  (ranking first needs more: beating every other effect).

These are expectations of the same linear model that ``graincal.diagnose`` fits, so they
say what the observables can tell apart, not how a given draw falls; ``diagnosis_sweep.py``
measures the hit rates on DEM twins. ``--repeats`` and ``--twin-runs`` show what more lab
repeats or twins averaged over more DEM runs (``inf``: an exact simulation) would add.

``--heap-packing FOLDER[,FOLDER]`` adds an observable the library does not have, to see what it
would be worth: the heap's bulk density at each load, its mass on the plate over the volume
under its saved height profile (``heap_z`` of each funnel run in the library's run folders),
with the lab's scatter of Table 3's bulk density (sample 2: 1.48 g/L of 769.06). It is a proxy:
the lab's bulk density is measured in a container, not on a heap.

    python benchmarks/diagnosis_power.py [--library PATH] [--repeats 3] [--twin-runs 1]
        [--pairs all|a+b,...] [--heap-packing benchmarks/effect_library_runs/standard_maize-2,...]
"""

from __future__ import annotations

import argparse
import json
import math

import glob

import numpy as np
import xarray as xr
from scipy import stats

import graincal.twin as twin_module
from diagnosis_sweep import library_effects, parse_pairs

from graincal.diagnosis import SUPPORT_DBIC, SignatureModel, _fit
from graincal.effects import EFFECTS
from graincal.twin import PAPER_SCATTER, load_library, twin_observations


def asimov(lib, model: SignatureModel, effects: dict[str, float], repeats: int,
           twin_runs: float = 1.0, semi_synthetic: bool = False):
    """The noiseless twin of ``effects`` (name -> strength) in the diagnosis's table, with
    the stds of a twin of one DEM run (``twin_runs`` > 1: the mean of that many, whose
    run-to-run part is that many times smaller; ``inf``: the paper's scatter alone), or with
    ``semi_synthetic`` those of a twin made of three (``twin_observations(plus=)``, as
    ``diagnosis_sweep.py --pairs`` makes them)."""
    names = list(effects)
    twin = f"twin:{names[0]}" if names else "twin:none"
    plus = {f"twin:{e}": 1.0 for e in names[1:]} if semi_synthetic else None
    obs = twin_observations(lib, twin, seed=0, repeats=repeats, plus=plus)
    paper = []
    for q, m in zip(obs["quantity"], obs["mean"]):
        v, kind = PAPER_SCATTER[q]
        paper.append(v * abs(m) if kind == "rel" else v)
    paper = np.array(paper)
    sim2 = obs["std"].to_numpy(float) ** 2 - paper**2
    obs["std"] = np.sqrt(paper**2 + sim2 / twin_runs)
    d = model.design(obs, tuple(names))
    obs["mean"] = d["y0"] + (d["S"] @ np.array([effects[e] for e in names]) if names else 0.0)
    return obs


#: Table 3's bulk density of sample 2 and its std over repeats [kg m-3].
BULK_DENSITY_SAMPLE2 = (769.06, 1.48)


def heap_packing(lib: xr.Dataset, folders: list[str]) -> xr.Dataset:
    """``lib`` with a ``bulk_density`` observable at each funnel load [kg m-3]: the mass on
    the plate over the volume under each run's heap profile, taken from the library's run
    folders (the configuration names in their campaigns' ``library_configs``)."""
    value: dict[tuple[str, float], float] = {}
    for folder in folders:
        cfgs = json.loads(xr.open_dataset(f"{folder}/funnel/campaign.nc")
                          .attrs["library_configs"])
        for f in sorted(glob.glob(f"{folder}/funnel/run_*.nc")):
            with xr.open_dataset(f) as ds:
                if ds.attrs.get("status") != "ok":
                    continue
                r = ds["heap_r"].values
                z = np.nan_to_num(ds["heap_z"].values)
                vol = float(np.sum(2 * np.pi * r * z * np.diff(r).mean()))
                m = float(ds["mass_kg"]) * float(ds["discharged_fraction"])
                value[(cfgs[int(ds["config"])]["name"], round(float(ds["mass_kg"]), 3))] = m / vol
    masses = sorted({float(m) for m in lib["mass_kg"].values if np.isfinite(m)})
    keys = [f"funnel|{m:g} kg|bulk_density" for m in masses]
    vals = np.array([[value.get((str(c), round(m, 3)), np.nan) for m in masses]
                     for c in lib["config"].values])
    if np.isnan(vals[lib["role"].values == "base"]).all():
        raise SystemExit(f"--heap-packing: no base run of the library in {folders}")
    lib = lib.assign_coords({c: lib[c].astype("<U40") for c in ("key", "test", "condition",
                                                                 "quantity")})
    ext = xr.Dataset({"value": (("config", "key"), vals),
                      "status": (("config", "key"), np.full(vals.shape, "ok"))},
                     coords={"config": lib["config"], "role": lib["role"], "key": keys,
                             "test": ("key", ["funnel"] * len(keys)),
                             "condition": ("key", [f"{m:g} kg" for m in masses]),
                             "quantity": ("key", ["bulk_density"] * len(keys)),
                             "mass_kg": ("key", masses)})
    out = xr.concat([lib.drop_vars(["hist", "seed"], errors="ignore"), ext], dim="key",
                    data_vars="minimal", coords="minimal", compat="override",
                    combine_attrs="override")
    out["hist"] = lib["hist"]
    out.attrs["unit_bulk_density"] = "kg m-3"
    rho, sd = BULK_DENSITY_SAMPLE2
    PAPER_SCATTER["bulk_density"] = (sd / rho, "rel")
    twin_module._REL.add("bulk_density")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--twin-runs", type=float, default=1.0,
                    help="DEM runs averaged in a twin (default 1, as the library's twins; "
                         "inf: the paper's scatter alone, an exact simulation)")
    ap.add_argument("--pairs", default="")
    ap.add_argument("--heap-packing", default="",
                    help="the library's run folders, comma-separated: adds the heap's bulk "
                         "density as an observable (module docstring)")
    a = ap.parse_args()
    if not a.twin_runs > 0 or a.repeats < 1:
        raise SystemExit(f"--twin-runs must be > 0 and --repeats >= 1; got {a.twin_runs:g} "
                         f"and {a.repeats}.")
    lib = load_library(a.library)
    if a.heap_packing:
        lib = heap_packing(lib, a.heap_packing.split(","))
    model = SignatureModel.from_library(lib)
    effects = library_effects(lib)
    print(f"library {lib.attrs.get('material')} preset {lib.attrs.get('preset')}; "
          f"{a.repeats} lab repeats; twins of {a.twin_runs:g} DEM runs")
    print(f"{'effect':22s} {'chi2 no refit':>14s} {'chi2 refit':>11s} {'absorbed':>9s} "
          f"{'power':>6s}  largest parts after the refit")
    powers = []
    for e in effects:
        ref = EFFECTS[e].reference
        obs = asimov(lib, model, {e: ref}, a.repeats, a.twin_runs)
        d = model.design(obs, e)
        sigma = np.sqrt(obs["std"].to_numpy(float) ** 2 / a.repeats + d["var0"])
        raw = float(np.nansum((d["S"][:, 0] * ref / sigma) ** 2))
        fb, fe = _fit(model, obs, None), _fit(model, obs, e)
        lam = max(fb.chi2 - fe.chi2, 0.0)
        n = fb.n
        power = float(stats.ncx2.sf(SUPPORT_DBIC + math.log(n), 1, lam)) if lam > 0 else 0.0
        z = (obs["mean"].to_numpy(float)[fb.used] - fb.prediction) / fb.sigma
        keys = (obs["test"] + "|" + obs["condition"] + "|" + obs["quantity"]).to_numpy()[fb.used]
        top = np.argsort(-np.abs(z))[:3]
        parts = ", ".join(f"{keys[i]} {z[i]:+.1f}" for i in top)
        powers.append(power)
        print(f"{e:22s} {raw:14.1f} {lam:11.1f} {100 * (1 - lam / raw) if raw else 0:8.0f}% "
              f"{100 * power:5.0f}%  {parts}")
    print(f"mean power of a single effect: {100 * float(np.mean(powers)):.0f}% of "
          f"{len(powers)} effects")
    if a.pairs:
        pairs = parse_pairs(a.pairs, effects)
        print("\npairs: chi2 of each effect beside the other (refit) and the power of "
              "finding both (the product of the two), for a DEM pair twin | a semi-synthetic "
              "one (three twins' runs)")
        ceiling = {False: [], True: []}
        for pa, pb in pairs:
            st = {pa: EFFECTS[pa].reference, pb: EFFECTS[pb].reference}
            cells = []
            for semi in (False, True):
                obs = asimov(lib, model, st, a.repeats, a.twin_runs, semi_synthetic=semi)
                fab = _fit(model, obs, (pa, pb))
                lam = {x: max(_fit(model, obs, y).chi2 - fab.chi2, 0.0)
                       for x, y in ((pa, pb), (pb, pa))}
                pw = [float(stats.ncx2.sf(SUPPORT_DBIC + math.log(fab.n), 1, lam[x]))
                      if lam[x] > 0 else 0.0 for x in (pa, pb)]
                ceiling[semi].append(pw[0] * pw[1])
                cells.append(f"{lam[pa]:7.1f} {lam[pb]:7.1f} {100 * pw[0] * pw[1]:4.0f}%")
            print(f"{pa + '+' + pb:45s} " + " | ".join(cells))
        for semi, what in ((False, "DEM pair twins"), (True, "semi-synthetic pairs")):
            print(f"mean power of finding both, {what}: "
                  f"{100 * float(np.mean(ceiling[semi])):.0f}% of {len(pairs)} pairs")


if __name__ == "__main__":
    main()
