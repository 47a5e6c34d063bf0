"""Rig identification (issue 8): the solver on campaigns with a known answer, the Table 6
check's bookkeeping, the stored rig, and one real run through the evaluator."""

import math

import numpy as np
import pytest
import xarray as xr

import doe
from graincal import identify
from graincal.identify import (RIG_FACTORS, RigFunnelTest, identify_drop, identify_rig, paper_rig,
                               paper_targets, save_paper_rig, table6_check)
from graincal.setup import PRESETS, maize_setup

TRUE = {"outlet_diameter": 0.0365, "cone_half_angle": 27.0}


def _aor(ppd, pbd, alpha):
    return 10.0 + 50.0 * ppd + 8.0 * pbd - 0.1 * (alpha - 30.0)


def _discharge_s(ppd, pbd, d, alpha):
    """Discharge of 0.25 kg [s]: log-quadratic in the coded factors (the surface's model
    class), with a Beverloo-like outlet slope (-0.27 per 4 mm is -2.5 log(D) near 38 mm)
    and a cone effect that grows with wall friction (what separates the cone from the
    outlet)."""
    u, v = (d - 0.038) / 0.004, (alpha - 30.0) / 6.0
    p, q = (ppd - 0.25) / 0.15, (pbd - 0.35) / 0.15
    return 1.35 * np.exp(-0.27 * u + 0.03 * u ** 2 + 0.09 * v + 0.05 * v * q + 0.12 * p
                         + 0.09 * q)


def _campaign(noise_aor=0.4, noise_dis=0.01, seed=3):
    space = identify._friction_factors() + [identify._rig_factor(n, None) for n in RIG_FACTORS]
    ds = doe.central_composite(space, "face_centred", center_points=(2, 0))
    rng = np.random.default_rng(seed)
    ppd, pbd = ds["dynamic_friction_pp"].values, ds["dynamic_friction_pw"].values
    d, a = ds["outlet_diameter"].values, ds["cone_half_angle"].values
    n = ds.sizes["run"]
    ds["aor_deg"] = ("run", _aor(ppd, pbd, a) + rng.normal(0, noise_aor, n), {"units": "deg"})
    ds["discharge_s"] = ("run", _discharge_s(ppd, pbd, d, a) + rng.normal(0, noise_dis, n),
                         {"units": "s"})
    ds["status"] = ("run", np.array(["ok"] * n, dtype=object))
    ds.attrs["funnel_mass"] = 0.25
    return ds


def _targets(aor_offset=3.0):
    t = paper_targets(8)
    ppd, pbd = t["dynamic_friction_pp"].values, t["dynamic_friction_pw"].values
    t = t.copy()
    t["angle_of_repose"] = ("run", _aor(ppd, pbd, TRUE["cone_half_angle"]) + aor_offset)
    t["discharge_time"] = ("run", 1e3 * 0.45 / 0.25 * _discharge_s(
        ppd, pbd, TRUE["outlet_diameter"], TRUE["cone_half_angle"]))
    return t


def test_identify_recovers_known_dimensions_despite_an_engine_offset():
    # The "paper" is the same law at known dimensions with its AoR 3 deg higher (an engine
    # difference no dimension explains). The outlet must come back within 0.3 mm (a tenth
    # of the searched half-range) and the cone within 1.5 deg, inside the 95% interval,
    # and the constant AoR difference must show as the residual's bias.
    ident = identify_rig(_campaign(), _targets(3.0), use=("aor_deg", "discharge_s"), fixed={},
                         n_draws=200)
    dims = ident.dimensions
    assert abs(dims.loc["outlet_diameter", "value"] - TRUE["outlet_diameter"]) < 0.3e-3
    assert abs(dims.loc["cone_half_angle", "value"] - TRUE["cone_half_angle"]) < 1.5
    for n, v in TRUE.items():
        assert dims.loc[n, "low"] <= v <= dims.loc[n, "high"], (n, dims.loc[n].to_dict())
        assert dims.loc[n, "std"] > 0
    assert ident.summary.loc["aor_deg", "bias"] == pytest.approx(-3.0, abs=0.5)
    # Discharge: the law's residual is the noise (0.01 s at 0.25 kg = 18 ms at 0.45 kg).
    assert ident.summary.loc["discharge_s", "rms"] < 40.0
    assert ident.discharge_scale == pytest.approx(1.8)
    assert list(ident.residuals.index) == list(range(1, 10))


