"""Export a DEM run to ParaView: one ``.vtu`` per recorded frame and a ``.pvd`` index.

:func:`write_vtk` writes, for each recorded frame ``k`` it keeps,

* ``particles_kkkk.vtu`` -- one point (VTK vertex cell) per particle present in
  that frame, with point data ``radius`` [m], ``id`` (the Dataset's particle
  index) and, where the run recorded them, ``velocity`` [m s-1],
  ``angular_velocity`` [rad s-1], ``orientation`` (unit quaternion w, x, y, z)
  and ``contact_count``;
* ``walls_kkkk.vtu`` -- the wall triangles moved to that frame's wall
  displacement, with cell data ``wall`` (index of the wall along the
  Dataset's ``wall`` dimension); not written for a run without walls;

* ``shapes_kkkk.vtu`` -- for runs with convex polyhedra that recorded
  ``orientation``: every polyhedral particle present as its hull's triangles
  placed at its position and orientation, with cell data ``id``;

and ``{prefix}.pvd``, a collection that lists the series by simulated time
[s] (``part="0"``: particles, ``part="1"``: walls, ``part="2"``: shapes).
``kkkk`` is the frame's index in the run's ``time`` dimension, zero-padded to
at least 4 digits.

Viewing in ParaView
-------------------
1. *File > Open* the ``.pvd`` file (not the single ``.vtu`` files) and press
   *Apply*; the time slider then steps through the frames at their real times.
2. Particles are points: select the particles block (the ``.pvd`` opens as a
   multiblock with parts 0 and 1; *Filters > Extract Block* separates them),
   add a *Glyph* filter, choose *Glyph Type* = *Sphere*, *Scale Array* =
   ``radius``, *Scale Factor* = 2 (a unit glyph sphere has diameter 1, so
   this draws each particle at its true size) and *Glyph Mode* = *All Points*.
   Colour by ``velocity`` or ``contact_count``.
3. Colour the walls by ``wall`` to tell them apart.
"""

from __future__ import annotations

import os
import pathlib
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np
import xarray as xr

from dem._validate import param_error
from dem.output import SCHEMA_VERSION
from dem.polyhedron import rotation_matrix

__all__ = ["write_vtk"]

#: Per-particle, per-frame variables copied to the particle files when recorded.
_PARTICLE_FRAME_VARIABLES = ("velocity", "angular_velocity", "orientation", "contact_count")


