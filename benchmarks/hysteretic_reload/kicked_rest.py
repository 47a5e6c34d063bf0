"""A sphere resting on a steel floor, kicked downwards by 5 mm/s, under the hysteretic spring
reloading along K_nu (Walton & Braun; Rocky's solver SDK) or along K_nl with an unloading floor
lambda K_nl delta (Rocky's law as Lee et al. 2024, Eq. 3, quote it).

Needs the engine of ``rocky_reload.diff`` (beside this file) applied; not an engine option.
Prints the mean overlap and the largest speed in the first, middle and last tenths of the run.
"""
import math
import sys

import numpy as np

import dem

R = 0.004
GRAIN = dem.Material("grain", 1200.0, 5e6, 0.3)
STEEL = dem.Material("steel", 7800.0, 2e11, 0.3)
MASS = 1200.0 * 4 / 3 * math.pi * R**3
K = 1 / (1 / (5e6 * 2 * R) + 1 / (2e11 * 2 * R))
DURATION = float(sys.argv[1]) if len(sys.argv) > 1 else 0.2

print(f"static overlap on the loading spring: {1e6 * MASS * 9.81 / K:.3f} um; e = 0.5; "
      f"{DURATION} s")
print("| reloading along | floor lambda | overlap, first / middle / last tenth [um] | "
      "largest speed [mm/s] |")
print("|---|---|---|---|")
for branch, lam in ((0, 0.0), (0, 0.05), (1, 0.0), (1, 0.01), (1, 0.05), (1, 0.5)):
    lp = {"reloading_branch": float(branch), "unloading_floor": lam}
    inter = [dem.Interaction("grain", "grain", 0.5, 0.5, 0.5, 0.0, lp),
             dem.Interaction("grain", "steel", 0.5, 0.5, 0.5, 0.0, lp)]
    z0 = R - MASS * 9.81 / K
    s = dem.Scene(materials=[GRAIN, STEEL], interactions=inter,
                  particles=[dem.Particles(dem.Sphere(R, "grain"), [[0, 0, z0]],
                                           velocities=[[0, 0, -0.005]])],
                  walls=[dem.plane_wall("floor", "steel", (0, 0, 0), (0, 0, 1), 0.2)],
                  gravity=(0, 0, -9.81), laws=dem.ContactLaws(normal="hysteretic_linear_spring"),
                  output=dem.Output(every=1e-4), domain=((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)))
    ds = dem.run(s, dem.RunSpec(duration=DURATION, safe_fraction=0.02))
    z = ds.position[:, 0, 2].values
    v = ds.velocity[:, 0, 2].values
    n = len(z)
    parts = [(0, n // 10), (n // 2, n // 2 + n // 10), (9 * n // 10, n)]
    ov = " / ".join(f"{1e6 * (R - z[a:b]).mean():.2f}" for a, b in parts)
    sp = " / ".join(f"{1e3 * np.abs(v[a:b]).max():.3f}" for a, b in parts)
    print(f"| {'K_nl' if branch else 'K_nu'} | {lam:g} | {ov} | {sp} |")
