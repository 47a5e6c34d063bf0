"""Cell grid and Verlet neighbour lists with a skin, history carried across rebuilds (internal).

Particle pairs are kept in a half list in CSR form (row i holds the j > i
within r_i + r_j + skin); particle-triangle candidates in a second CSR list
(row i holds the faces within r_i + skin). Each entry owns one history row;
on a rebuild the history of a pair (or particle-face candidate) that is still
listed is copied to its new row, so contact history is kept per pair.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from dem.engine._geometry import closest_point_triangle
from dem.engine._jit import JIT, PJIT


@nb.njit(**JIT)
def cell_index(x, y, z, lo, cs, dims):
    ix = int((x - lo[0]) / cs)
    iy = int((y - lo[1]) / cs)
    iz = int((z - lo[2]) / cs)
    ix = min(max(ix, 0), dims[0] - 1)
    iy = min(max(iy, 0), dims[1] - 1)
    iz = min(max(iz, 0), dims[2] - 1)
    return (iz * dims[1] + iy) * dims[0] + ix


@nb.njit(**JIT)
def bin_particles(pos, active, lo, cs, dims):
    """Counting sort of active particles into cells: (cell_of, cell_start, cell_items)."""
    n = pos.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    cell_of = np.full(n, -1, np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        if active[i] == 1:
            c = cell_index(pos[i, 0], pos[i, 1], pos[i, 2], lo, cs, dims)
            cell_of[i] = c
            count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    start = count.copy()
    fill = count[:-1].copy()
    items = np.empty(max(count[-1], 1), np.int64)
    for i in range(n):
        c = cell_of[i]
        if c >= 0:
            items[fill[c]] = i
            fill[c] += 1
    return cell_of, start, items


@nb.njit(**JIT)
def _sort_segment(vals, a, b):
    """Sort vals[a:b] in place (insertion sort: the rows are short)."""
    for u in range(a + 1, b):
        v = vals[u]
        w = u - 1
        while w >= a and vals[w] > v:
            vals[w + 1] = vals[w]
            w -= 1
        vals[w + 1] = v


@nb.njit(**PJIT)
def _scan_pairs(pos, radius, cell_of, cstart, citems, dims, skin, row, pj, fill):
    """Pairs (i, j > i) closer than r_i + r_j + skin, from the 27 cells around i.

    With ``fill`` False, ``row[i + 1]`` receives the count of row i; with ``fill``
    True, row i is written into ``pj[row[i]:]`` and sorted by j.
    """
    n = pos.shape[0]
    for i in nb.prange(n):
        c = cell_of[i]
        if c < 0:
            if not fill:
                row[i + 1] = 0
            continue
        k = row[i] if fill else 0
        cx = c % dims[0]
        cy = (c // dims[0]) % dims[1]
        cz = c // (dims[0] * dims[1])
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= dims[2]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= dims[1]:
                    continue
                for dx in range(-1, 2):
                    x = cx + dx
                    if x < 0 or x >= dims[0]:
                        continue
                    cc = (z * dims[1] + y) * dims[0] + x
                    for s in range(cstart[cc], cstart[cc + 1]):
                        j = citems[s]
                        if j <= i:
                            continue
                        rx = pos[j, 0] - pos[i, 0]
                        ry = pos[j, 1] - pos[i, 1]
                        rz = pos[j, 2] - pos[i, 2]
                        cut = radius[i] + radius[j] + skin
                        if rx * rx + ry * ry + rz * rz < cut * cut:
                            if fill:
                                pj[k] = j
                            k += 1
        if not fill:
            row[i + 1] = k
            continue
        _sort_segment(pj, row[i], k)  # so that history lookups can bisect


@nb.njit(**JIT)
def _find(sorted_vals, a, b, v):
    """Index of v in sorted_vals[a:b], or -1."""
    lo = a
    hi = b
    while lo < hi:
        mid = (lo + hi) // 2
        if sorted_vals[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    if lo < b and sorted_vals[lo] == v:
        return lo
    return -1


@nb.njit(**PJIT)
def _carry_history(row_new, col_new, row_old, col_old, hist_old, hist_new):
    n = row_new.shape[0] - 1
    nold = row_old.shape[0] - 1
    for i in nb.prange(n):
        for k in range(row_new[i], row_new[i + 1]):
            found = -1
            if i < nold:
                found = _find(col_old, row_old[i], row_old[i + 1], col_new[k])
            if found >= 0:
                for h in range(hist_new.shape[1]):
                    hist_new[k, h] = hist_old[found, h]
            else:
                for h in range(hist_new.shape[1]):
                    hist_new[k, h] = 0.0


@nb.njit(**JIT)
def build_pairs(pos, radius, active, lo, cs, dims, skin, row_old, col_old, hist_old):
    """Half neighbour list (CSR) and the carried-over history."""
    n = pos.shape[0]
    cell_of, cstart, citems = bin_particles(pos, active, lo, cs, dims)
    row = np.zeros(n + 1, np.int64)
    col = np.empty(0, np.int64)
    _scan_pairs(pos, radius, cell_of, cstart, citems, dims, skin, row, col, False)
    for i in range(n):
        row[i + 1] += row[i]
    npair = row[n]
    col = np.empty(npair, np.int64)
    _scan_pairs(pos, radius, cell_of, cstart, citems, dims, skin, row, col, True)
    hist = np.empty((npair, hist_old.shape[1]))
    _carry_history(row, col, row_old, col_old, hist_old, hist)
    return row, col, hist


@nb.njit(**JIT)
def bin_faces(verts, faces, lo, cs, dims, reach):
    """Faces binned into every cell their bounding box, grown by ``reach``, overlaps."""
    nf = faces.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    lohi = np.empty((nf, 6), np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for f in range(nf):
        for ax in range(3):
            mn = min(verts[faces[f, 0], ax], verts[faces[f, 1], ax], verts[faces[f, 2], ax])
            mx = max(verts[faces[f, 0], ax], verts[faces[f, 1], ax], verts[faces[f, 2], ax])
            a = int(math.floor((mn - reach - lo[ax]) / cs))
            b = int(math.floor((mx + reach - lo[ax]) / cs))
            lohi[f, ax] = min(max(a, 0), dims[ax] - 1)
            lohi[f, 3 + ax] = min(max(b, 0), dims[ax] - 1)
            if b < 0 or a > dims[ax] - 1:
                lohi[f, ax] = 1
                lohi[f, 3 + ax] = 0  # empty range: face outside the domain
        for z in range(lohi[f, 2], lohi[f, 5] + 1):
            for y in range(lohi[f, 1], lohi[f, 4] + 1):
                for x in range(lohi[f, 0], lohi[f, 3] + 1):
                    count[(z * dims[1] + y) * dims[0] + x + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    items = np.empty(max(count[-1], 1), np.int64)
    for f in range(nf):
        for z in range(lohi[f, 2], lohi[f, 5] + 1):
            for y in range(lohi[f, 1], lohi[f, 4] + 1):
                for x in range(lohi[f, 0], lohi[f, 3] + 1):
                    c = (z * dims[1] + y) * dims[0] + x
                    items[fill[c]] = f
                    fill[c] += 1
    return count, items


@nb.njit(**PJIT)
def _wall_candidates(pos, radius, active, verts, faces, lo, cs, dims, skin,
                     fstart, fitems, row, col, fill):
    n = pos.shape[0]
    for i in nb.prange(n):
        cnt = 0
        if active[i] == 1:
            c = cell_index(pos[i, 0], pos[i, 1], pos[i, 2], lo, cs, dims)
            cut = radius[i] + skin
            k = 0
            if fill:
                k = row[i]
            for s in range(fstart[c], fstart[c + 1]):
                f = fitems[s]
                qx, qy, qz, reg = closest_point_triangle(
                    pos[i, 0], pos[i, 1], pos[i, 2],
                    verts[faces[f, 0]], verts[faces[f, 1]], verts[faces[f, 2]])
                dx = pos[i, 0] - qx
                dy = pos[i, 1] - qy
                dz = pos[i, 2] - qz
                if dx * dx + dy * dy + dz * dz < cut * cut:
                    if fill:
                        col[k] = f
                        k += 1
                    cnt += 1
            if fill:
                _sort_segment(col, row[i], k)
        if not fill:
            row[i + 1] = cnt


@nb.njit(**JIT)
def build_wall_candidates(pos, radius, active, verts, faces, lo, cs, dims, skin, reach,
                          row_old, col_old, hist_old):
    """Particle-face candidate list (CSR) and the carried-over history."""
    n = pos.shape[0]
    if faces.shape[0] == 0:
        return np.zeros(n + 1, np.int64), np.empty(0, np.int64), np.empty((0, hist_old.shape[1]))
    fstart, fitems = bin_faces(verts, faces, lo, cs, dims, reach)
    row = np.zeros(n + 1, np.int64)
    col = np.empty(0, np.int64)
    _wall_candidates(pos, radius, active, verts, faces, lo, cs, dims, skin,
                     fstart, fitems, row, col, False)
    for i in range(n):
        row[i + 1] += row[i]
    col = np.empty(row[n], np.int64)
    _wall_candidates(pos, radius, active, verts, faces, lo, cs, dims, skin,
                     fstart, fitems, row, col, True)
    hist = np.empty((row[n], hist_old.shape[1]))
    _carry_history(row, col, row_old, col_old, hist_old, hist)
    return row, col, hist