def test_identify_reports_a_dimension_pinned_at_its_bound():
    # A "paper" that discharges 40% sooner than any outlet within the searched 42 mm allows:
    # the outlet sits on its bound, a large share of the draws says so (an interior
    # solution gives none, as above), and the residual keeps the discharge it cannot reach.
    t = _targets(0.0)
    t["discharge_time"] = t["discharge_time"] * 0.6
    ident = identify_rig(_campaign(), t, use=("aor_deg", "discharge_s"), fixed={}, n_draws=50)
    row = ident.dimensions.loc["outlet_diameter"]
    assert row["value"] == pytest.approx(RIG_FACTORS["outlet_diameter"][2])
    assert row["at_bound"] > 0.3
    assert ident.summary.loc["discharge_s", "bias"] > 100.0


def test_identify_with_the_cone_held_recovers_the_outlet_and_its_ridge(monkeypatch):
    # The default: the cone held (here at the truth, 27 deg), the outlet from the discharge
    # times alone. The outlet must come back within 0.1 mm and inside its interval; the
    # ridge must trade a wider outlet for a shallower cone (both lengthen the discharge),
    # at the same residual within 1% (the log-linear part of the law is flat along it).
    monkeypatch.setattr(identify, "DEFAULT_FIXED", {"cone_half_angle": TRUE["cone_half_angle"]})
    ident = identify_rig(_campaign(), _targets(3.0), n_draws=100)
    d = ident.dimensions
    assert abs(d.loc["outlet_diameter", "value"] - TRUE["outlet_diameter"]) < 0.1e-3
    assert d.loc["outlet_diameter", "low"] <= TRUE["outlet_diameter"] <= d.loc["outlet_diameter",
                                                                               "high"]
    assert not d.loc["cone_half_angle", "identified"]
    assert d.loc["cone_half_angle", "value"] == TRUE["cone_half_angle"]
    r = ident.ridge
    assert list(r["held_value"]) == [24.0, 30.0, 36.0]
    assert np.all(np.diff(r["outlet_diameter"].to_numpy()) > 0)
    with pytest.raises(ValueError, match="outside the campaign's range"):
        identify_rig(_campaign(), fixed={"cone_half_angle": 50.0}, n_draws=5)
    with pytest.raises(ValueError, match="'fixed' parameter"):
        identify_rig(_campaign(), fixed={"outlet_diameter": 0.04, "cone_half_angle": 30.0})


def _held_cone_campaign(alpha=TRUE["cone_half_angle"], seed=5):
    """The identification campaign with the cone held at ``alpha`` in every run (the design
    over the frictions and the outlet alone), the held value in the attrs, as
    identification_campaign(hold=...) records it."""
    space = identify._friction_factors() + [identify._rig_factor("outlet_diameter", None)]
    ds = doe.central_composite(space, "face_centred", center_points=(2, 0))
    rng = np.random.default_rng(seed)
    ppd, pbd = ds["dynamic_friction_pp"].values, ds["dynamic_friction_pw"].values
    d, n = ds["outlet_diameter"].values, ds.sizes["run"]
    ds["aor_deg"] = ("run", _aor(ppd, pbd, alpha) + rng.normal(0, 0.4, n), {"units": "deg"})
    ds["discharge_s"] = ("run", _discharge_s(ppd, pbd, d, alpha) + rng.normal(0, 0.01, n),
                         {"units": "s"})
    ds["status"] = ("run", np.array(["ok"] * n, dtype=object))
    ds.attrs.update(funnel_mass=0.25, funnel_cone_half_angle=alpha)
    return ds


