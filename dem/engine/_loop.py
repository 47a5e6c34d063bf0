"""The compiled time loop: velocity Verlet, neighbour lists, contacts, inlets, checks (internal).

Everything from the first to the last step runs here, with no Python per
step. ``run_loop`` returns a status code (0 ok, 1 NaN, 2 absurd speed,
3 kinetic energy without a source) that the Python wrapper turns into an
exception; what was recorded until then stays in the record arrays.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from dem.engine._geometry import (EDGE_AB, EDGE_BC, EDGE_CA, FACE, VERTEX_A, VERTEX_B,
                                  VERTEX_C, closest_point_triangle, quat_integrate)
from dem.engine._jit import JIT, PJIT
from dem.engine._laws import N_HISTORY, contact_force
from dem.engine._neighbors import build_pairs, build_wall_candidates

STATUS_OK, STATUS_NAN, STATUS_SPEED, STATUS_ENERGY = 0, 1, 2, 3

# fpar slots
F_DT, F_GX, F_GY, F_GZ, F_LOX, F_LOY, F_LOZ, F_HIX, F_HIY, F_HIZ, F_CS, F_SKIN, \
    F_MAXV, F_REACH, F_GREF, F_WALLE = range(16)
# ipar slots
I_NSTEPS, I_DX, I_DY, I_DZ, I_NLAW, I_TLAW, I_RLAW, I_CHECK, I_RECORD, I_MOVING, I_PARALLEL = \
    range(11)
# info slots (returned)
O_STATUS, O_STEP, O_PARTICLE, O_REBUILDS, O_FRAMES, O_INSERTED = range(6)


@nb.njit(**PJIT)
def _kick_drift(pos, vel, angvel, quat, force, torque, active, inv_mass, inv_inertia,
                pos_build, disp2, g, dt):
    hdt = 0.5 * dt
    for i in nb.prange(pos.shape[0]):
        if active[i] != 1:
            disp2[i] = 0.0
            continue
        im = inv_mass[i]
        for a in range(3):
            vel[i, a] += (force[i, a] * im + g[a]) * hdt
            pos[i, a] += vel[i, a] * dt
        ii = inv_inertia[i]
        if ii > 0.0:
            for a in range(3):
                angvel[i, a] += torque[i, a] * ii * hdt
            quat_integrate(quat, i, angvel[i, 0], angvel[i, 1], angvel[i, 2], dt)
        dx = pos[i, 0] - pos_build[i, 0]
        dy = pos[i, 1] - pos_build[i, 1]
        dz = pos[i, 2] - pos_build[i, 2]
        disp2[i] = dx * dx + dy * dy + dz * dz


@nb.njit(**PJIT)
def _pair_forces(pos, vel, angvel, radius, mass, inv_inertia, kp, mat, row_i, col, hist,
                 tab_e, tab_mus, tab_mud, tab_mur, tab_ktr, tab_rd, tab_td,
                 nlaw, tlaw, rlaw, dt, pf, pti, ptj, pcontact):
    for k in nb.prange(col.shape[0]):
        i = row_i[k]
        j = col[k]
        rx = pos[j, 0] - pos[i, 0]
        ry = pos[j, 1] - pos[i, 1]
        rz = pos[j, 2] - pos[i, 2]
        d2 = rx * rx + ry * ry + rz * rz
        rsum = radius[i] + radius[j]
        if d2 >= rsum * rsum or d2 == 0.0:
            for h in range(N_HISTORY):
                hist[k, h] = 0.0
            for a in range(3):
                pf[k, a] = 0.0
                pti[k, a] = 0.0
                ptj[k, a] = 0.0
            pcontact[k] = 0
            continue
        d = math.sqrt(d2)
        nx = rx / d
        ny = ry / d
        nz = rz / d
        delta = rsum - d
        # contact point halfway through the overlap
        li = radius[i] - 0.5 * delta
        lj = radius[j] - 0.5 * delta
        cix, ciy, ciz = li * nx, li * ny, li * nz      # c - x_i
        cjx, cjy, cjz = -lj * nx, -lj * ny, -lj * nz   # c - x_j
        wi0, wi1, wi2 = angvel[i, 0], angvel[i, 1], angvel[i, 2]
        wj0, wj1, wj2 = angvel[j, 0], angvel[j, 1], angvel[j, 2]
        vx = (vel[i, 0] + wi1 * ciz - wi2 * ciy) - (vel[j, 0] + wj1 * cjz - wj2 * cjy)
        vy = (vel[i, 1] + wi2 * cix - wi0 * ciz) - (vel[j, 1] + wj2 * cjx - wj0 * cjz)
        vz = (vel[i, 2] + wi0 * ciy - wi1 * cix) - (vel[j, 2] + wj0 * cjy - wj1 * cjx)
        k_nl = kp[i] * kp[j] / (kp[i] + kp[j])
        m_eff = mass[i] * mass[j] / (mass[i] + mass[j])
        isum = inv_inertia[i] + inv_inertia[j]
        i_eff = 1.0 / isum if isum > 0.0 else math.inf
        r_eff = radius[i] * radius[j] / rsum
        a = mat[i]
        b = mat[j]
        fx, fy, fz, mx, my, mz, fn = contact_force(
            nlaw, tlaw, rlaw, hist, k, nx, ny, nz, delta, vx, vy, vz,
            wi0 - wj0, wi1 - wj1, wi2 - wj2, k_nl, m_eff, i_eff, r_eff,
            tab_e[a, b], tab_mus[a, b], tab_mud[a, b], tab_mur[a, b], tab_ktr[a, b],
            tab_rd[a, b], tab_td[a, b], dt)
        pf[k, 0] = fx
        pf[k, 1] = fy
        pf[k, 2] = fz
        pti[k, 0] = ciy * fz - ciz * fy + mx
        pti[k, 1] = ciz * fx - cix * fz + my
        pti[k, 2] = cix * fy - ciy * fx + mz
        ptj[k, 0] = -(cjy * fz - cjz * fy) - mx
        ptj[k, 1] = -(cjz * fx - cjx * fz) - my
        ptj[k, 2] = -(cjx * fy - cjy * fx) - mz
        pcontact[k] = 1


@nb.njit(**JIT)
def _edge_shared(face_edge, f, e):
    return face_edge[f, 0] == e or face_edge[f, 1] == e or face_edge[f, 2] == e


@nb.njit(**PJIT)
def _particle_forces(pos, vel, angvel, force, torque, active, radius, mass, inv_mass,
                     inv_inertia, kp, lsize, mat, row, trow, tpair, pf, pti, ptj, pcontact,
                     verts, faces, face_wall, face_edge, edge_vert, face_normal,
                     wall_vel_now, wall_e, wall_mat, wrow, wcol, whist, cand_kind, cand_feat,
                     cand_q, cand_f, tab_e, tab_mus, tab_mud, tab_mur, tab_ktr, tab_rd, tab_td,
                     nlaw, tlaw, rlaw, g, dt, kick, ncontact):
    hdt = 0.5 * dt
    for i in nb.prange(pos.shape[0]):
        if active[i] != 1:
            continue
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        nc = 0
        for k in range(row[i], row[i + 1]):
            fx += pf[k, 0]
            fy += pf[k, 1]
            fz += pf[k, 2]
            tx += pti[k, 0]
            ty += pti[k, 1]
            tz += pti[k, 2]
            nc += pcontact[k]
        for s in range(trow[i], trow[i + 1]):
            k = tpair[s]
            fx -= pf[k, 0]
            fy -= pf[k, 1]
            fz -= pf[k, 2]
            tx += ptj[k, 0]
            ty += ptj[k, 1]
            tz += ptj[k, 2]
            nc += pcontact[k]
        # ---- walls: closest features, then one contact per touched feature
        a0 = wrow[i]
        a1 = wrow[i + 1]
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        ri = radius[i]
        for u in range(a0, a1):
            f = wcol[u]
            qx, qy, qz, reg = closest_point_triangle(
                px, py, pz, verts[faces[f, 0]], verts[faces[f, 1]], verts[faces[f, 2]])
            cand_q[u, 0] = qx
            cand_q[u, 1] = qy
            cand_q[u, 2] = qz
            dx = px - qx
            dy = py - qy
            dz = pz - qz
            if dx * dx + dy * dy + dz * dz >= ri * ri:
                cand_kind[u] = -1
            elif reg == FACE:
                cand_kind[u] = 0
                cand_feat[u] = f
            elif reg == EDGE_AB:
                cand_kind[u] = 1
                cand_feat[u] = face_edge[f, 0]
            elif reg == EDGE_BC:
                cand_kind[u] = 1
                cand_feat[u] = face_edge[f, 1]
            elif reg == EDGE_CA:
                cand_kind[u] = 1
                cand_feat[u] = face_edge[f, 2]
            elif reg == VERTEX_A:
                cand_kind[u] = 2
                cand_feat[u] = faces[f, 0]
            elif reg == VERTEX_B:
                cand_kind[u] = 2
                cand_feat[u] = faces[f, 1]
            else:
                cand_kind[u] = 2
                cand_feat[u] = faces[f, 2]
        for u in range(a0, a1):
            kind = cand_kind[u]
            keep = kind >= 0
            if kind == 1:
                e = cand_feat[u]
                for v in range(a0, a1):
                    if (cand_kind[v] == 0 and _edge_shared(face_edge, wcol[v], e)) or \
                            (v < u and cand_kind[v] == 1 and cand_feat[v] == e):
                        keep = False
                        break
            elif kind == 2:
                p = cand_feat[u]
                for v in range(a0, a1):
                    kv = cand_kind[v]
                    fv = wcol[v]
                    if kv == 0 and (faces[fv, 0] == p or faces[fv, 1] == p or faces[fv, 2] == p):
                        keep = False
                    elif kv == 1 and (edge_vert[cand_feat[v], 0] == p or
                                      edge_vert[cand_feat[v], 1] == p):
                        keep = False
                    elif kv == 2 and v < u and cand_feat[v] == p:
                        keep = False
                    if not keep:
                        break
            if not keep:
                for h in range(N_HISTORY):
                    whist[u, h] = 0.0
                cand_f[u, 0] = 0.0
                cand_f[u, 1] = 0.0
                cand_f[u, 2] = 0.0
                continue
            f = wcol[u]
            dx = cand_q[u, 0] - px
            dy = cand_q[u, 1] - py
            dz = cand_q[u, 2] - pz
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d > 1e-12 * ri:
                nx = dx / d
                ny = dy / d
                nz = dz / d
            else:
                nx = -face_normal[f, 0]
                ny = -face_normal[f, 1]
                nz = -face_normal[f, 2]
            delta = ri - d
            li = ri - 0.5 * delta
            cix, ciy, ciz = li * nx, li * ny, li * nz
            w = face_wall[f]
            w0, w1, w2 = angvel[i, 0], angvel[i, 1], angvel[i, 2]
            vx = vel[i, 0] + w1 * ciz - w2 * ciy - wall_vel_now[w, 0]
            vy = vel[i, 1] + w2 * cix - w0 * ciz - wall_vel_now[w, 1]
            vz = vel[i, 2] + w0 * ciy - w1 * cix - wall_vel_now[w, 2]
            kw = wall_e[w] * lsize[i]
            k_nl = kp[i] * kw / (kp[i] + kw)
            ii = inv_inertia[i]
            i_eff = 1.0 / ii if ii > 0.0 else math.inf
            a = mat[i]
            b = wall_mat[w]
            cfx, cfy, cfz, mx, my, mz, fn = contact_force(
                nlaw, tlaw, rlaw, whist, u, nx, ny, nz, delta, vx, vy, vz, w0, w1, w2,
                k_nl, mass[i], i_eff, ri, tab_e[a, b], tab_mus[a, b], tab_mud[a, b],
                tab_mur[a, b], tab_ktr[a, b], tab_rd[a, b], tab_td[a, b], dt)
            cand_f[u, 0] = cfx
            cand_f[u, 1] = cfy
            cand_f[u, 2] = cfz
            fx += cfx
            fy += cfy
            fz += cfz
            tx += ciy * cfz - ciz * cfy + mx
            ty += ciz * cfx - cix * cfz + my
            tz += cix * cfy - ciy * cfx + mz
            nc += 1
        force[i, 0] = fx
        force[i, 1] = fy
        force[i, 2] = fz
        torque[i, 0] = tx
        torque[i, 1] = ty
        torque[i, 2] = tz
        ncontact[i] = nc
        if kick:
            im = inv_mass[i]
            vel[i, 0] += (fx * im + g[0]) * hdt
            vel[i, 1] += (fy * im + g[1]) * hdt
            vel[i, 2] += (fz * im + g[2]) * hdt
            ii = inv_inertia[i]
            if ii > 0.0:
                angvel[i, 0] += tx * ii * hdt
                angvel[i, 1] += ty * ii * hdt
                angvel[i, 2] += tz * ii * hdt


# serial twins of the parallel kernels: small scenes run without thread launches
_kick_drift_s = nb.njit(**JIT)(_kick_drift.py_func)
_pair_forces_s = nb.njit(**JIT)(_pair_forces.py_func)
_particle_forces_s = nb.njit(**JIT)(_particle_forces.py_func)


@nb.njit(**JIT)
def _grid(pos, active, cs0, max_cells):
    """Cell grid over the bounding box of the active particles: (lo, cs, dims)."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for i in range(pos.shape[0]):
        if active[i] == 1:
            for a in range(3):
                lo[a] = min(lo[a], pos[i, a])
                hi[a] = max(hi[a], pos[i, a])
    if lo[0] > hi[0]:
        lo[:] = 0.0
        hi[:] = 0.0
    cs = cs0
    dims = np.ones(3, np.int64)
    while True:
        for a in range(3):
            dims[a] = int((hi[a] - lo[a]) / cs) + 1
        if dims[0] * dims[1] * dims[2] <= max_cells:
            break
        cs *= 1.5
    return lo, cs, dims


