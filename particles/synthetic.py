"""Synthetic kernel scans: wedge, ellipsoid and irregular maize kernels.

When no 3D scan is at hand, :func:`synthetic_kernel` makes a watertight
triangle mesh with the three axes (and, optionally, the volume) of a real
kernel and a slightly non-convex, seeded surface (bumps and dents of
controlled amplitude), so that the section method has the same kind of work
to do as on a scan.

The maize kernel shapes follow the classification quoted by the paper
(sec. 2.3.1, ref. 31: wedge, ellipsoid and irregular kernels, about 95%
wedge-shaped).
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.optimize import brentq

from dem._validate import check_real, param_error
from particles.metrics import principal_frame

__all__ = ["SHAPES", "synthetic_kernel"]

#: Shape families of :func:`synthetic_kernel`.
SHAPES: tuple[str, ...] = ("wedge", "ellipsoid", "irregular")

# Default fullness exponent q (see synthetic_kernel) when no volume is asked.
_DEFAULT_FULLNESS = {"wedge": 3.2, "ellipsoid": 2.0, "irregular": 2.8}
# Bracket of the fullness exponent searched to match a volume.
_Q_RANGE = (1.15, 12.0)
# Wedge taper of half-width and half-thickness toward the tip (crown at +x).
_WEDGE_TAPER = (0.55, 0.20)
_BUMP_WIDTH = 0.06  # Gaussian width of a bump, as a fraction of W


def _radii(dirs: np.ndarray, q: float, kw: float, kt: float) -> np.ndarray:
    """Solve F(r d) = 1 along unit rays ``dirs`` in normalised coordinates (bisection)."""
    lo = np.zeros(len(dirs))
    hi = np.full(len(dirs), 2.0)
    for _ in range(60):
        r = 0.5 * (lo + hi)
        xi, eta, zeta = (r[:, None] * dirs).T
        s = (0.5 * (1.0 - xi)) ** 2
        tw = 1.0 - kw * s
        tt = 1.0 - kt * s
        cross = ((np.abs(eta) / tw) ** q + (np.abs(zeta) / tt) ** q) ** (1.0 / q)
        f = np.abs(xi) ** q + cross ** q
        inside = f < 1.0
        lo = np.where(inside, r, lo)
        hi = np.where(inside, hi, r)
    return 0.5 * (lo + hi)


class _Recipe:
    """Everything random about one kernel, drawn once so that volume matching is smooth."""

    def __init__(self, shape: str, size: np.ndarray, roughness: float, n_bumps: int,
                 resolution: int, rng: np.random.Generator) -> None:
        self.shape = shape
        self.size = size
        sphere = trimesh.creation.icosphere(subdivisions=resolution)
        self.faces = np.asarray(sphere.faces)
        self.dirs = np.asarray(sphere.vertices, dtype=float)
        self.dirs /= np.linalg.norm(self.dirs, axis=1, keepdims=True)
        half = 0.5 * size
        if shape == "wedge":
            self.kw, self.kt = _WEDGE_TAPER
        elif shape == "ellipsoid":
            self.kw, self.kt = 0.0, 0.0
        else:
            self.kw = float(rng.uniform(-0.2, 0.6))
            self.kt = float(rng.uniform(-0.3, 0.3))
        # Bumps (s > 0) and dents (s < 0): Gaussians on the reference ellipsoid.
        ref = self.dirs * half
        centres = rng.normal(size=(n_bumps, 3))
        centres = centres / np.linalg.norm(centres, axis=1, keepdims=True) * half
        signs = rng.uniform(-1.0, 1.0, size=n_bumps)
        width = _BUMP_WIDTH * size[1]
        if shape == "irregular":
            # plus a few broad lumps: the irregular kernels are not smooth wedges
            extra = rng.normal(size=(4, 3))
            extra = extra / np.linalg.norm(extra, axis=1, keepdims=True) * half
            centres = np.vstack([centres, extra])
            signs = np.concatenate([signs, rng.uniform(-2.5, 2.5, size=4)])
        widths = np.full(len(centres), width)
        if shape == "irregular":
            widths[-4:] = 3.0 * width
        d2 = ((ref[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
        noise = (signs[None, :] * np.exp(-0.5 * d2 / widths[None, :] ** 2)).sum(axis=1)
        peak = np.abs(noise).max() if n_bumps else 0.0
        base = roughness * size[2] * (2.0 if shape == "irregular" else 1.0)
        self.displacement = noise / peak * base if peak > 0 else np.zeros(len(ref))
        # Irregular kernels are also bent and skewed along their length.
        self.bend = (rng.uniform(-0.12, 0.12, size=2) * size[[1, 2]]
                     if shape == "irregular" else np.zeros(2))

    def mesh(self, q: float) -> trimesh.Trimesh:
        half = 0.5 * self.size
        r = _radii(self.dirs, q, self.kw, self.kt)
        pts = r[:, None] * self.dirs * half
        unit = pts / np.linalg.norm(pts, axis=1, keepdims=True)
        pts = pts + self.displacement[:, None] * unit
        if np.any(self.bend):
            xi = pts[:, 0] / half[0]
            pts[:, 1] += self.bend[0] * (xi ** 2 - 1.0 / 3.0)
            pts[:, 2] += self.bend[1] * (xi ** 2 - 1.0 / 3.0)
        pts = _to_principal_size(pts, self.faces, self.size)
        return trimesh.Trimesh(pts, self.faces, process=False)


def _to_principal_size(pts: np.ndarray, faces: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Rotate into the principal frame (centroid at 0) and scale each axis to ``size``."""
    for _ in range(6):
        m = trimesh.Trimesh(pts, faces, process=False)
        centroid, axes, extents = principal_frame(m)
        # keep the orientation of the input: each axis close to +e_i
        for i in range(3):
            if axes[i, i] < 0:
                axes[i] = -axes[i]
        if np.linalg.det(axes) < 0:
            axes[2] = -axes[2]
        pts = (pts - centroid) @ axes.T
        if np.allclose(extents, size, rtol=1e-10, atol=0.0) and np.allclose(
                axes, np.eye(3), atol=1e-10):
            break
        pts = pts * (size / extents)
    centroid = trimesh.Trimesh(pts, faces, process=False).center_mass
    return pts - centroid


