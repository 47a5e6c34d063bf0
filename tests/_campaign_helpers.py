"""Evaluate functions for tests/test_doe_campaign.py.

They live in a module of their own (not the test module) so that spawned worker
processes import them cheaply, without pytest; every one is picklable.
"""

from __future__ import annotations

import multiprocessing
import os
import time
import uuid
from pathlib import Path

import numpy as np
import xarray as xr

import doe


def design(n_factors: int = 2) -> xr.Dataset:
    """2^k full factorial on friction [1], restitution [1] (and drop height [m])."""
    factors = [
        doe.Factor("friction", 0.2, 0.6, symbol="mu"),
        doe.Factor("restitution", 0.3, 0.7, symbol="e", limits=(0.0, 1.0)),
        doe.Factor("drop_height", 0.05, 0.15, units="m", symbol="h"),
    ][:n_factors]
    return doe.full_factorial(factors)


def aor_deg(friction: float, restitution: float) -> float:
    """The analytic 'angle of repose' [deg] the tests expect."""
    return 20.0 + 40.0 * friction - 10.0 * restitution + 5.0 * friction * restitution


def discharge_s(friction: float, restitution: float) -> float:
    """The analytic 'discharge time' [s]."""
    return 2.0 + 3.0 * friction


def n_bins(friction: float) -> int:
    """Bins of the histogram: 3 at low friction, 5 at high (to test NaN padding)."""
    return 3 if friction < 0.4 else 5


def analytic(point: dict[str, float], seed: int) -> xr.Dataset:
    """Scalar and array responses with units, per-run attrs, and the seed echoed."""
    mu, e = point["friction"], point["restitution"]
    nb = n_bins(mu)
    counts = np.arange(1, nb + 1) * (1 + int(10 * e))
    n_out = 4 if mu < 0.4 else 6
    times = np.linspace(0.0, 1.0 + mu, n_out)  # each run has its own time grid
    return xr.Dataset(
        {
            "aor_deg": ((), aor_deg(mu, e), {"units": "deg", "method": "heap surface fit"}),
            "discharge_s": ((), discharge_s(mu, e), {"units": "s"}),
            "seed_echo": ((), seed, {"units": "1"}),
            "bin_count": ("bin", counts, {"units": "1"}),
            "outflow": ("outflow_time", 0.45 * times / times[-1], {"units": "kg"}),
        },
        coords={
            "bin": ("bin", np.arange(1, nb + 1), {"long_name": "bin number"}),
            "outflow_time": ("outflow_time", times, {"units": "s"}),
        },
        attrs={"backend": "analytic", "preset": "unit-test", "n_particles": 100},
    )


def scalar(point: dict[str, float], seed: int) -> xr.Dataset:
    """Only the scalar analytic response."""
    return xr.Dataset({"aor_deg": ((), aor_deg(point["friction"], point["restitution"]),
                                   {"units": "deg"})})


def _mark(marker_dir: str | os.PathLike, seed: int) -> None:
    Path(marker_dir, f"call_{seed:05d}_{os.getpid()}_{uuid.uuid4().hex[:6]}").touch()


def calls(marker_dir: str | os.PathLike) -> dict[int, int]:
    """Seed -> number of evaluate calls recorded in ``marker_dir``."""
    out: dict[int, int] = {}
    for p in Path(marker_dir).glob("call_*"):
        s = int(p.name.split("_")[1])
        out[s] = out.get(s, 0) + 1
    return out


class Counting:
    """``analytic`` that leaves one marker file per call (counts across processes)."""

    def __init__(self, marker_dir: str | os.PathLike, delay_s: float = 0.0) -> None:
        self.marker_dir = str(marker_dir)
        self.delay_s = delay_s

    def __call__(self, point: dict[str, float], seed: int) -> xr.Dataset:
        _mark(self.marker_dir, seed)
        if self.delay_s:
            time.sleep(self.delay_s)
        return analytic(point, seed)


def failing(point: dict[str, float], seed: int, bad_friction: float = 0.6,
            bad_restitution: float = 0.3) -> xr.Dataset:
    """Raises for one design point, analytic elsewhere."""
    if np.isclose(point["friction"], bad_friction) and np.isclose(point["restitution"], bad_restitution):
        raise RuntimeError(f"solver diverged at friction={point['friction']}")
    return scalar(point, seed)


def no_discharge(point: dict[str, float], seed: int) -> xr.Dataset:
    """At high friction and low restitution the funnel clogs: status 'no_discharge', NaN."""
    ds = scalar(point, seed)
    ds["discharge_s"] = xr.Variable((), 2.0 + 3.0 * point["friction"], {"units": "s"})
    if np.isclose(point["friction"], 0.6) and np.isclose(point["restitution"], 0.3):
        ds["discharge_s"] = xr.Variable((), np.nan, {"units": "s"})
        ds.attrs.update(status="no_discharge", status_reason="nothing left the funnel in 5 s")
    return ds


def crashing(point: dict[str, float], seed: int) -> xr.Dataset:
    """Kills its worker process (as a segfault would) at one point; never kills the parent."""
    if (np.isclose(point["friction"], 0.2) and np.isclose(point["restitution"], 0.7)
            and multiprocessing.parent_process() is not None):
        os._exit(3)
    return scalar(point, seed)


def not_a_dataset(point: dict[str, float], seed: int) -> dict[str, float]:
    return {"aor_deg": 1.0}


def _unpickle_in_parent_only() -> "Unimportable":
    if multiprocessing.parent_process() is not None:
        raise ImportError("the evaluate module cannot be imported in this worker")
    return Unimportable()


class Unimportable:
    """An evaluate that pickles but cannot be unpickled in a worker process (as when its
    module is missing there): every worker that receives it dies."""

    def __reduce__(self):
        return (_unpickle_in_parent_only, ())

    def __call__(self, point: dict[str, float], seed: int) -> xr.Dataset:
        return scalar(point, seed)