def test_identify_on_a_campaign_that_held_the_cone_recovers_the_outlet_from_16_runs(
        monkeypatch):
    """Holding the cone in the campaign, as the fit holds it anyway, takes 16 runs instead of
    26 and gives the same outlet: within 0.1 mm of the truth and inside its interval, with
    the cone reported at its held value; a 'fixed' cone that contradicts the campaign's is
    refused."""
    monkeypatch.setattr(identify, "DEFAULT_FIXED", {"cone_half_angle": TRUE["cone_half_angle"]})
    camp = _held_cone_campaign()
    assert camp.sizes["run"] == 16
    ident = identify_rig(camp, _targets(3.0), n_draws=100)
    d = ident.dimensions
    assert list(d.index) == list(RIG_FACTORS)
    assert abs(d.loc["outlet_diameter", "value"] - TRUE["outlet_diameter"]) < 0.1e-3
    assert d.loc["outlet_diameter", "low"] <= TRUE["outlet_diameter"] <= d.loc["outlet_diameter",
                                                                               "high"]
    assert not d.loc["cone_half_angle", "identified"]
    assert d.loc["cone_half_angle", "value"] == TRUE["cone_half_angle"]
    assert ident.ridge is None
    with pytest.raises(ValueError, match="holds cone_half_angle at 27"):
        identify_rig(camp, _targets(3.0), fixed={"cone_half_angle": 30.0}, n_draws=5)
    with pytest.raises(ValueError, match="nothing is left to identify"):
        identify_rig(camp, _targets(3.0), fixed={"outlet_diameter": 0.037}, n_draws=5)


def test_identification_campaign_refuses_a_bad_hold_before_any_run(tmp_path):
    setup = maize_setup(2, "quick", rig="chosen")
    for hold, message in (({"cone_half_angle": 30.0, "outlet_diameter": 0.037},
                           "must leave a dimension"),
                          ({"outlet_height": 0.1}, "unknown dimensions"),
                          ({"cone_half_angle": -3.0}, "positive number")):
        with pytest.raises(ValueError, match=message):
            identify.identification_campaign(setup, tmp_path, hold=hold, progress=False)
    assert not any(tmp_path.iterdir())


def test_identify_refuses_a_campaign_without_the_dimensions():
    ds = _campaign().drop_vars("cone_half_angle")
    with pytest.raises(ValueError, match="cone_half_angle"):
        identify_rig(ds)
    ds = _campaign()
    del ds.attrs["funnel_mass"]
    with pytest.raises(ValueError, match="funnel mass"):
        identify_rig(ds)


def test_identify_leaves_out_failed_runs_and_says_how_many():
    ds = _campaign()
    ds["status"].values[[0, 5]] = "failed"
    ds["discharge_s"].values[[0, 5]] = np.nan
    ident = identify_rig(ds, _targets(0.0), use=("aor_deg", "discharge_s"), fixed={}, n_draws=20)
    assert ident.summary.loc["discharge_s", "left_out"] == 2
    assert ident.summary.loc["aor_deg", "left_out"] == 2
    assert abs(ident.values["outlet_diameter"] - TRUE["outlet_diameter"]) < 0.5e-3


def _check_campaign(aor_shift=1.0, dis_factor=1.1):
    t6 = paper_targets(6)
    ds = t6[t6.graincal.factors].copy()
    ds["aor_deg"] = ("run", t6["angle_of_repose"].values + aor_shift, {"units": "deg"})
    ds["discharge_s"] = ("run", t6["discharge_time"].values * dis_factor / 1e3 * 0.25 / 0.45,
                         {"units": "s"})
    ds["status"] = ("run", np.array(["ok"] * 16, dtype=object))
    ds.attrs["funnel_mass"] = 0.25
    return ds


def test_table6_check_scales_our_load_to_the_papers_and_scores_it():
    ds = _check_campaign(1.0, 1.1)
    ds["status"].values[3] = "failed"
    rows, summ = table6_check(ds)
    assert summ.loc["aor_deg", "bias"] == pytest.approx(1.0)
    assert summ.loc["aor_deg", "rms"] == pytest.approx(1.0)
    assert summ.loc["discharge_ms", "mean_abs_rel"] == pytest.approx(0.1)
    assert summ.loc["discharge_ms", "n"] == 15
    assert math.isnan(rows.loc[4, "ours_aor_deg"])
    assert summ.loc["aor_deg", "corr"] == pytest.approx(1.0)


def test_table6_check_refuses_other_inputs():
    ds = _check_campaign()
    ds["restitution_pp"].values[0] = 0.35
    with pytest.raises(ValueError, match="restitution_pp"):
        table6_check(ds)


