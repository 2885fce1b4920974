"""Candidate contact lists: a cell grid with a Verlet skin, linear in N, in 2D or 3D
(the positions' second dimension; in 2D the grid has one layer of cells).

A pair (i, j), i < j, is a candidate while its gap is below ``skin``; the
list stays valid until some particle has moved more than ``skin / 2`` from
where it was when the list was built (then two particles may have closed
the skin between them). Lists are sorted by (i, j), and wall candidates by
(particle, wall), so tangential displacements can be carried from an old
list to a new one by a linear merge: a contact that lives through a rebuild
keeps its spring.
"""

import sys

import numpy as np

from granchan.kernels import _jit
from granchan.kernels._jit import jit


@jit
def _grid(position, cell_size, n_particles):
    """Cell grid over the particles' bounding box (nz = 1 in 2D); cells grow until the grid
    has O(N) cells. Returns the box's low corner (3,), the cell size, nx, ny, nz."""
    dim = position.shape[1]
    low = np.zeros(3)
    extent = np.zeros(3)
    for a in range(dim):  # (loops, not .min()/.max(): those compile for a second longer)
        smallest = largest = position[0, a]
        for p in range(1, position.shape[0]):
            smallest = min(smallest, position[p, a])
            largest = max(largest, position[p, a])
        low[a] = smallest
        extent[a] = largest - smallest
    limit = max(4 * n_particles, 64)
    while True:
        nx = int(extent[0] / cell_size) + 1
        ny = int(extent[1] / cell_size) + 1
        nz = int(extent[2] / cell_size) + 1 if dim == 3 else 1
        if nx * ny * nz <= limit:
            return low, cell_size, nx, ny, nz
        cell_size *= 2.0


@jit
def build_pairs(position, radius, skin):
    """All pairs (i < j) with gap |s_i - s_j| - R_i - R_j < skin, sorted by (i, j).

    position: (N, 2) or (N, 3) [m]; radius: (N,) [m]; skin [m].
    Returns pair_i, pair_j: (P,) int64.
    """
    n = position.shape[0]
    dim = position.shape[1]
    if n < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    low, cell, nx, ny, nz = _grid(position, 2.0 * radius.max() + skin, n)
    cell_of = np.empty(n, np.int64)
    counts = np.zeros(nx * ny * nz + 1, np.int64)
    for p in range(n):
        cx = int((position[p, 0] - low[0]) / cell)
        cy = int((position[p, 1] - low[1]) / cell)
        cz = int((position[p, 2] - low[2]) / cell) if dim == 3 else 0
        cell_of[p] = (cx * ny + cy) * nz + cz
        counts[cell_of[p] + 1] += 1
    for c in range(nx * ny * nz):
        counts[c + 1] += counts[c]
    start = counts.copy()
    members = np.empty(n, np.int64)
    fill = counts[:-1].copy()
    for p in range(n):
        members[fill[cell_of[p]]] = p
        fill[cell_of[p]] += 1

    per_particle = np.zeros(n + 1, np.int64)
    pair_i = np.empty(0, np.int64)
    pair_j = np.empty(0, np.int64)
    for sweep in range(2):  # sweep 0 counts, sweep 1 fills
        if sweep == 1:
            for p in range(n):
                per_particle[p + 1] += per_particle[p]
            pair_i = np.empty(per_particle[n], np.int64)
            pair_j = np.empty(per_particle[n], np.int64)
        for i in range(n):
            cz = cell_of[i] % nz
            cy = (cell_of[i] // nz) % ny
            cx = cell_of[i] // (ny * nz)
            found = 0
            base = per_particle[i] if sweep == 1 else 0
            for ax in range(max(cx - 1, 0), min(cx + 2, nx)):
                for ay in range(max(cy - 1, 0), min(cy + 2, ny)):
                    for az in range(max(cz - 1, 0), min(cz + 2, nz)):
                        c = (ax * ny + ay) * nz + az
                        for m in range(start[c], start[c + 1]):
                            j = members[m]
                            if j <= i:
                                continue
                            dx = position[j, 0] - position[i, 0]
                            dy = position[j, 1] - position[i, 1]
                            dist_sq = dx * dx + dy * dy
                            if dim == 3:
                                dz = position[j, 2] - position[i, 2]
                                dist_sq += dz * dz
                            reach = radius[i] + radius[j] + skin
                            if dist_sq < reach * reach:
                                if sweep == 1:
                                    # insertion keeps each particle's partners sorted
                                    k = base + found
                                    while k > base and pair_j[k - 1] > j:
                                        pair_j[k] = pair_j[k - 1]
                                        k -= 1
                                    pair_j[k] = j
                                    pair_i[base + found] = i
                                found += 1
            if sweep == 0:
                per_particle[i + 1] = found
    return pair_i, pair_j


@jit
def build_wall_contacts(position, radius, wall_point, wall_normal, skin):
    """All (particle, wall) with gap dist - R < skin, sorted by (particle, wall).

    wall_point, wall_normal: (W, 2) or (W, 3), as the positions; the normal points into
    the domain. Returns wall_of, particle_of: (Q,) int64.
    """
    n = position.shape[0]
    dim = position.shape[1]
    n_walls = wall_point.shape[0]
    count = 0
    wall_of = np.empty(0, np.int64)
    particle_of = np.empty(0, np.int64)
    for sweep in range(2):
        if sweep == 1:
            wall_of = np.empty(count, np.int64)
            particle_of = np.empty(count, np.int64)
            count = 0
        for p in range(n):
            for w in range(n_walls):
                dist = (position[p, 0] - wall_point[w, 0]) * wall_normal[w, 0] \
                    + (position[p, 1] - wall_point[w, 1]) * wall_normal[w, 1]
                if dim == 3:
                    dist += (position[p, 2] - wall_point[w, 2]) * wall_normal[w, 2]
                if dist - radius[p] < skin:
                    if sweep == 1:
                        wall_of[count] = w
                        particle_of[count] = p
                    count += 1
    if n_walls == 0 or n == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    return wall_of, particle_of


@jit
def carry_over(old_first, old_second, old_values, new_first, new_second, stride):
    """Values of the old list's entries for the new list (0 where an entry is new).

    Both lists are sorted by the key first * stride + second, each key once.
    """
    values = np.zeros(new_first.shape[0])
    k = 0
    for m in range(new_first.shape[0]):
        key = new_first[m] * stride + new_second[m]
        while k < old_first.shape[0] and old_first[k] * stride + old_second[k] < key:
            k += 1
        if k < old_first.shape[0] and old_first[k] * stride + old_second[k] == key:
            values[m] = old_values[k]
    return values


@jit(inline="always")
def max_displacement_sq(position, reference):
    """max_i |s_i - s_i(ref)|^2 [m^2] over (N, 2) or (N, 3) positions: how far the
    particles moved since the lists were built at ``reference`` (the sum over the axes
    in order, (dx^2 + dy^2) + dz^2)."""
    worst = 0.0
    for p in range(position.shape[0]):
        d2 = 0.0
        for a in range(position.shape[1]):
            d = position[p, a] - reference[p, a]
            d2 += d * d
        if d2 > worst:
            worst = d2
    return worst


# content stamps (granchan.kernels._jit.stamp_with_sources): a checkout keeps the cache
_jit.stamp_with_sources(globals(), _jit, sys.modules[__name__])
