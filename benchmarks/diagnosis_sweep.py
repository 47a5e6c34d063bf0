"""Hit rate of the gap diagnosis over hidden-effect strengths and noise seeds.

For every twin of the effect library (each registered effect hidden alone, the
pair, and none) and every strength scale, the diagnosis runs blind on
``--seeds`` noise draws at the paper's scatter. Two hit rates per cell:

- **ranked**: the hidden effect is ranked first by BIC and supported (for the
  pair: its larger effect; for no effect: nothing supported);
- **joint**: by the model averaging (``Diagnosis.found``, posterior probability
  above 1/2): a single effect is found and the most probable; a pair has both
  effects found; no effect has nothing found.

Also printed: how often the leave-one-load-out chi-square
of the base model plus the top effect (``Diagnosis.crossval``) is within its
99% bound ("closed"; for no effect: of the base model plus the best-ranked one).

Strength scale 1 is the DEM twin run itself (the effect at its reference
strength, seeds the library never used). With ``--folds`` every DEM run of an effect
stands as its twin in turn, the others making its signature
(``graincal.twin.leave_one_run_out``: four DEM twins an effect in a library of three
signature runs, and four no-effect twins from the base runs), so a cell counts
``--seeds`` noise draws on each of them. Other scales are semi-synthetic:
the twin's base run plus the scale times the twin's DEM-measured change (no DEM
run exists at those strengths); they show where the effect stops being
detectable.

``--pairs`` (``all``, or ``a+b,c+d``) adds semi-synthetic twins of two effects at once
(``graincal.twin.pair_folds`` with ``--folds``): twin A's run plus twin B's change from
``twin:none``, both at the cell's scale, so three DEM runs the model never saw and their
run-to-run variance three times one run's (``twin_observations(plus=)``, which reports it).
They take no DEM run, and they assume the two changes add; the library's one DEM pair
(rolling resistance + half the outlet change) is the check of that. Their table: one of the
two ranked first / both found jointly (closed), kept out of the single-effect totals.

``--holdout`` and ``--tails`` run the diagnosis with another holdout (``auto``: the
largest load; a condition such as ``"funnel|0.45 kg"``) or likelihood (``gauss``: Gaussian
throughout; ``funnel``: Student-t for every funnel quantity) than its defaults.

    python benchmarks/diagnosis_sweep.py [--library PATH] [--seeds 40] [--folds]
        [--scales 1] [--holdout none|auto|COND] [--tails times|gauss|funnel]
        [--pairs all|a+b,...]
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

from scipy import stats

from graincal.diagnosis import TAIL_DOF, SignatureModel, diagnose
from graincal.twin import leave_one_run_out, load_library, pair_folds, twin_observations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--library")
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--scales", default="0.25,0.5,0.75,1.0,1.5")
    ap.add_argument("--folds", action="store_true",
                    help="every DEM run of an effect (its signature runs and its twin) stands "
                         "as the twin in turn")
    ap.add_argument("--holdout", default="none",
                    help="none (default: every load fitted), auto (the largest load) or a "
                         "condition such as 'funnel|0.45 kg'")
    ap.add_argument("--tails", default="times", choices=("times", "gauss", "funnel"),
                    help="Student-t for the times (default, graincal.diagnosis.TAIL_DOF), "
                         "Gaussian throughout, or Student-t for every funnel quantity")
    ap.add_argument("--pairs", default="",
                    help="semi-synthetic twins of two effects: 'all' (every pair of the "
                         "library's effects) or 'a+b,c+d'")
    ap.add_argument("--pairs-only", action="store_true",
                    help="with --pairs: only the semi-synthetic pairs' table")
    a = ap.parse_args()
    holdout = None if a.holdout == "none" else a.holdout
    dof = next(iter(TAIL_DOF.values()), 4.0)
    tails = {"times": dict(TAIL_DOF), "gauss": {},
             "funnel": {q: dof for q in ("aor_deg", "discharge_s", "t50_s", "heap_radius")}
             }[a.tails]
    lib = load_library(a.library)
    scales = [float(x) for x in a.scales.split(",")]
    twins = [c["name"] for c in json.loads(lib.attrs["configs"]) if c["role"] == "twin"]
    if a.pairs and a.pairs_only:
        t0 = time.perf_counter()
        _pair_sweep(lib, a.pairs, scales, a.seeds, a.folds, holdout, tails)
        print(f"({time.perf_counter() - t0:.0f} s)")
        return
    if a.folds:
        cases: dict[str, list] = {name: [] for name in twins}
        for name, _, fold in leave_one_run_out(lib):
            cases[name].append((fold, SignatureModel.from_library(fold)))
    else:
        model = SignatureModel.from_library(lib)
        cases = {name: [(lib, model)] for name in twins}
    t0 = time.perf_counter()
    runs = sum(len(v) for v in cases.values())
    print(f"library: {lib.attrs.get('material')} preset {lib.attrs.get('preset')}, "
          f"{runs} DEM twins, {a.seeds} noise seeds each per cell, holdout {a.holdout}, "
          f"tails {a.tails}; "
          f"hit % ranked / joint (closed %)")
    print(f"{'twin':45s}" + "".join(f"  x{s:<14g}" for s in scales))
    total = hits = 0
    joint: dict[str, int] = {"single": 0, "single_n": 0, "pair": 0, "pair_n": 0,
                             "none": 0, "none_n": 0}
    confusion: dict[str, dict[str, int]] = {}
    found_as: dict[str, dict[str, int]] = {}
    for name in twins:
        hidden = name.split(":", 1)[1]
        expect = None if hidden == "none" else hidden.split("+")[0]
        hidden_set = [] if hidden == "none" else hidden.split("+")
        kind = "none" if not hidden_set else ("single" if len(hidden_set) == 1 else "pair")
        cells = []
        for sc in scales:
            if hidden == "none" and sc != 1.0:
                cells.append("        -  ")
                continue
            h = hj = c = 0
            draws = [(fl, m, s) for fl, m in cases[name] for s in range(a.seeds)]
            for fl, m, s in draws:
                d = diagnose(twin_observations(fl, name, seed=1000 + s, strength_scale=sc), m,
                             holdout=holdout, tails=tails)
                h += d.top == expect
                found = d.found
                if kind == "none":
                    hj += not found
                elif kind == "single":
                    hj += found[:1] == hidden_set
                else:
                    hj += all(e in found for e in hidden_set)
                c += closed(d)
                if sc == 1.0:
                    confusion.setdefault(hidden, {}).setdefault(str(d.top), 0)
                    confusion[hidden][str(d.top)] += 1
                    key = "+".join(found) or "nothing"
                    found_as.setdefault(hidden, {}).setdefault(key, 0)
                    found_as[hidden][key] += 1
            n = len(draws)
            if sc == 1.0:
                total += n
                hits += h
                joint[kind] += hj
                joint[f"{kind}_n"] += n
            cells.append(f"{100 * h / n:3.0f} / {100 * hj / n:3.0f} "
                         f"({100 * c / n:3.0f})")
        print(f"{name:45s}" + "".join(f"  {x:15s}" for x in cells))
    print(f"\nhit rate at the DEM twins' own strength (scale 1): {100 * hits / total:.1f}% "
          f"of {total} blind diagnoses")
    for kind, what in (("single", "single effects found and most probable"),
                       ("pair", "pairs with both effects found"),
                       ("none", "no-effect twins with nothing found")):
        n = joint[f"{kind}_n"]
        if n:
            print(f"joint, scale 1: {what}: {100 * joint[kind] / n:.1f}% of {n}")
    print("what was ranked top (scale 1):")
    for k, v in confusion.items():
        print(f"  hidden {k:40s} -> " + ", ".join(f"{t}: {n}" for t, n in
                                                    sorted(v.items(), key=lambda x: -x[1])))
    print("what was found jointly (scale 1):")
    for k, v in found_as.items():
        print(f"  hidden {k:40s} -> " + ", ".join(f"{t}: {n}" for t, n in
                                                    sorted(v.items(), key=lambda x: -x[1])))
    if a.pairs:
        _pair_sweep(lib, a.pairs, scales, a.seeds, a.folds, holdout, tails)
    print(f"({time.perf_counter() - t0:.0f} s)")


def closed(d) -> bool:
    """The leave-one-load-out chi-square of the model with the top effect is within its 99%
    bound (judged on >= 2 known predictions; ``Diagnosis.crossval_chi2``)."""
    _, after, n = d.crossval_chi2
    return n >= 2 and after < stats.chi2.ppf(0.99, n)


def library_effects(lib) -> list[str]:
    """The effects that have a single-effect twin in the library, in its order."""
    return [c["name"].split(":", 1)[1] for c in json.loads(lib.attrs["configs"])
            if c["role"] == "twin" and c["name"] != "twin:none" and "+" not in c["name"]]


def parse_pairs(spec: str, effects: list[str]) -> list[tuple[str, str]]:
    """``all`` (every two of ``effects``) or ``a+b,c+d``; SystemExit naming a bad pair."""
    if spec == "all":
        return list(itertools.combinations(effects, 2))
    pairs = [tuple(x.split("+")) for x in spec.split(",")]
    bad = [p for p in pairs if len(p) != 2 or p[0] == p[1] or not set(p) <= set(effects)]
    if bad:
        raise SystemExit(f"--pairs: {bad} are not pairs of the library's effects {effects}.")
    return pairs


def _pair_sweep(lib, spec: str, scales: list[float], seeds: int, folds: bool, holdout,
                tails) -> None:
    """The semi-synthetic pairs' table (module docstring)."""
    pairs = parse_pairs(spec, library_effects(lib))
    print(f"\nsemi-synthetic pairs (three DEM runs each), one ranked first / both found "
          f"jointly (closed %):")
    print(f"{'pair':45s}" + "".join(f"  x{s:<14g}" for s in scales))
    both = n_all = 0
    for pa, pb in pairs:
        cases = (pair_folds(lib, pa, pb) if folds else [(0, lib)])
        models = [(fl, SignatureModel.from_library(fl)) for _, fl in cases]
        cells = []
        for sc in scales:
            h = hj = c = 0
            for fl, m in models:
                for s in range(seeds):
                    obs = twin_observations(fl, f"twin:{pa}", seed=1000 + s,
                                            strength_scale=sc, plus={f"twin:{pb}": sc})
                    d = diagnose(obs, m, holdout=holdout, tails=tails)
                    h += d.top in (pa, pb)
                    hj += pa in d.found and pb in d.found
                    c += closed(d)
            n = len(models) * seeds
            if sc == 1.0:
                both += hj
                n_all += n
            cells.append(f"{100 * h / n:3.0f} / {100 * hj / n:3.0f} ({100 * c / n:3.0f})")
        print(f"{pa + '+' + pb:45s}" + "".join(f"  {x:15s}" for x in cells))
    if n_all:
        print(f"semi-synthetic pairs, scale 1: both effects found jointly in "
              f"{100 * both / n_all:.1f}% of {n_all}")


if __name__ == "__main__":
    main()
