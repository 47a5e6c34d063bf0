"""Particle materials: Young's modulus of maize from moisture (Eq. 2), properties.

Reference: the paper of ``README.md``, section 2.3.1, Eq. 2 and Table 3
(Eq. 2 is taken by the paper from its ref. 37).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dem._validate import check_real, param_error

__all__ = ["MaterialProperties", "youngs_modulus_from_moisture"]


def youngs_modulus_from_moisture(moisture_wb_percent: float, z: float = 1.0) -> float:
    r"""Young's modulus of maize kernels from their moisture content (Eq. 2).

    .. math:: Y = \exp(6.772 - 0.1096\, m + 0.345\, Z) \quad [\mathrm{MPa}]

    Parameters
    ----------
    moisture_wb_percent : float
        Moisture content m, wet basis [%], in [0, 100).
    z : float
        Kernel-type dummy Z: 0 for dent, 1 for flint kernels (the paper uses
        Z = 1 for the partial-flint Xianyu-335). Values in between are
        accepted as an interpolation, not a published model.

    Returns
    -------
    float
        Young's modulus [Pa].

    Notes
    -----
    At the paper's rounded moisture contents 10.9, 13.9 and 17.2% this gives
    373.3, 268.7 and 187.2 MPa; Table 3 lists 374.93, 269.58 and 186.33 MPa
    (differences -0.43%, -0.33% and +0.47%). Solving Eq. 2 for m gives 10.86,
    13.87 and 17.24% for the Table 3 values, so the table was presumably
    computed from unrounded moisture contents that print as 10.9, 13.9 and
    17.2.
    """
    where = "youngs_modulus_from_moisture"
    m = check_real(moisture_wb_percent, "moisture_wb_percent", where, 0.0, 100.0,
                   high_open=True)
    zz = check_real(z, "z", where, 0.0, 1.0)
    return math.exp(6.772 - 0.1096 * m + 0.345 * zz) * 1e6


@dataclass(frozen=True)
class MaterialProperties:
    """Intrinsic properties of a particle material.

    Parameters
    ----------
    density : float
        Density of the solid [kg m-3] (the particle density, not the bulk
        density of a packing, unless chosen on purpose).
    youngs_modulus : float
        Young's modulus [Pa].
    poisson_ratio : float
        Poisson's ratio [-], in [0, 0.5).
    name : str
        Material key (e.g. ``"maize"``).
    """

    density: float
    youngs_modulus: float
    poisson_ratio: float
    name: str = "maize"

    def __post_init__(self) -> None:
        where = f"MaterialProperties({self.name!r})"
        if not isinstance(self.name, str) or not self.name:
            raise param_error("name", "MaterialProperties", "a non-empty string", self.name)
        object.__setattr__(self, "density", check_real(self.density, "density", where, 0.0,
                                                       math.inf, low_open=True))
        object.__setattr__(self, "youngs_modulus",
                           check_real(self.youngs_modulus, "youngs_modulus", where, 0.0,
                                      math.inf, low_open=True))
        object.__setattr__(self, "poisson_ratio",
                           check_real(self.poisson_ratio, "poisson_ratio", where, 0.0, 0.5,
                                      high_open=True))

    def as_material_kwargs(self) -> dict[str, float | str]:
        """Keyword arguments for ``dem.Material(**kwargs)``.

        Returns
        -------
        dict
            ``name``, ``density`` [kg m-3], ``youngs_modulus`` [Pa],
            ``poisson_ratio`` [-].
        """
        return {"name": self.name, "density": self.density,
                "youngs_modulus": self.youngs_modulus, "poisson_ratio": self.poisson_ratio}
