"""particles/: the section method (sec. 2.3.1) and the array-distance study (Fig. 5)."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest
import trimesh
from numpy.testing import assert_allclose
from scipy.spatial import cKDTree

import particles
from particles import array_distance_study, fit_polygon, section_method, synthetic_kernel

matplotlib.use("Agg")

KERNEL = synthetic_kernel("wedge", volume=293.52e-9, seed=7)


@pytest.fixture(scope="module")
def model():
    return section_method(KERNEL, array_distance=0.5e-3)


def _max_outside(points: np.ndarray, hull: trimesh.Trimesh) -> float:
    """Largest signed distance of points outside a convex hull (<= 0: all inside) [m]."""
    normals, origins = hull.facets_normal, hull.facets_origin
    if len(normals) == 0:
        normals, origins = hull.face_normals, hull.triangles[:, 0]
    normals = np.vstack([normals, hull.face_normals])
    origins = np.vstack([origins, hull.triangles[:, 0]])
    return float(np.max(np.einsum("ij,kj->ik", points, normals)
                        - np.einsum("ij,ij->i", origins, normals)[None, :], axis=1).max())


def test_model_is_a_convex_polyhedron_in_the_body_frame(model):
    v = model.vertices
    assert isinstance(v, np.ndarray) and v.dtype == np.float64 and v.ndim == 2 and v.shape[1] == 3
    assert v.flags["C_CONTIGUOUS"] and model.faces.dtype == np.int64
    mesh = model.mesh
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert_allclose(mesh.convex_hull.volume, mesh.volume, rtol=1e-10)  # convex
    assert_allclose(mesh.center_mass, 0.0, atol=1e-12)                 # centred
    assert len(trimesh.convex.convex_hull(v).vertices) == len(v)        # no interior points
    assert model.facets == particles.facet_count(mesh) <= len(model.faces)
    # thickness axis is the section normal: model's T along z, L along x
    ext = np.ptp(v, axis=0)
    assert ext[0] > ext[1] > ext[2]
    assert "ConvexModel(array_distance=0.5 mm" in repr(model)


def test_sections_are_spaced_by_the_array_distance(model):
    h = np.array([s.height for s in model.sections])
    assert_allclose(np.diff(h), 0.5e-3, rtol=1e-9)
    assert np.any(np.isclose(h, 0.0, atol=1e-15))  # plane 0 through the centroid
    # every plane inside the kernel, and the next one out would not be
    _, axes, ext = particles.principal_frame(KERNEL)
    z = (KERNEL.vertices - KERNEL.center_mass) @ axes[2]
    assert z.min() < h.min() and h.max() < z.max()
    assert h.min() - 0.5e-3 <= z.min() and h.max() + 0.5e-3 >= z.max()


def test_model_contains_the_contours_within_the_fit_tolerance(model):
    # contour points in the scan's principal frame -> model body frame
    inv = np.linalg.inv(model.transform)
    _, axes, _ = particles.principal_frame(KERNEL)
    for s in model.sections:
        pts = np.vstack(s.contours)
        local = np.column_stack([pts, np.full(len(pts), s.height)])
        world = local @ axes + KERNEL.center_mass
        body = trimesh.transform_points(world, inv)
        assert _max_outside(body, model.mesh) <= model.tolerance
    # the model overlays the scan: each placed vertex is near a contour point or a scan vertex
    placed = trimesh.transform_points(model.vertices, model.transform)
    world = [np.column_stack([np.vstack(s.contours), np.full(sum(map(len, s.contours)),
                                                             s.height)]) @ axes
             + KERNEL.center_mass for s in model.sections]
    dist, _ = cKDTree(np.vstack([*world, KERNEL.vertices])).query(placed)
    assert dist.max() < 0.2e-3


def test_errors_shrink_with_the_array_distance():
    fine = section_method(KERNEL, 0.3e-3)
    coarse = section_method(KERNEL, 1.0e-3)
    assert fine.relative_errors["V"] < coarse.relative_errors["V"]
    assert fine.relative_errors["max_axis"] < coarse.relative_errors["max_axis"] + 1e-3
    assert fine.facets > coarse.facets
    assert len(fine.sections) > len(coarse.sections)


def test_ends_none_loses_thickness_to_the_outermost_planes():
    m = section_method(KERNEL, 0.5e-3, ends="none")
    h = np.array([s.height for s in m.sections])
    # without end points the model's extent along the section normal is h_max - h_min
    assert_allclose(np.ptp(m.vertices[:, 2]), h.max() - h.min(), rtol=1e-9)
    assert m.relative_errors["T"] > section_method(KERNEL, 0.5e-3).relative_errors["T"]


def test_box_is_an_analytic_case():
    # 12 x 8 x 4.2 mm box, d = 0.5 mm: planes at 0, +-0.5, ..., +-2.0 mm; rectangles exactly
    box = trimesh.creation.box([12e-3, 8e-3, 4.2e-3])
    m = section_method(box, 0.5e-3, ends="none")
    assert len(m.sections) == 9
    assert_allclose([m.metrics["L"], m.metrics["W"], m.metrics["T"]], [12e-3, 8e-3, 4e-3],
                    rtol=1e-9)
    assert_allclose(m.metrics["V"], 12e-3 * 8e-3 * 4e-3, rtol=1e-9)
    assert m.facets == 6
    assert_allclose(m.relative_errors["T"], 0.2 / 4.2, rtol=1e-9)


def test_ellipsoid_volume_below_it_by_a_bounded_amount():
    a, b, c = 6e-3, 4e-3, 2.1e-3
    ell = trimesh.creation.icosphere(5).apply_scale([a, b, c])
    d = 0.5e-3
    m = section_method(ell, d, fit="chords", tolerance=1e-7)
    # the model is the hull of points on the convex scan: never larger than it
    assert m.metrics["V"] <= ell.volume * (1 + 1e-12)
    # exact sections of an ellipsoid are similar ellipses; the hull between two planes is a
    # frustum of an elliptic cone and each end a cone to the pole: the analytic value
    z = np.arange(-4, 5) * d
    area = math.pi * a * b * (1 - (z / c) ** 2)
    frusta = sum(d / 3 * (a1 + a2 + math.sqrt(a1 * a2)) for a1, a2 in zip(area[:-1], area[1:]))
    cones = 2 * area[0] * (c - 4 * d) / 3
    v_analytic = frusta + cones
    v_true = 4 / 3 * math.pi * a * b * c
    assert v_analytic < v_true
    # the scan mesh itself is 0.2% below the analytic ellipsoid (chordal facets)
    assert_allclose(m.metrics["V"], v_analytic, rtol=4e-3)
    assert 0.01 < 1 - m.metrics["V"] / ell.volume < 0.06


def test_fit_polygon_on_a_circle():
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    r = 4e-3
    circle = r * np.column_stack([np.cos(t), np.sin(t)])
    tol = 0.05e-3
    chords = fit_polygon(circle, tol, fit="chords")
    lsq = fit_polygon(circle, tol, fit="least_squares")
    area = lambda p: 0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], 1))  # noqa: E731
                               - np.dot(p[:, 1], np.roll(p[:, 0], 1)))
    a_true = math.pi * r * r
    # chords are inscribed (vertices on the circle): area below, by at most ~ tol * perimeter
    assert_allclose(np.linalg.norm(chords, axis=1), r, rtol=1e-9)
    assert a_true * (1 - 2 * tol / r) < area(chords) < a_true
    # least squares lines cut the arcs: the area is kept much better
    assert abs(area(lsq) / a_true - 1) < 0.25 * (1 - area(chords) / a_true)
    for p in (chords, lsq):  # convex, counter-clockwise
        e1, e2 = np.roll(p, -1, axis=0) - p, np.roll(p, -2, axis=0) - np.roll(p, -1, axis=0)
        assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)
    with pytest.raises(ValueError, match="The 'fit' parameter of fit_polygon"):
        fit_polygon(circle, tol, fit="spline")


def test_section_method_errors():
    with pytest.raises(ValueError, match="The 'array_distance' parameter of section_method"):
        section_method(KERNEL, 0.0)
    with pytest.raises(ValueError, match="smaller than the scan's thickness"):
        section_method(KERNEL, 10e-3)
    with pytest.raises(ValueError, match="The 'ends' parameter of section_method"):
        section_method(KERNEL, ends="caps")
    with pytest.raises(particles.MeshError):
        section_method(trimesh.Trimesh(KERNEL.vertices, KERNEL.faces[:-5], process=False))


def test_array_distance_study_dataset_and_plot():
    meshes = [KERNEL, synthetic_kernel("wedge", 12.0e-3, 8.2e-3, 4.3e-3, seed=8)]
    d = (0.3e-3, 0.5e-3, 1.0e-3)
    ds = array_distance_study(meshes, d)
    assert dict(ds.sizes) == {"kernel": 2, "array_distance": 3}
    assert ds["array_distance"].attrs["units"] == "m"
    for v in ("rel_error_L", "rel_error_W", "rel_error_T", "rel_error_V", "max_axis_error"):
        assert ds[v].attrs["units"] == "1"
        assert np.all(ds[v] >= 0)
    direct = section_method(KERNEL, 0.5e-3)
    assert_allclose(float(ds["rel_error_V"].sel(kernel=0, array_distance=0.5e-3)),
                    direct.relative_errors["V"], rtol=1e-12)
    assert int(ds["faces"].sel(kernel=0, array_distance=0.5e-3)) == direct.facets
    assert np.all(ds["faces"].sel(array_distance=0.3e-3) > ds["faces"].sel(array_distance=1e-3))
    assert np.all(ds["source_hull_excess"] > 0)
    ax, ax2 = particles.plot_array_distance_study(ds)
    assert ax.get_xlabel() == "array distance [mm]" and len(ax.lines) == 5
    assert len(particles.PAPER_ARRAY_DISTANCES) == 8
    assert_allclose(particles.PAPER_ARRAY_DISTANCES[2], 0.5e-3)