@nb.njit(**JIT)
def _row_owner(row, npair):
    owner = np.empty(npair, np.int64)
    for i in range(row.shape[0] - 1):
        for k in range(row[i], row[i + 1]):
            owner[k] = i
    return owner


@nb.njit(**JIT)
def _energy(vel, angvel, active, mass, inv_inertia):
    ke = 0.0
    for i in range(vel.shape[0]):
        if active[i] == 1:
            ke += 0.5 * mass[i] * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
            if inv_inertia[i] > 0.0:
                ke += 0.5 / inv_inertia[i] * (angvel[i, 0] ** 2 + angvel[i, 1] ** 2
                                              + angvel[i, 2] ** 2)
    return ke


@nb.njit(**JIT)
def _potential(pos, i, mass, g, gref):
    return mass[i] * (gref - (g[0] * pos[i, 0] + g[1] * pos[i, 1] + g[2] * pos[i, 2]))


@nb.njit(**JIT)
def _record(fr, t, pos, vel, angvel, quat, active, ncontact, mass, inv_inertia, wcol, cand_f,
            face_wall, wall_disp, rec_time, rec_pos, rec_vel, rec_w, rec_q, rec_cc, rec_ke,
            rec_nact, rec_wf, rec_wd):
    rec_time[fr] = t
    nact = 0
    for i in range(pos.shape[0]):
        if active[i] == 1:
            nact += 1
            for a in range(3):
                rec_pos[fr, i, a] = pos[i, a]
                rec_vel[fr, i, a] = vel[i, a]
                rec_w[fr, i, a] = angvel[i, a]
            for a in range(4):
                rec_q[fr, i, a] = quat[i, a]
            rec_cc[fr, i] = ncontact[i]
        else:
            for a in range(3):
                rec_pos[fr, i, a] = np.nan
                rec_vel[fr, i, a] = np.nan
                rec_w[fr, i, a] = np.nan
            for a in range(4):
                rec_q[fr, i, a] = np.nan
            rec_cc[fr, i] = -1
    rec_nact[fr] = nact
    rec_ke[fr] = _energy(vel, angvel, active, mass, inv_inertia)
    for w in range(rec_wf.shape[1]):
        for a in range(3):
            rec_wf[fr, w, a] = 0.0
            rec_wd[fr, w, a] = wall_disp[w, a]
    for u in range(wcol.shape[0]):
        w = face_wall[wcol[u]]
        for a in range(3):
            rec_wf[fr, w, a] -= cand_f[u, a]


