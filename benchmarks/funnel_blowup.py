"""The funnel blow-up of the quick preset, found and fixed: this run must now finish.

Response-surface run 1 of an earlier main job: sample 2, quick preset, ppd = 0.1, pbd = 0.2,
restitutions CP = 0.4863, CB = 0.7302, seed 1, at 0.1 of the critical step. Kernels 636 and 617,
flying above the settling bed, touched at t = 0.289004 s; two steps later the contact point that
`dem.engine._convex.centroid2d` gave for their thin patch lay 55 mm from both centres. The
torque of that lever spun them to 15000 and 8000 rad/s within five steps. The run stopped at
t = 0.30 s with "kinetic energy grew beyond what the scene can supply".

The cause: the shoelace sums ran in world coordinates (0.19 m), so a patch a few tenths of a
millimetre long and thin cancelled to its last digits. They now run about the vertices' mean,
and the centroid stays in the patch's bounding box. Regression tests: the two kernels' contact in
`tests/test_dem_polyhedra.py`. The script prints "no blow-up" when the run ends cleanly, or
the last frames of the particle that blew up. It takes about 1 min on one core, warm.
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
        print("no blow-up: the run reached t = 0.35 s")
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
