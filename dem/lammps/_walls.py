"""Triangle-mesh walls as LAMMPS regions for ``fix wall/gran/region``.

LAMMPS has no triangle-mesh wall for granular particles; ``fix wall/gran/region`` takes
analytic regions. A :class:`dem.Wall` is recognised as one of

- a **rectangle** (coplanar triangles that tile a rectangle): a thin ``block`` region,
  rotated into the rectangle's plane, with particles outside it (``side out``). Its faces
  lie ``half_thickness`` in front of and behind the mesh plane; its edges and corners are
  exact (LAMMPS finds the nearest point of a block, edges included);
- a **vertical frustum or cylinder** (two horizontal rings of equally many vertices
  around one vertical axis, as :func:`dem.rigs._meshes.frustum` builds): a ``cone`` or
  ``cylinder`` region with open ends, with particles inside it (``side in``). The region's
  radius at each ring is the polygon's face distance (its inscribed circle), which the flat
  faces of the mesh touch; the polygon's corners, up to r (1 - cos(pi / n)) farther out,
  are smoothed away. Particles outside the cone do not feel it (one-sided).

Any other mesh raises a ValueError that names the wall. A wall's :class:`dem.Translation`
becomes the region's ``move`` with an equal-style displacement variable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem.scene import Wall

__all__ = ["RegionWall", "wall_region"]


@dataclass(frozen=True)
class RegionWall:
    """One wall as LAMMPS commands: variables, the region, and how it was read."""

    name: str
    region_id: str
    commands: tuple[str, ...]
    kind: str
    description: str


def _g(x: float) -> str:
    return repr(float(x))


def _motion_commands(wall: Wall, rid: str) -> tuple[list[str], str]:
    """Displacement variables of a translating wall and the region's ``move`` clause."""
    m = wall.motion
    if m is None or not np.any(np.asarray(m.velocity) != 0):
        return [], ""
    cmds, names = [], []
    for axis, v in zip("xyz", m.velocity):
        if v == 0.0:
            names.append("NULL")
            continue
        # clamp(time - start, 0, stop - start) with LAMMPS' logical operators (its min()
        # and max() are reductions over atoms, not math functions)
        t0 = _g(m.start)
        if math.isfinite(m.stop):
            t1 = _g(m.stop)
            tau = (f"((time-{t0})*(time>{t0})*(time<{t1})+"
                   f"{_g(m.stop - m.start)}*(time>={t1}))")
        else:
            tau = f"((time-{t0})*(time>{t0}))"
        var = f"{rid}_d{axis}"
        cmds.append(f'variable        {var} equal "{_g(v)}*{tau}"')
        names.append(f"v_{var}")
    return cmds, " move " + " ".join(names)


def _rotation_axis_angle(R: np.ndarray) -> tuple[np.ndarray, float]:
    """Axis and angle [rad] of a proper rotation matrix."""
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))
    if angle < 1e-12:
        return np.array([0.0, 0.0, 1.0]), 0.0
    if math.pi - angle < 1e-6:
        # a half turn: the axis is the eigenvector of eigenvalue 1
        w, v = np.linalg.eigh((R + R.T) / 2.0)
        return v[:, int(np.argmax(w))], math.pi
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return axis / np.linalg.norm(axis), angle


def _as_rectangle(verts: np.ndarray, faces: np.ndarray, tol: float):
    """(centre, u, v, n, a, b) if the mesh tiles a rectangle in one plane, else None.

    The rectangle's sides are taken along an edge of the first triangle; the mesh tiles
    it when its vertices lie in the plane, inside the rectangle that bounds them, and its
    triangles' areas add up to that rectangle's.
    """
    c0 = verts.mean(axis=0)
    _, s, vt = np.linalg.svd(verts - c0)
    if s[2] > tol * math.sqrt(len(verts)):
        return None
    n = vt[2]
    a_, b_, c_ = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b_ - a_, c_ - a_), axis=1).sum()
    f0 = verts[faces[0]]
    for k in range(3):
        u = f0[(k + 1) % 3] - f0[k]
        u = u - (u @ n) * n
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        pu, pv = verts @ u, verts @ v
        a, b = np.ptp(pu), np.ptp(pv)
        if abs(area - a * b) <= 1e-6 * a * b:
            centre = (pu.min() + a / 2) * u + (pv.min() + b / 2) * v + (c0 @ n) * n
            return centre, u, v, n, a, b
    return None


