"""Triangle meshes of the rigs' parts: rectangles, frustums, discs (vertices [m], faces)."""

from __future__ import annotations

import numpy as np

__all__ = ["rectangle", "frustum", "disc"]


def rectangle(center, u, v, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """A rectangle of sides ``a`` along unit ``u`` and ``b`` along unit ``v`` [m], two triangles.

    The triangles' normal is ``u x v``.
    """
    c = np.asarray(center, float)
    u = np.asarray(u, float) / np.linalg.norm(u)
    v = np.asarray(v, float) / np.linalg.norm(v)
    verts = np.array([c + sa * a / 2 * u + sb * b / 2 * v
                      for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    return verts, np.array([[0, 1, 2], [0, 2, 3]])


def frustum(r_bottom: float, r_top: float, z_bottom: float, z_top: float,
            segments: int, center=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """The side of a vertical cone frustum (or a cylinder when the radii are equal) [m].

    ``segments`` flat quads (two triangles each) around the axis, so the
    polygonal cross-section is inscribed in the circle of each radius.
    """
    ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    cx, cy = center
    ring = lambda r, z: np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang),  # noqa: E731
                                         np.full(segments, z)])
    verts = np.vstack([ring(r_bottom, z_bottom), ring(r_top, z_top)])
    faces = []
    for i in range(segments):
        j = (i + 1) % segments
        faces += [[i, j, segments + j], [i, segments + j, segments + i]]
    return verts, np.array(faces)


def disc(radius: float, z: float, segments: int, center=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal polygonal disc facing +z (a fan of ``segments`` triangles) [m]."""
    ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    cx, cy = center
    verts = np.vstack([[cx, cy, z], np.column_stack([cx + radius * np.cos(ang),
                                                     cy + radius * np.sin(ang),
                                                     np.full(segments, z)])])
    faces = [[0, 1 + i, 1 + (i + 1) % segments] for i in range(segments)]
    return verts, np.array(faces)
