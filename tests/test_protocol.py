"""The calibration protocol: each step against hand solutions or the paper's tables."""

import math

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import dem
import doe
import graincal
from dem.rigs import DropRig, FunnelRig
from graincal import data
from graincal.protocol import (CLOG_RESEED, FunnelTest, calibrate_restitution, clogged,
                               restitution_sweep, significant_frictions, solve_friction,
                               usable_runs, validate)
from graincal.setup import CalibrationSetup, Preset, maize_setup
from surrogate import screen

R = 4e-3
TINY = Preset("tiny", array_distance=1.5e-3, softening_drop=0.1, softening_funnel=0.001,
              restitution_step=0.4, normal_law="hysteretic_linear_spring")


def _sphere_setup(**fixed) -> CalibrationSetup:
    """Frictionless spheres dropped from the pipe's axis: every kernel lands where a
    reflected ray puts it, so a sweep has no scatter."""
    base = {"static_friction_pp": 0.0, "dynamic_friction_pp": 0.0, "static_friction_pw": 0.0,
            "dynamic_friction_pw": 0.0}
    base.update(fixed)
    return maize_setup(2, TINY, template=dem.Sphere(R, "maize"),
                       drop=DropRig(pipe_diameter=2 * R * 1.0001, count=2, release_interval=0.1,
                                    drop_height=0.1, bin_origin=0.0),
                       funnel=FunnelRig(mass=0.02, settle_time=0.3, discharge_window=0.8),
                       fixed=base)


def _sweep(values, avg, status=None):
    design = doe.sweep(doe.Factor("restitution_pw", 0.1, 0.9, symbol="CB"), num=len(values))
    np.testing.assert_allclose(design["restitution_pw"].values, values)
    design["avg_bin"] = ("run", np.asarray(avg, float))
    design["status"] = ("run", np.array(status or ["ok"] * len(values), dtype="<U16"))
    return design


def _drop_measured(mean=3.8, std=0.03, contact="p-w", sample=2):
    return graincal.load_drop_experiment(pd.DataFrame(
        {"contact": [contact], "sample": [sample], "avg_bin_mean": [mean],
         "avg_bin_std": [std]}))


def test_calibrate_restitution_inverts_a_linear_sweep_and_leaves_out_failed_runs():
    x = np.linspace(0.1, 0.9, 9)
    avg = 1.0 + 4.0 * x
    avg[3] = np.nan                         # a failed run
    status = ["ok"] * 9
    status[3] = "failed"
    out = calibrate_restitution({"p-w": _sweep(x, avg, status)}, _drop_measured(3.8), 2)
    r = out.sel(parameter="restitution_pw", response="avg_bin_p-w")
    assert float(r["value"]) == pytest.approx(0.7, abs=1e-9)      # 1 + 4 e = 3.8
    assert float(r["sensitivity"]) == pytest.approx(4.0, abs=1e-9)
    assert float(r["prediction"]) == pytest.approx(3.8, abs=1e-9)
    assert int(r["n_left_out"]) == 1
    # the interval is the measured std of the mean through the slope: +- 1.96 * 0.03/sqrt3/4
    half = 1.96 * 0.03 / math.sqrt(3) / 4.0
    assert float(r["high"]) - float(r["low"]) == pytest.approx(2 * half, rel=0.05)


def test_calibrate_restitution_names_a_missing_condition():
    x = np.linspace(0.1, 0.9, 5)
    with pytest.raises(ValueError, match="0 rows for contact 'p-w' and sample 3"):
        calibrate_restitution({"p-w": _sweep(x, 1 + 4 * x)}, _drop_measured(3.8), 3)


def test_significant_frictions_of_the_papers_screening_are_ppd_and_pbd():
    t6 = data.paper_screening_design()
    res = {r: screen(t6, r) for r in ("angle_of_repose", "discharge_time")}
    assert significant_frictions(res) == ["dynamic_friction_pp", "dynamic_friction_pw"]


def _table8_campaign(sample: int, time_scale: float = 1.0) -> xr.Dataset:
    t8 = data.paper_rsm_design().sel(sample=sample)
    ds = t8[["dynamic_friction_pp", "dynamic_friction_pw"]].copy()
    ds["aor_deg"] = t8["angle_of_repose"]
    ds["discharge_s"] = t8["discharge_time"] / 1000.0 * time_scale
    ds["status"] = ("run", np.array(["ok"] * ds.sizes["run"], dtype="<U16"))
    return ds


@pytest.mark.parametrize("sample", [1, 2, 3])
def test_solve_friction_on_table8_gives_table10(sample):
    out, _ = solve_friction(_table8_campaign(sample), graincal.embedded_funnel_experiment(),
                            sample, n_draws=300)
    t10 = data.load_table("table10").sel(sample=sample)
    for name in ("dynamic_friction_pp", "dynamic_friction_pw"):
        assert float(out["value"].sel(parameter=name)) == pytest.approx(float(t10[name]),
                                                                         abs=0.003)
    assert float(out["desirability"].max()) == pytest.approx(1.0, abs=1e-6)


