"""Sphere clumps: a rigid body made of overlapping spheres, fitted to a convex polyhedron.

Engines without convex polyhedra (LAMMPS, most open DEM codes) simulate a non-spherical
grain as a rigid clump of spheres. :func:`fit_clump` fills a convex polyhedron with
``n_spheres`` inscribed spheres chosen greedily to cover the most of its volume (a
maximum-coverage heuristic on a Monte Carlo sample of the hull, in the spirit of the
multi-sphere fits reviewed by Kruggel-Emden et al. 2008, doi:10.1016/j.powtec.2007.07.027):
every sphere lies inside the hull, so the clump never reaches beyond the kernel, and the
spheres are at least ``min_radius_fraction`` of the largest inscribed sphere, so a fit does
not shorten the time step with tiny spheres.

The clump keeps the polyhedron's mass (its :attr:`SphereClump.volume` is the hull's
volume, so a rig fills and feeds the same number of kernels). How the spheres share that
mass is solved for: non-negative least squares on the total mass, the centre of mass and
the six inertia components of the hull, each sphere keeping at least a tenth of an equal
share. (Shared in proportion to sphere volume, the mass crowds the clump's middle: 12
spheres in a maize kernel gave 0.79-0.83 of the hull's principal moments.) The clump's
inertia is that of its sphere masses about their common centre (point masses plus each
sphere's own 2/5 m r^2): what an engine that sums its atoms (LAMMPS ``fix rigid/small``)
simulates; :attr:`SphereClump.inertia_ratio` compares it with the hull's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dem._validate import check_real, param_error
from dem.scene import ParticleTemplate

__all__ = ["SphereClump", "fit_clump"]


@dataclass(frozen=True, eq=False)
class SphereClump(ParticleTemplate):
    """A rigid clump of overlapping spheres.

    Parameters
    ----------
    centers : array_like, shape (k, 3)
        Sphere centres [m] in the body frame. They are shifted here so that the origin
        is the clump's centre of mass (sphere masses in proportion to their volumes).
    radii : array_like, shape (k,)
        Sphere radii [m].
    material : str
        Key of its :class:`~dem.scene.Material`.
    volume : float or None
        Volume that sets the mass [m^3]; None: the union volume of the spheres. A fitted
        clump carries its polyhedron's volume, so that it has the kernel's mass.
    union_volume : float or None
        Volume of the union of the spheres [m^3] (None: estimated here by Monte Carlo).
    weights : array_like, shape (k,), or None
        Each sphere's share of the mass (normalised here); None: in proportion to r^3.
    source : dict
        What it was fitted to (``fit_clump`` records the hull's volume, extents and
        inertia, and the coverage).
    """

    centers: Any
    radii: Any
    material: str
    volume: float | None = None  # type: ignore[assignment]
    union_volume: float | None = None
    weights: Any = None
    source: dict = field(default_factory=dict)
    kind = "clump"

    def __post_init__(self) -> None:
        where = "SphereClump"
        c = np.asarray(self.centers, dtype=float)
        r = np.asarray(self.radii, dtype=float).reshape(-1)
        if c.ndim != 2 or c.shape[1] != 3 or len(c) == 0 or not np.all(np.isfinite(c)):
            raise param_error("centers", where, "a non-empty (k, 3) array of finite "
                              "coordinates [m]", f"array of shape {c.shape}")
        if r.shape != (len(c),) or not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise param_error("radii", where, f"{len(c)} positive finite radii [m]",
                              r.tolist()[:5])
        if not isinstance(self.material, str) or not self.material:
            raise param_error("material", where, "a material name", self.material)
        w = r**3 if self.weights is None else np.asarray(self.weights, float).reshape(-1)
        if w.shape != r.shape or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise param_error("weights", where, f"{len(r)} positive mass shares",
                              w.tolist()[:5])
        w = w / w.sum()
        c = c - (w[:, None] * c).sum(axis=0)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "centers", c)
        object.__setattr__(self, "radii", r)
        if self.union_volume is None:
            object.__setattr__(self, "union_volume", _union_volume(c, r))
        if self.volume is None:
            object.__setattr__(self, "volume", float(self.union_volume))
        check_real(self.volume, "volume", where, 0.0, math.inf, low_open=True)

    def __len__(self) -> int:
        return len(self.radii)

    @property
    def bounding_radius(self) -> float:
        """Centre of mass to the farthest sphere surface [m]."""
        return float(np.max(np.linalg.norm(self.centers, axis=1) + self.radii))

    @property
    def sphere_masses_per_density(self) -> np.ndarray:
        """Mass of each sphere divided by density [m^3]: the volume shared by the weights."""
        return self.volume * self.weights

    def inertia_tensor_per_density(self) -> np.ndarray:
        """Inertia tensor about the centre of mass, body frame, per unit density [m^5]."""
        m = self.sphere_masses_per_density
        c = self.centers
        own = 0.4 * m * self.radii**2
        d2 = np.einsum("ij,ij->i", c, c)
        tensor = np.eye(3) * float((m * d2 + own).sum()) - np.einsum("i,ij,ik->jk", m, c, c)
        return tensor

    def principal_inertia_per_density(self) -> np.ndarray:
        """Principal moments of inertia of the sphere masses, per unit density [m^5]."""
        return np.sort(np.linalg.eigvalsh(self.inertia_tensor_per_density()))

    @property
    def inertia_ratio(self) -> np.ndarray:
        """Principal moments of the clump over those of the fitted hull (NaN unfitted)."""
        hull = self.source.get("hull_principal_inertia_per_density")
        if hull is None:
            return np.full(3, np.nan)
        return self.principal_inertia_per_density() / np.sort(np.asarray(hull, float))

    @property
    def coverage(self) -> float:
        """Fraction of the fitted hull's volume inside the spheres (NaN unfitted)."""
        return float(self.source.get("coverage", math.nan))

    def world_centers(self, position: Any, orientation: Any = (1.0, 0.0, 0.0, 0.0)
                      ) -> np.ndarray:
        """Sphere centres [m] of a clump at ``position`` turned by quaternion (w, x, y, z)."""
        from dem.polyhedron import rotation_matrix

        return np.asarray(position, float) + self.centers @ rotation_matrix(orientation).T

    def __repr__(self) -> str:
        return (f"SphereClump({len(self)} spheres, r {self.radii.min() * 1e3:.2f}-"
                f"{self.radii.max() * 1e3:.2f} mm, material={self.material!r})")


