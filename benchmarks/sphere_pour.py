"""Sphere pour: our Numba engine against LAMMPS on the same scene, per core and on two.

2000 spheres of 8 mm (density 1200 kg/m^3) on a jittered lattice settle on the
floor of an open 0.2 m x 0.2 m box; softened stiffness K_nl = 5000 N/m for
particle-particle and particle-wall contacts, restitution 0.5, friction 0.5,
tangential stiffness = normal, dt = 1e-5 s, 20000 steps.

- ours: hysteretic linear spring (Walton-Braun), linear-spring Coulomb limit,
  walls as triangle meshes (10 triangles); E = 1.25 MPa for particles and walls
  so the springs in series give 5000 N/m.
- LAMMPS: ``pair_style gran/hooke/history`` and ``fix wall/gran`` planes with
  kn = kt = 5000 N/m, damping set for e = 0.5 on particle pairs (m_eff = m/2)
  and on walls (m_eff = m), friction 0.5, ``processors * * 1`` (see
  ``_lammps_pour.py``).

Prints throughput in particle-steps per second on 1 core and on 2 (threads for
us, MPI ranks for LAMMPS), Numba compile time (cold cache) and warm start
(cached kernels) separately, and as its last line the ratio on one core::

    ratio graincal/lammps 1 core: X

Run: ``pip install -e '.[bench]'`` then ``python benchmarks/sphere_pour.py [STEPS]``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from _lammps_pour import demo_spec, lammps_available, run_lammps_pour  # noqa: E402

import dem  # noqa: E402


def graincal_scene(spec: dict, normal: str = "hysteretic_linear_spring") -> dem.Scene:
    """Our scene for the LAMMPS spec (see the module docstring)."""
    d = spec["diameter"]
    e_mod = 2 * spec["kn"] / d  # K_p = E d, two in series -> E d / 2 = kn
    grain = dem.Material("grain", spec["density"], e_mod, 0.3)
    wall_mat = dem.Material("box", 7800.0, e_mod, 0.3)  # K_w = K_p -> wall spring kn
    (x0, x1), (y0, y1), (z0, z1) = spec["box"]
    walls = dem.box_walls((x0, y0, z0), (x1, y1, z1), "box")
    mu = spec["friction"]
    inter = [dem.Interaction("grain", "grain", spec["restitution"], mu, mu),
             dem.Interaction("grain", "box", spec["restitution"], mu, mu)]
    return dem.Scene(
        materials=[grain, wall_mat], interactions=inter,
        particles=[dem.Particles(dem.Sphere(d / 2, "grain"), spec["positions"])],
        walls=walls, gravity=(0, 0, -spec["gravity"]), laws=dem.ContactLaws(normal=normal),
        domain=((x0 - 0.01, y0 - 0.01, z0 - 0.01), (x1 + 0.01, y1 + 0.01, z1 + 0.05)),
        output=dem.Output(every=spec["dt"] * spec["steps"] / 4,
                          variables=("position", "velocity")),
    )


def run_graincal(spec: dict, threads: int, normal: str = "hysteretic_linear_spring") -> dict:
    scene = graincal_scene(spec, normal)
    run_spec = dem.RunSpec(duration=spec["dt"] * spec["steps"], time_step=spec["dt"],
                           threads=threads)
    ds = dem.run(scene, run_spec)
    n, steps, wall = len(ds.particle), ds.attrs["steps"], ds.attrs["loop_wall_time"]
    z = ds.position[-1, :, 2].values
    speed = np.linalg.norm(ds.velocity[-1].values, axis=1)
    return {"particle_steps_per_s": n * steps / wall, "wall_s": wall,
            "final_mean_z": float(np.mean(z)), "final_max_speed": float(speed.max()),
            "rebuilds": ds.attrs["neighbor_rebuilds"], "threads": ds.attrs["threads"],
            "layer": ds.attrs["threading_layer"]}


_STARTUP = """
import time; t0 = time.perf_counter()
import dem, numpy as np
s = dem.Scene(materials=[dem.Material('g', 1200, 1e6), dem.Material('w', 1200, 1e6)],
    interactions=[dem.Interaction('g', 'g', 0.5, 0.5, 0.5), dem.Interaction('g', 'w', 0.5, 0.5, 0.5)],
    particles=[dem.Particles(dem.Sphere(0.004, 'g'), [[0, 0, 0.004], [0, 0, 0.013]])],
    walls=[dem.plane_wall('f', 'w', (0, 0, 0), (0, 0, 1), 0.1)])
for th in (1, 2):
    dem.run(s, dem.RunSpec(duration=1e-3, threads=th))
print(time.perf_counter() - t0)
"""


def startup_time(cache_dir: str | None) -> float:
    """Seconds to import and run a tiny scene serially and threaded in a fresh process."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _STARTUP], env=env, capture_output=True,
                         text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> int:
    steps = int(argv[1]) if len(argv) > 1 else 20000
    spec = demo_spec(steps=steps)
    spec["wall_restitution"] = spec["restitution"]  # walls at e = 0.5, as ours
    n = len(spec["positions"])
    print(f"sphere pour: {n} spheres, {steps} steps of {spec['dt']:g} s")
    with tempfile.TemporaryDirectory() as cold:
        compile_s = startup_time(cold)
    warm_s = startup_time(None)
    print(f"graincal numba compile (cold cache): {compile_s:.1f} s; warm start (cached): "
          f"{warm_s:.2f} s")
    warm = dict(spec, steps=100)  # load the cached kernels in this process before timing
    for th in (1, 2):
        run_graincal(warm, th)
    ours = {th: run_graincal(spec, th) for th in (1, 2)}
    for th, r in ours.items():
        print(f"graincal {th} thread{'s' if th > 1 else ''}: {r['particle_steps_per_s']:.3e} "
              f"particle-steps/s ({r['wall_s']:.2f} s, {r['rebuilds']} list rebuilds, "
              f"layer {r['layer']}); final mean z {r['final_mean_z'] * 1e3:.2f} mm, "
              f"max speed {r['final_max_speed']:.3f} m/s")
    same = run_graincal(spec, 1, "linear_spring_dashpot")
    print(f"graincal with LAMMPS's model (linear_spring_dashpot), 1 thread: "
          f"{same['particle_steps_per_s']:.3e} particle-steps/s; final mean z "
          f"{same['final_mean_z'] * 1e3:.2f} mm, max speed {same['final_max_speed']:.3f} m/s")
    why = lammps_available()
    if why is not None:
        print(f"LAMMPS not run: {why}")
        print("ratio graincal/lammps 1 core: n/a")
        return 1
    theirs = {}
    with tempfile.TemporaryDirectory() as work:
        for ranks in (1, 2):
            theirs[ranks] = run_lammps_pour(spec, ranks, Path(work) / f"np{ranks}")
            r = theirs[ranks]
            print(f"LAMMPS {r['lammps_version']} {ranks} rank{'s' if ranks > 1 else ''}: "
                  f"{r['particle_steps_per_s']:.3e} particle-steps/s ({r['wall_s']:.2f} s); "
                  f"final mean z {r['final_mean_z'] * 1e3:.2f} mm, "
                  f"max speed {r['final_max_speed']:.3f} m/s")
    r2 = ours[2]["particle_steps_per_s"] / theirs[2]["particle_steps_per_s"]
    print(f"ratio graincal 2 threads / lammps 2 ranks: {r2:.2f}")
    r1 = ours[1]["particle_steps_per_s"] / theirs[1]["particle_steps_per_s"]
    print(f"ratio graincal/lammps 1 core: {r1:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