def test_paper_targets_are_the_papers_tables():
    t8 = paper_targets(8)
    assert t8.sizes["run"] == 9
    assert float(t8["angle_of_repose"].sel(run=4)) == pytest.approx(24.01)
    assert float(t8["discharge_time"].sel(run=4)) == pytest.approx(2231)
    t6 = paper_targets(6)
    assert float(t6["angle_of_repose"].sel(run=8)) == pytest.approx(38.50)
    with pytest.raises(ValueError, match="sample 2 only"):
        paper_targets(6, sample=1)


def test_stored_rig_round_trips_and_refuses_a_broken_value(tmp_path, monkeypatch):
    ident = identify_rig(_campaign(), _targets(0.0), fixed={}, n_draws=20)
    drop = identify_drop(_drop_campaign(n=200), _measured(0.25, 0.2), n_draws=5)
    path = save_paper_rig(tmp_path / "rig_paper.csv", funnel=ident, drop=drop, note="synthetic")
    from graincal import data

    monkeypatch.setattr(data, "RIG_FILE", str(path))
    real = data.data_path
    monkeypatch.setattr(data, "data_path", lambda f: path if f == str(path) else real(f))
    for rig, found in (("funnel", ident), ("drop", drop)):
        got = paper_rig(rig)
        assert got.keys() == found.values.keys()
        for n, v in found.values.items():
            assert got[n] == pytest.approx(v, rel=1e-5)
    s = maize_setup(2, "quick", rig="paper")
    assert s.funnel.outlet_diameter == pytest.approx(ident.values["outlet_diameter"], rel=1e-5)
    assert s.drop.drop_height == pytest.approx(drop.values["drop_height"], rel=1e-5)
    assert s.funnel.mass == 0.25 and s.drop.count == 150      # the preset's fields stay
    text = path.read_text().splitlines()
    i = next(k for k, line in enumerate(text) if line.startswith("funnel,cone_half_angle"))
    cells = text[i].split(",")
    cells[3] = "nan"
    text[i] = ",".join(cells)
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match="cone_half_angle"):
        paper_rig("funnel")


def test_a_preset_runs_on_the_rig_identified_on_its_own_model_else_on_quicks(tmp_path,
                                                                             monkeypatch):
    from graincal import data

    assert data.rig_file("fidelity", shipped=False) == "rig_paper_fidelity.csv"
    assert data.rig_file("quick", shipped=False) == data.rig_file(None) == data.RIG_FILE
    assert data.rig_file("fidelity+step0.2", shipped=False) == "rig_paper_fidelity.csv"
    assert data.rig_file("quick+stepwise040") == data.RIG_FILE
    assert identify.campaign_file("drop", "fidelity") == "identify_drop_campaign_fidelity.nc"
    assert identify.campaign_file("drop", "quick") == identify.CAMPAIGN_FILES["drop"]
    assert identify.campaign_file("drop", "fidelity+step0.2") == identify.campaign_file(
        "drop", "fidelity")
    quick = maize_setup(2, "quick", rig="paper")
    ident = identify_rig(_campaign(), _targets(0.0), fixed={}, n_draws=20)
    drop = identify_drop(_drop_campaign(n=200), _measured(0.25, 0.2), n_draws=5)
    own = save_paper_rig(tmp_path / "rig_paper_paper.csv", funnel=ident, drop=drop)
    real = data.data_path
    monkeypatch.setattr(data, "data_path",
                        lambda f: own if f == own.name else real(f))
    assert data.rig_preset("paper") == "paper" and data.rig_preset("quick") == "quick"
    mine = maize_setup(2, "paper", rig="paper")
    assert mine.funnel.outlet_diameter == pytest.approx(ident.values["outlet_diameter"],
                                                        rel=1e-5)
    assert mine.drop.drop_height == pytest.approx(drop.values["drop_height"], rel=1e-5)
    # the presets without their own identification keep quick's rig
    for name in [n for n in PRESETS if data.rig_preset(n) == "quick"]:
        s = maize_setup(2, name, rig="paper")
        assert s.funnel.outlet_diameter == quick.funnel.outlet_diameter
        assert s.drop.drop_height == quick.drop.drop_height
    with pytest.raises(ValueError, match="No 'drop' campaign is shipped for the preset"):
        identify.shipped_campaign("drop", "paper")
    with pytest.raises(ValueError, match="'rig' parameter"):
        paper_rig("hopper")


