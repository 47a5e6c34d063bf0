"""The array-distance study of the section method (paper Fig. 5).

For each kernel and each array distance, the section-method model is built
and its relative errors on L, W, T and V and its face and vertex counts are
recorded in an xarray Dataset with dimensions ``(kernel, array_distance)``.

Reference: the paper of ``README.md``, section 2.3.1 and Fig. 5.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np
import trimesh
import xarray as xr

from dem._validate import param_error
from particles.section import section_method

__all__ = ["PAPER_ARRAY_DISTANCES", "PAPER_ACCURACY", "array_distance_study",
           "plot_array_distance_study"]

#: The paper's array distances, 0.3 to 1.0 mm in steps of 0.1 mm [m].
PAPER_ARRAY_DISTANCES: tuple[float, ...] = tuple(round(0.1 * k, 1) * 1e-3 for k in range(3, 11))

#: The paper's errors of its chosen 0.5 mm model (sec. 2.3.1): the largest
#: relative error of the three axes and that of the volume [-].
PAPER_ACCURACY: dict[str, float] = {"array_distance": 0.5e-3, "max_axis": 0.0381, "V": 0.0048}


def array_distance_study(meshes: Sequence[trimesh.Trimesh] | trimesh.Trimesh,
                         distances: Iterable[float] = PAPER_ARRAY_DISTANCES,
                         **section_kwargs) -> xr.Dataset:
    """Section-method models of each kernel at each array distance (Fig. 5).

    Parameters
    ----------
    meshes : sequence of trimesh.Trimesh
        Kernel scans [m] (one mesh is taken as a list of one).
    distances : iterable of float
        Array distances [m] (default: the paper's 0.3 to 1.0 mm).
    **section_kwargs
        Passed to :func:`particles.section_method` (``tolerance``, ``fit``,
        ``ends``).

    Returns
    -------
    xarray.Dataset
        Dimensions ``kernel`` and ``array_distance`` (coordinate in m).
        Variables ``rel_error_L``, ``rel_error_W``, ``rel_error_T``,
        ``rel_error_V``, ``max_axis_error`` [1], ``faces`` (merged planar
        facets), ``vertices``, ``sections`` (number of section planes) [1],
        and per kernel the scan's ``source_L``, ``source_W``, ``source_T`` [m],
        ``source_V`` [m^3] and ``source_hull_excess`` (convex-hull volume over
        scan volume, minus 1) [1].
    """
    if isinstance(meshes, trimesh.Trimesh):
        meshes = [meshes]
    meshes = list(meshes)
    if not meshes:
        raise param_error("meshes", "array_distance_study", "a non-empty sequence of meshes",
                          meshes)
    d = np.asarray([float(x) for x in distances], dtype=float)
    if d.size == 0 or np.any(~np.isfinite(d)) or np.any(d <= 0):
        raise param_error("distances", "array_distance_study",
                          "a non-empty sequence of positive lengths [m]", list(d))
    names = ("L", "W", "T", "V", "max_axis")
    err = {k: np.empty((len(meshes), d.size)) for k in names}
    faces = np.empty((len(meshes), d.size), dtype=np.int64)
    verts = np.empty_like(faces)
    nsec = np.empty_like(faces)
    src = {k: np.empty(len(meshes)) for k in ("L", "W", "T", "V")}
    excess = np.empty(len(meshes))
    for i, mesh in enumerate(meshes):
        for j, dist in enumerate(d):
            model = section_method(mesh, dist, **section_kwargs)
            for k in names:
                err[k][i, j] = model.relative_errors[k]
            faces[i, j] = model.facets
            verts[i, j] = len(model.vertices)
            nsec[i, j] = len(model.sections)
        for k in src:
            src[k][i] = model.source_metrics[k]
        excess[i] = mesh.convex_hull.volume / mesh.volume - 1.0
    dims = ("kernel", "array_distance")
    ds = xr.Dataset(coords={"kernel": np.arange(len(meshes)),
                            "array_distance": ("array_distance", d, {"units": "m"})})
    for k in ("L", "W", "T", "V"):
        ds[f"rel_error_{k}"] = (dims, err[k], {
            "units": "1", "long_name": f"relative error of {k}: |model - scan| / scan"})
    ds["max_axis_error"] = (dims, err["max_axis"], {
        "units": "1", "long_name": "largest relative error of L, W, T"})
    ds["faces"] = (dims, faces, {"units": "1", "long_name": "planar faces (merged facets)"})
    ds["vertices"] = (dims, verts, {"units": "1", "long_name": "model vertices"})
    ds["sections"] = (dims, nsec, {"units": "1", "long_name": "section planes"})
    for k in ("L", "W", "T"):
        ds[f"source_{k}"] = ("kernel", src[k], {"units": "m"})
    ds["source_V"] = ("kernel", src["V"], {"units": "m^3"})
    ds["source_hull_excess"] = ("kernel", excess, {
        "units": "1", "long_name": "convex hull volume / scan volume - 1"})
    ds.attrs.update({
        "title": "Section-method array-distance study (paper Fig. 5)",
        "section_kwargs": repr(section_kwargs),
    })
    return ds


def plot_array_distance_study(ds: xr.Dataset, ax=None):
    """Plot a study like Fig. 5: mean errors [%] and face count vs array distance.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`array_distance_study`.
    ax : matplotlib.axes.Axes, optional
        Axes for the errors (a new figure if None); the face count goes on a
        twin axis on the right.

    Returns
    -------
    (matplotlib.axes.Axes, matplotlib.axes.Axes)
        The error axes and the face-count axes. Lines are means over the
        kernels, the shaded bands their min-max range.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4))
    x = ds["array_distance"].values * 1e3
    for var, label in (("rel_error_L", "L"), ("rel_error_W", "W"), ("rel_error_T", "T"),
                       ("rel_error_V", "V"), ("max_axis_error", "max of L, W, T")):
        v = 100.0 * ds[var]
        line, = ax.plot(x, v.mean("kernel"), marker="o", label=label,
                        ls="--" if var == "max_axis_error" else "-")
        if ds.sizes["kernel"] > 1:
            ax.fill_between(x, v.min("kernel"), v.max("kernel"), color=line.get_color(),
                            alpha=0.12)
    ax.set_xlabel("array distance [mm]")
    ax.set_ylabel("relative error [%]")
    ax2 = ax.twinx()
    ax2.plot(x, ds["faces"].mean("kernel"), color="k", marker="s", label="faces")
    ax2.set_ylabel("faces (mean)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize="small")
    ax.set_title(f"Section method on {ds.sizes['kernel']} kernels")
    return ax, ax2
