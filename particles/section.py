"""The section method: a convex polyhedral kernel model from a scan (sec. 2.3.1).

The paper builds its Rocky DEM kernel in four steps (Fig. 4): section planes
through the centroid, equally spaced by the *array distance* along the
thickness axis; the contour line of the scan in each plane; a multi-segment
straight-line fit of each contour, which keeps the model convex; and a
surface through the fitted lines with adjacent faces blended. This module
does the same with trimesh (plane-mesh intersection), shapely (convex hull
and Douglas-Peucker simplification), a total-least-squares line fit per
segment, and qhull (the convex hull of all fitted polygons).

Reference: the paper of ``README.md``, section 2.3.1 and Figs. 4-5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
import trimesh
from shapely.geometry import MultiPoint, Polygon

from dem._validate import check_real, param_error
from particles.mesh import check_mesh
from particles.metrics import principal_frame, relative_errors, shape_metrics

__all__ = ["ConvexModel", "ENDS", "FITS", "Section", "fit_polygon", "section_method"]

#: How the ends beyond the outermost section planes are closed.
ENDS: tuple[str, ...] = ("extreme_points", "none")
#: Straight-line fits of a contour.
FITS: tuple[str, ...] = ("least_squares", "chords")

# The default Douglas-Peucker tolerance, as a fraction of the array distance.
DEFAULT_TOLERANCE_RATIO = 0.1


@dataclass(frozen=True, eq=False)
class Section:
    """One section plane of the section method, in the scan's principal frame.

    Attributes
    ----------
    height : float
        Offset of the plane from the scan's centroid along the thickness
        axis [m] (``k * array_distance``).
    contours : tuple of numpy.ndarray
        Closed contour loops of the scan in the plane, each (n, 2) (x along
        L, y along W) [m].
    polygon : numpy.ndarray
        Vertices of the fitted convex polygon, (k, 2), counter-clockwise [m].
    """

    height: float
    contours: tuple[np.ndarray, ...]
    polygon: np.ndarray


@dataclass(frozen=True, eq=False)
class ConvexModel:
    """A convex polyhedral particle model made by :func:`section_method`.

    Attributes
    ----------
    vertices : numpy.ndarray
        (N, 3) float64 hull vertices [m] in the body frame: origin at the
        model's centroid, axes along the scan's principal axes (x = L,
        y = W, z = T). Pass to ``dem.Polyhedron(model.vertices, ...)``.
    faces : numpy.ndarray
        (M, 3) int64 triangles into ``vertices``, wound outward.
    facets : int
        Number of planar faces after merging coplanar triangles
        (:func:`particles.facet_count`); the face count of Fig. 5.
    mesh : trimesh.Trimesh
        ``vertices`` and ``faces`` as a mesh.
    array_distance : float
        Spacing of the section planes [m].
    tolerance : float
        Douglas-Peucker tolerance of the polygon fit [m].
    fit, ends : str
        The polygon fit and the end closure used.
    sections : tuple of Section
        The section planes, contours and fitted polygons (sorted by height).
    transform : numpy.ndarray
        (4, 4) homogeneous map from the body frame to the scan's frame:
        ``model.mesh.copy().apply_transform(model.transform)`` overlays the
        scan.
    source_metrics, metrics : dict
        :func:`particles.shape_metrics` of the scan and of the model.
    relative_errors : dict
        :func:`particles.relative_errors` of the model against the scan.
    """

    vertices: np.ndarray
    faces: np.ndarray
    facets: int
    mesh: trimesh.Trimesh
    array_distance: float
    tolerance: float
    fit: str
    ends: str
    sections: tuple[Section, ...]
    transform: np.ndarray
    source_metrics: dict = field(repr=False)
    metrics: dict = field(repr=False)
    relative_errors: dict = field(repr=False)

    def __repr__(self) -> str:
        e = self.relative_errors
        return (f"ConvexModel(array_distance={self.array_distance * 1e3:g} mm, "
                f"{len(self.vertices)} vertices, {self.facets} facets, "
                f"max axis error {100 * e['max_axis']:.2f}%, volume error {100 * e['V']:.2f}%)")


def _tls_line(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total-least-squares line through points: (point on line, unit direction)."""
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    return c, vt[0]


