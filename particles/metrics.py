"""Shape metrics of a closed particle mesh: three axes, volume, faces.

The three axes follow the paper's definition (sec. 2.3.1, Fig. 3): length L,
width W and thickness T are the extents of the kernel along its principal
axes of inertia, sorted so that L >= W >= T. The section method and the
synthetic scan generator both use :func:`principal_frame` so that a model and
its source are measured in the same way.
"""

from __future__ import annotations

import numpy as np
import trimesh

__all__ = [
    "AXES",
    "facet_count",
    "principal_frame",
    "relative_errors",
    "shape_metrics",
]

#: The three axes in the order of :func:`principal_frame` (longest first).
AXES: tuple[str, str, str] = ("L", "W", "T")


def principal_frame(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, principal axes and extents of a closed mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed, outward-wound mesh [m].

    Returns
    -------
    centroid : numpy.ndarray, shape (3,)
        Volume centroid (centre of mass at uniform density) [m].
    axes : numpy.ndarray, shape (3, 3)
        Rows are unit principal axes of inertia, sorted by decreasing extent
        of the mesh along them (L, W, T), with ``det(axes) = +1``.
    extents : numpy.ndarray, shape (3,)
        Extents (max - min of the vertex projections) along ``axes`` [m].

    Notes
    -----
    The principal axes are the eigenvectors of the inertia tensor about the
    centroid. For a body with two equal moments (e.g. a cylinder) the axes
    inside the degenerate plane are arbitrary, so are the extents there.
    """
    centroid = np.asarray(mesh.center_mass, dtype=float)
    inertia = np.asarray(mesh.moment_inertia, dtype=float)
    _, vectors = np.linalg.eigh(0.5 * (inertia + inertia.T))
    axes = vectors.T
    proj = (np.asarray(mesh.vertices, dtype=float) - centroid) @ axes.T
    extents = proj.max(axis=0) - proj.min(axis=0)
    order = np.argsort(-extents, kind="stable")
    axes, extents = axes[order], extents[order]
    if np.linalg.det(axes) < 0:
        axes[2] = -axes[2]
    return centroid, axes, extents


def facet_count(mesh: trimesh.Trimesh) -> int:
    """Number of planar faces after merging adjacent coplanar triangles.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A triangle mesh.

    Returns
    -------
    int
        ``len(mesh.facets)`` plus the triangles in no facet. A facet is a
        connected group of triangles that trimesh finds coplanar (dihedral
        angle and out-of-plane distance below its numerical tolerance
        ``trimesh.tol``): strict coplanarity, no angular smoothing.
    """
    facets = mesh.facets
    in_facets = int(sum(len(f) for f in facets))
    return int(len(mesh.faces) - in_facets + len(facets))


def shape_metrics(mesh: trimesh.Trimesh) -> dict[str, float | int]:
    """Three axes, volume, surface area, face and vertex counts of a mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed, outward-wound mesh [m] (see :func:`particles.check_mesh`).

    Returns
    -------
    dict
        ``L``, ``W``, ``T``: extents along the principal axes of inertia,
        ``L >= W >= T`` [m]; ``V``: volume [m^3]; ``area``: surface area
        [m^2]; ``faces``: planar facets after merging coplanar triangles
        (:func:`facet_count`); ``triangles``: triangle count; ``vertices``:
        vertex count.
    """
    _, _, extents = principal_frame(mesh)
    return {
        "L": float(extents[0]),
        "W": float(extents[1]),
        "T": float(extents[2]),
        "V": float(mesh.volume),
        "area": float(mesh.area),
        "faces": facet_count(mesh),
        "triangles": int(len(mesh.faces)),
        "vertices": int(len(mesh.vertices)),
    }


def relative_errors(model_mesh: trimesh.Trimesh | dict,
                    source_mesh: trimesh.Trimesh | dict) -> dict[str, float]:
    """Relative errors of a particle model against its source, as in Fig. 5.

    Parameters
    ----------
    model_mesh, source_mesh : trimesh.Trimesh or dict
        Meshes [m], or their :func:`shape_metrics` dicts.

    Returns
    -------
    dict
        ``L``, ``W``, ``T``, ``V``: ``|model - source| / source`` [-];
        ``max_axis``: the largest of the three axis errors [-].
    """
    m = model_mesh if isinstance(model_mesh, dict) else shape_metrics(model_mesh)
    s = source_mesh if isinstance(source_mesh, dict) else shape_metrics(source_mesh)
    out = {k: abs(m[k] - s[k]) / s[k] for k in (*AXES, "V")}
    out["max_axis"] = max(out[k] for k in AXES)
    return out
