"""The LAMMPS backend (registered as ``"lammps"``): the same scene on an MPI DEM code.

``dem.run(scene, spec, backend="lammps")`` runs a scene in LAMMPS (``pip install -e
'.[lammps]'``, the PyPI wheel ``lammps[mpi]``); ``backend="lammps:4"`` on 4 MPI ranks.
Kernels become rigid sphere clumps (:func:`dem.fit_clump`), walls analytic regions. See
:mod:`dem.lammps.backend` for the mapping and how it differs from our engine.
"""

from dem.lammps._launch import (LammpsRunError, LammpsUnavailableError, import_lammps,
                                lammps_available)
from dem.lammps.backend import LammpsBackend

__all__ = ["LammpsBackend", "LammpsRunError", "LammpsUnavailableError", "import_lammps",
           "lammps_available"]
