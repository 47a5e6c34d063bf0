"""The raw-run Dataset every backend returns, and its checks.

Dimensions: ``time`` (recorded frames), ``particle`` (every particle the run
can hold, initial ones first, then inlet-fed ones in insertion order of
their schedule), ``xyz``, ``quaternion`` (w, x, y, z), ``wall``; walls are
stored as their t = 0 mesh (``wall_vertices``, ``wall_faces``) plus their
displacement over time. A particle not yet inserted, or removed after leaving
the domain, is NaN in that frame. Polyhedral runs add the templates' body-frame
hulls (``shape_vertices``, ``shape_faces``, dimension ``template``). Units are
in each variable's ``attrs``.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import xarray as xr

from dem._validate import PACKAGE_VERSION

__all__ = ["SCHEMA_VERSION", "run_dataset", "save_run", "load_run"]

SCHEMA_VERSION = "graincal.dem.run/1"


def run_dataset(*, time: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                angular_velocity: np.ndarray, orientation: np.ndarray,
                contact_count: np.ndarray, kinetic_energy: np.ndarray,
                n_active: np.ndarray, radius: np.ndarray, mass: np.ndarray,
                template: np.ndarray, material: list[str], inserted_at: np.ndarray,
                removed_at: np.ndarray, wall_names: list[str], wall_vertices: np.ndarray,
                wall_faces: np.ndarray, wall_of_face: np.ndarray, wall_force: np.ndarray,
                wall_displacement: np.ndarray, variables: tuple[str, ...],
                attrs: Mapping[str, Any],
                shapes: list[tuple[np.ndarray, np.ndarray] | None] | None = None
                ) -> xr.Dataset:
    """Assemble the raw-run Dataset (see the module docstring for its layout).

    ``shapes`` gives, per template index, a polyhedron's body-frame hull
    (vertices [m], triangles) or None for a sphere; stored NaN/-1 padded as
    ``shape_vertices`` and ``shape_faces`` when any template is a polyhedron.
    """
    coords = {
        "time": ("time", np.asarray(time, float), {"units": "s"}),
        "particle": np.arange(len(radius)),
        "xyz": ["x", "y", "z"],
        "quaternion": ["w", "x", "y", "z"],
        "wall": list(wall_names),
    }
    per = {
        "position": (("time", "particle", "xyz"), position, "m", "centre of mass"),
        "velocity": (("time", "particle", "xyz"), velocity, "m s-1", "velocity"),
        "angular_velocity": (("time", "particle", "xyz"), angular_velocity, "rad s-1",
                             "angular velocity (world frame)"),
        "orientation": (("time", "particle", "quaternion"), orientation, "1",
                        "unit quaternion body-to-world"),
        "contact_count": (("time", "particle"), contact_count, "1",
                          "contacts touching the particle (-1: absent)"),
    }
    data = {}
    for name in variables:
        dims, arr, units, desc = per[name]
        data[name] = (dims, arr, {"units": units, "long_name": desc})
    data.update({
        "kinetic_energy": ("time", kinetic_energy, {"units": "J",
                                                    "long_name": "translational + rotational"}),
        "n_active": ("time", n_active, {"units": "1", "long_name": "particles in the domain"}),
        "radius": ("particle", radius, {"units": "m", "long_name": "bounding radius"}),
        "mass": ("particle", mass, {"units": "kg"}),
        "template": ("particle", template, {"units": "1", "long_name": "template index"}),
        "material": ("particle", np.asarray(material, dtype=str)),
        "inserted_at": ("particle", inserted_at, {"units": "s"}),
        "removed_at": ("particle", removed_at, {"units": "s",
                                                "long_name": "time it left the domain"}),
        "wall_vertices": (("wall_vertex", "xyz"), wall_vertices,
                          {"units": "m", "long_name": "wall mesh vertices at t = 0"}),
        "wall_faces": (("wall_face", "corner"), wall_faces, {"units": "1"}),
        "wall_of_face": ("wall_face", wall_of_face, {"units": "1"}),
        "wall_force": (("time", "wall", "xyz"), wall_force,
                       {"units": "N", "long_name": "force of the particles on the wall"}),
        "wall_displacement": (("time", "wall", "xyz"), wall_displacement, {"units": "m"}),
    })
    if shapes is not None and any(sh is not None for sh in shapes):
        nv = max(len(sh[0]) for sh in shapes if sh is not None)
        nf = max(len(sh[1]) for sh in shapes if sh is not None)
        sv = np.full((len(shapes), nv, 3), np.nan)
        sf = np.full((len(shapes), nf, 3), -1, np.int64)
        for t, sh in enumerate(shapes):
            if sh is not None:
                sv[t, :len(sh[0])] = sh[0]
                sf[t, :len(sh[1])] = sh[1]
        data["shape_vertices"] = (("template", "shape_vertex", "xyz"), sv, {
            "units": "m", "long_name": "polyhedron hull vertices in the body frame (NaN: none)"})
        data["shape_faces"] = (("template", "shape_face", "corner"), sf, {
            "units": "1", "long_name": "polyhedron hull triangles (-1: none)"})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update({"schema_version": SCHEMA_VERSION, "package_version": PACKAGE_VERSION})
    ds.attrs.update({k: v for k, v in attrs.items()})
    return ds


def save_run(ds: xr.Dataset, path) -> None:
    """Write a run to netCDF through a temporary name and a rename (never half a file)."""
    import os
    from pathlib import Path

    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    ds.to_netcdf(tmp)
    os.replace(tmp, path)


def load_run(path) -> xr.Dataset:
    """Read a run written by :func:`save_run`, checking its schema."""
    ds = xr.load_dataset(path)
    if ds.attrs.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(f"{path} is not a graincal DEM run (schema_version "
                         f"{ds.attrs.get('schema_version')!r}, expected {SCHEMA_VERSION!r}).")
    return ds