@nb.njit(**JIT)
def run_loop(fpar, ipar, pos, vel, angvel, quat, active, inserted_at, removed_at,
             radius, mass, inv_mass, inv_inertia, kp, lsize, mat,
             tab_e, tab_mus, tab_mud, tab_mur, tab_ktr, tab_rd, tab_td,
             verts0, vert_wall, faces, face_wall, face_edge, edge_vert, face_normal,
             wall_vel, wall_t0, wall_t1, wall_e, wall_mat,
             ins_particle, ins_time, ins_pos, ins_vel, ins_quat,
             rec_time, rec_pos, rec_vel, rec_w, rec_q, rec_cc, rec_ke, rec_nact, rec_wf,
             rec_wd, info):
    """Advance the scene ``ipar[I_NSTEPS]`` steps; see the module docstring."""
    n = pos.shape[0]
    nw = wall_vel.shape[0]
    dt = fpar[F_DT]
    g = np.array([fpar[F_GX], fpar[F_GY], fpar[F_GZ]])
    lo = np.array([fpar[F_LOX], fpar[F_LOY], fpar[F_LOZ]])
    hi = np.array([fpar[F_HIX], fpar[F_HIY], fpar[F_HIZ]])
    cs = fpar[F_CS]
    skin = fpar[F_SKIN]
    max_speed = fpar[F_MAXV]
    reach = fpar[F_REACH]
    gref = fpar[F_GREF]
    wall_e_per_mass = fpar[F_WALLE]
    nsteps = ipar[I_NSTEPS]
    dims = np.array([ipar[I_DX], ipar[I_DY], ipar[I_DZ]])
    nlaw, tlaw, rlaw = ipar[I_NLAW], ipar[I_TLAW], ipar[I_RLAW]
    check_every = ipar[I_CHECK]
    record_every = ipar[I_RECORD]
    moving = ipar[I_MOVING] != 0
    par = ipar[I_PARALLEL] != 0
    cs0 = cs
    max_cells = 4 * n + 64

    force = np.zeros((n, 3))
    torque = np.zeros((n, 3))
    ncontact = np.zeros(n, np.int64)
    disp2 = np.zeros(n)
    verts = verts0.copy()
    wall_disp = np.zeros((nw, 3))
    wall_vel_now = np.zeros((nw, 3))
    wall_disp_build = np.zeros((nw, 3))
    for w in range(nw):
        if wall_t0[w] <= 0.0 < wall_t1[w]:
            for a in range(3):
                wall_vel_now[w, a] = wall_vel[w, a]

    # energy budget: kinetic + potential (>= 0 inside the domain) of what is present
    budget = _energy(vel, angvel, active, mass, inv_inertia)
    for i in range(n):
        if active[i] == 1:
            budget += _potential(pos, i, mass, g, gref) + mass[i] * wall_e_per_mass

    glo, cs, dims = _grid(pos, active, cs0, max_cells)
    empty_row = np.zeros(1, np.int64)
    empty_col = np.empty(0, np.int64)
    empty_hist = np.empty((0, N_HISTORY))
    row, col, hist, trow, tpair = build_pairs(pos, radius, active, glo, cs, dims, skin,
                                              empty_row, empty_col, empty_hist)
    wrow, wcol, whist = build_wall_candidates(pos, radius, active, verts, faces, glo, cs, dims,
                                              skin, reach, empty_row, empty_col, empty_hist)
    rebuilds = 1
    pos_build = pos.copy()
    row_i = _row_owner(row, col.shape[0])
    pf = np.zeros((col.shape[0], 3))
    pti = np.zeros((col.shape[0], 3))
    ptj = np.zeros((col.shape[0], 3))
    pcontact = np.zeros(col.shape[0], np.int64)
    cand_kind = np.zeros(wcol.shape[0], np.int64)
    cand_feat = np.zeros(wcol.shape[0], np.int64)
    cand_q = np.zeros((wcol.shape[0], 3))
    cand_f = np.zeros((wcol.shape[0], 3))

    _pair_forces_s(pos, vel, angvel, radius, mass, inv_inertia, kp, mat, row_i, col, hist,
                   tab_e, tab_mus, tab_mud, tab_mur, tab_ktr, tab_rd, tab_td, nlaw, tlaw, rlaw,
                   dt, pf, pti, ptj, pcontact)
    _particle_forces_s(pos, vel, angvel, force, torque, active, radius, mass, inv_mass,
                       inv_inertia, kp, lsize, mat, row, trow, tpair, pf, pti, ptj, pcontact,
                       verts, faces, face_wall, face_edge, edge_vert, face_normal, wall_vel_now,
                       wall_e, wall_mat, wrow, wcol, whist, cand_kind, cand_feat, cand_q, cand_f,
                       tab_e, tab_mus, tab_mud, tab_mur, tab_ktr, tab_rd, tab_td, nlaw, tlaw,
                       rlaw, g, dt, False, ncontact)
    frame = 0
    _record(frame, 0.0, pos, vel, angvel, quat, active, ncontact, mass, inv_inertia, wcol,
            cand_f, face_wall, wall_disp, rec_time, rec_pos, rec_vel, rec_w, rec_q, rec_cc,
            rec_ke, rec_nact, rec_wf, rec_wd)
    frame = 1
    next_ins = 0
    n_ins = ins_time.shape[0]
    status = STATUS_OK
    bad = -1
    step = 0
    for step in range(1, nsteps + 1):
        t = step * dt
        if par:
            _kick_drift(pos, vel, angvel, quat, force, torque, active, inv_mass, inv_inertia,
                        pos_build, disp2, g, dt)
        else:
            _kick_drift_s(pos, vel, angvel, quat, force, torque, active, inv_mass, inv_inertia,
                          pos_build, disp2, g, dt)
        rebuild = False
        if moving:
            for w in range(nw):
                tau = min(max(t - wall_t0[w], 0.0), wall_t1[w] - wall_t0[w])
                on = wall_t0[w] <= t < wall_t1[w]
                for a in range(3):
                    wall_disp[w, a] = wall_vel[w, a] * tau
                    wall_vel_now[w, a] = wall_vel[w, a] if on else 0.0
            for v in range(verts.shape[0]):
                w = vert_wall[v]
                for a in range(3):
                    verts[v, a] = verts0[v, a] + wall_disp[w, a]
        # particles leaving the domain are removed; leaving at an absurd speed is a blow-up
        for i in range(n):
            if active[i] == 1:
                out = False
                for a in range(3):
                    x = pos[i, a]
                    if not (lo[a] <= x <= hi[a]):
                        out = True
                if out:
                    sp = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
                    if not (sp <= max_speed):
                        status = STATUS_NAN if sp != sp else STATUS_SPEED
                        bad = i
                        break
                    active[i] = 2
                    removed_at[i] = t
                    rebuild = True
        if status != STATUS_OK:
            break
        # inlets
        while next_ins < n_ins and ins_time[next_ins] <= t + 0.5 * dt:
            p = ins_particle[next_ins]
            placed = False
            for c in range(ins_pos.shape[1]):
                free = True
                for j in range(n):
                    if active[j] == 1:
                        dx = pos[j, 0] - ins_pos[next_ins, c, 0]
                        dy = pos[j, 1] - ins_pos[next_ins, c, 1]
                        dz = pos[j, 2] - ins_pos[next_ins, c, 2]
                        rr = radius[j] + radius[p]
                        if dx * dx + dy * dy + dz * dz < rr * rr:
                            free = False
                            break
                if free:
                    for a in range(3):
                        pos[p, a] = ins_pos[next_ins, c, a]
                        vel[p, a] = ins_vel[next_ins, a]
                        angvel[p, a] = 0.0
                        force[p, a] = 0.0
                        torque[p, a] = 0.0
                    for a in range(4):
                        quat[p, a] = ins_quat[next_ins, a]
                    active[p] = 1
                    inserted_at[p] = t
                    budget += 0.5 * mass[p] * (vel[p, 0] ** 2 + vel[p, 1] ** 2 + vel[p, 2] ** 2)
                    budget += _potential(pos, p, mass, g, gref) + mass[p] * wall_e_per_mass
                    placed = True
                    break
            if not placed:
                break
            next_ins += 1
            rebuild = True
        # neighbour lists
        if not rebuild:
            dmax2 = 0.0
            for i in range(n):
                if disp2[i] > dmax2:
                    dmax2 = disp2[i]
            dmax = math.sqrt(dmax2)
            wmax = 0.0
            if moving:
                for w in range(nw):
                    ww = math.sqrt((wall_disp[w, 0] - wall_disp_build[w, 0]) ** 2
                                   + (wall_disp[w, 1] - wall_disp_build[w, 1]) ** 2
                                   + (wall_disp[w, 2] - wall_disp_build[w, 2]) ** 2)
                    wmax = max(wmax, ww)
            rebuild = 2.0 * dmax > skin or dmax + wmax > skin
        if rebuild:
            glo, cs, dims = _grid(pos, active, cs0, max_cells)
            row, col, hist, trow, tpair = build_pairs(pos, radius, active, glo, cs, dims, skin,
                                                      row, col, hist)
            wrow, wcol, whist = build_wall_candidates(pos, radius, active, verts, faces, glo,
                                                      cs, dims, skin, reach, wrow, wcol, whist)
            rebuilds += 1
            pos_build[:, :] = pos
            wall_disp_build[:, :] = wall_disp
            row_i = _row_owner(row, col.shape[0])
            if pf.shape[0] < col.shape[0]:
                pf = np.zeros((col.shape[0], 3))
                pti = np.zeros((col.shape[0], 3))
                ptj = np.zeros((col.shape[0], 3))
                pcontact = np.zeros(col.shape[0], np.int64)
            if cand_kind.shape[0] != wcol.shape[0]:
                cand_kind = np.zeros(wcol.shape[0], np.int64)
                cand_feat = np.zeros(wcol.shape[0], np.int64)
                cand_q = np.zeros((wcol.shape[0], 3))
                cand_f = np.zeros((wcol.shape[0], 3))
        if par:
            _pair_forces(pos, vel, angvel, radius, mass, inv_inertia, kp, mat, row_i, col, hist,
                         tab_e, tab_mus, tab_mud, tab_mur, tab_ktr, tab_rd, tab_td, nlaw, tlaw,
                         rlaw, dt, pf, pti, ptj, pcontact)
            _particle_forces(pos, vel, angvel, force, torque, active, radius, mass, inv_mass,
                             inv_inertia, kp, lsize, mat, row, trow, tpair, pf, pti, ptj,
                             pcontact, verts, faces, face_wall, face_edge, edge_vert, face_normal,
                             wall_vel_now, wall_e, wall_mat, wrow, wcol, whist, cand_kind,
                             cand_feat, cand_q, cand_f, tab_e, tab_mus, tab_mud, tab_mur, tab_ktr,
                             tab_rd, tab_td, nlaw, tlaw, rlaw, g, dt, True, ncontact)
        else:
            _pair_forces_s(pos, vel, angvel, radius, mass, inv_inertia, kp, mat, row_i, col,
                           hist, tab_e, tab_mus, tab_mud, tab_mur, tab_ktr, tab_rd, tab_td, nlaw,
                           tlaw, rlaw, dt, pf, pti, ptj, pcontact)
            _particle_forces_s(pos, vel, angvel, force, torque, active, radius, mass, inv_mass,
                               inv_inertia, kp, lsize, mat, row, trow, tpair, pf, pti, ptj,
                               pcontact, verts, faces, face_wall, face_edge, edge_vert,
                               face_normal, wall_vel_now, wall_e, wall_mat, wrow, wcol, whist,
                               cand_kind, cand_feat, cand_q, cand_f, tab_e, tab_mus, tab_mud,
                               tab_mur, tab_ktr, tab_rd, tab_td, nlaw, tlaw, rlaw, g, dt, True,
                               ncontact)
        if step % check_every == 0 or step == nsteps:
            vmax2 = 0.0
            for i in range(n):
                if active[i] == 1:
                    s2 = 0.0
                    for a in range(3):
                        s2 += vel[i, a] ** 2 + angvel[i, a] * 0.0 + pos[i, a] * 0.0
                    if s2 != s2:
                        status = STATUS_NAN
                        bad = i
                        break
                    if s2 > vmax2:
                        vmax2 = s2
                        bad = i
            if status == STATUS_OK and not (math.sqrt(vmax2) <= max_speed):
                status = STATUS_SPEED
            if status == STATUS_OK:
                ke = _energy(vel, angvel, active, mass, inv_inertia)
                if ke != ke:
                    status = STATUS_NAN
                elif ke > 1.5 * budget + 1e-12:
                    status = STATUS_ENERGY
            if status != STATUS_OK:
                break
            bad = -1
        if step % record_every == 0 and frame < rec_time.shape[0]:
            _record(frame, t, pos, vel, angvel, quat, active, ncontact, mass, inv_inertia,
                    wcol, cand_f, face_wall, wall_disp, rec_time, rec_pos, rec_vel, rec_w,
                    rec_q, rec_cc, rec_ke, rec_nact, rec_wf, rec_wd)
            frame += 1
    info[O_STATUS] = status
    info[O_STEP] = step
    info[O_PARTICLE] = bad
    info[O_REBUILDS] = rebuilds
    info[O_FRAMES] = frame
    info[O_INSERTED] = next_ins
    return status