def _union_volume(centers: np.ndarray, radii: np.ndarray, n: int = 40000,
                  seed: int = 0) -> float:
    """Monte Carlo volume of a union of spheres [m^3] (relative error about 1%)."""
    lo = (centers - radii[:, None]).min(axis=0)
    hi = (centers + radii[:, None]).max(axis=0)
    rng = np.random.default_rng(seed)
    p = lo + (hi - lo) * rng.random((n, 3))
    inside = np.zeros(n, bool)
    for c, r in zip(centers, radii):
        inside |= np.einsum("ij,ij->i", p - c, p - c) <= r * r
    return float(np.prod(hi - lo) * inside.mean())


def fit_clump(polyhedron: Any, n_spheres: int = 10, *, min_radius_fraction: float = 0.35,
              samples: int = 6000, candidates: int = 1500, seed: int = 0) -> SphereClump:
    """Fit a clump of ``n_spheres`` inscribed spheres to a convex polyhedron.

    Parameters
    ----------
    polyhedron : dem.Polyhedron
        The particle to represent (body frame: centroid at the origin, principal axes).
    n_spheres : int
        Number of spheres, at least 1.
    min_radius_fraction : float
        Smallest admitted sphere as a fraction of the largest inscribed sphere, in (0, 1].
    samples, candidates : int
        Monte Carlo points inside the hull that measure coverage, and candidate centres.
    seed : int
        Seed of the sampling (the fit is deterministic for a seed).

    Returns
    -------
    SphereClump
        With the hull's volume (so the kernel's mass), its material and, in ``source``,
        the hull's extents and principal inertia, and the covered fraction ``coverage``.
    """
    where = "fit_clump"
    if getattr(polyhedron, "kind", None) != "polyhedron":
        raise param_error("polyhedron", where, "a dem.Polyhedron", polyhedron)
    if isinstance(n_spheres, bool) or not isinstance(n_spheres, (int, np.integer)) \
            or n_spheres < 1:
        raise param_error("n_spheres", where, "a positive int", n_spheres)
    check_real(min_radius_fraction, "min_radius_fraction", where, 0.0, 1.0, low_open=True)
    from scipy.spatial import ConvexHull

    verts = np.asarray(polyhedron.vertices, float)
    eq = ConvexHull(verts).equations            # n . x + d <= 0 inside
    normals, offsets = eq[:, :3], eq[:, 3]
    rng = np.random.default_rng(seed)
    lo, hi = verts.min(axis=0), verts.max(axis=0)

    def inside(n_want: int) -> np.ndarray:
        got: list[np.ndarray] = []
        count = 0
        while count < n_want:
            p = lo + (hi - lo) * rng.random((4 * n_want, 3))
            p = p[np.all(p @ normals.T + offsets <= 0.0, axis=1)]
            got.append(p)
            count += len(p)
        return np.vstack(got)[:n_want]

    pts = inside(samples)
    cand = inside(candidates)
    depth = -(cand @ normals.T + offsets).max(axis=1)      # distance to the nearest face
    r_max = float(depth.max())
    keep = depth >= min_radius_fraction * r_max
    cand, depth = cand[keep], depth[keep]
    # the deepest point as a candidate of its own (the largest inscribed sphere, near it)
    d2 = ((cand[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2)
    covers = d2 <= depth[:, None] ** 2
    covered = np.zeros(len(pts), bool)
    chosen: list[int] = []
    for _ in range(int(n_spheres)):
        gain = (covers & ~covered).sum(axis=1)
        if chosen:
            gain[chosen] = -1
        k = int(np.argmax(gain + 1e-9 * depth))   # ties: the deeper sphere
        if gain[k] <= 0 and chosen:
            break                                  # nothing left to cover
        chosen.append(k)
        covered |= covers[k]
    centers, radii = cand[chosen], depth[chosen]
    hull_inertia = np.asarray(polyhedron.principal_inertia_per_density(), float)
    weights = _inertia_weights(centers, radii, float(polyhedron.volume), hull_inertia)
    source = {
        "hull_volume": float(polyhedron.volume),
        "hull_extents": np.asarray(polyhedron.extents, float).tolist(),
        "hull_principal_inertia_per_density":
            hull_inertia.tolist(),
        "coverage": float(covered.mean()),
        "n_requested": int(n_spheres),
        # where the clump's centre of mass (its origin) lies in the hull's frame [m]
        "origin_in_hull": (weights[:, None] * centers).sum(axis=0).tolist(),
        "seed": int(seed),
    }
    union = float(covered.mean()) * float(polyhedron.volume)
    return SphereClump(centers, radii, polyhedron.material, volume=float(polyhedron.volume),
                       union_volume=union, weights=weights, source=source)


def _inertia_weights(centers: np.ndarray, radii: np.ndarray, volume: float,
                     hull_inertia: np.ndarray, floor: float = 0.1) -> np.ndarray:
    """Mass shares of the spheres that best give the hull's mass, centre and inertia.

    Non-negative least squares on the rows (mass; centre of mass; the six inertia
    components in the body frame, where the hull's tensor is diagonal), each row scaled
    to order one, with every share at least ``floor`` of an equal share.
    """
    from scipy.optimize import nnls

    k = len(radii)
    d2 = np.einsum("ij,ij->i", centers, centers)
    own = 0.4 * radii**2
    cols = []
    for i in range(k):
        c = centers[i]
        t = np.eye(3) * (d2[i] + own[i]) - np.outer(c, c)
        cols.append([1.0, *c, t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]])
    A = np.array(cols).T                                   # (10, k), per unit mass share
    target = np.array([1.0, 0, 0, 0, *(hull_inertia / volume), 0, 0, 0])
    length = float(np.sqrt(hull_inertia.mean() / volume))
    scale = np.array([1.0, *(3 * [1 / length]), *(6 * [1 / length**2])])
    A, target = A * scale[:, None], target * scale
    base = floor / k
    rest, _ = nnls(A, target - A.sum(axis=1) * base)
    w = base + rest
    return w / w.sum()
