"""An analytic stand-in for the DEM effect library: the diagnosis's statistics tested alone.

A linear model with known Jacobian and signatures plays the engine; its
"runs" carry Gaussian run-to-run scatter of a known size. The library Dataset
has the same layout as ``graincal.twin.summarise_library``'s, so the
diagnosis cannot tell it from a DEM one.
"""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from graincal.effects import EFFECTS
from graincal.twin import BASE_STEPS, QUANTITIES, library_configs

MASSES = (0.1, 0.2, 0.3)
POINT = {"restitution_pw": 0.73, "restitution_pp": 0.49, "dynamic_friction_pp": 0.25,
         "dynamic_friction_pw": 0.45}


def _keys():
    keys = []
    for plate in ("p-w", "p-p"):
        for q in QUANTITIES["drop"]:
            keys.append(("drop", plate, q, np.nan))
    for m in MASSES:
        for q in QUANTITIES["funnel"]:
            keys.append(("funnel", f"{m:g} kg", q, m))
    return keys


def analytic_library(seed: int = 0, scatter: float = 1.0,
                     signature_replicates: int = 3, jacobian_replicates: int = 3) -> xr.Dataset:
    """A library of the linear stand-in (``scatter`` scales the run-to-run noise;
    ``signature_replicates`` and ``jacobian_replicates`` run each signature and each
    Jacobian step that many times, three as in the shipped library)."""
    rng = np.random.default_rng(seed)
    keys = _keys()
    k = len(keys)
    m = np.array([0.0 if np.isnan(x[3]) else x[3] for x in keys])
    q = [x[2] for x in keys]
    y0 = np.array([{"avg_bin": 3.8, "bin_std": 1.4, "aor_deg": 22.0, "discharge_s": 0.0,
                    "t50_s": 0.0, "heap_radius": 0.0}[x] for x in q])
    y0 = y0 + np.where([x == "discharge_s" for x in q], 5.0 * m, 0.0) \
        + np.where([x == "t50_s" for x in q], 2.4 * m, 0.0) \
        + np.where([x == "heap_radius" for x in q], 0.05 + 0.2 * m, 0.0)
    sd = np.array([{"avg_bin": 0.03, "bin_std": 0.02, "aor_deg": 0.5}.get(x, 0.0) for x in q])
    sd = np.where(sd == 0, 0.012 * y0, sd) * scatter
    # Jacobians (per unit parameter) and signatures (per unit strength): distinct patterns
    is_drop = np.array([x[0] == "drop" for x in keys])
    pw = np.array([x[1] == "p-w" for x in keys])
    def per(qname, v):
        return np.where(np.array(q) == qname, v, 0.0)
    jac = {
        "restitution_pw": np.where(is_drop & pw, 1.0, 0.0) * (per("avg_bin", 3.0) + per("bin_std", 0.5)),
        "restitution_pp": np.where(is_drop & ~pw, 1.0, 0.0) * (per("avg_bin", 2.5) + per("bin_std", 0.4)),
        "dynamic_friction_pp": per("aor_deg", 25.0) + per("discharge_s", 2.0 * m) + per("t50_s", 1.0 * m)
                               + per("heap_radius", -0.05) + np.where(is_drop, -0.5, 0.0) * per("avg_bin", 1.0),
        "dynamic_friction_pw": per("aor_deg", 8.0) + per("discharge_s", 1.5 * m + 0.1) + per("t50_s", 0.5 * m)
                               + np.where(is_drop, -1.5, 0.0) * per("avg_bin", 1.0),
    }
    sig = {
        "size_distribution": per("discharge_s", 0.6 * m ** 2 * 10) + per("bin_std", 0.8) + per("aor_deg", 2.0),
        "shape_mixture": per("avg_bin", 0.6) + per("aor_deg", -4.0) + per("t50_s", -0.15 * m),
        "rolling_resistance": per("aor_deg", 30.0) + per("heap_radius", -0.08) + per("avg_bin", -2.0)
                              + per("discharge_s", 0.5 * m),
        "stiffness_softening": per("discharge_s", 0.05) + per("t50_s", 0.06) + per("bin_std", -0.2),
        "particle_density": per("heap_radius", -0.05 - 0.1 * m) + per("discharge_s", -1.0 * m),
        "outlet_diameter": per("discharge_s", -400.0 * m) + per("t50_s", -300.0 * m) + per("aor_deg", 200.0),
        "cohesion": per("aor_deg", 10.0) + per("discharge_s", 1.5 * m) + per("avg_bin", 0.6)
                    + per("bin_std", -0.3),
    }
    cfgs = library_configs(signature_replicates=signature_replicates,
                           jacobian_replicates=jacobian_replicates)
    val = np.zeros((len(cfgs), k))
    for i, c in enumerate(cfgs):
        y = y0.copy()
        for p, d in c["delta"].items():
            y = y + jac[p] * d
        for e, s in c["effects"].items():
            y = y + sig[e] * s
        if c["delta"] and "funnel" not in c["tests"]:
            y = np.where(is_drop, y, np.nan)
        val[i] = y + rng.normal(0, 1, k) * sd
    hist = np.full((len(cfgs), 2, 12), np.nan)
    b = np.arange(1, 13)
    for i in range(len(cfgs)):
        for j in range(2):
            key = ("drop", ("p-w", "p-p")[j])
            ia = [n for n, x in enumerate(keys) if x[:2] == key and x[2] == "avg_bin"][0]
            ib = [n for n, x in enumerate(keys) if x[:2] == key and x[2] == "bin_std"][0]
            w = np.exp(-0.5 * ((b - val[i, ia]) / val[i, ib]) ** 2)
            hist[i, j] = rng.multinomial(150, w / w.sum())
    return xr.Dataset(
        {"value": (("config", "key"), val),
         "status": (("config", "key"), np.full(val.shape, "ok")),
         "hist": (("config", "plate", "bin"), hist)},
        coords={"config": [c["name"] for c in cfgs], "role": ("config", [c["role"] for c in cfgs]),
                "key": ["|".join(x[:3]) for x in keys], "test": ("key", [x[0] for x in keys]),
                "condition": ("key", [x[1] for x in keys]), "quantity": ("key", q),
                "mass_kg": ("key", [x[3] for x in keys]), "plate": ["p-w", "p-p"],
                "bin": b},
        attrs={"configs": json.dumps(cfgs), "point": json.dumps(POINT),
               "effects": json.dumps({e.name: {"parameter": e.parameter, "unit": e.unit,
                                               "reference": e.reference, "bounds": list(e.bounds)}
                                      for e in EFFECTS.values()}),
               "base_steps": json.dumps(BASE_STEPS), "material": "analytic", "preset": "none"})
