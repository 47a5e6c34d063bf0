"""Reproduce the funnel blow-up of the quick preset (open bug; see the note of issue 5).

Response-surface run 1 of the main job: sample 2, quick preset, ppd = 0.1, pbd = 0.2, the
calibrated restitutions CP = 0.4863, CB = 0.7302, seed 1, at 0.1 of the critical step. At
t = 0.29 s kernel 636, inside the settling bed (r = 5 mm, z = 188 mm, far from every wall), jumps
from 0.07 to 2.5 m/s within 2 ms and the run stops with "kinetic energy grew beyond what the scene
can supply": a kernel-kernel contact returns a wrong overlap or normal. Prints the last frames of
the blown-up particle. About 1 min on one core.
"""

import math
import re

import numpy as np

import dem
import graincal

if __name__ == "__main__":
    s = graincal.maize_setup(2, "quick", rig="chosen").with_fixed(
        restitution_pp=0.48628802456729053, restitution_pw=0.7301890156290913)
    point = {"dynamic_friction_pp": 0.1, "dynamic_friction_pw": 0.2}
    pp, pw = s.interactions(point)
    rig = s.funnel
    sc = rig.scene(s.template, s.material, s.wall, pp, pw,
                   softening_factor=s.preset.softening_funnel, laws=s.contact_laws, seed=1)
    sc = dem.Scene(materials=sc.materials, interactions=sc.interactions, particles=sc.particles,
                   walls=sc.walls, softening_factor=sc.softening_factor, laws=sc.laws,
                   domain=sc.domain, output=dem.Output(every=0.002, variables=(
                       "position", "velocity", "contact_count")))
    try:
        dem.run(sc, dem.RunSpec(duration=0.35, seed=1, threads=1, skin=s.skin,
                                safe_fraction=0.1))
        print("no blow-up (the bug may be fixed)")
    except dem.SimulationError as exc:
        p = exc.partial
        print(str(exc).split(";")[0])
        i = int(re.search(r"particle (\d+)", str(exc)).group(1))
        print("kinetic energy of the last frames [mJ]:",
              np.round(p.kinetic_energy.values[-6:] * 1e3, 2))
        for k in range(-6, 0):
            x, y, z = p.position.values[k, i]
            v = float(np.linalg.norm(p.velocity.values[k, i]))
            print(f"t = {float(p.time[k]):.4f} s  r = {math.hypot(x, y) * 1e3:6.2f} mm  "
                  f"z = {z * 1e3:6.2f} mm  speed = {v:6.3f} m/s  "
                  f"contacts = {int(p.contact_count.values[k, i])}")