def write_vtk(run: xr.Dataset, directory: str | os.PathLike, *, every: int = 1,
              prefix: str = "run") -> pathlib.Path:
    """Write a DEM run as ParaView files.

    Per recorded frame, ``particles_XXXX.vtu`` (points) and ``walls_XXXX.vtu``
    (triangles at that frame's wall displacement), and a ``{prefix}.pvd``
    collection indexing both by time [s]. See the module docstring for the
    file contents and how to view them.

    Parameters
    ----------
    run : xarray.Dataset
        A run as returned by :func:`dem.run` or :func:`dem.load_run`; it must
        have recorded ``position`` [m].
    directory : str or os.PathLike
        Folder to write into; created (with its parents) when missing.
        Existing files of the same names are overwritten.
    every : int
        Write every ``every``-th recorded frame (frames 0, every, 2 every, ...).
    prefix : str
        Name of the collection file, ``{prefix}.pvd``.

    Returns
    -------
    pathlib.Path
        Path of the ``.pvd`` file.

    Raises
    ------
    ValueError
        If ``run`` is not a graincal DEM run Dataset (its ``schema_version``
        attribute is not :data:`dem.SCHEMA_VERSION`), has no ``position``, has
        an inconsistent wall mesh, or if ``every`` is not a positive int or
        ``prefix`` is not a non-empty file name.

    Notes
    -----
    Only particles present in a frame (finite position) are written to that
    frame's file; their ``id`` point data keeps them identifiable across
    frames. Wall vertices at frame ``k`` are
    ``wall_vertices + wall_displacement[k, wall of the vertex]`` [m].
    """
    where = "write_vtk"
    if not isinstance(run, xr.Dataset):
        raise param_error("run", where, "an xarray Dataset returned by dem.run",
                          type(run).__name__)
    version = run.attrs.get("schema_version")
    if version != SCHEMA_VERSION:
        raise ValueError(f"The 'run' parameter of {where} must be a graincal DEM run "
                         f"(schema_version {SCHEMA_VERSION!r}). Got a Dataset with "
                         f"schema_version {version!r} instead: it is not a graincal DEM run.")
    if "position" not in run:
        raise ValueError(f"The 'run' parameter of {where} must have recorded 'position' "
                         f"(dem.Output(variables=(\"position\", ...))). Got a run with "
                         f"{sorted(run.data_vars)} instead.")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise param_error("every", where, "a positive int", every)
    if not isinstance(prefix, str) or not prefix or prefix != os.path.basename(prefix) \
            or prefix in (".", ".."):
        raise param_error("prefix", where, "a non-empty file name without folders", prefix)

    out = pathlib.Path(directory)
    out.mkdir(parents=True, exist_ok=True)

    times = np.asarray(run["time"].values, dtype=float)
    frames = range(0, len(times), int(every))
    width = max(4, len(str(max(len(times) - 1, 0))))

    position = _values(run, "position", ("time", "particle", "xyz"))
    radius = np.asarray(run["radius"].transpose("particle").values, dtype=float)
    ids = np.asarray(run["particle"].values)
    extra = {name: _values(run, name, ("time", "particle") + tuple(
        d for d in run[name].dims if d not in ("time", "particle")))
        for name in _PARTICLE_FRAME_VARIABLES if name in run}

    walls = _wall_mesh(run)
    shapes = _shapes(run)

    entries: list[tuple[float, int, str]] = []
    for k in frames:
        pos = position[k]
        keep = np.all(np.isfinite(pos), axis=1)
        point_data = {"radius": radius[keep], "id": ids[keep]}
        for name, arr in extra.items():
            point_data[name] = arr[k][keep]
        n = int(keep.sum())
        mesh = meshio.Mesh(pos[keep], cells=[("vertex", np.arange(n).reshape(n, 1))],
                           point_data=point_data)
        name = f"particles_{k:0{width}d}.vtu"
        _write(out / name, mesh)
        entries.append((float(times[k]), 0, name))

        if walls is not None:
            verts0, faces, wall_of_face, wall_of_vertex, displacement = walls
            verts = verts0.copy()
            moved = wall_of_vertex >= 0
            verts[moved] += displacement[k][wall_of_vertex[moved]]
            mesh = meshio.Mesh(verts, cells=[("triangle", faces)],
                               cell_data={"wall": [wall_of_face]})
            name = f"walls_{k:0{width}d}.vtu"
            _write(out / name, mesh)
            entries.append((float(times[k]), 1, name))

        if shapes is not None:
            verts, faces, template, quat = shapes
            pts, tris, owner = [], [], []
            nbase = 0
            for p in np.flatnonzero(keep):
                t = template[p]
                v = verts[t]
                if v is None:
                    continue
                pts.append(v @ rotation_matrix(quat[k, p]).T + pos[p])
                tris.append(faces[t] + nbase)
                owner.append(np.full(len(faces[t]), ids[p]))
                nbase += len(v)
            if pts:
                mesh = meshio.Mesh(np.vstack(pts), cells=[("triangle", np.vstack(tris))],
                                   cell_data={"id": [np.concatenate(owner)]})
            else:
                mesh = meshio.Mesh(np.zeros((0, 3)), cells=[("triangle",
                                                             np.zeros((0, 3), np.int64))])
            name = f"shapes_{k:0{width}d}.vtu"
            _write(out / name, mesh)
            entries.append((float(times[k]), 2, name))

    pvd = out / f"{prefix}.pvd"
    _write_pvd(pvd, entries)
    return pvd


