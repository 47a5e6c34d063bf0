"""Size and shape distributions of kernels: draws, synthetic scans, models.

A :class:`KernelPopulation` holds means and standard deviations of the three
axes and the volume, a shape mixture and an optional correlation matrix. It
draws kernels (truncated normals), turns them into synthetic scans
(:func:`particles.synthetic_kernel`) and into section-method models
(:func:`particles.section_method`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import trimesh

from dem._validate import check_real, param_error
from particles.section import ConvexModel, section_method
from particles.synthetic import SHAPES, synthetic_kernel

__all__ = ["KernelDraw", "KernelPopulation", "SAMPLE2", "SAMPLE2_SHAPE_MIX"]

#: Shape mixture of maize kernels (paper sec. 2.3.1, ref. 31: 94.72% wedge);
#: the split of the remaining 5% between ellipsoid and irregular is assumed.
SAMPLE2_SHAPE_MIX: dict[str, float] = {"wedge": 0.95, "ellipsoid": 0.03, "irregular": 0.02}

#: Sample 2 (Xianyu-335, 13.9% w.b.), 20 scanned wedge kernels, as (mean, std)
#: in SI units. Source: paper sec. 2.3.1 = graincal/data/kernel_geometry.csv
#: (L 12.56 +- 0.59 mm, W 8.52 +- 0.32 mm, T 4.42 +- 0.19 mm,
#: V 293.52 +- 25.24 mm^3).
SAMPLE2: dict[str, tuple[float, float]] = {
    "length": (12.56e-3, 0.59e-3),
    "width": (8.52e-3, 0.32e-3),
    "thickness": (4.42e-3, 0.19e-3),
    "volume": (293.52e-9, 25.24e-9),
}

_NAMES = ("length", "width", "thickness", "volume")


class KernelDraw(NamedTuple):
    """One drawn kernel: shape family, three axes [m] and volume [m^3]."""

    shape: str
    length: float
    width: float
    thickness: float
    volume: float


def _mean_std(value: object, name: str) -> tuple[float, float]:
    where = "KernelPopulation"
    try:
        mean, std = value  # type: ignore[misc]
    except (TypeError, ValueError):
        raise param_error(name, where, "a (mean, std) pair", value) from None
    return (check_real(mean, name, where, 0.0, math.inf, low_open=True),
            check_real(std, name, where, 0.0, math.inf))


@dataclass(frozen=True)
class KernelPopulation:
    """A population of kernels: axis and volume distributions, shape mixture.

    Parameters
    ----------
    length, width, thickness : (float, float)
        Mean and standard deviation of L, W, T [m]. Defaults: sample 2
        (:data:`SAMPLE2`).
    volume : (float, float)
        Mean and standard deviation of V [m^3].
    shape_mix : dict
        Probability of each shape family (``"wedge"``, ``"ellipsoid"``,
        ``"irregular"``); normalised to sum 1.
    correlation : array_like, optional
        4 x 4 correlation matrix of (L, W, T, V). None (default):
        independent, since the paper gives no correlations (real kernels
        have a V strongly correlated with L W T; pass one if known).
    truncation : float
        Draws are normal, truncated to ``mean +- truncation * std`` and to
        positive values, by redrawing (default 4: the truncated std is
        0.9993 of the nominal one).

    Notes
    -----
    Independent draws give V / (L W T) a spread of about 11% around 0.62
    for sample 2; a wedge of given axes reaches only 0.22 to 0.74 of L W T
    (:func:`particles.synthetic_kernel`), so :meth:`meshes` clips the
    volume of the few draws beyond (about 6% of independent sample-2 draws;
    a warning says how many, and ``mesh.metadata`` holds the draw and a
    ``volume_clipped`` flag).
    """

    length: tuple[float, float] = SAMPLE2["length"]
    width: tuple[float, float] = SAMPLE2["width"]
    thickness: tuple[float, float] = SAMPLE2["thickness"]
    volume: tuple[float, float] = SAMPLE2["volume"]
    shape_mix: dict = field(default_factory=lambda: dict(SAMPLE2_SHAPE_MIX))
    correlation: np.ndarray | None = None
    truncation: float = 4.0

    def __post_init__(self) -> None:
        where = "KernelPopulation"
        for name in _NAMES:
            object.__setattr__(self, name, _mean_std(getattr(self, name), name))
        if not isinstance(self.shape_mix, dict) or not self.shape_mix:
            raise param_error("shape_mix", where, f"a dict of probabilities over {SHAPES}",
                              self.shape_mix)
        mix = {}
        for k, p in self.shape_mix.items():
            if k not in SHAPES:
                raise param_error("shape_mix", where, f"keyed by {SHAPES}", k)
            mix[k] = check_real(p, f"shape_mix[{k!r}]", where, 0.0, math.inf)
        total = sum(mix.values())
        if total <= 0:
            raise param_error("shape_mix", where, "a dict with a positive total", self.shape_mix)
        object.__setattr__(self, "shape_mix", {k: p / total for k, p in mix.items()})
        if self.correlation is not None:
            c = np.asarray(self.correlation, dtype=float)
            ok = (c.shape == (4, 4) and np.all(np.isfinite(c)) and np.allclose(c, c.T)
                  and np.allclose(np.diag(c), 1.0) and np.all(np.abs(c) <= 1.0))
            if ok:
                ok = bool(np.linalg.eigvalsh(c).min() > -1e-12)
            if not ok:
                raise param_error("correlation", where,
                                  "a symmetric positive semi-definite 4 x 4 correlation matrix "
                                  "of (L, W, T, V)", self.correlation)
            object.__setattr__(self, "correlation", c)
        object.__setattr__(self, "truncation",
                           check_real(self.truncation, "truncation", where, 0.0, math.inf,
                                      low_open=True))

    def _values(self, n: int, rng: np.random.Generator) -> np.ndarray:
        mean = np.array([getattr(self, k)[0] for k in _NAMES])
        std = np.array([getattr(self, k)[1] for k in _NAMES])
        corr = np.eye(4) if self.correlation is None else self.correlation
        cov = corr * np.outer(std, std)
        out = np.empty((0, 4))
        while len(out) < n:
            z = rng.multivariate_normal(mean, cov, size=max(2 * (n - len(out)), 16),
                                        method="eigh")
            ok = np.all((np.abs(z - mean) <= self.truncation * std + 0.0) & (z > 0), axis=1)
            out = np.vstack([out, z[ok]])
        return out[:n]

    def sample(self, n: int, seed: int | None = None) -> list[KernelDraw]:
        """Draw kernels.

        Parameters
        ----------
        n : int
            Number of kernels.
        seed : int, optional
            Seed of ``numpy.random.default_rng``.

        Returns
        -------
        list of KernelDraw
            ``(shape, length [m], width [m], thickness [m], volume [m^3])``.
        """
        if not isinstance(n, (int, np.integer)) or n < 0:
            raise param_error("n", "KernelPopulation.sample", "a non-negative integer", n)
        rng = np.random.default_rng(seed)
        shapes = list(self.shape_mix)
        kinds = rng.choice(len(shapes), size=n, p=[self.shape_mix[s] for s in shapes])
        vals = self._values(int(n), rng)
        return [KernelDraw(shapes[k], *map(float, v)) for k, v in zip(kinds, vals)]

    def meshes(self, n: int, seed: int | None = None, **kwargs) -> list[trimesh.Trimesh]:
        """Synthetic scans of ``n`` drawn kernels.

        Parameters
        ----------
        n : int
            Number of kernels.
        seed : int, optional
            Seed of ``numpy.random.default_rng`` (draws and surface bumps).
        **kwargs
            Passed to :func:`particles.synthetic_kernel` (``roughness``,
            ``resolution``, ``n_bumps``).

        Returns
        -------
        list of trimesh.Trimesh
            One mesh per draw, with ``metadata["draw"]`` (the KernelDraw) and
            ``metadata["volume_clipped"]`` (True where the drawn volume was
            out of the shape's reach and the nearest reachable one was used).
        """
        rng = np.random.default_rng(seed)
        draws = self.sample(n, seed=rng.integers(2**63))
        seeds = rng.integers(2**63, size=len(draws))
        out, clipped = [], 0
        for draw, s in zip(draws, seeds):
            kw = dict(shape=draw.shape, length=draw.length, width=draw.width,
                      thickness=draw.thickness, seed=int(s), **kwargs)
            mesh = synthetic_kernel(volume=draw.volume, clip_volume=True, **kw)
            clipped += bool(mesh.metadata["volume_clipped"])
            mesh.metadata["draw"] = draw
            out.append(mesh)
        if clipped:
            warnings.warn(f"{clipped} of {len(draws)} drawn volumes were out of reach of their "
                          "shape at the drawn axes and were clipped to the nearest reachable "
                          "volume (see KernelPopulation notes).", stacklevel=2)
        return out

    def models(self, n: int, array_distance: float = 0.5e-3, seed: int | None = None,
               **kwargs) -> list[ConvexModel]:
        """Section-method models of ``n`` synthetic kernels.

        Parameters
        ----------
        n : int
            Number of kernels.
        array_distance : float
            Spacing of the section planes [m].
        seed : int, optional
            Seed, as in :meth:`meshes`.
        **kwargs
            Passed to :func:`particles.section_method`.

        Returns
        -------
        list of ConvexModel
        """
        return [section_method(m, array_distance, **kwargs) for m in self.meshes(n, seed)]

