"""Geometry kernels: closest point on a triangle, small vector and quaternion ops (internal)."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from dem.engine._jit import JIT

# closest-point regions of a triangle (a, b, c)
FACE = 0
VERTEX_A, VERTEX_B, VERTEX_C = 1, 2, 3
EDGE_AB, EDGE_BC, EDGE_CA = 4, 5, 6


@nb.njit(**JIT)
def closest_point_triangle(px, py, pz, a, b, c):
    """Closest point of triangle (a, b, c) to p, and the region it lies in.

    Voronoi-region walk of Ericson, *Real-Time Collision Detection* (2005),
    section 5.1.5. Returns ``(qx, qy, qz, region)`` with ``region`` one of
    FACE, VERTEX_A..C, EDGE_AB, EDGE_BC, EDGE_CA.
    """
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    acx, acy, acz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    apx, apy, apz = px - a[0], py - a[1], pz - a[2]
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return a[0], a[1], a[2], VERTEX_A
    bpx, bpy, bpz = px - b[0], py - b[1], pz - b[2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return b[0], b[1], b[2], VERTEX_B
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a[0] + v * abx, a[1] + v * aby, a[2] + v * abz, EDGE_AB
    cpx, cpy, cpz = px - c[0], py - c[1], pz - c[2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return c[0], c[1], c[2], VERTEX_C
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a[0] + w * acx, a[1] + w * acy, a[2] + w * acz, EDGE_CA
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]),
                b[2] + w * (c[2] - b[2]), EDGE_BC)
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return (a[0] + abx * v + acx * w, a[1] + aby * v + acy * w,
            a[2] + abz * v + acz * w, FACE)


@nb.njit(**JIT)
def quat_integrate(q, i, wx, wy, wz, dt):
    """Advance unit quaternion q[i] (w, x, y, z) by world angular velocity w over dt."""
    w0, x0, y0, z0 = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
    h = 0.5 * dt
    # dq = 0.5 * (0, w) (x) q
    w1 = w0 + h * (-wx * x0 - wy * y0 - wz * z0)
    x1 = x0 + h * (wx * w0 + wy * z0 - wz * y0)
    y1 = y0 + h * (-wx * z0 + wy * w0 + wz * x0)
    z1 = z0 + h * (wx * y0 - wy * x0 + wz * w0)
    inv = 1.0 / math.sqrt(w1 * w1 + x1 * x1 + y1 * y1 + z1 * z1)
    q[i, 0] = w1 * inv
    q[i, 1] = x1 * inv
    q[i, 2] = y1 * inv
    q[i, 3] = z1 * inv


def closest_point(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Python entry to :func:`closest_point_triangle`: returns (point (3,), region)."""
    qx, qy, qz, region = closest_point_triangle(float(p[0]), float(p[1]), float(p[2]),
                                                np.asarray(a, float), np.asarray(b, float),
                                                np.asarray(c, float))
    return np.array([qx, qy, qz]), int(region)
