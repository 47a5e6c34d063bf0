"""Contact stiffness and the critical time step of a scene (backend-neutral).

Stiffness follows Rocky's linear-spring convention, as we read its manual:
a body's spring is K = E * L with E its (softened) Young's modulus [Pa] and
L the particle's equivalent (volume) diameter [m]; the two bodies' springs act
in series, so K_nl = (1 / K_1 + 1 / K_2)^-1, and a wall's spring uses the
wall's Young's modulus with the particle's size. The hysteretic law unloads
along K_nu = K_nl / e^2, the stiffest spring of a contact.

The critical step is the Verlet stability limit of the stiffest spring on
the lightest effective mass, t_crit = 2 sqrt(m / k), taken over the normal
spring (loading and unloading; m the reduced mass; for the spring-dashpot,
2 sqrt(m / k) (sqrt(1 + zeta^2) - zeta) with zeta its damping ratio), the tangential spring
(m the reduced mass at the contact point, which for free spheres is 2/7 of
the reduced mass) and the rolling spring (m the reduced moment of inertia).
For a non-spherical body (a convex polyhedron) the normal force does not
pass through the centre: a contact up to a bounding radius away turns the
body, so its normal springs also act on the reduced mass at the contact
point, like the tangential one. (A flat kernel rocking on an edge: without
this term, runs with a tangential stiffness ratio of 0.3 blew up at 0.2 of
the computed step.) A run's step must not exceed ``safe_fraction * t_crit``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dem.scene import ParticleTemplate, Scene

__all__ = ["TimeStepInfo", "critical_time_step", "damping_ratio", "run_time_step",
           "spring_stiffness"]


def damping_ratio(restitution: float) -> float:
    """Damping ratio of a linear spring-dashpot whose head-on impact rebounds with
    ``restitution`` e: beta = -ln e / sqrt(pi^2 + ln^2 e) [-]."""
    le = math.log(restitution)
    return -le / math.sqrt(math.pi**2 + le**2)


def spring_stiffness(youngs_modulus: float, size: float) -> float:
    """One body's normal spring K = E * L [N m-1] (E [Pa], L [m])."""
    return youngs_modulus * size


@dataclass(frozen=True)
class TimeStepInfo:
    """The critical time step [s] and the contact that sets it."""

    critical: float
    limiting: str

    def safe(self, fraction: float) -> float:
        """The largest admitted step [s] at ``fraction`` of the critical one."""
        return fraction * self.critical


def _templates(scene: Scene) -> list[ParticleTemplate]:
    seen: dict[int, ParticleTemplate] = {}
    for t in [b.template for b in scene.particles] + [i.template for i in scene.inlets]:
        seen.setdefault(id(t), t)
    return list(seen.values())


def _rocks(t: ParticleTemplate) -> bool:
    """Whether a normal contact force can miss the body's centre (not a sphere)."""
    from dem.scene import Sphere

    return not isinstance(t, Sphere)


def _reduced(a: float, b: float) -> float:
    """a b / (a + b), with infinite members (fixed rotation) handled."""
    if math.isinf(a):
        return b
    if math.isinf(b):
        return a
    return a * b / (a + b)


def critical_time_step(scene: Scene) -> TimeStepInfo:
    """Critical time step of ``scene`` over every template pair and template-wall pair."""
    laws = scene.laws.resolve()
    sf = scene.softening_factor
    best = (math.inf, "no contact")
    temps = _templates(scene)

    def body(t: ParticleTemplate) -> tuple[float, float, float, float]:
        mat = scene.material(t.material)
        m = t.mass(mat.density)
        inertia = float(t.principal_inertia_per_density().min()) * mat.density
        k = spring_stiffness(sf * mat.youngs_modulus, t.equivalent_diameter)
        return m, inertia, k, t.bounding_radius

    def consider(label: str, k_nl: float, e: float, m_eff: float, m_t: float,
                 i_eff: float, r_eff: float, mu_r: float, kt_ratio: float,
                 rocking: bool = False) -> None:
        nonlocal best
        m_n = m_t if rocking else m_eff
        if laws["normal"].key == "hysteretic_linear_spring":
            springs = [(k_nl, m_n, "loading"), (k_nl / e**2, m_n, "unloading")]
        else:  # a damped spring is less stable: the limit shrinks by sqrt(1 + z^2) - z
            zeta = damping_ratio(e)
            damping = math.sqrt(1 + zeta**2) - zeta
            springs = [(k_nl / damping**2, m_n, "damped normal")]
        springs.append((kt_ratio * k_nl, m_t, "tangential"))
        if laws["rolling"].key == "elastic_plastic_spring" and mu_r > 0 and math.isfinite(i_eff):
            springs.append((2.25 * mu_r**2 * k_nl * r_eff**2, i_eff, "rolling"))
        for k, m, which in springs:
            t = 2.0 * math.sqrt(m / k)
            if t < best[0]:
                best = (t, f"{which} spring of {label}")

    for a_idx, a in enumerate(temps):
        ma, ia, ka, ra = body(a)
        for b in temps[a_idx:]:
            mb, ib, kb, rb = body(b)
            it = scene.interaction(a.material, b.material)
            inv_t = 1 / ma + 1 / mb + (ra**2 / ia if math.isfinite(ia) else 0.0) \
                + (rb**2 / ib if math.isfinite(ib) else 0.0)
            consider(f"{a.material}-{b.material} particles", ka * kb / (ka + kb),
                     it.restitution, ma * mb / (ma + mb), 1 / inv_t,
                     _reduced(ia, ib), ra * rb / (ra + rb), it.rolling_resistance,
                     scene.law_value(a.material, b.material, "tangential",
                                     "tangential_stiffness_ratio"),
                     _rocks(a) or _rocks(b))
        for w in scene.walls:
            wm = scene.material(w.material)
            kw = spring_stiffness(sf * wm.youngs_modulus, a.equivalent_diameter)
            it = scene.interaction(a.material, w.material)
            inv_t = 1 / ma + (ra**2 / ia if math.isfinite(ia) else 0.0)
            consider(f"{a.material} particle on wall {w.name!r}", ka * kw / (ka + kw),
                     it.restitution, ma, 1 / inv_t, ia, ra, it.rolling_resistance,
                     scene.law_value(a.material, w.material, "tangential",
                                     "tangential_stiffness_ratio"), _rocks(a))
    return TimeStepInfo(best[0], best[1])


def run_time_step(scene: Scene, spec) -> tuple[float, TimeStepInfo]:
    """The step [s] a backend runs ``scene`` with under ``spec`` (a :class:`dem.RunSpec`).

    ``spec.time_step`` if given (refused above ``spec.safe_fraction`` of the critical
    step), else that fraction of the critical step; returned with the critical step.
    """
    info = critical_time_step(scene)
    safe = info.safe(spec.safe_fraction)
    if spec.time_step is None:
        return safe, info
    dt = float(spec.time_step)
    if dt > safe * (1 + 1e-9):
        raise ValueError(
            f"The 'time_step' parameter of RunSpec must be at most {safe:.4g} s "
            f"({spec.safe_fraction:g} of the critical step {info.critical:.4g} s, set by the "
            f"{info.limiting}). Got {dt!r} instead. Use time_step={safe:.3g} or smaller, or "
            f"soften the stiffness (Scene softening_factor)."
        )
    return dt, info