def _resample_ring(ring: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along a closed polyline at spacing <= step, and their arc lengths."""
    seg = np.diff(ring, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    s_nodes = np.concatenate([[0.0], np.cumsum(lengths)])
    n = max(int(math.ceil(s_nodes[-1] / step)), 3 * len(ring))
    s = np.linspace(0.0, s_nodes[-1], n, endpoint=False)
    x = np.interp(s, s_nodes, ring[:, 0])
    y = np.interp(s, s_nodes, ring[:, 1])
    return np.column_stack([x, y]), s_nodes


def fit_polygon(points: np.ndarray, tolerance: float, fit: str = "least_squares") -> np.ndarray:
    """Fit a convex multi-segment straight-line polygon to a planar contour.

    Parameters
    ----------
    points : numpy.ndarray
        (n, 2) contour points [m] (one or several loops, any order).
    tolerance : float
        Douglas-Peucker tolerance [m]: the largest distance between the
        contour's convex hull and a chord of the fit.
    fit : {"least_squares", "chords"}
        ``"chords"``: the Douglas-Peucker polygon of the contour's convex
        hull (its vertices lie on the contour, so the polygon is inscribed
        and loses area). ``"least_squares"`` (default): the same breakpoints
        choose the segments, then each segment is a total-least-squares line
        fitted to the hull boundary between its breakpoints (sampled evenly
        in arc length) and the polygon's vertices are where consecutive lines
        meet; the lines cut through the arcs, so the area is kept to first
        order (the fit neither inscribes nor circumscribes the contour).

    Returns
    -------
    numpy.ndarray
        (k, 2) vertices of a convex polygon, counter-clockwise [m]. Fewer
        than three points are returned as they are.

    Notes
    -----
    The convex hull is taken first: the model must be convex, and a subset of
    the vertices of a convex polygon (Douglas-Peucker keeps a subset) is
    convex. For the least-squares fit the convex hull of the line
    intersections is returned, and a vertex whose two lines meet at less
    than 2 degrees (an ill-conditioned intersection) is replaced by its
    breakpoint.
    """
    if fit not in FITS:
        raise param_error("fit", "fit_polygon", f"one of {FITS}", fit)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    hull = MultiPoint(pts).convex_hull
    if not isinstance(hull, Polygon) or hull.area <= 0.0:
        return np.asarray(hull.coords, dtype=float) if hull.geom_type != "Point" else pts[:1]
    hull = shapely.geometry.polygon.orient(hull, sign=1.0)
    ring = np.asarray(hull.exterior.coords, dtype=float)  # closed, CCW
    simple = hull.simplify(tolerance, preserve_topology=False)
    if not isinstance(simple, Polygon) or len(simple.exterior.coords) < 4:
        simple = hull
    simple = shapely.geometry.polygon.orient(simple, sign=1.0)
    kept = np.asarray(simple.exterior.coords, dtype=float)[:-1]
    if fit == "chords" or len(kept) < 3:
        return kept
    # indices of the kept breakpoints along the hull ring
    ring_open = ring[:-1]
    idx = np.array([int(np.argmin(((ring_open - k) ** 2).sum(axis=1))) for k in kept])
    order = np.argsort(idx)
    idx, kept = idx[order], kept[order]
    dense, s_nodes = _resample_ring(ring, tolerance / 4.0)
    s_dense = np.linspace(0.0, s_nodes[-1], len(dense), endpoint=False)
    lines = []
    for a, b in zip(idx, np.roll(idx, -1)):
        sa, sb = s_nodes[a], s_nodes[b]
        if sb <= sa:
            mask = (s_dense >= sa) | (s_dense <= sb)
        else:
            mask = (s_dense >= sa) & (s_dense <= sb)
        seg_pts = np.vstack([dense[mask], ring_open[a], ring_open[b]])
        lines.append(_tls_line(seg_pts))
    verts = []
    for i in range(len(lines)):
        (p1, d1), (p2, d2) = lines[i - 1], lines[i]
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        if abs(cross) < math.sin(math.radians(2.0)):
            verts.append(kept[i])
            continue
        t = ((p2 - p1)[0] * d2[1] - (p2 - p1)[1] * d2[0]) / cross
        verts.append(p1 + t * d1)
    out = MultiPoint(np.asarray(verts)).convex_hull
    out = shapely.geometry.polygon.orient(out, sign=1.0)
    return np.asarray(out.exterior.coords, dtype=float)[:-1]


def section_method(mesh: trimesh.Trimesh, array_distance: float = 0.5e-3,
                   tolerance: float | None = None, fit: str = "least_squares",
                   ends: str = "extreme_points") -> ConvexModel:
    """Build a convex polyhedral kernel model by the paper's section method.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The scan [m]: one closed, outward-wound body (e.g. from
        :func:`particles.read_scan`).
    array_distance : float
        Spacing of the section planes [m] (the paper: 0.3 to 1.0 mm, chose
        0.5 mm).
    tolerance : float, optional
        Douglas-Peucker tolerance of the polygon fit [m]; default
        ``0.1 * array_distance``, so finer sections also get finer polygons
        (both raise the face count as in Fig. 5).
    fit : {"least_squares", "chords"}
        The straight-line fit of each contour (:func:`fit_polygon`).
    ends : {"extreme_points", "none"}
        ``"extreme_points"`` (default) adds the scan's two extreme vertices
        along the thickness axis to the hull, closing each end with a
        pyramid-like cap over the outermost polygon: T is then kept up to the
        small tilt of the model's own principal axes, and the volume of each
        end cap is underestimated (a pyramid instead of a dome). ``"none"``
        uses the sections only: T shrinks by the two gaps between the
        outermost planes and the scan's faces (up to two array distances).

    Returns
    -------
    ConvexModel
        The model, its sections and its errors against the scan.

    Notes
    -----
    - Thickness axis: the principal axis of inertia along which the scan has
      the least extent. Plane 0 passes through the scan's volume centroid,
      the others at ``k * array_distance`` for every integer k whose plane
      cuts the scan (strictly between its extreme vertices).
    - Contours: plane-mesh intersection (``trimesh.Trimesh.section_multiplane``),
      all loops of a plane together.
    - Fit: :func:`fit_polygon` (convex hull of the contour, Douglas-Peucker
      breakpoints, one straight line per segment).
    - Model: the convex hull (qhull) of all fitted polygons' vertices and,
      with ``ends="extreme_points"``, the two extreme points; coplanar
      adjacent triangles count as one face (``facets``), which is the
      paper's "adjacent surfaces were blended" on the flat parts.
    - For a non-convex scan the hull bridges the concavities, so its volume
      exceeds the scan's there; the fit and the ends lose volume. The volume
      error is the net of the two.
    """
    where = "section_method"
    check_mesh(mesh, where)
    d = check_real(array_distance, "array_distance", where, 0.0, math.inf, low_open=True)
    if tolerance is None:
        tol = DEFAULT_TOLERANCE_RATIO * d
    else:
        tol = check_real(tolerance, "tolerance", where, 0.0, math.inf, low_open=True)
    if fit not in FITS:
        raise param_error("fit", where, f"one of {FITS}", fit)
    if ends not in ENDS:
        raise param_error("ends", where, f"one of {ENDS}", ends)

    centroid, axes, extents = principal_frame(mesh)
    if d >= extents[2]:
        raise param_error("array_distance", where,
                          f"smaller than the scan's thickness ({extents[2]:.4g} m)", d)
    local = (np.asarray(mesh.vertices, dtype=float) - centroid) @ axes.T
    zmin, zmax = local[:, 2].min(), local[:, 2].max()
    eps = 1e-9 * extents[2]
    k = np.arange(math.ceil((zmin + eps) / d), math.floor((zmax - eps) / d) + 1)
    heights = k * d
    heights = heights[(heights > zmin + eps) & (heights < zmax - eps)]
    local_mesh = trimesh.Trimesh(local, np.asarray(mesh.faces), process=False)
    paths = local_mesh.section_multiplane(plane_origin=[0.0, 0.0, 0.0],
                                          plane_normal=[0.0, 0.0, 1.0], heights=heights)
    sections: list[Section] = []
    points: list[np.ndarray] = []
    for h, path in zip(heights, paths):
        if path is None or len(path.vertices) == 0:
            continue
        to3d = path.metadata["to_3D"]
        loops = tuple(trimesh.transform_points(np.column_stack([c, np.zeros(len(c))]),
                                               to3d)[:, :2] for c in path.discrete)
        allpts = np.vstack(loops)
        poly = fit_polygon(allpts, tol, fit)
        sections.append(Section(float(h), loops, poly))
        points.append(np.column_stack([poly, np.full(len(poly), h)]))
    if ends == "extreme_points":
        points.append(local[[int(np.argmin(local[:, 2])), int(np.argmax(local[:, 2]))]])
    hull = trimesh.convex.convex_hull(np.vstack(points))
    c_model = np.asarray(hull.center_mass, dtype=float)
    vertices = np.ascontiguousarray(np.asarray(hull.vertices, dtype=np.float64) - c_model)
    faces = np.ascontiguousarray(np.asarray(hull.faces, dtype=np.int64))
    model_mesh = trimesh.Trimesh(vertices, faces, process=False)
    transform = np.eye(4)
    transform[:3, :3] = axes.T
    transform[:3, 3] = axes.T @ c_model + centroid
    source_metrics = shape_metrics(mesh)
    metrics = shape_metrics(model_mesh)
    return ConvexModel(
        vertices=vertices, faces=faces, facets=int(metrics["faces"]), mesh=model_mesh,
        array_distance=d, tolerance=tol, fit=fit, ends=ends, sections=tuple(sections),
        transform=transform, source_metrics=source_metrics, metrics=metrics,
        relative_errors=relative_errors(metrics, source_metrics),
    )
