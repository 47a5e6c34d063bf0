"""The built-in Numba DEM engine (registered as backend ``"numba"``).

The compiled kernels live in private modules (``_geometry``, ``_laws``,
``_neighbors``, ``_loop``); :class:`NumbaBackend` is the thin Python side.
"""

from dem.engine.backend import NumbaBackend

__all__ = ["NumbaBackend"]