def _values(run: xr.Dataset, name: str, dims: tuple[str, ...]) -> np.ndarray:
    """``run[name]`` as a NumPy array with its dimensions in the order ``dims``."""
    return np.asarray(run[name].transpose(*dims).values)


def _shapes(run: xr.Dataset):
    """Per template its hull (vertices [m], triangles) or None, the particles' templates and
    orientations; None for a run without polyhedra or without recorded orientations."""
    if "shape_vertices" not in run or "orientation" not in run:
        return None
    sv = _values(run, "shape_vertices", ("template", "shape_vertex", "xyz"))
    sf = _values(run, "shape_faces", ("template", "shape_face", "corner"))
    verts, faces = [], []
    for t in range(sv.shape[0]):
        nv = int(np.isfinite(sv[t, :, 0]).sum())
        verts.append(sv[t, :nv] if nv else None)
        faces.append(sf[t][sf[t, :, 0] >= 0])
    return (verts, faces, np.asarray(run["template"].values, np.int64),
            _values(run, "orientation", ("time", "particle", "quaternion")))


def _wall_mesh(run: xr.Dataset):
    """The run's wall mesh and displacements, or None for a run without walls.

    Returns ``(vertices [m] at t = 0, faces, wall of each face, wall of each
    vertex (-1: in no face), displacement [m] per (time, wall, xyz))``.
    """
    needed = ("wall_vertices", "wall_faces", "wall_of_face", "wall_displacement")
    if any(v not in run for v in needed) or run.sizes.get("wall", 0) == 0 \
            or run.sizes.get("wall_face", 0) == 0:
        return None
    verts = np.asarray(_values(run, "wall_vertices", ("wall_vertex", "xyz")), dtype=float)
    faces = np.asarray(_values(run, "wall_faces", ("wall_face", "corner")), dtype=np.int64)
    wall_of_face = np.asarray(run["wall_of_face"].values, dtype=np.int64)
    displacement = np.asarray(_values(run, "wall_displacement", ("time", "wall", "xyz")),
                              dtype=float)
    n_walls = run.sizes["wall"]
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 \
            or faces.max() >= len(verts):
        raise ValueError(f"The 'run' parameter of write_vtk must have wall_faces indexing "
                         f"its {len(verts)} wall_vertices. Got indices from {faces.min()} to "
                         f"{faces.max()} instead.")
    if wall_of_face.min() < 0 or wall_of_face.max() >= n_walls:
        raise ValueError(f"The 'run' parameter of write_vtk must have wall_of_face in "
                         f"[0, {n_walls - 1}]. Got values from {wall_of_face.min()} to "
                         f"{wall_of_face.max()} instead.")
    wall_of_vertex = np.full(len(verts), -1, dtype=np.int64)
    corner_walls = np.repeat(wall_of_face, 3)
    wall_of_vertex[faces.reshape(-1)] = corner_walls
    if np.any(wall_of_vertex[faces.reshape(-1)] != corner_walls):
        raise ValueError("The 'run' parameter of write_vtk must have each wall vertex in the "
                         "faces of one wall only. Got vertices shared by faces of different "
                         "walls instead.")
    return verts, faces, wall_of_face, wall_of_vertex, displacement


def _write(path: pathlib.Path, mesh: meshio.Mesh) -> None:
    """Write one ``.vtu``; zlib-compressed unless empty (a zero-block zlib header is odd)."""
    compression = "zlib" if len(mesh.points) else None
    meshio.write(path, mesh, file_format="vtu", compression=compression)


def _write_pvd(path: pathlib.Path, entries: list[tuple[float, int, str]]) -> None:
    """Write the ParaView collection, through a temporary name and a rename."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, part, name in entries:
        lines.append(f'    <DataSet timestep="{t!r}" group="" part="{part}" '
                     f"file={quoteattr(name)}/>")
    lines += ["  </Collection>", "</VTKFile>", ""]
    tmp = path.with_name(path.name + ".part")
    tmp.write_text("\n".join(lines), encoding="utf-8")
    os.replace(tmp, path)