def test_rig_evaluator_splits_dimensions_from_contact_parameters():
    s = maize_setup(2, "quick", rig="chosen")
    ev = RigFunnelTest(s)
    setup, rest = ev.rig_for({"outlet_diameter": 0.04, "cone_half_angle": 33.0,
                              "dynamic_friction_pp": 0.2})
    assert setup.funnel.outlet_diameter == 0.04 and setup.funnel.cone_half_angle == 33.0
    assert setup.funnel.upper_diameter == s.funnel.upper_diameter
    assert rest == {"dynamic_friction_pp": 0.2}
    with pytest.raises(ValueError, match="outlet_diameter"):
        ev.rig_for({"outlet_diameter": 0.2})      # wider than the sleeve


# ---------------------------------------------------------------- the drop rig
E = {(1, 0): 0.856, (2, 0): 0.789, (3, 0): 0.750, (1, 1): 0.567, (2, 1): 0.547, (3, 1): 0.505}


def _mean_x(h, e):
    """Mean landing distance past the impact point [m]: grows with the restitution and,
    ever more slowly, with the drop height (a quadratic: the model class of the fit)."""
    return e * (0.05 + 1.0 * h - 0.8 * h ** 2)


def _drop_campaign(n=3000, spread=0.03, seed=4):
    rng = np.random.default_rng(seed)
    rows, xs = [], []
    for (s, p), e in E.items():
        for h in identify.DROP_HEIGHTS:
            rows.append((s, p, h))
            xs.append(_mean_x(h, e) + rng.normal(0, spread, n))
    ds = xr.Dataset({"sample": ("run", [r[0] for r in rows]),
                     "plate": ("run", [r[1] for r in rows]),
                     "drop_height": ("run", [r[2] for r in rows]),
                     "landing_x": (("run", "kernel"), np.array(xs)),
                     "status": ("run", np.array(["ok"] * len(rows), dtype=object))},
                    coords={"run": np.arange(1, len(rows) + 1)})
    return ds


def _measured(h, b, spread=0.03):
    """Table 1 as the synthetic rig gives it at height h and bin origin b (a 200 000-kernel
    sample: exact to 1e-3 bins), with Table 1's stds."""
    rng = np.random.default_rng(9)
    from graincal.experiments import embedded_drop_experiment

    m = embedded_drop_experiment().copy(deep=True)
    for i in range(m.sizes["condition"]):
        s, c = int(m["sample"].values[i]), str(m["contact"].values[i])
        x = _mean_x(h, E[(s, 0 if c == "p-w" else 1)]) + rng.normal(0, spread, 200_000)
        m["avg_bin_mean"].values[i] = identify._avg_bin(x, b, 0.030, 12)
    return m


def test_identify_drop_recovers_the_height_and_bin_origin():
    # Truth on a run height (0.25) and between two (0.21). Tolerances: 15 mm of height (a
    # fifth of the 75 mm spacing that the spline interpolates across) and 5 mm of origin (a
    # sixth of a bin); our bin numbers then within 0.1 bin of the measured (about 5 of
    # Table 1's standard errors, what 600 kernels per run and the interpolation leave).
    for h, b in ((0.25, 0.03), (0.21, 0.02)):
        ident = identify_drop(_drop_campaign(n=600), _measured(h, b), n_draws=10)
        d = ident.dimensions
        assert abs(d.loc["drop_height", "value"] - h) < 0.015, d
        assert abs(d.loc["bin_origin", "value"] - b) < 0.005, d
        assert d.loc["drop_height", "std"] > 0
        assert np.abs(ident.residuals["diff"]).max() < 0.1
        assert len(ident.residuals) == 6 and set(ident.residuals["contact"]) == {"p-w", "p-p"}


def test_identify_drop_refuses_a_missing_run():
    ds = _drop_campaign(n=200)
    ds["status"].values[3] = "failed"
    with pytest.raises(ValueError, match="usable runs at drop height"):
        identify_drop(ds, _measured(0.25, 0.2))


