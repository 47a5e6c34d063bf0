"""Monte Carlo uncertainty of calibrated parameters."""

import numpy as np
import pytest

import doe
from graincal import data
from surrogate import (Maximize, ResponseSurface, Target, calibration_uncertainty,
                       solve_desirability)

SPACE = [doe.Factor("a", 0.0, 1.0), doe.Factor("b", 0.0, 2.0)]


def _linear_surfaces(noise=1e-3, seed=0):
    rng = np.random.default_rng(seed)
    ds = doe.full_factorial(SPACE, levels=3)
    a, b = ds["a"].values, ds["b"].values
    ds["y1"] = ("run", 10 + 4 * a + 1 * b + noise * rng.standard_normal(a.size), {"role": "response"})
    ds["y2"] = ("run", 5 + 1 * a - 3 * b + noise * rng.standard_normal(a.size), {"role": "response"})
    return {k: ResponseSurface(order="linear").fit(ds, k) for k in ("y1", "y2")}


def test_matches_analytic_covariance_without_surrogate_error():
    s = _linear_surfaces()
    a0, b0 = 0.5, 1.0
    targets = {"y1": (10 + 4 * a0 + b0, 0.05), "y2": (5 + a0 - 3 * b0, 0.08)}
    u = calibration_uncertainty(s, targets, include_surrogate=False, n_draws=4000, seed=1)
    J = np.array([[4.0, 1.0], [1.0, -3.0]])
    cov = np.linalg.inv(J) @ np.diag([0.05**2, 0.08**2]) @ np.linalg.inv(J).T
    sd = np.sqrt(np.diag(cov))
    # std of a sample std with n = 4000 is 1.1 %; allow 5 %
    assert u.std["a"] == pytest.approx(sd[0], rel=0.05)
    assert u.std["b"] == pytest.approx(sd[1], rel=0.05)
    rho = cov[0, 1] / (sd[0] * sd[1])
    assert u.correlation.loc["a", "b"] == pytest.approx(rho, abs=0.05)
    assert u.value["a"] == pytest.approx(a0, abs=1e-3)
    assert u.linearised_std["a"] == pytest.approx(sd[0], rel=0.01)
    lo, hi = u.interval["a"]
    assert lo == pytest.approx(a0 - 1.96 * sd[0], abs=0.15 * sd[0])
    assert hi == pytest.approx(a0 + 1.96 * sd[0], abs=0.15 * sd[0])
    assert u.at_bound["a"] == 0.0


def test_surrogate_error_widens_the_interval():
    t8 = data.paper_rsm_design().sel(sample=2)
    s = {r: ResponseSurface().fit(t8, r) for r in ("angle_of_repose", "discharge_time")}
    targets = {"angle_of_repose": (28.52, 1.26 / np.sqrt(3)), "discharge_time": (2382, 29.33 / np.sqrt(3))}
    without = calibration_uncertainty(s, targets, include_surrogate=False, n_draws=400, seed=2)
    with_ = calibration_uncertainty(s, targets, include_surrogate=True, n_draws=400, seed=2)
    assert with_.linearised_std["dynamic_friction_pp"] > without.linearised_std["dynamic_friction_pp"]
    assert with_.std["dynamic_friction_pp"] > without.std["dynamic_friction_pp"]
    # ppd and pbd trade off against each other (both raise AoR and discharge time)
    assert with_.correlation.loc["ppd", "pbd"] < -0.3


def test_underdetermined_and_bad_targets():
    s = _linear_surfaces()
    with pytest.raises(ValueError, match="cannot determine 2 parameters"):
        calibration_uncertainty(s, {"y1": (12.0, 0.1)})
    with pytest.raises(ValueError, match=r"targets\[.y1.\].* parameter of calibration_uncertainty"):
        calibration_uncertainty(s, {"y1": (12.0, 0.0), "y2": (3.0, 0.1)})
    with pytest.raises(KeyError, match="have no surface"):
        calibration_uncertainty(s, {"y3": (1.0, 0.1), "y2": (3.0, 0.1)})


def test_model_jacobian_matches_finite_differences():
    from surrogate._terms import model_matrix, model_matrix_jacobian, term_powers

    powers = term_powers(3, "cubic")
    c = np.array([0.3, -0.7, 0.45])
    jac = model_matrix_jacobian(c, powers)
    h = 1e-6
    for i in range(3):
        dc = np.zeros(3)
        dc[i] = h
        fd = (model_matrix(c + dc, powers)[0] - model_matrix(c - dc, powers)[0]) / (2 * h)
        np.testing.assert_allclose(jac[:, i], fd, atol=1e-8)


