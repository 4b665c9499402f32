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
def _fix_normal(p, n, centre, up):
    """In place: a degenerate normal (|n|^2 < NORMAL_MIN2 or NaN) becomes the direction
    from the obstacle geom's centre to the robot's witness point p, or ``up``."""
    if n[0] ** 2 + n[1] ** 2 + n[2] ** 2 > NORMAL_MIN2:  # NaN fails the test too
        return
    v = p - centre
    norm = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    n[:] = v / norm if norm > 1e-12 else up


@jit
def fix_normals(P, N, geom, centre, up):
    """Unit normals (k, 3) from Coal's, already negated to point obstacle -> robot, with
    degenerate ones replaced (:func:`_fix_normal`)."""
    out = N.copy()
    for r in range(N.shape[0]):
        _fix_normal(P[r], out[r], centre[geom[r]], up)
    return out


@jit
def _jacobian_row(p, n, J, support, out):
    """out = n^T J_p(p): [n; p x n]^T [v; w] on the collider's support columns."""
    w0, w1, w2 = p[1] * n[2] - p[2] * n[1], p[2] * n[0] - p[0] * n[2], p[0] * n[1] - p[1] * n[0]
    for c in range(J.shape[1]):
        out[c] = support[c] * (n[0] * J[0, c] + n[1] * J[1, c] + n[2] * J[2, c]
                               + w0 * J[3, c] + w1 * J[4, c] + w2 * J[5, c])


@jit
def jacobian_rows(P, N, J, support):
    """Rows n^T J_p(p) (k, nv) from the world-frame joint Jacobians J (6, nv) (spatial
    velocity at the world origin): n^T (v + w x p) = [n; p x n]^T [v; w], times each
    collider's support mask (k, nv)."""
    rows = np.empty((P.shape[0], J.shape[1]))
    for r in range(P.shape[0]):
        _jacobian_row(P[r], N[r], J, support[r], rows[r])
    return rows


@jit
def gather(results, rows, epa, pairs, below, n_geoms, owner, n_obstacles, compound, centre,
           up, J, support):
    """The rows of a collision step from Coal's results of ``pairs``.

    ``results[rows[r]]`` = [signed distance, Coal normal (robot -> obstacle), robot
    witness point] of pair ``pairs[r]``. Keeps the pairs with d < ``below`` and, for an
    obstacle of several geoms (``compound``), the nearest geom per (collider, obstacle).
    Returns (done, collider indices, obstacle indices, d, robot points, unit normals
    obstacle -> robot, obstacle points p - d n, distance Jacobian rows); done is False,
    with empty rows, when a kept pair is marked in ``epa`` and penetrates (its depth must
    be corrected first, see PairWorkspace.read).
    """
    k = pairs.size
    nv = J.shape[1]
    keep = np.zeros(k, np.bool_)
    best = np.full(n_obstacles, -1, np.int64)
    current = -1
    for r in range(k):
        d = results[rows[r], 0]
        if not d < below:
            continue
        if d < 0.0 and epa[pairs[r]]:
            return (False, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0),
                    np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, nv)))
        if not compound:
            keep[r] = True
            continue
        collider = pairs[r] // n_geoms
        if collider != current:  # pairs come grouped by collider
            best[:] = -1
            current = collider
        o = owner[pairs[r] % n_geoms]
        b = best[o]
        if b < 0 or d < results[rows[b], 0]:
            if b >= 0:
                keep[b] = False
            best[o] = r
            keep[r] = True
    n = 0
    for r in range(k):
        if keep[r]:
            n += 1
    colliders = np.empty(n, np.int64)
    obstacles = np.empty(n, np.int64)
    dist = np.empty(n)
    P = np.empty((n, 3))
    N = np.empty((n, 3))
    P_obstacle = np.empty((n, 3))
    Jrows = np.empty((n, nv))
    j = 0
    for r in range(k):
        if not keep[r]:
            continue
        row, geom = rows[r], pairs[r] % n_geoms
        colliders[j], obstacles[j] = pairs[r] // n_geoms, owner[geom]
        d = dist[j] = results[row, 0]
        for c in range(3):
            N[j, c] = -results[row, 1 + c]
            P[j, c] = results[row, 4 + c]
        _fix_normal(P[j], N[j], centre[geom], up)
        for c in range(3):
            P_obstacle[j, c] = P[j, c] - d * N[j, c]
        _jacobian_row(P[j], N[j], J, support[colliders[j]], Jrows[j])
        j += 1
    return True, colliders, obstacles, dist, P, N, P_obstacle, Jrows