def _as_frustum(verts: np.ndarray, tol: float):
    """(cx, cy, z_lo, z_hi, r_lo, r_hi, n) of a vertical frustum's two rings, else None."""
    z = verts[:, 2]
    levels = np.unique(np.round(z / tol) * tol)
    if len(levels) != 2:
        return None
    lo = verts[np.abs(z - levels[0]) <= tol]
    hi = verts[np.abs(z - levels[1]) <= tol]
    if len(lo) != len(hi) or len(lo) < 6:
        return None
    axis = lo[:, :2].mean(axis=0)
    if np.linalg.norm(hi[:, :2].mean(axis=0) - axis) > tol:
        return None
    r_lo = np.linalg.norm(lo[:, :2] - axis, axis=1)
    r_hi = np.linalg.norm(hi[:, :2] - axis, axis=1)
    if np.ptp(r_lo) > tol or np.ptp(r_hi) > tol:
        return None
    n = len(lo)
    face = math.cos(math.pi / n)      # the flat faces' distance from the axis per radius
    return (float(axis[0]), float(axis[1]), float(lo[0, 2]), float(hi[0, 2]),
            float(r_lo.mean()) * face, float(r_hi.mean()) * face, n)


def wall_region(wall: Wall, index: int, half_thickness: float) -> RegionWall:
    """The LAMMPS region of ``wall`` (see the module docstring for what is recognised).

    Parameters
    ----------
    wall : dem.Wall
    index : int
        Position of the wall in the scene (names the region ``w{index}``).
    half_thickness : float
        Half the thickness of a rectangle's block [m].

    Raises
    ------
    ValueError
        If the mesh is neither a rectangle nor a vertical frustum or cylinder.
    """
    verts = np.asarray(wall.vertices, float)
    scale = float(np.ptp(verts, axis=0).max())
    tol = 1e-6 * scale
    rid = f"w{index}"
    motion, move = _motion_commands(wall, rid)
    rect = _as_rectangle(verts, np.asarray(wall.faces), tol)
    if rect is not None:
        c, u, v, n, a, b = rect
        R = np.column_stack([u, v, n])
        axis, angle = _rotation_axis_angle(R)
        h = float(half_thickness)
        cmds = motion + [f"variable        {rid}_th equal {_g(angle)}"]
        cmds.append(
            f"region          {rid} block {_g(c[0] - a / 2)} {_g(c[0] + a / 2)} "
            f"{_g(c[1] - b / 2)} {_g(c[1] + b / 2)} {_g(c[2] - h)} {_g(c[2] + h)} side out "
            f"rotate v_{rid}_th {_g(c[0])} {_g(c[1])} {_g(c[2])} {_g(axis[0])} {_g(axis[1])} "
            f"{_g(axis[2])}{move} units box")
        desc = (f"rectangle {a * 1e3:.1f} x {b * 1e3:.1f} mm as a block "
                f"{2 * h * 1e6:.1f} um thick, normal ({n[0]:.3f}, {n[1]:.3f}, {n[2]:.3f})")
        return RegionWall(wall.name, rid, tuple(cmds), "rectangle", desc)
    fr = _as_frustum(verts, tol)
    if fr is not None:
        cx, cy, zl, zh, rl, rh, nseg = fr
        if abs(rl - rh) <= tol:
            body = f"cylinder z {_g(cx)} {_g(cy)} {_g(rl)} {_g(zl)} {_g(zh)}"
            kind = "cylinder"
        else:
            body = f"cone z {_g(cx)} {_g(cy)} {_g(rl)} {_g(rh)} {_g(zl)} {_g(zh)}"
            kind = "cone"
        cmds = motion + [f"region          {rid} {body} open 1 open 2 side in{move} units box"]
        desc = (f"{nseg}-sided frustum as an open {kind}, radius {rl * 1e3:.2f} to "
                f"{rh * 1e3:.2f} mm over z {zl * 1e3:.1f} to {zh * 1e3:.1f} mm, inside only")
        return RegionWall(wall.name, rid, tuple(cmds), kind, desc)
    raise ValueError(
        f"The lammps backend cannot represent the mesh of Wall({wall.name!r}) "
        f"({len(verts)} vertices, {len(wall.faces)} triangles): LAMMPS has no triangle-mesh "
        f"wall for granular particles, and the backend maps only rectangles (four coplanar "
        f"corners) and vertical frustums or cylinders to its regions. Split the wall into "
        f"rectangles, or run it on the numba backend.")
