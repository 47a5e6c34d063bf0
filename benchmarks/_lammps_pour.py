"""LAMMPS half of the sphere-pour benchmark.

Runs the pour scene of ``benchmarks/sphere_pour.py`` (monodisperse spheres settling under
gravity in an open-topped box) in LAMMPS with its classic linear spring-dashpot model
(``pair_style gran/hooke/history`` + ``fix wall/gran granular hooke``) and reports
LAMMPS's own loop time as throughput in particle-steps per second.

LAMMPS comes from the ``bench`` extra (``pip install -e '.[bench]'``, i.e. the PyPI wheel
``lammps[mpi]``, which ships the ``lmp`` executable inside the ``lammps`` package and an
MPICH runtime with ``mpiexec`` in the environment's ``bin/``). Each run is a subprocess
``mpiexec -n RANKS <site-packages>/lammps/lmp -in in.pour ...`` with one OpenMP thread per
rank; the input script, the data file and the log are written to the caller's work folder.

Contact model for particle pairs (LAMMPS docs, ``pair_style gran``; checked in
``pair_gran_hooke_history.cpp``)::

    F_n = k_n * delta - m_eff * gamma_n * v_n,      m_eff = m_i m_j / (m_i + m_j)
    F_t = -(k_t * Delta_s_t + m_eff * gamma_t * v_t), |F_t| <= mu |F_n|

``gamma_n`` is in [1/s]. For a head-on impact the overlap obeys
``m_eff x'' + m_eff gamma_n x' + k_n x = 0``, so the damping ratio is
``zeta = gamma_n / (2 sqrt(k_n / m_eff))`` and the restitution ``e = exp(-pi zeta / sqrt(1 -
zeta^2))``; inverting gives ``zeta = -ln(e) / sqrt(pi^2 + ln(e)^2)`` and
``gamma_n = 2 zeta sqrt(k_n / m_eff)``. Tangential damping is switched off (``gamma_t = 0``,
``dampflag = 0``). ``fix wall/gran`` uses ``m_eff = m`` (the particle's own mass) with the
same ``gamma_n``, so with identical parameters a particle-wall impact is more strongly damped
than a particle-particle one (``zeta_wall = sqrt(2) zeta``); :func:`measure_restitution`
measures both.

Walls use ``fix wall/gran granular hooke kn gamma_n tangential linear_history kt 0 mu damping
mass_velocity``, the same physics as ``hooke/history``. The classic ``wall/gran
hooke/history`` of this build (22 Jul 2025, Update 4) applies far too little wall friction.
Three checks show it:
- A sphere given 0.5 m/s of slip on the floor should roll at 5/7 v0 after
  2 v0 / (7 mu g) = 0.029 s. It only reaches rolling after about 0.065 s, and then oscillates.
- On a floor tilted 30 degrees with mu = 0.1, v at 0.1 s should be 0.4055 m/s. It is 0.4518.
- The pour settles 0.8 mm denser than ours at mu = 0.5.

The ``granular`` wall matches the analytic answers and our engine to 4 digits. With it, the
mean bed height agrees with ours within 0.1 mm at mu = 0, 0.2 and 0.5.

Run this file to time the demo scene with 1 and 2 ranks::

    python benchmarks/_lammps_pour.py [STEPS] [--workdir DIR]
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from dem.lammps._launch import (LammpsRunError, LammpsUnavailableError,  # noqa: E402,F401
                                find_launcher, lammps_available, run_lammps)


_REQUIRED_KEYS = (
    "positions",
    "diameter",
    "density",
    "kn",
    "kt",
    "restitution",
    "friction",
    "dt",
    "steps",
    "gravity",
    "box",
)

_LOOP_RE = re.compile(
    r"^Loop time of (?P<wall>\S+) on (?P<procs>\d+) procs for (?P<steps>\d+) steps"
    r" with (?P<atoms>\d+) atoms",
    re.MULTILINE,
)
_VERSION_RE = re.compile(r"^LAMMPS \((?P<version>[^)]*)\)", re.MULTILINE)
_RESULT_RE = re.compile(r"^GRAINCAL_RESULT (?P<body>.*)$", re.MULTILINE)


# Finding LAMMPS and MPI, and running it: the backend's launcher (dem.lammps._launch), which
# also puts the wheel's libmpi.so.12 on the subprocess's library path
_find_launcher = find_launcher


# --------------------------------------------------------------------------------------------
# Contact parameters
# --------------------------------------------------------------------------------------------


def sphere_mass(diameter: float, density: float) -> float:
    """Mass of a solid sphere.

    Parameters
    ----------
    diameter : float
        Sphere diameter [m].
    density : float
        Material density [kg/m^3].

    Returns
    -------
    float
        Mass [kg].
    """
    return density * math.pi * diameter**3 / 6.0


def damping_ratio(restitution: float) -> float:
    """Damping ratio of a linear spring-dashpot contact with the given restitution.

    Parameters
    ----------
    restitution : float
        Normal coefficient of restitution e, 0 < e < 1 [-].

    Returns
    -------
    float
        ``beta = -ln(e) / sqrt(pi^2 + ln(e)^2)`` [-].
    """
    if not 0.0 < restitution < 1.0:
        raise ValueError(
            f"restitution must lie strictly between 0 and 1, got {restitution!r} "
            "(LAMMPS' wall model divides gamma_t by gamma_n, so e = 1 is not supported)"
        )
    log_e = math.log(restitution)
    return -log_e / math.sqrt(math.pi**2 + log_e**2)


def normal_damping(kn: float, mass_eff: float, restitution: float) -> float:
    """LAMMPS ``gamma_n`` that gives ``restitution`` for a contact of effective mass ``mass_eff``.

    Parameters
    ----------
    kn : float
        Normal spring stiffness [N/m].
    mass_eff : float
        Effective mass of the contact [kg]; m/2 for two equal spheres, m for a sphere on a wall.
    restitution : float
        Target normal coefficient of restitution [-].

    Returns
    -------
    float
        ``gamma_n = 2 beta sqrt(kn / mass_eff)`` [1/s], as ``pair_style gran/hooke/history``
        expects it (the damping force is ``m_eff * gamma_n * v_n``).
    """
    return 2.0 * damping_ratio(restitution) * math.sqrt(kn / mass_eff)


# --------------------------------------------------------------------------------------------
# Input files
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Scene:
    """Validated pour scene (SI units throughout)."""

    positions: np.ndarray
    diameter: float
    density: float
    kn: float
    kt: float
    restitution: float
    wall_restitution: float | None
    friction: float
    dt: float
    steps: int
    gravity: float
    walls: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]

    @property
    def mass(self) -> float:
        """Particle mass [kg]."""
        return sphere_mass(self.diameter, self.density)


def _scene_from_spec(spec: Mapping[str, Any]) -> _Scene:
    """Check ``spec`` and convert it to a :class:`_Scene`.

    Raises
    ------
    KeyError
        If a required key is missing.
    ValueError
        If a value is out of range or a particle lies outside the walls.
    """
    missing = [key for key in _REQUIRED_KEYS if key not in spec]
    if missing:
        raise KeyError(f"pour spec lacks {', '.join(missing)} (needs {', '.join(_REQUIRED_KEYS)})")
    positions = np.ascontiguousarray(spec["positions"], dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 3 or positions.shape[0] == 0:
        raise ValueError(
            f"spec['positions'] must have shape (N, 3) with N > 0, got {positions.shape}"
        )
    if not np.all(np.isfinite(positions)):
        raise ValueError("spec['positions'] contains NaN or infinite values")
    try:
        (xlo, xhi), (ylo, yhi), (zlo, zhi) = spec["box"]
    except (TypeError, ValueError) as exc:
        raise ValueError("spec['box'] must be ((xlo, xhi), (ylo, yhi), (zlo, zhi)) [m]") from exc
    walls = ((float(xlo), float(xhi)), (float(ylo), float(yhi)), (float(zlo), float(zhi)))
    for axis, (lo, hi) in zip("xyz", walls):
        if not lo < hi:
            raise ValueError(f"spec['box'] {axis} range must have lo < hi, got ({lo}, {hi})")
    for axis, (lo, hi) in enumerate(walls):
        outside = (positions[:, axis] <= lo) | (positions[:, axis] >= hi)
        if np.any(outside):
            raise ValueError(
                f"{int(outside.sum())} particle centres lie outside the box along "
                f"{'xyz'[axis]} ({lo}, {hi}) [m]; move them inside the walls"
            )
    wall_restitution = spec.get("wall_restitution")
    scene = _Scene(
        positions=positions,
        diameter=float(spec["diameter"]),
        density=float(spec["density"]),
        kn=float(spec["kn"]),
        kt=float(spec["kt"]),
        restitution=float(spec["restitution"]),
        wall_restitution=None if wall_restitution is None else float(wall_restitution),
        friction=float(spec["friction"]),
        dt=float(spec["dt"]),
        steps=int(spec["steps"]),
        gravity=float(spec["gravity"]),
        walls=walls,
    )
    for name in ("diameter", "density", "kn", "dt"):
        if not getattr(scene, name) > 0.0:
            raise ValueError(f"spec['{name}'] must be positive, got {getattr(scene, name)!r}")
    if scene.kt < 0.0 or scene.friction < 0.0 or scene.gravity < 0.0:
        raise ValueError("spec['kt'], spec['friction'] and spec['gravity'] must be non-negative")
    if scene.steps < 1:
        raise ValueError(f"spec['steps'] must be at least 1, got {scene.steps}")
    damping_ratio(scene.restitution)
    if scene.wall_restitution is not None:
        damping_ratio(scene.wall_restitution)
    return scene


def _write_data_file(
    path: Path,
    positions: np.ndarray,
    diameter: float,
    density: float,
    bounds: Sequence[tuple[float, float]],
    velocities: np.ndarray | None = None,
) -> None:
    """Write a LAMMPS ``atom_style sphere`` data file.

    Parameters
    ----------
    path : Path
        File to write.
    positions : ndarray, shape (N, 3)
        Sphere centres [m].
    diameter : float
        Sphere diameter [m].
    density : float
        Sphere density [kg/m^3].
    bounds : sequence of 3 (lo, hi) pairs
        Simulation box [m].
    velocities : ndarray, shape (N, 3), optional
        Initial velocities [m/s]; zero if omitted.
    """
    lines = [
        "graincal sphere pour (SI units)",
        "",
        f"{len(positions)} atoms",
        "1 atom types",
        "",
    ]
    for (lo, hi), axis in zip(bounds, "xyz"):
        lines.append(f"{lo!r} {hi!r} {axis}lo {axis}hi")
    lines += ["", "Atoms # sphere", ""]
    lines += [
        f"{i} 1 {diameter!r} {density!r} {x!r} {y!r} {z!r}"
        for i, (x, y, z) in enumerate(positions.tolist(), start=1)
    ]
    if velocities is not None:
        lines += ["", "Velocities", ""]
        lines += [
            f"{i} {vx!r} {vy!r} {vz!r} 0.0 0.0 0.0"
            for i, (vx, vy, vz) in enumerate(np.asarray(velocities, dtype=float).tolist(), start=1)
        ]
    path.write_text("\n".join(lines) + "\n")


def _granular_args(kn: float, kt: float, gamma_n: float, friction: float) -> str:
    """``Kn Kt gamma_n gamma_t xmu dampflag`` for the classic hooke/history model."""
    return f"{kn!r} {kt!r} {gamma_n!r} 0.0 {friction!r} 0"


def _pour_input(scene: _Scene, data_name: str, thermo_every: int) -> str:
    """LAMMPS input script for the pour scene."""
    mass_eff = scene.mass / 2.0
    gamma_pair = normal_damping(scene.kn, mass_eff, scene.restitution)
    gamma_wall = (
        gamma_pair
        if scene.wall_restitution is None
        else normal_damping(scene.kn, scene.mass, scene.wall_restitution)
    )
    pair = _granular_args(scene.kn, scene.kt, gamma_pair, scene.friction)
    # The classic ``wall/gran hooke/history`` of this LAMMPS build applies far too little
    # friction: a sphere sliding on it does not reach 5/7 v0, and a sphere on a tilted floor
    # with mu = 0.1 slides at the wrong rate; the ``granular`` wall with the same physics
    # (linear spring, mass-velocity damping, linear_history tangential spring, no tangential
    # damping) matches the analytic answers and our engine to 4 digits.
    wall = (f"granular hooke {scene.kn!r} {gamma_wall!r} tangential linear_history "
            f"{scene.kt!r} 0.0 {scene.friction!r} damping mass_velocity")
    (xlo, xhi), (ylo, yhi), (zlo, _) = scene.walls
    skin = 0.3 * scene.diameter
    return f"""\