def test_desirability_draws_keep_the_value_inside_its_interval_when_a_target_is_out_of_reach():
    # y1 = 10 + 4a + b reaches at most 16; aiming it at 20 makes the desirability optimum
    # sit on the kink y2 = 1 at a = 1 (b = 5/3, analytic), while weighted least squares
    # trades y2 off its target: with c = b - 1, (c - 5) / 0.3^2 = 3 (2 - 3c) / 0.1^2 at a = 1,
    # so b = 1 + 59/82 = 1.7195.
    s = _linear_surfaces()
    targets = {"y1": (20.0, 0.3), "y2": (1.0, 0.1)}
    goals = {k: Target(m) for k, (m, _) in targets.items()}
    sol = solve_desirability(s, goals)
    assert sol.params["a"] == pytest.approx(1.0, abs=1e-6)
    assert sol.params["b"] == pytest.approx(5 / 3, abs=2e-3)
    ls = calibration_uncertainty(s, targets, solution=sol.params, include_surrogate=False,
                                 n_draws=2000, seed=3)
    de = calibration_uncertainty(s, targets, solution=sol.params, include_surrogate=False,
                                 n_draws=2000, seed=3, goals=goals)
    assert ls.objective == "least_squares" and de.objective == "desirability"
    # least-squares draws scatter about the least-squares optimum, not the reported value
    assert np.median(ls.draws["b"]) == pytest.approx(1 + 59 / 82, abs=0.005)
    # desirability draws about the value; y2 alone fixes b on a = 1: std = 0.1 / 3
    assert np.median(de.draws["b"]) == pytest.approx(sol.params["b"], abs=0.005)
    assert de.std["b"] == pytest.approx(0.1 / 3, rel=0.05)
    lo, hi = de.interval["b"]
    assert lo < sol.params["b"] < hi
    assert de.at_bound["a"] == 1.0


def test_desirability_draws_agree_with_least_squares_where_every_target_is_met():
    s = _linear_surfaces()
    a0, b0 = 0.5, 1.0
    targets = {"y1": (10 + 4 * a0 + b0, 0.05), "y2": (5 + a0 - 3 * b0, 0.08)}
    goals = {k: Target(m) for k, (m, _) in targets.items()}
    ls = calibration_uncertainty(s, targets, n_draws=300, seed=4)
    de = calibration_uncertainty(s, targets, n_draws=300, seed=4, goals=goals)
    for f in ("a", "b"):
        # same draws, both solve y = target exactly: equal to the grid's 1e-5 resolution
        assert np.max(np.abs(ls.draws[f].values - de.draws[f].values)) < 1e-4
    assert de.value["a"] == pytest.approx(a0, abs=1e-3)


def test_desirability_nominal_matches_solve_desirability_on_table8():
    t8 = data.paper_rsm_design().sel(sample=2)
    s = {r: ResponseSurface().fit(t8, r) for r in ("angle_of_repose", "discharge_time")}
    targets = {"angle_of_repose": (28.52, 0.727), "discharge_time": (2382.0, 16.9)}
    goals = {k: Target(m) for k, (m, _) in targets.items()}
    sol = solve_desirability(s, goals)
    u = calibration_uncertainty(s, targets, n_draws=50, seed=0, goals=goals)  # no solution given
    for name, v in sol.params.items():
        assert u.value[name] == pytest.approx(v, abs=1e-4)


def test_goals_must_be_a_target_per_target():
    s = _linear_surfaces()
    targets = {"y1": (12.0, 0.1), "y2": (3.0, 0.1)}
    with pytest.raises(ValueError, match="'goals' parameter of calibration_uncertainty"):
        calibration_uncertainty(s, targets, goals={"y1": Target(12.0)})
    with pytest.raises(ValueError, match="'goals' parameter of calibration_uncertainty"):
        calibration_uncertainty(s, targets, goals={"y1": Target(12.0), "y2": Maximize()})


def test_desirability_draws_follow_an_oblique_ridge():
    """y1 = 5 - 3 (a - 0.3)^2 - 3 (b - 0.2)^2 cannot reach its target 7, so the optimum is the
    point of the kink y2 = a + 0.37 b + 2 = t2 closest to (0.3, 0.2): a ridge oblique to the
    axes, on which a fixed-pattern grid search had stalled 0.03 off (coded)."""
    space = [doe.Factor("a", -1.0, 1.0), doe.Factor("b", -1.0, 1.0)]
    ds = doe.full_factorial(space, levels=5)
    a, b = ds["a"].values, ds["b"].values
    ds["y1"] = ("run", 5 - 3 * (a - 0.3) ** 2 - 3 * (b - 0.2) ** 2, {"role": "response"})
    ds["y2"] = ("run", 2 + a + 0.37 * b, {"role": "response"})
    s = {"y1": ResponseSurface(order="quadratic").fit(ds, "y1"),
         "y2": ResponseSurface(order="linear").fit(ds, "y2")}
    n, p = np.array([1.0, 0.37]), np.array([0.3, 0.2])
    for t2 in (1.8, 2.0):
        targets = {"y1": (7.0, 0.1), "y2": (t2, 0.01)}
        goals = {k: Target(m) for k, (m, _) in targets.items()}
        exact = p - (n @ p - (t2 - 2)) / (n @ n) * n
        u = calibration_uncertainty(s, targets, n_draws=20, seed=0, goals=goals)
        assert [u.value["a"], u.value["b"]] == pytest.approx(exact, abs=1e-4)
        sol = solve_desirability(s, goals)
        assert [sol.params["a"], sol.params["b"]] == pytest.approx(exact, abs=1e-4)
