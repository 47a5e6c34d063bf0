"""Validation helpers shared by the scene, the laws and the backends (internal)."""

from __future__ import annotations

import math
from importlib.metadata import PackageNotFoundError, version

import numpy as np

try:
    PACKAGE_VERSION = version("graincal")
except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
    PACKAGE_VERSION = "0+unknown"


def param_error(name: str, where: str, constraint: str, value: object) -> ValueError:
    """The project's one error template for a bad parameter."""
    return ValueError(
        f"The {name!r} parameter of {where} must be {constraint}. Got {value!r} instead."
    )


def check_real(value: object, name: str, where: str, low: float = -math.inf,
               high: float = math.inf, low_open: bool = False,
               high_open: bool = False) -> float:
    """Return ``value`` as a finite float inside the given interval, or raise."""
    lo_b = "(" if low_open else "["
    hi_b = ")" if high_open else "]"
    constraint = f"a finite real number in the range {lo_b}{low:g}, {high:g}{hi_b}"
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise param_error(name, where, constraint, value) from None
    if isinstance(value, bool) or not math.isfinite(x):
        raise param_error(name, where, constraint, value)
    if x < low or x > high or (low_open and x == low) or (high_open and x == high):
        raise param_error(name, where, constraint, value)
    return x


def check_vector(value: object, name: str, where: str, size: int = 3) -> np.ndarray:
    """Return ``value`` as a finite float vector of ``size`` entries, or raise."""
    constraint = f"a sequence of {size} finite real numbers"
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise param_error(name, where, constraint, value) from None
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise param_error(name, where, constraint, value)
    return v


def check_points(value: object, name: str, where: str) -> np.ndarray:
    """Return ``value`` as a finite (n, 3) float array, or raise."""
    constraint = "an (n, 3) array of finite coordinates [m]"
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise param_error(name, where, constraint, value) from None
    if v.ndim == 1 and v.size == 3:
        v = v.reshape(1, 3)
    if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
        shown = value if v.size <= 12 else f"array of shape {v.shape}"
        raise param_error(name, where, constraint, shown)
    return v
