"""A number-weighted mixture of particle templates, for rigs that fill or feed several shapes."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from dem.scene import ParticleTemplate

__all__ = ["TemplateMix"]


@dataclass(frozen=True, eq=False)
class TemplateMix:
    """Several particle templates of one material in fixed number fractions.

    The rigs accept it wherever they take a template: the funnel fills
    ``round(mass / mean particle mass)`` particles and assigns each lattice
    site a template so that the counts follow ``fractions`` (largest
    remainder); the drop rig feeds each template from its own inlet,
    staggered in time, so that the releases keep the rig's interval.

    Parameters
    ----------
    templates : sequence of dem.ParticleTemplate
        All of the same material.
    fractions : sequence of float
        Number fractions (> 0), normalised here.
    label : str
        What the mixture is, for records (e.g. ``"size sigma=0.15, 5 classes"``).
    """

    templates: Sequence[Any]
    fractions: Sequence[float]
    label: str = "mixture"

    def __post_init__(self) -> None:
        t = tuple(self.templates)
        if not t or not all(isinstance(x, ParticleTemplate) for x in t):
            raise ValueError(f"TemplateMix: 'templates' must be a non-empty sequence of "
                             f"dem particle templates. Got {self.templates!r} instead.")
        mats = {x.material for x in t}
        if len(mats) != 1:
            raise ValueError(f"TemplateMix: every template must be of one material; got {mats}.")
        f = np.asarray(self.fractions, float)
        if f.shape != (len(t),) or not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise ValueError(f"TemplateMix: 'fractions' must be {len(t)} positive finite numbers. "
                             f"Got {self.fractions!r} instead.")
        object.__setattr__(self, "templates", t)
        object.__setattr__(self, "fractions", tuple(float(x) for x in f / f.sum()))

    @property
    def material(self) -> str:
        return self.templates[0].material

    @property
    def volume(self) -> float:
        """Number-weighted mean volume [m^3]."""
        return float(sum(f * t.volume for f, t in zip(self.fractions, self.templates)))

    @property
    def equivalent_diameter(self) -> float:
        """Diameter of the sphere of the mean volume [m]."""
        return (6.0 * self.volume / math.pi) ** (1.0 / 3.0)

    @property
    def bounding_radius(self) -> float:
        """The largest bounding radius of the templates [m]."""
        return float(max(t.bounding_radius for t in self.templates))

    def mass(self, density: float) -> float:
        """Number-weighted mean particle mass [kg] at ``density`` [kg m-3]."""
        return density * self.volume

    def counts(self, n: int) -> np.ndarray:
        """How many of ``n`` particles each template gets (largest remainder)."""
        raw = np.asarray(self.fractions) * n
        c = np.floor(raw).astype(int)
        order = np.argsort(-(raw - c), kind="stable")
        c[order[: n - int(c.sum())]] += 1
        return c

    def assign(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """A random order of template indices with :meth:`counts` of each."""
        idx = np.repeat(np.arange(len(self.templates)), self.counts(n))
        return rng.permutation(idx)

    def __repr__(self) -> str:
        parts = ", ".join(f"{f:.3g} x {t!r} (V={t.volume:.4g})"
                          for f, t in zip(self.fractions, self.templates))
        return f"TemplateMix({self.label}: {parts})"
