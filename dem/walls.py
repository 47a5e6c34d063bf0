"""Small builders of triangle-mesh walls: a square plate and an open box."""

from __future__ import annotations

import numpy as np

from dem._validate import check_real, check_vector, param_error
from dem.scene import Translation, Wall

__all__ = ["plane_wall", "box_walls"]


def plane_wall(name: str, material: str, center, normal, size: float,
               motion: Translation | None = None, divisions: int = 1) -> Wall:
    """A square plate of side ``size`` [m] centred at ``center``, facing ``normal``.

    ``divisions`` splits each side into that many cells (2 triangles each), so
    contacts on shared edges can be exercised.
    """
    c = check_vector(center, "center", "plane_wall")
    n = check_vector(normal, "normal", "plane_wall")
    if np.linalg.norm(n) == 0:
        raise param_error("normal", "plane_wall", "a non-zero vector", normal)
    n = n / np.linalg.norm(n)
    s = check_real(size, "size", "plane_wall", 0.0, np.inf, low_open=True)
    if not isinstance(divisions, int) or divisions < 1:
        raise param_error("divisions", "plane_wall", "a positive int", divisions)
    helper = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    u = np.linspace(-s / 2, s / 2, divisions + 1)
    verts = np.array([c + a * e1 + b * e2 for b in u for a in u])
    m = divisions + 1
    faces = []
    for j in range(divisions):
        for i in range(divisions):
            v0 = j * m + i
            faces += [[v0, v0 + 1, v0 + m + 1], [v0, v0 + m + 1, v0 + m]]
    faces = np.array(faces)
    # orient triangles so their normal is ``normal``
    a, b, cc = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    if np.dot(np.cross(b - a, cc - a)[0], n) < 0:
        faces = faces[:, ::-1]
    return Wall(name, (verts, faces), material, motion)


def box_walls(lo, hi, material: str, open_top: bool = True, prefix: str = "") -> list[Wall]:
    """Floor and four sides (and a lid unless ``open_top``) of the box ``lo``-``hi`` [m]."""
    lo = check_vector(lo, "lo", "box_walls")
    hi = check_vector(hi, "hi", "box_walls")
    if np.any(hi <= lo):
        raise param_error("hi", "box_walls", "greater than lo on every axis", hi)
    ctr = (lo + hi) / 2
    ext = hi - lo
    walls = []
    specs = [("floor", 2, lo[2], (0, 0, 1)), ("x_lo", 0, lo[0], (1, 0, 0)),
             ("x_hi", 0, hi[0], (-1, 0, 0)), ("y_lo", 1, lo[1], (0, 1, 0)),
             ("y_hi", 1, hi[1], (0, -1, 0))]
    if not open_top:
        specs.append(("lid", 2, hi[2], (0, 0, -1)))
    for name, axis, value, normal in specs:
        c = ctr.copy()
        c[axis] = value
        others = [k for k in range(3) if k != axis]
        size = float(max(ext[others]))
        w = plane_wall(prefix + name, material, c, normal, size)
        # plane_wall makes a square; squash it to the box face
        verts = w.vertices.copy()
        for k in others:
            verts[:, k] = ctr[k] + (verts[:, k] - ctr[k]) * ext[k] / size
        walls.append(Wall(prefix + name, (verts, w.faces), material))
    return walls