# ---------------------------------------------------------------- the shipped identification
@pytest.mark.parametrize("preset", ["quick", "fidelity", "standard"])
def test_identify_rig_cli_refits_the_shipped_campaigns_to_the_stored_rig(tmp_path, capsys,
                                                                         preset):
    from graincal import data
    from graincal.cli import main

    rc = main(["identify-rig", "--draws", "10", "--results", str(tmp_path), "--no-check",
               "--preset", preset])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert data.rig_preset(preset) == preset      # each has its own identification shipped
    assert f"the stored rig (graincal/data/{data.rig_file(preset)}) is reproduced" in out
    stored = {**paper_rig("funnel", preset), **paper_rig("drop", preset)}
    for n, (_, lo, hi, _) in RIG_FACTORS.items():
        assert lo <= stored[n] <= hi
    assert 0.10 <= stored["drop_height"] <= 0.40
    text = (tmp_path / "rig_identification.md").read_text()
    assert "Table 8 (sample 2) at the paper's inputs" in text and "Drop rig" in text
    assert (tmp_path / "rig_identified.csv").is_file()


@pytest.mark.skipif(not identify.has_shipped_campaign("table6"),
                    reason="the Table 6 check campaign is not shipped")
def test_shipped_table6_check_covers_the_16_runs():
    rows, summ = table6_check(identify.shipped_campaign("table6"))
    assert len(rows) == 16
    assert summ.loc["discharge_ms", "n"] >= 12          # at most 4 runs failed or clogged
    dims = paper_rig("funnel")
    camp = identify.shipped_campaign("table6")
    assert camp.attrs["funnel_outlet_diameter"] == pytest.approx(dims["outlet_diameter"])


def test_identify_rig_cli_refuses_two_samples(tmp_path, capsys):
    from graincal.cli import main

    assert main(["identify-rig", "--samples", "1", "2", "--results", str(tmp_path)]) == 2
    assert "one Table 8 sample" in capsys.readouterr().err


def test_identify_refuses_a_nan_target_and_bad_draws():
    t = _targets(0.0)
    t["discharge_time"].values[2] = np.nan
    with pytest.raises(ValueError, match="discharge_time has missing values"):
        identify_rig(_campaign(), t, n_draws=5)
    with pytest.raises(ValueError, match="'n_draws' parameter"):
        identify_rig(_campaign(), _targets(0.0), n_draws=1)


def test_a_run_that_blows_up_is_reseeded_once_and_says_so():
    """`graincal.twin.reseeding`, the retry of the identification and library evaluators:
    a blow-up reruns the point from another seed, once, and a second blow-up is raised."""
    import dem
    from graincal.twin import reseeding

    seeds = []

    def flaky(seed):
        seeds.append(seed)
        if len(seeds) == 1:
            raise dem.SimulationError("The run blew up at step 7; details")
        return xr.Dataset(attrs={"seed": seed})

    out = reseeding(flaky, 3)
    assert len(seeds) == 2 and seeds[1] != 3 and out.attrs["seed"] == seeds[1]
    assert out.attrs["reseeded_from"] == "seed 3: The run blew up at step 7"

    def broken(seed):
        raise dem.SimulationError("blew up again")

    with pytest.raises(dem.SimulationError, match="blew up again"):
        reseeding(broken, 3)


def test_identify_rig_cli_refuses_hold_cone_without_simulate(tmp_path, capsys):
    from graincal import cli

    assert cli.main(["identify-rig", "--hold-cone", "--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "'--hold-cone'" in err and "--simulate" in err and "Traceback" not in err


def test_identification_runs_get_a_discharge_window_that_grows_with_the_load():
    """The least window is 9.6 s per kg: the 2.4 s the quick identification ran with at
    0.25 kg, and 4.3 s at the fidelity preset's 0.45 kg, which is that preset's own window
    (the slowest corner of the design takes about 3.4 s at 0.45 kg)."""
    quick, fid = maize_setup(2, "quick", rig="chosen"), maize_setup(2, "fidelity", rig="chosen")
    assert identify._windowed(quick, None).funnel.discharge_window == pytest.approx(2.4)
    assert identify._windowed(fid, None).funnel.discharge_window == pytest.approx(4.32)
    assert identify._windowed(fid, 2.0).funnel.discharge_window == fid.funnel.discharge_window
