"""Sphere clumps fitted to convex polyhedra (dem.fit_clump): geometry and mass properties."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import dem
from graincal.setup import maize_kernel


@pytest.fixture(scope="module")
def kernel() -> dem.Polyhedron:
    return maize_kernel()


def _box(a: float, b: float, c: float) -> dem.Polyhedron:
    pts = np.array(list(itertools.product((-a / 2, a / 2), (-b / 2, b / 2), (-c / 2, c / 2))))
    return dem.Polyhedron(pts, "maize")


def test_spheres_lie_inside_the_hull(kernel):
    """Every sphere is inscribed: its centre lies at least its radius inside every face
    (centres taken back to the hull's frame), and some sphere touches a face."""
    clump = dem.fit_clump(kernel, 12)
    eq = ConvexHull(kernel.vertices).equations
    centres = clump.centers + np.asarray(clump.source["origin_in_hull"])
    depth = -(centres @ eq[:, :3].T + eq[:, 3]).max(axis=1)
    assert len(clump) == 12
    assert np.all(clump.radii <= depth * (1 + 1e-9))
    assert np.min(depth - clump.radii) < 1e-9


def test_box_clump_uses_the_inscribed_radius():
    """In a 12 x 8 x 4 mm box the largest inscribed sphere has radius 2 mm (half the
    thickness); the fit's spheres are at most that and at least 0.35 of it."""
    clump = dem.fit_clump(_box(12e-3, 8e-3, 4e-3), 6)
    assert clump.radii.max() == pytest.approx(2e-3, rel=0.03)
    assert clump.radii.min() >= 0.35 * 2e-3 * 0.97


def test_clump_keeps_the_kernels_mass_centre_and_near_its_inertia(kernel):
    """Same volume (so mass) as the hull, centre of mass at the origin, and principal
    moments within 8% of the hull's for 16 spheres (the mass shares are solved for; the
    inscribed spheres cannot reach the kernel's thin rim, which caps the smallest moment
    near 0.93 of the hull's however many spheres: 0.886 at 12, 0.927 at 16, 0.930 at 30)."""
    clump = dem.fit_clump(kernel, 16)
    assert clump.volume == pytest.approx(kernel.volume, rel=1e-12)
    assert clump.mass(1306.0) == pytest.approx(kernel.mass(1306.0), rel=1e-12)
    com = (clump.weights[:, None] * clump.centers).sum(axis=0)
    np.testing.assert_allclose(com, 0.0, atol=1e-12)
    np.testing.assert_allclose(clump.inertia_ratio, 1.0, atol=0.08)
    assert clump.weights.sum() == pytest.approx(1.0)
    assert np.all(clump.weights >= 0.1 / 16 * 0.98)     # the floor, after normalising


def test_coverage_grows_with_the_number_of_spheres(kernel):
    """More spheres cover more of the hull (greedy maximum coverage never loses volume),
    and the union never exceeds the hull (inscribed spheres)."""
    cov = [dem.fit_clump(kernel, n).coverage for n in (1, 4, 12)]
    assert cov[0] < cov[1] < cov[2] <= 1.0
    assert cov[2] > 0.6


def test_fit_is_deterministic_for_a_seed(kernel):
    a, b = dem.fit_clump(kernel, 8, seed=3), dem.fit_clump(kernel, 8, seed=3)
    np.testing.assert_array_equal(a.centers, b.centers)
    np.testing.assert_array_equal(a.radii, b.radii)


@pytest.mark.parametrize("bad, match", [
    ({"n_spheres": 0}, "n_spheres"),
    ({"n_spheres": 2.5}, "n_spheres"),
    ({"min_radius_fraction": 0.0}, "min_radius_fraction"),
])
def test_bad_fit_arguments_are_refused(kernel, bad, match):
    kw = {"n_spheres": 8, **bad}
    with pytest.raises(ValueError, match=match):
        dem.fit_clump(kernel, **kw)


def test_fit_needs_a_polyhedron():
    with pytest.raises(ValueError, match="polyhedron"):
        dem.fit_clump(dem.Sphere(1e-3, "maize"), 4)


def test_bad_clump_is_refused():
    with pytest.raises(ValueError, match="radii"):
        dem.SphereClump([[0, 0, 0], [1e-3, 0, 0]], [1e-3, -1e-3], "maize")
    with pytest.raises(ValueError, match="weights"):
        dem.SphereClump([[0, 0, 0]], [1e-3], "maize", weights=[0.0])


def test_numba_backend_refuses_a_clump():
    """Our engine simulates spheres and polyhedra; a clump is for engines without them."""
    clump = dem.SphereClump([[0, 0, 0], [2e-3, 0, 0]], [1.5e-3, 1.5e-3], "m")
    mat = dem.Material("m", 1000.0, 1e7)
    scene = dem.Scene(materials=[mat], interactions=[dem.Interaction("m", "m", 0.5, 0.3, 0.3)],
                      particles=[dem.Particles(clump, [[0, 0, 0]])], gravity=(0, 0, 0))
    with pytest.raises(ValueError, match="numba backend simulates"):
        dem.run(scene, dem.RunSpec(duration=1e-3))
