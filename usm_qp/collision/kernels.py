"""Compiled parts of the collision step (usm_qp.jit): broad phase, result rows, Jacobians.

Coal's narrow phase runs in C++ (``pin.computeDistances``); what surrounds it here was
~25 us of numpy calls per step on 12 colliders x 8 obstacle geoms and is one kernel
call each side of it.
"""

from __future__ import annotations

import numpy as np

from usm_qp.jit import jit

NORMAL_MIN2 = 0.25  # a Coal normal with |n|^2 below this (or NaN) is degenerate


@jit
def broad_phase(centres, idx, reach2, box_centre, box_half, offset, mask):
    """Mark in ``mask[i, offset + g]`` the pairs (collider idx[a], obstacle geom g) whose
    bounding sphere (centre, radius) is within the influence distance of the geom's
    world AABB (``reach2[a] = (radius + d_i)^2``); their pair indices i * G + g.

    Rows of colliders not in ``idx`` are cleared.
    """
    G = box_centre.shape[0]
    if idx.size != centres.shape[0]:
        mask[:centres.shape[0], offset:offset + G] = False
    pairs = np.empty(idx.size * G, np.int64)
    count = 0
    for a in range(idx.size):
        i = idx[a]
        for g in range(G):
            d2 = 0.0
            for c in range(3):
                gap = abs(centres[i, c] - box_centre[g, c]) - box_half[g, c]
                if gap > 0.0:
                    d2 += gap * gap
            near = d2 < reach2[a]
            mask[i, offset + g] = near
            if near:
                pairs[count] = i * G + g
                count += 1
    return pairs[:count]


@jit
def fix_normals(P, N, geom, centre, up):
    """Unit normals (k, 3) from Coal's, already negated to point obstacle -> robot: a
    degenerate one (|n|^2 < NORMAL_MIN2 or NaN) becomes the direction from the obstacle
    geom's centre to the robot's witness point, or ``up`` when they coincide."""
    out = N.copy()
    for r in range(N.shape[0]):
        n2 = N[r, 0] ** 2 + N[r, 1] ** 2 + N[r, 2] ** 2
        if n2 > NORMAL_MIN2:  # NaN fails the test too
            continue
        v = P[r] - centre[geom[r]]
        norm = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        out[r] = v / norm if norm > 1e-12 else up
    return out


@jit
def jacobian_rows(P, N, J, support):
    """Rows n^T J_p(p) (k, nv) from the world-frame joint Jacobians J (6, nv) (spatial
    velocity at the world origin): n^T (v + w x p) = [n; p x n]^T [v; w], times each
    collider's support mask (k, nv)."""
    k, nv = P.shape[0], J.shape[1]
    rows = np.empty((k, nv))
    for r in range(k):
        px, py, pz = P[r, 0], P[r, 1], P[r, 2]
        nx, ny, nz = N[r, 0], N[r, 1], N[r, 2]
        w0, w1, w2 = py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx  # p x n
        for c in range(nv):
            rows[r, c] = support[r, c] * (nx * J[0, c] + ny * J[1, c] + nz * J[2, c]
                                          + w0 * J[3, c] + w1 * J[4, c] + w2 * J[5, c])
    return rows


@jit
def gather(results, pairs, below, n_geoms, owner, n_obstacles, compound, centre, up, J,
           support):
    """The rows of a collision step from Coal's results of ``pairs``.

    ``results`` (k, 7): [signed distance, Coal normal (robot -> obstacle), robot witness
    point] per pair. Keeps the pairs with d < ``below`` and, for an obstacle of several
    geoms (``compound``), the nearest geom per (collider, obstacle). Returns collider,
    geom and obstacle indices, d, robot points, unit normals (obstacle -> robot),
    obstacle points (p - d n) and the distance Jacobian rows.
    """
    k = pairs.size
    keep = np.zeros(k, np.bool_)
    best = np.full(n_obstacles, -1, np.int64)
    current = -1
    for r in range(k):
        if not results[r, 0] < below:
            continue
        if not compound:
            keep[r] = True
            continue
        collider = pairs[r] // n_geoms
        if collider != current:  # pairs come grouped by collider
            best[:] = -1
            current = collider
        o = owner[pairs[r] % n_geoms]
        b = best[o]
        if b < 0 or results[r, 0] < results[b, 0]:
            if b >= 0:
                keep[b] = False
            best[o] = r
            keep[r] = True
    sel = np.flatnonzero(keep)
    n = sel.size
    colliders = np.empty(n, np.int64)
    geoms = np.empty(n, np.int64)
    d = np.empty(n)
    P = np.empty((n, 3))
    N = np.empty((n, 3))
    for j in range(n):
        r = sel[j]
        colliders[j], geoms[j] = pairs[r] // n_geoms, pairs[r] % n_geoms
        d[j] = results[r, 0]
        for c in range(3):
            N[j, c] = -results[r, 1 + c]
            P[j, c] = results[r, 4 + c]
    N = fix_normals(P, N, geoms, centre, up)
    obstacles = owner[geoms]
    P_obstacle = P - np.expand_dims(d, 1) * N
    return (colliders, geoms, obstacles, d, P, N, P_obstacle,
            jacobian_rows(P, N, J, support[colliders]))
