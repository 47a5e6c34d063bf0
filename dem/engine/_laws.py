"""Compiled contact laws, dispatched by the integer codes of :mod:`dem.laws` (internal).

One function computes the force and rolling moment of one contact from its
kinematics and updates its history row in place. Sign conventions: ``n`` is
the unit normal from body i to body j (the wall), ``delta`` > 0 the overlap
[m], ``v*`` the velocity of i relative to j at the contact point [m s-1],
``w*`` the angular velocity of i relative to j [rad s-1]. The returned force
[N] and moment [N m] act on i; j receives their opposites.
"""

from __future__ import annotations

import math

import numba as nb

from dem.engine._jit import JIT

# history columns of a contact (the union of what the laws keep)
H_FN, H_DELTA, H_UX, H_UY, H_UZ, H_SLIDING, H_MX, H_MY, H_MZ = range(9)
N_HISTORY = 9

TWO_PI = 2.0 * math.pi


@nb.njit(**JIT)
def _rotate_into_plane(hist, k, c0, nx, ny, nz):
    """Project the 3-vector hist[k, c0:c0+3] onto the plane normal to n, keeping its length."""
    ux, uy, uz = hist[k, c0], hist[k, c0 + 1], hist[k, c0 + 2]
    old2 = ux * ux + uy * uy + uz * uz
    if old2 == 0.0:
        return
    un = ux * nx + uy * ny + uz * nz
    ux -= un * nx
    uy -= un * ny
    uz -= un * nz
    new2 = ux * ux + uy * uy + uz * uz
    if new2 > 0.0:
        s = math.sqrt(old2 / new2)
        ux *= s
        uy *= s
        uz *= s
    hist[k, c0] = ux
    hist[k, c0 + 1] = uy
    hist[k, c0 + 2] = uz


@nb.njit(**JIT)
def contact_force(normal_law, tangential_law, rolling_law, hist, k,
                  nx, ny, nz, delta, vx, vy, vz, wx, wy, wz,
                  k_nl, m_eff, inertia_eff, r_eff,
                  e, mu_s, mu_d, mu_r, kt_ratio, rolling_damping, tangential_damping, dt):
    """Force and rolling moment on body i of contact ``k`` (history row ``hist[k]``).

    Returns ``(fx, fy, fz, mx, my, mz, fn)`` with ``fn`` >= 0 the normal force
    magnitude [N] (negative only for the unclipped dashpot at separation).
    """
    vn = vx * nx + vy * ny + vz * nz  # approach speed (> 0 when closing)
    # ---- normal
    if normal_law == 0:  # hysteretic linear spring (Walton & Braun 1986)
        k_nu = k_nl / (e * e)
        fn = hist[k, H_FN] + k_nu * (delta - hist[k, H_DELTA])
        load = k_nl * delta
        if fn > load:
            fn = load
        if fn < 0.0:
            fn = 0.0
        hist[k, H_FN] = fn
        hist[k, H_DELTA] = delta
    else:  # linear spring-dashpot, unclipped
        le = math.log(e)
        beta = -le / math.sqrt(math.pi * math.pi + le * le)
        fn = k_nl * delta + 2.0 * beta * math.sqrt(m_eff * k_nl) * vn
    fx = -fn * nx
    fy = -fn * ny
    fz = -fn * nz
    fcap = fn if fn > 0.0 else 0.0
    # ---- tangential: linear spring, Coulomb limit with static/dynamic switch
    k_t = kt_ratio * k_nl
    tx = vx - vn * nx
    ty = vy - vn * ny
    tz = vz - vn * nz
    _rotate_into_plane(hist, k, H_UX, nx, ny, nz)
    ux = hist[k, H_UX] + tx * dt
    uy = hist[k, H_UY] + ty * dt
    uz = hist[k, H_UZ] + tz * dt
    eta_t = 0.0
    if tangential_damping > 0.0:
        eta_t = 2.0 * tangential_damping * math.sqrt(m_eff * k_t)
    ftx = -k_t * ux - eta_t * tx
    fty = -k_t * uy - eta_t * ty
    ftz = -k_t * uz - eta_t * tz
    ft = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
    sliding = hist[k, H_SLIDING]
    cap = mu_d * fcap
    if sliding == 0.0 and ft > mu_s * fcap:
        sliding = 1.0
    elif sliding != 0.0 and ft <= cap:
        sliding = 0.0
    if sliding != 0.0:
        if ft > 0.0:
            s = cap / ft
            ftx *= s
            fty *= s
            ftz *= s
        # the spring takes what the cap leaves after damping
        ux = -(ftx + eta_t * tx) / k_t
        uy = -(fty + eta_t * ty) / k_t
        uz = -(ftz + eta_t * tz) / k_t
    hist[k, H_UX] = ux
    hist[k, H_UY] = uy
    hist[k, H_UZ] = uz
    hist[k, H_SLIDING] = sliding
    fx += ftx
    fy += fty
    fz += ftz
    # ---- rolling resistance
    mx = 0.0
    my = 0.0
    mz = 0.0
    if rolling_law != 0 and mu_r > 0.0:
        wn = wx * nx + wy * ny + wz * nz
        rx = wx - wn * nx
        ry = wy - wn * ny
        rz = wz - wn * nz
        wr = math.sqrt(rx * rx + ry * ry + rz * rz)
        mcap = mu_r * r_eff * fcap
        if rolling_law == 1:  # constant moment (Ai et al. 2011, model A)
            if wr > 0.0:
                stop = inertia_eff * wr / dt
                mag = mcap if mcap < stop else stop
                mx = -mag * rx / wr
                my = -mag * ry / wr
                mz = -mag * rz / wr
        else:  # elastic-plastic spring (Ai et al. 2011, model C)
            k_r = 2.25 * mu_r * mu_r * k_nl * r_eff * r_eff
            _rotate_into_plane(hist, k, H_MX, nx, ny, nz)
            sx = hist[k, H_MX] - k_r * rx * dt
            sy = hist[k, H_MY] - k_r * ry * dt
            sz = hist[k, H_MZ] - k_r * rz * dt
            sm = math.sqrt(sx * sx + sy * sy + sz * sz)
            if sm > mcap:
                s = mcap / sm
                sx *= s
                sy *= s
                sz *= s
                mx, my, mz = sx, sy, sz
            else:
                c_r = 0.0
                if inertia_eff < math.inf:
                    c_r = 2.0 * rolling_damping * math.sqrt(inertia_eff * k_r)
                mx = sx - c_r * rx
                my = sy - c_r * ry
                mz = sz - c_r * rz
            hist[k, H_MX] = sx
            hist[k, H_MY] = sy
            hist[k, H_MZ] = sz
    return fx, fy, fz, mx, my, mz, fn