# graincal sphere pour: {len(scene.positions)} spheres, {scene.steps} steps
units           si
dimension       3
boundary        f f f
atom_style      sphere
atom_modify     map array
newton          on
processors      * * 1
comm_modify     vel yes
read_data       {data_name}

pair_style      gran/hooke/history {pair}
pair_coeff      * *
neighbor        {skin!r} bin
neigh_modify    delay 0 every 1 check yes

fix             integrate all nve/sphere
fix             gravity all gravity {scene.gravity!r} vector 0 0 -1
fix             floor all wall/gran {wall} zplane {zlo!r} NULL
fix             xwalls all wall/gran {wall} xplane {xlo!r} {xhi!r}
fix             ywalls all wall/gran {wall} yplane {ylo!r} {yhi!r}

variable        speed atom sqrt(vx*vx+vy*vy+vz*vz)
compute         mean_z all reduce ave z
compute         max_speed all reduce max v_speed
thermo_style    custom step atoms ke c_mean_z c_max_speed
thermo_modify   lost error norm no
thermo          {thermo_every}
timestep        {scene.dt!r}
run             {scene.steps}

print           "GRAINCAL_RESULT atoms $(atoms) mean_z $(c_mean_z:%.15g) max_speed $(c_max_speed:%.15g)"
"""


# --------------------------------------------------------------------------------------------
# Running and parsing
# --------------------------------------------------------------------------------------------


def _run(launcher, ranks: int, workdir: Path, input_name: str, log_name: str,
         timeout_s: float | None) -> str:
    """Run ``lmp -in input_name`` in ``workdir`` on ``ranks`` ranks; return the log text."""
    return run_lammps(launcher, ranks, workdir, input_name, log_name, timeout_s)


def _parse_result(log_text: str, log_path: Path) -> dict[str, float]:
    """Parse the ``GRAINCAL_RESULT key value ...`` line printed after the run."""
    match = _RESULT_RE.search(log_text)
    if match is None:
        raise LammpsRunError(f"no GRAINCAL_RESULT line in {log_path}")
    tokens = match.group("body").split()
    return {key: float(value) for key, value in zip(tokens[::2], tokens[1::2])}


def _lammps_version(log_text: str) -> str:
    """LAMMPS version string from the first log line, e.g. ``22 Jul 2025 - Update 4``."""
    match = _VERSION_RE.search(log_text)
    return match.group("version") if match else "unknown"


def _check_ranks(ranks: int) -> int:
    """Validate the number of MPI ranks."""
    if isinstance(ranks, bool) or not isinstance(ranks, (int, np.integer)) or ranks < 1:
        raise ValueError(f"ranks must be a positive integer, got {ranks!r}")
    return int(ranks)


def run_lammps_pour(
    spec: Mapping[str, Any],
    ranks: int,
    workdir: str | os.PathLike[str],
    *,
    timeout_s: float | None = 3600.0,
) -> dict[str, float | int | str]:
    """Run the pour scene in LAMMPS with ``ranks`` MPI ranks, one OpenMP thread each.

    Parameters
    ----------
    spec : mapping
        Scene, SI units: ``positions`` (N, 3) initial centres [m] (velocities are zero),
        ``diameter`` [m], ``density`` [kg/m^3], ``kn`` and ``kt`` spring stiffnesses [N/m],
        ``restitution`` particle-particle normal restitution [-], ``friction`` Coulomb
        coefficient for particles and walls [-], ``dt`` [s], ``steps`` [-], ``gravity``
        [m/s^2] along -z, ``box`` ((xlo, xhi), (ylo, yhi), (zlo, zhi)) [m]: floor at zlo,
        side walls at xlo, xhi, ylo, yhi, open top (zhi is only the simulation-box top).
        Optional ``wall_restitution`` [-]: if given, the walls' ``gamma_n`` is set so that a
        particle-wall impact (effective mass m) has this restitution; by default the walls
        use exactly the particle-particle parameters.
    ranks : int
        Number of MPI ranks; the domain is split in x and y only (``processors * * 1``).
    workdir : str or os.PathLike
        Folder for the input script, data file and log (created if missing); files are named
        ``in.pour.npR``, ``pour.data`` and ``log.pour.npR``.
    timeout_s : float or None, optional
        Wall-clock limit for the LAMMPS subprocess [s].

    Returns
    -------
    dict
        ``particle_steps_per_s`` (N * steps / wall_s) [1/s], ``wall_s`` loop time from LAMMPS'
        ``Loop time`` line [s], ``n_particles``, ``steps``, ``final_mean_z`` mean particle
        height at the end [m], ``final_max_speed`` [m/s], ``lammps_version``.

    Raises
    ------
    LammpsUnavailableError
        If LAMMPS or mpiexec cannot be found or started.
    LammpsRunError
        If LAMMPS fails (the message quotes the ERROR lines of its log) or loses atoms.
    KeyError, ValueError
        If ``spec`` is incomplete or inconsistent.
    """
    ranks = _check_ranks(ranks)
    scene = _scene_from_spec(spec)
    launcher = _find_launcher()
    folder = Path(workdir)
    folder.mkdir(parents=True, exist_ok=True)

    pad = scene.diameter
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = scene.walls
    bounds = ((xlo - pad, xhi + pad), (ylo - pad, yhi + pad), (zlo - pad, zhi))
    data_name = "pour.data"
    input_name = f"in.pour.np{ranks}"
    log_name = f"log.pour.np{ranks}"
    _write_data_file(folder / data_name, scene.positions, scene.diameter, scene.density, bounds)
    (folder / input_name).write_text(_pour_input(scene, data_name, thermo_every=5000))

    log_text = _run(launcher, ranks, folder, input_name, log_name, timeout_s)
    loops = list(_LOOP_RE.finditer(log_text))
    if not loops:
        raise LammpsRunError(f"no 'Loop time' line in {folder / log_name}")
    loop = loops[-1]
    wall_s = float(loop.group("wall"))
    steps = int(loop.group("steps"))
    n_atoms = int(loop.group("atoms"))
    result = _parse_result(log_text, folder / log_name)
    n_particles = len(scene.positions)
    if n_atoms != n_particles or int(result["atoms"]) != n_particles:
        raise LammpsRunError(
            f"LAMMPS ended with {int(result['atoms'])} of {n_particles} atoms; "
            f"see {folder / log_name}"
        )
    if int(loop.group("procs")) != ranks:
        raise LammpsRunError(
            f"LAMMPS ran on {loop.group('procs')} procs, not {ranks}: mpiexec ({launcher.mpiexec}) "
            "does not match the MPI that lmp was linked against"
        )
    return {
        "particle_steps_per_s": n_particles * steps / wall_s if wall_s > 0.0 else math.inf,
        "wall_s": wall_s,
        "n_particles": n_particles,
        "steps": steps,
        "final_mean_z": result["mean_z"],
        "final_max_speed": result["max_speed"],
        "lammps_version": _lammps_version(log_text),
    }


def measure_restitution(
    spec: Mapping[str, Any],
    workdir: str | os.PathLike[str],
    *,
    wall: bool = False,
    impact_speed: float = 0.1,
) -> float:
    """Measure in LAMMPS the normal restitution of one head-on impact with ``spec``'s contact.

    Parameters
    ----------
    spec : mapping
        Pour spec; uses ``diameter``, ``density``, ``kn``, ``kt``, ``restitution``,
        ``friction``, ``dt`` and the optional ``wall_restitution`` (see
        :func:`run_lammps_pour`).
    workdir : str or os.PathLike
        Folder for the input, data and log files (created if missing).
    wall : bool, optional
        False: two equal spheres approach each other head-on along x, each at
        ``impact_speed``. True: one sphere hits the floor (``fix wall/gran zplane``).
    impact_speed : float, optional
        Approach speed of each sphere [m/s].

    Returns
    -------
    float
        Measured restitution: separation speed over approach speed [-]. No gravity acts.
    """
    diameter = float(spec["diameter"])
    density = float(spec["density"])
    kn, kt = float(spec["kn"]), float(spec["kt"])
    friction, dt = float(spec["friction"]), float(spec["dt"])
    restitution = float(spec["restitution"])
    impact_speed = float(impact_speed)
    if not impact_speed > 0.0:
        raise ValueError(f"impact_speed must be positive, got {impact_speed!r} [m/s]")
    wall_restitution = spec.get("wall_restitution")
    mass = sphere_mass(diameter, density)
    gamma_pair = normal_damping(kn, mass / 2.0, restitution)
    gamma_wall = (
        gamma_pair if wall_restitution is None
        else normal_damping(kn, mass, float(wall_restitution))
    )
    launcher = _find_launcher()
    folder = Path(workdir)
    folder.mkdir(parents=True, exist_ok=True)

    radius = diameter / 2.0
    gap = 0.05 * diameter
    size = 4.0 * diameter
    if wall:
        positions = np.array([[0.0, 0.0, radius + gap]])
        velocities = np.array([[0.0, 0.0, -impact_speed]])
        mass_eff, gamma_n = mass, gamma_wall
        bounds = ((-size, size), (-size, size), (-diameter, size))
        wall_args = _granular_args(kn, kt, gamma_wall, friction)
        contact = f"fix floor all wall/gran hooke/history {wall_args} zplane 0.0 NULL"
        rebound = "$(vz[1]/" + repr(impact_speed) + ":%.15g)"
        name = "wall"
    else:
        positions = np.array([[-(radius + gap / 2.0), 0.0, 0.0], [radius + gap / 2.0, 0.0, 0.0]])
        velocities = np.array([[impact_speed, 0.0, 0.0], [-impact_speed, 0.0, 0.0]])
        mass_eff, gamma_n = mass / 2.0, gamma_pair
        bounds = ((-size, size), (-size, size), (-size, size))
        contact = ""
        rebound = "$((vx[2]-vx[1])/" + repr(2.0 * impact_speed) + ":%.15g)"
        name = "pair"
    omega0 = math.sqrt(kn / mass_eff)
    zeta = gamma_n / (2.0 * omega0)
    # half period of the damped oscillator; an overdamped contact ends within a few 1/omega0
    contact_time = math.pi / (omega0 * math.sqrt(max(1.0 - zeta**2, 0.01)))
    steps = int(math.ceil((gap / impact_speed + 3.0 * contact_time) / dt))

    data_name = f"impact_{name}.data"
    input_name = f"in.impact_{name}"
    log_name = f"log.impact_{name}"
    _write_data_file(folder / data_name, positions, diameter, density, bounds, velocities)
    script = f"""\