def synthetic_kernel(shape: str = "wedge", length: float = 12.56e-3, width: float = 8.52e-3,
                     thickness: float = 4.42e-3, volume: float | None = None,
                     roughness: float = 0.03, seed: int | None = None, resolution: int = 4,
                     n_bumps: int = 40, clip_volume: bool = False) -> trimesh.Trimesh:
    r"""A synthetic, watertight, slightly non-convex kernel scan.

    The defaults are the mean sample-2 kernel of the paper (sec. 2.3.1:
    L = 12.56 mm, W = 8.52 mm, T = 4.42 mm).

    Parameters
    ----------
    shape : {"wedge", "ellipsoid", "irregular"}
        Shape family (see Notes).
    length, width, thickness : float
        Target three axes L >= W >= T [m]: extents along the principal axes of
        inertia, met to rounding (the last step scales each principal axis).
    volume : float, optional
        Target volume [m^3]. Met within 0.5% (in practice 1e-4) by adjusting
        the fullness exponent q; without it q takes a per-shape default
        (wedge 3.2, which gives the sample-2 ratio V / (L W T) = 0.62;
        ellipsoid 2.0; irregular 2.8).
    roughness : float
        Largest radial bump or dent, as a fraction of T [-] (default 0.03,
        0.13 mm on a 4.42 mm kernel; irregular kernels get twice that).
        0 gives a smooth (convex) body.
    seed : int, optional
        Seed of ``numpy.random.default_rng`` for bumps and irregular shapes.
    resolution : int
        Icosphere subdivision level of the surface: 3, 4, 5 give 642, 2562,
        10242 vertices (default 4: mean edge about 0.3 mm on a sample-2
        kernel).
    n_bumps : int
        Number of Gaussian bumps and dents.
    clip_volume : bool
        If True, a volume out of reach gives the nearest reachable volume
        instead of an error (``metadata["volume_clipped"]`` says so).

    Returns
    -------
    trimesh.Trimesh
        Watertight mesh [m], centroid at the origin, principal axes along
        x (L), y (W), z (T); the wedge's crown is at +x. ``metadata`` holds
        ``fullness_exponent`` (q), ``volume_clipped`` and ``shape``.

    Raises
    ------
    ValueError
        For bad parameters, or a volume no fullness exponent in [1.15, 12]
        can reach (the message gives the reachable range).

    Notes
    -----
    In normalised coordinates :math:`(\xi, \eta, \zeta) \in [-1, 1]^3`
    (x, y, z over L/2, W/2, T/2) the body is

    .. math::

        |\xi|^q + \left[\left(\frac{|\eta|}{\tau_w(\xi)}\right)^q
        + \left(\frac{|\zeta|}{\tau_t(\xi)}\right)^q\right] \le 1 ,
        \qquad \tau_{w,t}(\xi) = 1 - k_{w,t} \left(\frac{1 - \xi}{2}\right)^2 ,

    a superellipse of exponent q in every cross-section, with a superellipse
    profile of the same exponent along the length, and a taper toward the
    tip (-x) that is quadratic in the distance from the crown (+x), so the
    crown half is nearly parallel-sided; q = 2 without taper is the
    ellipsoid, larger q is fuller (boxier), smaller q more pointed. At fixed
    L, W, T the wedge's V / (L W T) grows monotonically with q from 0.22
    (q = 1.15) to 0.74 (q = 12); a sample-2 kernel (0.62) has q near 3.2.

    - **wedge** (dent-kernel shape): :math:`k_w = 0.55` (the body at the
      tip end is 45% as wide as at the crown) and :math:`k_t = 0.20`; both
      ends are rounded by the length profile, the tip cap is the narrow end.
      An assumed geometry, not a fit to scans.
    - **ellipsoid**: no taper (q = 2 is the ellipsoid).
    - **irregular**: random tapers :math:`k_w \in [-0.2, 0.6]`,
      :math:`k_t \in [-0.3, 0.3]`, a random bend of the mid-line
      (up to 0.12 W and 0.12 T, parabolic in x), four broad lumps and twice
      the roughness.

    The surface is an icosphere mapped onto the body along rays of the
    reference ellipsoid (a star-shaped body: no self-intersection). Bumps and
    dents are Gaussians of width 0.06 W (0.5 mm on a sample-2 kernel)
    centred at random points of the reference ellipsoid, with random signed
    heights scaled so that the largest radial displacement is
    ``roughness * T``. The mesh is then
    rotated into its principal frame and each principal axis scaled to the
    target extent (this is not a uniform scale and only corrects the few
    per cent that taper, bumps and bend change); the volume is met by the
    fullness exponent, not by scaling.
    """
    where = "synthetic_kernel"
    if shape not in SHAPES:
        raise param_error("shape", where, f"one of {SHAPES}", shape)
    size = np.array([check_real(length, "length", where, 0.0, math.inf, low_open=True),
                     check_real(width, "width", where, 0.0, math.inf, low_open=True),
                     check_real(thickness, "thickness", where, 0.0, math.inf, low_open=True)])
    if not (size[0] > size[1] > size[2]):
        raise param_error("length, width, thickness", where, "strictly decreasing (L > W > T)",
                          tuple(size.tolist()))
    roughness = check_real(roughness, "roughness", where, 0.0, 0.2)
    if not isinstance(resolution, (int, np.integer)) or not 2 <= resolution <= 6:
        raise param_error("resolution", where, "an integer in [2, 6]", resolution)
    if not isinstance(n_bumps, (int, np.integer)) or n_bumps < 0:
        raise param_error("n_bumps", where, "a non-negative integer", n_bumps)
    rng = np.random.default_rng(seed)
    recipe = _Recipe(shape, size, roughness, int(n_bumps), int(resolution), rng)
    if volume is None:
        return _finish(recipe.mesh(_DEFAULT_FULLNESS[shape]), _DEFAULT_FULLNESS[shape], shape,
                       False)
    target = check_real(volume, "volume", where, 0.0, math.inf, low_open=True)
    lo, hi = _Q_RANGE
    m_lo, m_hi = recipe.mesh(lo), recipe.mesh(hi)
    v_lo, v_hi = m_lo.volume, m_hi.volume
    if clip_volume and target < v_lo:
        return _finish(m_lo, lo, shape, True)
    if clip_volume and target > v_hi:
        return _finish(m_hi, hi, shape, True)
    if not v_lo <= target <= v_hi:
        raise param_error(
            "volume", where,
            f"reachable for a {shape} kernel of these axes, i.e. in "
            f"[{v_lo:.4g}, {v_hi:.4g}] m^3 ({v_lo / size.prod():.3f} to "
            f"{v_hi / size.prod():.3f} of L*W*T)", target)
    q = brentq(lambda x: recipe.mesh(x).volume - target, lo, hi, xtol=1e-6, rtol=1e-8)
    return _finish(recipe.mesh(q), q, shape, False)


def _finish(mesh: trimesh.Trimesh, q: float, shape: str, clipped: bool) -> trimesh.Trimesh:
    mesh.metadata.update(fullness_exponent=float(q), shape=shape, volume_clipped=clipped)
    return mesh
