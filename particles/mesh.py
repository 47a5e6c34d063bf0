"""Reading and checking scanned particle meshes (STL, PLY, OBJ).

A scan is read with trimesh, converted to metres, repaired where a repair is
safe, and refused with a :class:`MeshError` that names the defect where it is
not: the section method and every volume metric need one closed,
consistently wound body of positive volume.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from dem._validate import param_error

__all__ = ["MeshError", "UNITS", "check_mesh", "open_edge_count", "read_scan", "repair_mesh"]

#: Length units accepted by :func:`read_scan`, as metres per unit.
UNITS: dict[str, float] = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}

_SUFFIXES = (".stl", ".ply", ".obj")


class MeshError(ValueError):
    """A mesh that cannot be used as a particle (open, empty, inverted, several bodies)."""


def open_edge_count(mesh: trimesh.Trimesh) -> int:
    """Number of boundary edges (edges used by one face only) of a mesh."""
    if len(mesh.faces) == 0:
        return 0
    return int(len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)))


def repair_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Repair what can safely be repaired, on a copy.

    Steps, in order: merge coincident vertices, drop duplicate and degenerate
    (zero-area) faces and unreferenced vertices, make the winding consistent
    and the normals outward (``trimesh.repair.fix_normals``), and fill holes
    bounded by three or four edges (``trimesh.repair.fill_holes``). Larger
    holes are left open, so :func:`check_mesh` refuses them: guessing the
    surface over a large gap would invent volume.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Any triangle mesh.

    Returns
    -------
    trimesh.Trimesh
        The repaired copy (the input is not changed).
    """
    m = mesh.copy()
    if len(m.faces) == 0:
        return m
    m.merge_vertices()
    m.update_faces(m.unique_faces())
    m.update_faces(m.nondegenerate_faces())
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        return m
    if not m.is_watertight:
        trimesh.repair.fill_holes(m)
    trimesh.repair.fix_normals(m, multibody=True)
    return m


def check_mesh(mesh: trimesh.Trimesh, where: str = "check_mesh") -> trimesh.Trimesh:
    """Check that a mesh is one closed, outward-wound body of positive volume.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The mesh [m].
    where : str
        Name of the caller, for the error message.

    Returns
    -------
    trimesh.Trimesh
        ``mesh`` itself, unchanged.

    Raises
    ------
    MeshError
        If the mesh is empty, has several bodies, is not watertight (the
        message gives the number of open edges), has an inconsistent winding,
        or has zero or negative volume.
    """
    if not isinstance(mesh, trimesh.Trimesh):
        raise param_error("mesh", where, "a trimesh.Trimesh", type(mesh).__name__)
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise MeshError(f"The mesh given to {where} is empty (no faces).")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError(f"The mesh given to {where} has non-finite vertex coordinates.")
    bodies = mesh.split(only_watertight=False)
    if len(bodies) > 1:
        raise MeshError(
            f"The mesh given to {where} has {len(bodies)} separate bodies; a particle must be "
            "one body. Split it first (mesh.split()) and pass one body at a time."
        )
    n_open = open_edge_count(mesh)
    if n_open:
        raise MeshError(
            f"The mesh given to {where} is not watertight after repair: {n_open} open edges "
            "remain (a hole larger than a quad, or a non-manifold seam). Close the scan in a "
            "mesh editor first."
        )
    if not mesh.is_winding_consistent:
        raise MeshError(f"The mesh given to {where} has an inconsistent face winding.")
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh divides by a zero volume
        volume = float(mesh.volume)
    if not volume > 0.0:
        raise MeshError(
            f"The mesh given to {where} has zero or negative volume ({volume:.6g} m^3): it is "
            "flat or inside out."
        )
    return mesh


def read_scan(path: str | os.PathLike, units: str = "mm", repair: bool = True) -> trimesh.Trimesh:
    """Read a scanned particle (STL, PLY or OBJ) into metres, repaired and checked.

    Parameters
    ----------
    path : str or path-like
        File with a ``.stl``, ``.ply`` or ``.obj`` suffix.
    units : {"mm", "cm", "m"}
        Length unit of the coordinates in the file (STL carries none; 3D
        scanners usually write mm).
    repair : bool
        Apply :func:`repair_mesh` before the checks (default True).

    Returns
    -------
    trimesh.Trimesh
        One closed, outward-wound body in metres, in the file's frame.

    Raises
    ------
    ValueError
        For an unknown unit or suffix.
    FileNotFoundError
        If the file does not exist.
    MeshError
        If the mesh cannot be used (see :func:`check_mesh`).
    """
    where = "read_scan"
    if units not in UNITS:
        raise param_error("units", where, f"one of {sorted(UNITS)}", units)
    p = Path(path)
    if p.suffix.lower() not in _SUFFIXES:
        raise param_error("path", where, f"a file ending in one of {_SUFFIXES}", str(path))
    if not p.is_file():
        raise FileNotFoundError(f"No scan file at {str(p)!r}.")
    try:
        loaded = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:  # trimesh raises assorted errors on corrupt files
        raise MeshError(f"{where} could not read {str(p)!r}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"The file {str(p)!r} given to {where} holds no triangles.")
    mesh = repair_mesh(loaded) if repair else loaded
    mesh.apply_scale(UNITS[units])
    return check_mesh(mesh, f"read_scan({p.name!r})")
