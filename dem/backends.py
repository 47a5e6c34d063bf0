"""The backend protocol and the registry of DEM backends.

A backend turns a backend-neutral :class:`~dem.scene.Scene` and a
:class:`~dem.scene.RunSpec` into the raw-run Dataset of :mod:`dem.output`.
Backends register by name; ``"numba"`` is built in; third-party packages add
theirs through the entry-point group ``graincal.backends`` (the entry point
names a Backend class or instance)::

    [project.entry-points."graincal.backends"]
    rocky = "my_package.rocky:RockyBackend"
"""

from __future__ import annotations

from importlib.metadata import entry_points
from typing import Callable, Protocol, runtime_checkable

import xarray as xr

from dem.scene import RunSpec, Scene

__all__ = ["Backend", "SimulationError", "register_backend", "get_backend",
           "available_backends", "run"]

ENTRY_POINT_GROUP = "graincal.backends"


class SimulationError(RuntimeError):
    """A run stopped because it blew up numerically.

    ``partial`` holds the Dataset of what was recorded before the stop;
    ``step`` and ``time`` say when, ``particle`` which particle tripped it.
    """

    def __init__(self, message: str, partial: xr.Dataset | None = None, step: int = -1,
                 time: float = float("nan"), particle: int = -1) -> None:
        super().__init__(message)
        self.partial = partial
        self.step = step
        self.time = time
        self.particle = particle


@runtime_checkable
class Backend(Protocol):
    """What a DEM backend provides."""

    name: str
    #: laws by family that the backend implements, e.g. {"normal": {"hysteretic_linear_spring"}}
    laws: dict

    def run(self, scene: Scene, spec: RunSpec) -> xr.Dataset:
        """Simulate ``scene`` as ``spec`` says; return the raw-run Dataset."""
        ...


_FACTORIES: dict[str, Callable[[], Backend]] = {}
_INSTANCES: dict[str, Backend] = {}
_ENTRY_POINTS_LOADED = False


def register_backend(name: str, factory: Callable[[], Backend] | Backend, *,
                     replace: bool = False) -> None:
    """Register a backend under ``name`` (a class, a factory or an instance)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"The 'name' parameter of register_backend must be a non-empty "
                         f"string. Got {name!r} instead.")
    if name in _FACTORIES and not replace:
        raise ValueError(f"A backend named {name!r} is already registered.")
    if isinstance(factory, type) or not hasattr(factory, "run"):
        _FACTORIES[name] = factory  # a class or a factory function
    else:
        _FACTORIES[name] = lambda f=factory: f  # an instance
    _INSTANCES.pop(name, None)


def _load_entry_points() -> None:
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in _FACTORIES:
            _FACTORIES[ep.name] = lambda ep=ep: _instantiate(ep.load())


def _instantiate(obj):
    return obj() if isinstance(obj, type) else obj


def available_backends() -> list[str]:
    """Names of the registered backends (built-in and from entry points)."""
    _load_entry_points()
    return sorted(_FACTORIES)


def get_backend(name: str) -> Backend:
    """The backend registered as ``name``; an unknown name lists the available ones.

    ``"name:option"`` passes ``option`` to the backend's factory (``"lammps:4"``: four MPI
    ranks); a factory that takes no option refuses one.
    """
    _load_entry_points()
    if not isinstance(name, str):
        raise ValueError(f"The 'name' parameter of get_backend must be a string. Got "
                         f"{name!r} instead.")
    base, sep, option = name.partition(":")
    if sep:
        if base not in _FACTORIES:
            return get_backend(base)    # raises, listing the backends
        if name not in _INSTANCES:
            try:
                _INSTANCES[name] = _instantiate(_FACTORIES[base](option))
            except TypeError:
                raise ValueError(f"The backend {base!r} takes no option; got {name!r}.") \
                    from None
        return _INSTANCES[name]
    if name not in _FACTORIES:
        raise ValueError(
            f"No DEM backend is named {name!r}. Available backends: {available_backends()}. "
            f"Third-party backends register through the entry-point group "
            f"{ENTRY_POINT_GROUP!r}."
        )
    if name not in _INSTANCES:
        _INSTANCES[name] = _instantiate(_FACTORIES[name]())
    return _INSTANCES[name]


def run(scene: Scene, spec: RunSpec, backend: str = "numba") -> xr.Dataset:
    """Simulate ``scene`` with the backend named ``backend``; returns the raw-run Dataset."""
    if not isinstance(scene, Scene):
        raise ValueError(f"The 'scene' parameter of run must be a dem.Scene. Got "
                         f"{type(scene).__name__} instead.")
    if not isinstance(spec, RunSpec):
        raise ValueError(f"The 'spec' parameter of run must be a dem.RunSpec. Got "
                         f"{type(spec).__name__} instead.")
    be = get_backend(backend)
    for family, key in scene.laws.as_attrs().items():
        fam = family.removesuffix("_law")
        if key not in be.laws.get(fam, ()):
            raise ValueError(
                f"The backend {backend!r} does not implement the {fam} law {key!r}; it "
                f"implements {sorted(be.laws.get(fam, ()))}."
            )
    return be.run(scene, spec)