units           si
boundary        f f f
atom_style      sphere
atom_modify     map array
newton          on
comm_modify     vel yes
read_data       {data_name}
pair_style      gran/hooke/history {_granular_args(kn, kt, gamma_pair, friction)}
pair_coeff      * *
neighbor        {0.3 * diameter!r} bin
neigh_modify    delay 0 every 1 check yes
fix             integrate all nve/sphere
{contact}
timestep        {dt!r}
thermo          {steps}
run             {steps}
print           "GRAINCAL_RESULT atoms $(atoms) restitution {rebound}"
"""
    (folder / input_name).write_text(script)
    log_text = _run(launcher, 1, folder, input_name, log_name, timeout_s=600.0)
    return _parse_result(log_text, folder / log_name)["restitution"]


# --------------------------------------------------------------------------------------------
# Demo
# --------------------------------------------------------------------------------------------


def demo_spec(
    steps: int = 20000,
    n_particles: int = 2000,
    spacing: float = 0.01,
    jitter: float = 0.0008,
    seed: int = 0,
) -> dict[str, Any]:
    """Demo pour scene: spheres on a square lattice in a 0.2 m x 0.2 m box.

    Parameters
    ----------
    steps : int, optional
        Number of time steps [-].
    n_particles : int, optional
        Number of spheres; they fill 20 x 20 layers from z = 0.006 m upward.
    spacing : float, optional
        Lattice spacing [m].
    jitter : float, optional
        Half-width of a uniform random offset added to each coordinate [m]; it breaks the
        lattice's symmetry so the columns collapse. Kept below (spacing - diameter) / 2 so no
        spheres overlap each other or the walls at the start.
    seed : int, optional
        Seed of the jitter.

    Returns
    -------
    dict
        Spec for :func:`run_lammps_pour`.
    """
    half_width = 0.1
    per_row = int(round(2.0 * half_width / spacing))
    per_layer = per_row * per_row
    n_layers = -(-n_particles // per_layer)
    coords = (np.arange(per_row) + 0.5) * spacing - half_width
    z_levels = 0.006 + spacing * np.arange(n_layers)
    zz, yy, xx = np.meshgrid(z_levels, coords, coords, indexing="ij")
    positions = np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])[:n_particles]
    rng = np.random.default_rng(seed)
    positions = positions + rng.uniform(-jitter, jitter, size=positions.shape)
    return {
        "positions": positions,
        "diameter": 0.008,
        "density": 1200.0,
        "kn": 5000.0,
        "kt": 5000.0,
        "restitution": 0.5,
        "friction": 0.5,
        "dt": 1e-5,
        "steps": int(steps),
        "gravity": 9.81,
        "box": ((-half_width, half_width), (-half_width, half_width), (0.0, 0.2)),
    }


def _main(argv: Sequence[str] | None = None) -> int:
    """Time the demo pour with 1 and 2 ranks and check the contact restitution."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "steps", nargs="?", type=int, default=20000, help="time steps (default 20000)"
    )
    parser.add_argument("--workdir", type=Path, default=None, help="keep LAMMPS files here")
    args = parser.parse_args(argv)

    reason = lammps_available()
    if reason is not None:
        print(f"LAMMPS unavailable: {reason}", file=sys.stderr)
        return 1
    spec = demo_spec(steps=args.steps)
    with tempfile.TemporaryDirectory(prefix="lammps_pour_") as scratch:
        workdir = args.workdir if args.workdir is not None else Path(scratch)
        target = float(spec["restitution"])
        e_pair = measure_restitution(spec, workdir)
        e_wall = measure_restitution(spec, workdir, wall=True)
        kn = float(spec["kn"])
        mass = sphere_mass(float(spec["diameter"]), float(spec["density"]))
        zeta_wall = normal_damping(kn, mass / 2.0, target) / (2.0 * math.sqrt(kn / mass))
        e_wall_theory = math.exp(-math.pi * zeta_wall / math.sqrt(1.0 - zeta_wall**2))
        print(f"restitution particle-particle: {e_pair:.4f} (target {target}, "
              f"error {100.0 * (e_pair / target - 1.0):+.2f}%)")
        print(f"restitution particle-wall:     {e_wall:.4f} (same gamma_n, m_eff = m; "
              f"linear theory {e_wall_theory:.4f})")
        initial_mean_z = float(np.mean(np.asarray(spec["positions"])[:, 2]))
        print(f"initial mean z: {initial_mean_z:.5f} m")
        for ranks in (1, 2):
            result = run_lammps_pour(spec, ranks, workdir)
            print(f"ranks={ranks}: " + ", ".join(f"{k}={v}" for k, v in result.items()))
    return 0


if __name__ == "__main__":
    sys.exit(_main())