def test_solve_friction_scales_the_measured_time_to_the_rigs_mass():
    """A rig that simulates half the load and discharges in half the time calibrates to
    the same frictions (constant discharge rate)."""
    full, _ = solve_friction(_table8_campaign(2), graincal.embedded_funnel_experiment(), 2,
                             n_draws=200)
    half, _ = solve_friction(_table8_campaign(2, 0.5), graincal.embedded_funnel_experiment(), 2,
                             n_draws=200, rig_mass=0.225)
    assert half.attrs["discharge_target_scale"] == pytest.approx(0.5)
    np.testing.assert_allclose(half["value"].values, full["value"].values, atol=1e-3)


def test_solve_friction_interval_holds_its_value_when_the_aor_is_out_of_reach():
    """Our engine's AoR runs about 10 deg below Rocky's: with Table 8's AoR lowered by 15 deg
    the measured 28.5 deg cannot be met, and the desirability optimum keeps the discharge
    time on its target. Least-squares draws had put both ends of the ppd interval at 0.400
    beside a value of 0.388; the draws now re-solve the desirability."""
    camp = _table8_campaign(2)
    camp["aor_deg"] = camp["aor_deg"] - 15.0
    out, _ = solve_friction(camp, graincal.embedded_funnel_experiment(), 2, n_draws=500)
    assert "not reachable" in out["message"].item()
    for name in ("dynamic_friction_pp", "dynamic_friction_pw"):
        r = out.sel(parameter=name)
        assert float(r["low"]) <= float(r["value"]) <= float(r["high"])
    assert float(out["high"].sel(parameter="dynamic_friction_pp")) \
        - float(out["low"].sel(parameter="dynamic_friction_pp")) > 0.005


def test_solve_friction_leaves_out_clogged_runs_and_says_so():
    camp = _table8_campaign(2)
    camp["status"].values[7] = "no_discharge"        # the rig leaves both responses NaN
    camp["discharge_s"].values[7] = np.nan
    camp["aor_deg"].values[7] = np.nan
    camp["status"].values[2] = "no_heap"             # emptied, but built no heap
    camp["aor_deg"].values[2] = np.nan
    out, _ = solve_friction(camp, graincal.embedded_funnel_experiment(), 2, n_draws=200)
    assert int(out["n_left_out"].sel(response="discharge_s")) == 1
    assert int(out["n_left_out"].sel(response="aor_deg")) == 2
    assert usable_runs(camp, "discharge_s")[0].sizes["run"] == 8
    camp["status"].values[0] = "failed"              # a failed run never counts
    assert usable_runs(camp, "discharge_s")[0].sizes["run"] == 7


def test_restitution_sweep_on_the_engine_matches_reflection_and_resumes(tmp_path):
    """Frictionless spheres: the sweep's bin numbers are the reflected-ray bins, and a
    second call finds every run on disk (no new run files)."""
    setup = _sphere_setup()
    camp = restitution_sweep(setup, "p-w", tmp_path, executor="serial", progress=False)
    assert list(camp["restitution_pw"].values) == pytest.approx([0.1, 0.5, 0.9])
    assert (camp["status"].values == "ok").all()
    assert np.all(np.diff(camp["avg_bin"].values) >= 0)
    assert camp["avg_bin"].values[-1] > camp["avg_bin"].values[0]
    files = sorted((tmp_path / "maize-2" / "drop_p-w").glob("run_*.nc"))
    mtimes = [f.stat().st_mtime_ns for f in files]
    again = restitution_sweep(setup, "p-w", tmp_path, executor="serial", progress=False)
    assert [f.stat().st_mtime_ns for f in files] == mtimes
    xr.testing.assert_identical(again["avg_bin"], camp["avg_bin"])
    assert camp.attrs["preset"] == "tiny"


def test_a_clogging_design_point_is_recorded_as_such_not_as_a_failure(tmp_path):
    setup = _sphere_setup(static_friction_pp=0.5, dynamic_friction_pp=0.5,
                          static_friction_pw=0.5, dynamic_friction_pw=0.5)
    clog = CalibrationSetup(**{**setup.__dict__,
                               "funnel": FunnelRig(mass=0.02, outlet_diameter=0.012,
                                                   settle_time=0.3, discharge_window=0.5)})
    design = doe.full_factorial([doe.Factor("dynamic_friction_pw", 0.4, 0.5, symbol="pbd")], 2)
    camp = doe.run_campaign(design, FunnelTest(clog), tmp_path / "clog", executor="serial",
                            progress=False)
    assert set(camp["status"].values) == {"no_discharge"}
    assert camp.attrs["n_failed"] == 0
    assert usable_runs(camp, "discharge_s")[0].sizes["run"] == 0
    # each point clogged at its own seed and at the two fills it was repeated from
    for seed, tried in zip(camp["seed"].values, camp["clogged_seeds"].values):
        assert tried == ", ".join(str(int(seed) + k * CLOG_RESEED) for k in range(3))
    with pytest.raises(ValueError, match="'clog_retries' parameter of FunnelTest"):
        FunnelTest(clog, clog_retries=-1)


