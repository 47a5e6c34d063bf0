"""The sim-to-real gap diagnosis (graincal.diagnosis), proven on twins with withheld effects.

Two kinds of twin:

- an analytic stand-in (tests/_diagnosis_helpers.py): a linear model with
  known signatures and scatter, so the statistics are tested alone;
- the shipped DEM effect library (graincal/data/effect_library.nc, built by
  benchmarks/effect_library.py on our engine at the standard preset): the twin
  runs are DEM runs with the effect switched on, from seeds the diagnosis's
  model never saw, plus noise at the paper's scatter.

Held-out criterion ("the gap shrinks to within the noise"): the held-out
observables' chi-square sum(z^2) after the top effect is added is below the
99th percentile of chi-square with one degree of freedom per observable
(consistent with the model at the 1% level), where before it was above it or
larger. A single |z| < 2 on every observable would fail 19% of perfect
four-observable twins by chance alone.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from _diagnosis_helpers import analytic_library
from graincal.diagnosis import (SignatureModel, diagnose, load_observations,
                                maize_observations, save_observations)
from graincal.effects import EFFECTS
from graincal.twin import BASE_STEPS, library_configs, load_library, twin_observations


def _chi2_ok(z) -> bool:
    z = np.asarray(z, float)
    z = z[np.isfinite(z)]         # NaN: the effect's signature is unknown there
    assert z.size >= 2, "too few held-out observables to judge"
    return float(np.sum(z**2)) < stats.chi2.ppf(0.99, z.size)


# ------------------------------------------------------------------ analytic stand-in
@pytest.fixture(scope="module")
def analytic():
    return analytic_library(seed=0)


@pytest.mark.parametrize("effect", list(EFFECTS))
def test_analytic_twin_ranks_the_hidden_effect_first(analytic, effect):
    d = diagnose(twin_observations(analytic, f"twin:{effect}", seed=3), analytic,
                 holdout="auto")
    assert d.held_out == ["funnel|0.3 kg"]
    assert d.significant_gap
    assert d.top == effect, d.ranking[["effect", "dbic"]]
    # its fitted strength is the hidden one within 3 of its fit's standard errors: the
    # signature noise of the analytic library is 1/ref of the scatter, so within 50%
    assert d.ranking.loc[0, "strength"] == pytest.approx(EFFECTS[effect].reference, rel=0.5)
    assert _chi2_ok(d.holdout["z_after"])
    # jointly: the hidden effect is the one found, and the most probable
    assert d.found[:1] == [effect], d.inclusion[["effect", "probability"]]


def test_analytic_twin_without_effect_reports_nothing_significant(analytic):
    d = diagnose(twin_observations(analytic, "twin:none", seed=3), analytic)
    assert not d.significant_gap
    assert d.top is None and d.supported == []
    assert "nothing significant remains" in d.verdict


def _arched(obs: pd.DataFrame) -> pd.DataFrame:
    """``obs`` with its 0.2 kg discharge time 25% slower, as one run through a transient arch."""
    out = obs.copy()
    out.loc[(out["quantity"] == "discharge_s") & (out["condition"] == "0.2 kg"), "mean"] *= 1.25
    return out


def test_a_heavy_tailed_likelihood_takes_one_arched_discharge_for_what_it_is():
    """One discharge time 25% slow (about 10 of its standard deviations) on twins of the
    analytic stand-in, 20 noise draws each. Under a Gaussian likelihood it is a gap that some
    effect must explain: a twin with no effect finds one in nearly every draw (20 of 20 when
    measured). Under a Student-t likelihood of 4 degrees of freedom for the times it is an
    outlier: nothing is found in most draws (18 of 20), and a twin with the outlet changed is
    still diagnosed as the outlet (19 of 20)."""
    lib = analytic_library(seed=0)
    model = SignatureModel.from_library(lib)
    heavy = {"discharge_s": 4.0, "t50_s": 4.0}
    null = [_arched(twin_observations(lib, "twin:none", seed=s)) for s in range(20)]
    gauss = sum(not diagnose(o, model, tails={}).found for o in null)
    robust = sum(not diagnose(o, model, tails=heavy).found for o in null)
    assert gauss <= 4, gauss
    assert robust >= 15, robust
    outlet = [_arched(twin_observations(lib, "twin:outlet_diameter", seed=s)) for s in range(20)]
    assert sum(diagnose(o, model, tails=heavy).top == "outlet_diameter" for o in outlet) >= 17
    with pytest.raises(ValueError, match="degrees of freedom > 0"):
        diagnose(null[0], model, tails={"discharge_s": 0.0})


def test_model_averaging_finds_both_effects_of_a_pair_in_most_twins():
    """The pair twin (rolling resistance at its reference strength, the outlet at half of
    its own) on 30 analytic libraries and noise draws: the model averaging finds both
    effects (posterior probability above 1/2 each) in at least 70% of them (the diagnosis
    issue's target; measured 25 of 30), where ranking single effects names only one of the
    two. The posterior over the subsets is a distribution: it sums to 1."""
    both = 0
    for s in range(30):
        lib = analytic_library(seed=200 + s)
        d = diagnose(twin_observations(lib, "twin:rolling_resistance+outlet_diameter",
                                       seed=s), lib)
        assert d.posterior["probability"].sum() == pytest.approx(1.0, abs=1e-12)
        both += {"rolling_resistance", "outlet_diameter"} <= set(d.found)
    assert both >= 21, both


def test_model_averaging_finds_nothing_in_most_no_effect_twins():
    """40 analytic libraries and noise draws with no effect hidden: the model averaging finds
    an effect in at most 10% of them (the diagnosis issue's target; the prior of 0.05 per
    effect sets the bar at the support threshold's dBIC of 5.9; measured 4 of 60), and the
    posterior probability of no effect is above 1/2 in the median twin."""
    finds, none = 0, []
    for s in range(40):
        lib = analytic_library(seed=100 + s)
        d = diagnose(twin_observations(lib, "twin:none", seed=s), lib)
        finds += bool(d.found)
        none.append(d.probability_none)
    assert finds <= 4, finds
    assert float(np.median(none)) > 0.5


def test_replicated_signatures_are_averaged_with_their_variance_shrunk():
    """A library with three runs of each signature (s:<effect>, s:<effect>#1, #2): the
    model's signature is their mean change per unit strength, and its variance the scatter
    of one run over three (plus the base mean's), a third of one run's."""
    lib = analytic_library(seed=4, signature_replicates=3)
    m = SignatureModel.from_library(lib)
    names = lib["config"].values.astype(str)
    val = lib["value"].values
    for e, eff in EFFECTS.items():
        rows = [i for i, n in enumerate(names) if n.split("#")[0] == f"s:{e}"]
        assert len(rows) == 3 and m.effects[e]["replicates"] == 3
        # on the tests the effect acts on (elsewhere its signature is zero by definition)
        on = np.isin(lib["test"].values.astype(str), list(eff.tests)) | (
            lib["test"].values.astype(str) == "sample")
        expect = (val[rows].mean(axis=0) - m.y0) / eff.reference
        assert np.allclose(m.signatures[e].to_numpy()[on], expect[on], equal_nan=True)
        assert np.all(m.signatures[e].to_numpy()[~on] == 0.0)
        var3 = m.var_signatures[e].to_numpy()[on]
        assert np.allclose(var3, (m.sim_sd[on]**2 / 3 + m.var_y0[on]) / eff.reference**2,
                           equal_nan=True)


def test_replicated_jacobian_steps_are_averaged_with_their_variance_shrunk():
    """Three runs of each Jacobian step (d:<parameter>, d:<parameter>#1, #2): the model's
    Jacobian is their mean change per unit step, its variance one run's scatter over three
    (plus the base mean's), and on the noiseless stand-in it is the stand-in's own slope."""
    lib = analytic_library(seed=5, jacobian_replicates=3)
    m = SignatureModel.from_library(lib)
    names = lib["config"].values.astype(str)
    val = lib["value"].values
    steps = json.loads(lib.attrs["base_steps"])
    for p, step in steps.items():
        rows = [i for i, n in enumerate(names) if n.split("#")[0] == f"d:{p}"]
        assert len(rows) == 3
        stepped = np.isfinite(val[rows]).all(axis=0)
        expect = (val[rows].mean(axis=0) - m.y0) / step
        assert np.allclose(m.jacobian[p].to_numpy()[stepped], expect[stepped])
        assert np.all(m.jacobian[p].to_numpy()[~stepped] == 0.0)
        assert np.allclose(m.var_jacobian[p].to_numpy()[stepped],
                           (m.sim_sd[stepped]**2 / 3 + m.var_y0[stepped]) / step**2)
    exact = SignatureModel.from_library(analytic_library(seed=5, scatter=1e-9,
                                                         jacobian_replicates=3))
    assert exact.jacobian.loc["funnel|0.2 kg|aor_deg", "dynamic_friction_pp"] == \
        pytest.approx(25.0, rel=1e-6)
    # with one run a step (as the shipped library was first built) a step's variance is one
    # run's whole scatter
    one = SignatureModel.from_library(analytic_library(seed=5, jacobian_replicates=1))
    p = "dynamic_friction_pp"
    on = one.jacobian[p].to_numpy() != 0
    assert np.allclose((one.var_jacobian[p] * steps[p]**2 - one.var_y0).to_numpy()[on],
                       one.sim_sd[on]**2)


def test_library_configs_refuses_no_jacobian_run():
    with pytest.raises(ValueError, match="jacobian_replicates"):
        library_configs(jacobian_replicates=0)
    names = [c["name"] for c in library_configs(jacobian_replicates=2)
             if c["role"] == "jacobian"]
    assert names == [f"d:{p}{r}" for p in BASE_STEPS for r in ("", "#1")]


def test_jacobian_steps_point_into_the_calibration_range():
    """The Jacobian's steps keep the stepped parameter inside its calibration range: at the
    standard main job's pbd of 0.200 (the range's lower bound) it steps up, at the quick
    job's 0.500 (the upper bound) down; a point without a base parameter is refused."""
    from graincal.twin import BASE_STEPS, base_steps, library_configs

    low = {"restitution_pw": 0.794, "restitution_pp": 0.518, "dynamic_friction_pp": 0.361,
           "dynamic_friction_pw": 0.200}
    assert base_steps(low) == {"restitution_pw": 0.1, "restitution_pp": 0.1,
                               "dynamic_friction_pp": -0.1, "dynamic_friction_pw": 0.1}
    assert base_steps({**low, "dynamic_friction_pw": 0.5})["dynamic_friction_pw"] == -0.1
    assert base_steps(None) == BASE_STEPS
    cfgs = library_configs(point=low)
    assert {c["name"]: c["delta"] for c in cfgs if c["role"] == "jacobian"}[
        "d:dynamic_friction_pw"] == {"dynamic_friction_pw": 0.1}
    with pytest.raises(ValueError, match="the point has no 'restitution_pp'"):
        base_steps({"restitution_pw": 0.7})


def test_a_library_covers_the_effects_it_is_given():
    """``library_configs(effects=...)`` runs the signatures and twins of those effects alone,
    in the registry's layout (so a build started before an effect was registered resumes
    with the list it started with); the pair twin only when both of its effects are in;
    an unknown effect is refused."""
    from graincal.twin import library_configs

    six = [e for e in EFFECTS if e != "cohesion"]
    cfgs = library_configs(signature_replicates=3, effects=six)
    names = [c["name"] for c in cfgs]
    assert not any("cohesion" in n for n in names)
    assert sum(c["role"] == "signature" for c in cfgs) == 3 * len(six)
    assert "twin:rolling_resistance+outlet_diameter" in names
    assert "twin:rolling_resistance+outlet_diameter" not in [
        c["name"] for c in library_configs(effects=["rolling_resistance"])]
    with pytest.raises(ValueError, match="unknown effects \\['moisture'\\]"):
        library_configs(effects=["moisture"])


def test_false_alarm_rate_of_the_no_effect_twin_is_near_alpha():
    # 60 libraries x noise seeds without any effect: the gap test at alpha = 0.05 may
    # fire in about 5% of them; a binomial 99.9% bound on 60 trials at p = 0.05 is 10
    alarms = 0
    for s in range(60):
        lib = analytic_library(seed=100 + s)
        alarms += diagnose(twin_observations(lib, "twin:none", seed=s), lib).top is not None
    assert alarms <= stats.binom.ppf(0.999, 60, 0.05)


def test_trend_along_the_load_is_found_and_named():
    lib = analytic_library(seed=1, scatter=0.3)
    obs = twin_observations(lib, "twin:none", seed=0)
    sel = obs["quantity"] == "discharge_s"
    obs.loc[sel, "mean"] *= 1 + 0.4 * obs.loc[sel, "mass_kg"]     # +4% per 0.1 kg
    d = diagnose(obs, lib, holdout=None)
    t = d.trends.set_index("quantity")
    assert bool(t.loc["discharge_s", "significant"])
    assert t.loc["discharge_s", "slope_per_kg"] == pytest.approx(0.4, abs=4 * t.loc[
        "discharge_s", "slope_std"])
    assert "discharge_s changes with the load" in d.verdict


def test_a_wider_bin_histogram_is_a_distribution_mismatch(analytic):
    model = SignatureModel.from_library(analytic)
    obs = twin_observations(analytic, "twin:none", seed=0)
    rng = np.random.default_rng(0)
    same = rng.multinomial(450, model.base_hist["p-w"] / model.base_hist["p-w"].sum())
    b = np.arange(1, 13)
    wide = np.exp(-0.5 * ((b - 3.8) / 2.5) ** 2)
    wider = rng.multinomial(450, wide / wide.sum())
    i = obs.index[(obs["condition"] == "p-w") & (obs["quantity"] == "avg_bin")][0]
    obs.at[i, "hist"] = list(map(float, same))
    d_same = diagnose(obs, analytic).distributions.set_index("observable")
    obs.at[i, "hist"] = list(map(float, wider))
    d_wide = diagnose(obs, analytic).distributions.set_index("observable")
    key = "drop|p-w|bin histogram"
    assert d_same.loc[key, "p"] > 0.01
    assert d_wide.loc[key, "significant"] and d_wide.loc[key, "observed_std"] > \
        d_wide.loc[key, "model_std"]


# ------------------------------------------------------------------ bad input
def test_observation_table_errors_name_the_problem(analytic, tmp_path):
    obs = twin_observations(analytic, "twin:none")
    bad = obs.copy()
    bad.loc[2, "mean"] = math.nan
    with pytest.raises(ValueError, match="row 3: column 'mean' must be a finite number"):
        diagnose(bad, analytic)
    bad = obs.copy()
    bad.loc[0, "quantity"] = "aor_deg"
    with pytest.raises(ValueError, match="'aor_deg' is not a drop observable"):
        diagnose(bad, analytic)
    bad = obs.copy()
    bad.loc[1, "std"] = 0.0
    with pytest.raises(ValueError, match="'std' must be > 0"):
        diagnose(bad, analytic)
    with pytest.raises(ValueError, match="lacks the columns \\['repeats'\\]"):
        diagnose(obs.drop(columns="repeats"), analytic)
    with pytest.raises(ValueError, match="held-out conditions \\['funnel\\|0.45 kg'\\]"):
        diagnose(obs, analytic, holdout="funnel|0.45 kg")
    with pytest.raises(ValueError, match="no signature of \\['moisture'\\]"):
        diagnose(obs, analytic, effects=["moisture"])
    with pytest.raises(ValueError, match="repeats the observable"):
        diagnose(pd.concat([obs, obs.iloc[:1]]), analytic)
    p = save_observations(obs, tmp_path / "obs.csv")
    back = load_observations(p)
    assert np.allclose(back["mean"], obs["mean"]) and back["hist"][0] == obs["hist"][0]
    with pytest.raises(ValueError, match="must be in \\[0, 0.4\\]"):
        EFFECTS["rolling_resistance"].apply(None, 1.4)


# ------------------------------------------------------------------ the DEM library
@pytest.fixture(scope="module")
def library():
    return load_library()


#: Effects whose change at the reference strength does not stand out of a twin's noise in the
#: shipped library, with the evidence (strict: a library where it does fails the mark).
NOT_STANDING_OUT = {
    "shape_mixture": "all ellipsoids move no observable beyond the scatter at standard: the norm "
                     "of its standardised shifts is 1.4 (its largest move, -0.67 deg of AoR at "
                     "0.9 kg over three runs, is 1.8 standard errors)",
}


def _marks(effect, table):
    return [pytest.mark.xfail(strict=True, reason=table[effect])] if effect in table else []


#: The effects the shipped library has signatures of (each signature run three times).
SHIPPED = sorted({c["name"].split(":", 1)[1].split("#")[0]
                  for c in json.loads(load_library().attrs["configs"])
                  if c["role"] == "signature"})


def test_shipped_library_is_complete(library):
    lib = library
    model = SignatureModel.from_library(lib)
    assert np.all(np.isfinite(model.y0)), "a base observable has no finite value"
    assert set(SHIPPED) == set(EFFECTS), "the library lacks a registered effect's signature"
    assert all(info["replicates"] == 3 for info in model.effects.values())
    steps = [str(n).split("#")[0] for n, r in zip(lib["config"].values, lib["role"].values)
             if r == "jacobian"]
    assert all(steps.count(f"d:{p}") == 3 for p in BASE_STEPS), steps
    # the library's own model: the default preset on its identified rig at the paper's loads
    assert lib.attrs["preset"] == "standard"
    assert sorted(set(np.round(model.mass[np.isfinite(model.mass)], 2))) == [0.45, 0.6, 0.9]


@pytest.mark.parametrize("effect", [pytest.param(e, marks=_marks(e, NOT_STANDING_OUT))
                                    for e in SHIPPED])
def test_shipped_signature_stands_out_of_the_noise(library, effect):
    from graincal.twin import PAPER_SCATTER

    model = SignatureModel.from_library(library)
    # the effect's change at its reference strength ("a strength that matters") stands out of
    # a twin's noise by more than 3 stds over all observables together (the norm of the
    # standardised shifts): two runs' scatter (the signature's and the twin's) and the
    # paper's scatter of a 3-repeat mean
    s_exp = np.array([PAPER_SCATTER[q][0] * (abs(y) if PAPER_SCATTER[q][1] == "rel" else 1)
                      for q, y in zip(model.quantity, model.y0)])
    noise = np.sqrt(2 * model.sim_sd**2 + model.var_y0 + s_exp**2 / 3)
    shift = np.abs(model.signatures[effect].to_numpy() * model.effects[effect]["reference"])
    assert math.sqrt(np.nansum((shift / noise) ** 2)) > 3


#: Effects the shipped library does not rank first on their own twin at the reference
#: strength, with the evidence (``benchmarks/diagnosis_sweep.py --folds``: four DEM twins an
#: effect, 20 noise draws each; strict).
NOT_RANKED = {
    "shape_mixture": NOT_STANDING_OUT["shape_mixture"],
    "rolling_resistance": "its funnel signature (AoR +3.2 deg, discharge +15% at 0.45 kg) is "
                          "nearly that of a ppd step and its p-p drop signature that of a "
                          "restitution step, so the refitted base takes part of it; the outlet "
                          "(dBIC 12.5) then edges it out (12.0, fitted strength 0.18 of 0.15), "
                          "and over the fold twins it is ranked first in 13 of 40 draws",
    "stiffness_softening": "the built twin's 0.9 kg run went through an arch (t50 +31%, "
                           "discharge +11%, where the signature has -7% and -6%): a gap no "
                           "effect fits (every dBIC < 0); over the fold twins ranked first in "
                           "none of 40 draws (its signature is a -1.9 deg heap at 0.9 kg)",
}
#: Effects whose held-out (leave-one-load-out) gap does not come within the noise
#: (chi-square 99%) once the top effect is added.
NOT_CLOSED = {
    "shape_mixture": NOT_STANDING_OUT["shape_mixture"],
    "rolling_resistance": NOT_RANKED["rolling_resistance"],
    "stiffness_softening": NOT_RANKED["stiffness_softening"],
}


@pytest.mark.parametrize("effect", [pytest.param(e, marks=_marks(e, NOT_RANKED))
                                    for e in SHIPPED])
def test_dem_twin_ranks_the_hidden_effect_first(library, effect):
    d = diagnose(twin_observations(library, f"twin:{effect}", seed=1), library)
    assert d.top == effect, d.ranking[["effect", "dbic"]].head(3)


@pytest.mark.parametrize("effect", [pytest.param(e, marks=_marks(e, NOT_CLOSED))
                                    for e in SHIPPED])
def test_dem_twin_held_out_gap_shrinks_to_within_the_noise(library, effect):
    d = diagnose(twin_observations(library, f"twin:{effect}", seed=1), library)
    cv = d.crossval
    ok = np.isfinite(cv["z_after"].to_numpy(float))
    before = float(np.sum(cv["z_before"].to_numpy(float)[ok] ** 2))
    after = float(np.sum(cv["z_after"].to_numpy(float)[ok] ** 2))
    assert cv["effect"].iloc[0] == effect
    assert d.crossval_chi2 == pytest.approx((before, after, int(ok.sum())))
    assert after < before
    assert _chi2_ok(cv["z_after"])


def test_dem_twin_without_effect_reports_nothing_significant(library):
    d = diagnose(twin_observations(library, "twin:none", seed=1), library)
    assert not d.significant_gap and d.top is None


def test_leave_one_run_out_rotates_each_effects_runs_through_the_twin(library):
    """Each run of an effect's group (its three signature runs and its twin) stands as the
    twin once, with the other three as the signature; the base runs and the no-effect twin
    rotate the same way; a twin with no signature of its own (the pair) stays as built."""
    from graincal.twin import leave_one_run_out

    folds = leave_one_run_out(library)
    by = {}
    for name, k, lib in folds:
        by.setdefault(name, []).append(lib)
    assert len(by["twin:none"]) == 4 and len(by["twin:outlet_diameter"]) == 4
    assert len(by["twin:rolling_resistance+outlet_diameter"]) == 1
    seen = {float(lib["value"].sel(config="twin:outlet_diameter",
                                   key="funnel|0.45 kg|discharge_s"))
            for lib in by["twin:outlet_diameter"]}
    runs = [float(library["value"].sel(config=c, key="funnel|0.45 kg|discharge_s"))
            for c in ("twin:outlet_diameter", "s:outlet_diameter", "s:outlet_diameter#1",
                      "s:outlet_diameter#2")]
    assert seen == set(runs)
    for lib in by["twin:outlet_diameter"]:
        m = SignatureModel.from_library(lib)
        assert m.effects["outlet_diameter"]["replicates"] == 3
        twin = float(lib["value"].sel(config="twin:outlet_diameter",
                                      key="funnel|0.45 kg|discharge_s"))
        sig = [float(lib["value"].sel(config=c, key="funnel|0.45 kg|discharge_s"))
               for c in ("s:outlet_diameter", "s:outlet_diameter#1", "s:outlet_diameter#2")]
        assert twin not in sig and sorted(sig + [twin]) == sorted(runs)
    # the no-effect folds keep three base runs, so the model's mean and scatter stay defined
    for lib in by["twin:none"]:
        assert int((lib["role"].values == "base").sum()) == 3


@pytest.mark.xfail(strict=True, reason=(
    "the pair twin (rolling resistance 0.15 + the outlet's change at half strength) is "
    "diagnosed as nothing: the two effects' discharge changes cancel (rolling resistance "
    "+15%, half the outlet's about -10%: the pair's 0.45 kg discharge is the base's), and "
    "the rolling resistance's heap and drop changes are taken by the refitted ppd and "
    "restitution (see NOT_RANKED)"))
def test_dem_twin_with_two_effects_finds_the_larger(library):
    # rolling resistance at its reference strength and the outlet at half of its own:
    # the rolling resistance's change is the larger by the library's signatures
    d = diagnose(twin_observations(library, "twin:rolling_resistance+outlet_diameter",
                                   seed=1), library)
    assert d.top == "rolling_resistance"


def test_embedded_maize_diagnosis_finds_the_heap_the_calibration_cannot_reach(library):
    # sample 2's lab heap (28.52 deg) stands above the calibrated model's at 0.45 kg, where the
    # friction solve's best reachable AoR at the discharge target was 27.98 deg: the AoR's
    # residual is positive, and the effect that explains the data best lifts the heap
    d = diagnose(maize_observations(2), library)
    r = d.residuals.set_index("observable")
    assert r.loc["funnel|0.45 kg|aor_deg", "residual"] > 0
    assert not bool(r.loc["funnel|0.45 kg|aor_deg", "extrapolated"])
    model = SignatureModel.from_library(library)
    top = d.ranking.iloc[0]
    lift = model.signatures[top["effect"]].loc["funnel|0.45 kg|aor_deg"] * top["strength"]
    assert lift > 0


# ------------------------------------------------------------------ CLI
def test_cli_twin_then_diagnose_writes_the_report(analytic, tmp_path, capsys):
    from graincal.cli import main

    lib = tmp_path / "analytic.nc"
    analytic.to_netcdf(lib)
    out = tmp_path / "twin.csv"
    assert main(["twin", "--effect", "rolling_resistance", "--library", str(lib), "--out",
                 str(out), "--seed", "4"]) == 0
    assert main(["diagnose", "--observations", str(out), "--library", str(lib), "--results",
                 str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "rolling_resistance explains the data best" in text
    # nothing held out by default: "how far" is each funnel load left out in turn
    assert "How far, each funnel load left out in turn" in text
    md = (tmp_path / "diagnosis" / "twin.md").read_text()
    assert "## 3. How far" in md and "Leave one funnel load out" in md
    for fig in ("twin_residuals.png", "twin_signatures.png"):
        assert fig in md and (tmp_path / "diagnosis" / fig).stat().st_size > 5000
    assert "twin_holdout.png" not in md
    assert main(["diagnose", "--observations", str(out), "--library", str(lib), "--results",
                 str(tmp_path), "--holdout", "auto"]) == 0
    assert "How far, on the held-out funnel|0.3 kg" in capsys.readouterr().out
    md = (tmp_path / "diagnosis" / "twin.md").read_text()
    assert "twin_holdout.png" in md
    assert (tmp_path / "diagnosis" / "twin_holdout.png").stat().st_size > 5000
    ranking = pd.read_csv(tmp_path / "diagnosis" / "twin_ranking.csv")
    assert ranking.loc[0, "effect"] == "rolling_resistance"
    # a twin the library does not hold is refused, and names the way out
    assert main(["twin", "--effect", "rolling_resistance=0.3", "--library", str(lib),
                 "--out", str(out)]) == 2
    assert "--simulate" in capsys.readouterr().err


def test_cli_diagnose_on_the_embedded_maize_data(tmp_path, capsys):
    from graincal.cli import main

    assert main(["diagnose", "--results", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("Where: ") and "Jointly" in text
    residuals = pd.read_csv(tmp_path / "diagnosis" / "maize-2_residuals.csv")
    assert "funnel|0.45 kg|aor_deg" in set(residuals["observable"])
    assert (tmp_path / "diagnosis" / "maize-2.md").exists()


def test_cli_diagnose_says_when_the_library_is_of_another_preset(library, tmp_path,
                                                                  monkeypatch):
    """A calibration whose funnel campaigns ran at another preset than the library's is told
    so: the library's signatures are another model's. At its own preset and point the
    library applies."""
    import xarray as xr

    from graincal import cli

    folder = tmp_path / "maize-2"
    (folder / "response_surface").mkdir(parents=True)
    xr.Dataset(attrs={"preset": "quick"}).to_netcdf(folder / "response_surface" /
                                                    "campaign.nc")
    point = json.loads(library.attrs["point"])
    monkeypatch.setattr(cli, "_saved_parameters", lambda f: dict(point))
    assert cli._calibration_preset(folder) == "quick"
    note = cli._point_note(library, folder)
    assert note.startswith("Note:") and "built at the 'standard' preset" in note
    assert "ran at 'quick'" in note and "Rebuild the library" in note
    xr.Dataset(attrs={"preset": "standard"}).to_netcdf(folder / "response_surface" /
                                                       "campaign.nc")
    assert cli._point_note(library, folder).endswith("the library applies.")


def test_shipped_library_reproduces_on_this_engine(library):
    """The library is our engine's output, not numbers typed in: rerunning its first base
    drop run (plate p-w) with the recorded seed gives the same bin histogram. The rig
    drops one kernel at a time, so a rounding difference on another CPU can move a kernel
    to a neighbouring bin at most now and then: two kernels of 150 may move (the
    seed-to-seed scatter of the average bin number is several times larger)."""
    import json

    from graincal.twin import PLATES, LibraryRun, library_setup

    cfgs = json.loads(library.attrs["configs"])
    key = "drop|p-w|avg_bin"
    seed = int(library["seed"].sel(config="base#0", key=key))
    setup = library_setup(library)      # the model and identified rig it was built on
    point = json.loads(library.attrs["point"])
    out = LibraryRun(setup, point, cfgs, "drop")({"config": 0, "plate": PLATES.index("p-w")},
                                                 seed)
    stored = library["hist"].sel(config="base#0", plate="p-w").values
    moved = np.abs(out["bin_count"].values - stored[:out.sizes["bin"]]).sum() / 2
    assert moved <= 2
    assert float(out["avg_bin"]) == pytest.approx(float(library["value"].sel(
        config="base#0", key=key)), abs=2 / 150 + 1e-12)


def test_cli_twin_simulate_merges_the_new_run_into_the_library(analytic, tmp_path,
                                                                monkeypatch):
    """``graincal twin --simulate`` runs one new configuration on the engine (replaced here
    by the analytic stand-in's own twin, renamed) and draws the twin from it."""
    import json

    import graincal.twin as twin
    from graincal.cli import main

    calls = {}

    def fake_build(setup, point, results, *, configs, **kw):
        calls["configs"] = configs
        calls["setup"], calls["masses"] = setup, kw.get("masses")
        one = analytic.sel(config=["twin:outlet_diameter"]).assign_coords(
            config=["twin:custom"], role=("config", ["twin"]))
        one.attrs["configs"] = json.dumps(list(configs))
        return one

    monkeypatch.setattr(twin, "build_library", fake_build)
    lib = tmp_path / "analytic.nc"
    a = analytic.copy()
    a.attrs["preset"] = "quick"
    a.to_netcdf(lib)
    out = tmp_path / "sim.csv"
    assert main(["twin", "--effect", "outlet_diameter=0.002", "--simulate", "--library",
                 str(lib), "--out", str(out), "--results", str(tmp_path)]) == 0
    assert calls["configs"][0]["effects"] == {"outlet_diameter": 0.002}
    # a library that does not record its setup: sample 2's hand-chosen rig, its own loads
    assert calls["setup"].funnel.outlet_diameter == pytest.approx(0.036)
    assert calls["masses"] == (0.1, 0.2, 0.3)
    obs = load_observations(out)
    ref = twin_observations(analytic, "twin:outlet_diameter", seed=0)
    assert np.allclose(obs["mean"], ref["mean"])


def test_a_library_names_the_setup_its_twins_run_on():
    """A library records the setup it was built on: its twins are simulated on the same
    model, rig and loads (the standard preset's identified outlet of 36.31 mm, not the
    hand-chosen 36 mm); a library of another material is refused with the reason."""
    import json

    import graincal
    from graincal.twin import library_masses, library_setup

    lib = analytic_library(seed=0)
    assert library_masses(lib) == (0.1, 0.2, 0.3)
    std = graincal.maize_setup(3, "standard")
    lib.attrs.update(preset="standard", setup=json.dumps(std.attrs(), default=float))
    got = library_setup(lib)
    assert got.name == "maize-3" and got.preset.name == "standard"
    assert got.funnel.outlet_diameter == std.funnel.outlet_diameter
    assert got.attrs() == std.attrs()
    other = dict(std.attrs(), material="wheat-1")
    lib.attrs["setup"] = json.dumps(other, default=float)
    with pytest.raises(ValueError, match="built for 'wheat-1'"):
        library_setup(lib)


def test_cli_library_builds_at_the_users_calibration_and_diagnose_takes_it(analytic, tmp_path,
                                                                          monkeypatch, capsys):
    """``graincal library`` builds the library at the calibration a ``graincal calibrate``
    left in --results (here the committed standard main job of sample 2; the DEM build is
    replaced by the analytic stand-in): on that preset's model, with the Jacobian stepped
    into range from the calibrated point, three runs a signature and the paper's loads.
    ``graincal diagnose`` then takes that library by default. A calibration at another
    preset, a load out of range and an unknown effect are refused before any run."""
    import shutil
    from pathlib import Path

    import graincal.twin as twin
    from graincal.cli import main

    src = Path(__file__).resolve().parents[1] / "benchmarks" / "calibrate_runs" / "standard" / \
        "maize-2"
    dst = tmp_path / "maize-2"
    (dst / "response_surface").mkdir(parents=True)
    for f in ("restitution.nc", "friction.nc"):
        shutil.copy(src / f, dst / f)
    shutil.copy(src / "response_surface" / "campaign.nc", dst / "response_surface")
    calls = {}

    def fake_build(setup, point, results, *, configs, masses, **kw):
        calls.update(setup=setup, point=point, configs=configs, masses=masses)
        return analytic.copy()

    monkeypatch.setattr(twin, "build_library", fake_build)
    assert main(["library", "--results", str(tmp_path), "--no-progress"]) == 0
    assert calls["setup"].preset.name == "standard" and calls["masses"] == (0.45, 0.6, 0.9)
    from graincal.calibrated import saved_point

    saved, missing = saved_point(src)
    assert not missing
    for k, v in saved.items():
        assert calls["point"][k] == pytest.approx(v, abs=1e-9), k
    jac = {c["name"]: c["delta"] for c in calls["configs"] if c["role"] == "jacobian"}
    assert jac["d:dynamic_friction_pw"] == {
        "dynamic_friction_pw": twin.base_steps(saved)["dynamic_friction_pw"]}
    assert sum(c["name"].startswith("s:cohesion") for c in calls["configs"]) == 3
    assert sum(c["name"].split("#")[0] == "d:dynamic_friction_pw"
               for c in calls["configs"]) == 3
    assert (dst / "effect_library.nc").is_file()
    capsys.readouterr()
    # the stand-in library observes no kernel mass: diagnose its own twin as the measurement
    import graincal.diagnosis as diagnosis
    monkeypatch.setattr(diagnosis, "maize_observations",
                        lambda sample: twin_observations(analytic, "twin:none", seed=2))
    assert main(["diagnose", "--results", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "the library of this calibration" in out and "maize-2/effect_library.nc" in out
    calls.clear()
    for extra, why in ((["--preset", "quick"], "ran at the 'standard' preset; its library "
                                               "must be built on the same model: pass "
                                               "--preset standard"),
                       (["--masses", "0.45", "9"], "'--masses' option of graincal library"),
                       (["--effects", "moisture"], "unknown effects ['moisture']"),
                       (["--jacobian-replicates", "0"], "'--jacobian-replicates' option must "
                                                        "be a whole number >= 1")):
        assert main(["library", "--results", str(tmp_path), *extra]) == 2
        assert why in capsys.readouterr().err
    assert calls == {}, "a refused command ran the build"


def test_a_semi_synthetic_pair_twin_adds_both_changes_and_carries_their_variance(analytic):
    """``twin_observations(plus=)``: a twin of two effects at once is twin A plus twin B's
    change from ``twin:none``, three runs with coefficients +1, +1 and -1, so its run-to-run
    variance is three times one run's; a twin at half strength is 0.5 A + 0.5 none, half of
    it. The reported std carries that (std^2 = paper^2 + repeats x factor x run^2); with the
    paper's scatter set to zero the means are the combined runs exactly."""
    from graincal.twin import simulation_scatter

    zero = {q: (0.0, "abs") for q in ("avg_bin", "bin_std", "aor_deg", "discharge_s",
                                      "t50_s", "heap_radius", "kernel_mass")}
    a, b = "twin:outlet_diameter", "twin:particle_density"
    val = {c: analytic["value"].sel(config=c).values.astype(float) for c in (a, b, "twin:none")}
    run_sd = simulation_scatter(analytic)
    keys = list(analytic["key"].values)
    for plus, scale, coef, factor in (({b: 1.0}, 1.0, (1, 1, -1), 3.0),
                                      ({}, 0.5, (0.5, 0, 0.5), 0.5),
                                      ({}, 1.0, (1, 0, 0), 1.0)):
        obs = twin_observations(analytic, a, repeats=3, scatter=zero, plus=plus,
                                strength_scale=scale)
        expect = coef[0] * val[a] + coef[1] * val[b] + coef[2] * val["twin:none"]
        for _, row in obs.iterrows():
            j = keys.index(f"{row['test']}|{row['condition']}|{row['quantity']}")
            assert row["mean"] == pytest.approx(expect[j], rel=1e-12, abs=1e-12)
            assert row["std"] ** 2 == pytest.approx(3 * factor * run_sd[j] ** 2, rel=1e-9)
    with pytest.raises(ValueError, match="no configuration"):
        twin_observations(analytic, a, plus={"twin:moisture": 1.0})
    with pytest.raises(ValueError, match="twin:none"):
        twin_observations(analytic, a, plus={"twin:none": 1.0})


def test_pair_folds_make_a_pair_twin_of_runs_its_model_never_saw(library):
    """In fold k of a semi-synthetic pair, run k of each of the two effects' groups and of
    the base group stands as the twin; the fold's model averages the other three of each, so
    none of the pair twin's three runs is in it, and over the four folds every run of each
    group is a twin once."""
    from graincal.twin import pair_folds

    key = "funnel|0.45 kg|discharge_s"
    groups = {"outlet_diameter": ["twin:outlet_diameter", "s:outlet_diameter",
                                  "s:outlet_diameter#1", "s:outlet_diameter#2"],
              "cohesion": ["twin:cohesion", "s:cohesion", "s:cohesion#1", "s:cohesion#2"],
              "none": ["twin:none", "base#0", "base#1", "base#2"]}
    runs = {g: [float(library["value"].sel(config=c, key=key)) for c in cs]
            for g, cs in groups.items()}
    folds = pair_folds(library, "outlet_diameter", "cohesion")
    assert [k for k, _ in folds] == [0, 1, 2, 3]
    for g, cs in groups.items():
        twins = []
        for k, lib in folds:
            vals = [float(lib["value"].sel(config=c, key=key)) for c in cs]
            assert sorted(vals) == sorted(runs[g])          # the same four runs, relabelled
            assert vals[0] == runs[g][k]                     # run k stands as the twin
            twins.append(vals[0])
        assert sorted(twins) == sorted(runs[g])
    with pytest.raises(ValueError, match="two different effects"):
        pair_folds(library, "cohesion", "cohesion")