def test_a_funnel_that_drains_too_slowly_or_empties_is_not_clogged():
    """clogged() tells an arch (the flow stopped) from a slow drain (still flowing when the
    window ends) and from a run that emptied."""
    t = np.linspace(0.0, 2.0, 201)

    def run(m, status):
        return xr.Dataset({"funnel_mass": (("outflow_time",), m)},
                          coords={"outflow_time": t}, attrs={"status": status})
    arch = np.where(t < 0.3, 0.45 - 0.2 * t, 0.39)
    slow = 0.45 - 0.1 * t
    assert clogged(run(arch, "no_discharge"))
    assert not clogged(run(slow, "no_discharge"))
    assert not clogged(run(np.maximum(0.45 - 0.3 * t, 0.0), "ok"))
    assert not clogged(run(np.zeros_like(t), "no_discharge"))  # nothing was in the funnel


def test_setup_refuses_bad_contact_parameters():
    with pytest.raises(ValueError, match="'restitution_pw' entry of CalibrationSetup.fixed"):
        maize_setup(2, TINY, template=dem.Sphere(R, "maize"), fixed={"restitution_pw": 1.4})
    with pytest.raises(ValueError, match="'preset' parameter"):
        maize_setup(2, "fastest", template=dem.Sphere(R, "maize"))
    with pytest.raises(ValueError, match="not contact parameters"):
        _sphere_setup().contact({"friction": 0.3})


def test_validate_reports_eq3_against_measured_counts(tmp_path):
    setup = _sphere_setup(restitution_pw=0.5)
    measured = graincal.load_drop_experiment(pd.DataFrame(
        {"contact": ["p-w", "p-w"], "sample": [2, 2], "count": [2, 3],
         "avg_bin_mean": [3.0, 3.0], "avg_bin_std": [0.05, 0.05]}))
    table = validate(setup, {"restitution_pw": 0.5}, tmp_path, measured_drop=measured,
                     sample=2, executor="serial", progress=False)
    assert sorted(table["count"].tolist()) == [2, 3]
    sim = table["simulated"].to_numpy()
    np.testing.assert_allclose(table["relative_error_pct"], np.abs(sim - 3.0) / 3.0 * 100)
    # no scatter: both counts land every sphere in the same bin
    assert sim[0] == sim[1]


def test_report_shows_the_regression_the_contours_and_the_calibrated_table(tmp_path):
    """The report's figures are written and its tables carry the calibrated values."""
    from graincal.protocol import Calibration
    from graincal.report import write_report

    x = np.linspace(0.1, 0.9, 9)
    sweeps = {"p-w": _sweep(x, 1.0 + 4.0 * x)}
    rest = calibrate_restitution(sweeps, _drop_measured(3.8), 2)
    fr, surfaces = solve_friction(_table8_campaign(2), graincal.embedded_funnel_experiment(), 2,
                                  n_draws=200, reference=data.load_table("table10"))
    cal = Calibration(setup=_sphere_setup(), folder=tmp_path / "maize-2", sweeps=sweeps,
                      restitution=rest, screening=None, screening_results=None,
                      significant=["dynamic_friction_pp", "dynamic_friction_pw"],
                      rsm=_table8_campaign(2), friction=fr, surfaces=surfaces)
    path = write_report([cal], tmp_path)
    text = path.read_text()
    for png in ("maize-2_restitution.png", "maize-2_contours.png"):
        assert f"]({png})" in text
        assert (tmp_path / png).stat().st_size > 10_000
    assert "| CB | 0.700 |" in text                       # 1 + 4 e = 3.8
    ppd = float(fr["value"].sel(parameter="dynamic_friction_pp"))
    assert f"| ppd | {ppd:.3f} |" in text and abs(ppd - 0.377) < 0.003


def test_a_blown_up_run_is_repeated_once_at_half_the_step(monkeypatch):
    """The evaluators repeat a run that blew up at half the step fraction, say so in the
    result, and let a second blow-up through (the campaign records it as failed)."""
    import graincal.protocol as protocol
    from graincal.protocol import DropTest

    real = dem.run
    fractions = []

    def flaky(scene, spec, backend="numba", fail=(True,)):
        fractions.append(spec.safe_fraction)
        if len(fractions) <= len(fail) and fail[len(fractions) - 1]:
            raise dem.SimulationError("The run blew up at step 7 (t = 0.1 s): NaN; check it")
        return real(scene, spec, backend)

    monkeypatch.setattr(protocol.dem, "run", flaky)
    out = DropTest(_sphere_setup())({"restitution_pw": 0.5}, 0)
    assert fractions == [0.2, 0.1]
    assert "repeated at 0.1 of the critical step" in out.attrs["retried_after_blow_up"]
    assert int(out["n_counted"]) == 2
    fractions.clear()
    monkeypatch.setattr(protocol.dem, "run",
                        lambda sc, sp, backend="numba": flaky(sc, sp, backend, (True, True)))
    with pytest.raises(dem.SimulationError):
        DropTest(_sphere_setup())({"restitution_pw": 0.5}, 0)
