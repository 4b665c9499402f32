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
def _fix_normal(P, N, r, centre, g, up):
    """In place: a degenerate normal N[r] (|n|^2 < NORMAL_MIN2 or NaN) becomes the
    direction from obstacle geom g's centre to the robot's witness point P[r], or ``up``."""
    if N[r, 0] ** 2 + N[r, 1] ** 2 + N[r, 2] ** 2 > NORMAL_MIN2:  # NaN fails the test too
        return
    v0, v1, v2 = P[r, 0] - centre[g, 0], P[r, 1] - centre[g, 1], P[r, 2] - centre[g, 2]
    norm = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if norm > 1e-12:
        N[r, 0], N[r, 1], N[r, 2] = v0 / norm, v1 / norm, v2 / norm
    else:
        N[r, 0], N[r, 1], N[r, 2] = up[0], up[1], up[2]


@jit
def fix_normals(P, N, geom, centre, up):
    """Unit normals (k, 3) from Coal's, already negated to point obstacle -> robot, with
    degenerate ones replaced (:func:`_fix_normal`)."""
    out = N.copy()
    for r in range(N.shape[0]):
        _fix_normal(P, out, r, centre, geom[r], up)
    return out


@jit
def _jacobian_row(P, N, r, J, support, s, out):
    """out[r] = n^T J_p(p) for p = P[r], n = N[r]: [n; p x n]^T [v; w] on the support
    columns support[s] (indices, not row views: a view costs a reference count)."""
    px, py, pz, nx, ny, nz = P[r, 0], P[r, 1], P[r, 2], N[r, 0], N[r, 1], N[r, 2]
    w0, w1, w2 = py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx  # p x n
    for c in range(J.shape[1]):
        out[r, c] = support[s, c] * (nx * J[0, c] + ny * J[1, c] + nz * J[2, c]
                                     + w0 * J[3, c] + w1 * J[4, c] + w2 * J[5, c])


@jit
def jacobian_rows(P, N, J, support):
    """Rows n^T J_p(p) (k, nv) from the world-frame joint Jacobians J (6, nv) (spatial
    velocity at the world origin): n^T (v + w x p) = [n; p x n]^T [v; w], times each
    collider's support mask (k, nv)."""
    rows = np.empty((P.shape[0], J.shape[1]))
    for r in range(P.shape[0]):
        _jacobian_row(P, N, r, J, support, r, rows)
    return rows


@jit
def gather(results, rows, epa, pairs, below, n_geoms, owner, n_obstacles, compound, centre,
           up, J, support):
    """The rows of a collision step from Coal's results of ``pairs``.

    ``results[rows[r]]`` = [signed distance, Coal normal (robot -> obstacle), robot
    witness point] of pair ``pairs[r]``. Keeps the pairs with d < ``below`` and, for an
    obstacle of several geoms (``compound``), the nearest geom per (collider, obstacle).
    Returns (done, I, F): I (n, 2) = [collider, obstacle] indices per kept row, F (n,
    10 + nv) = [d, robot point, unit normal obstacle -> robot, obstacle point p - d n,
    distance Jacobian row] (one array each: returning arrays costs more than filling
    them); done is False, with no rows, when a kept pair is marked in ``epa`` and
    penetrates (its depth must be corrected first, see PairWorkspace.read).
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
            return False, np.zeros((0, 2), np.int64), np.zeros((0, 10 + nv))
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
    idx_out = np.empty((n, 2), np.int64)
    F = np.empty((n, 10 + nv))
    P = F[:, 1:4]
    N = F[:, 4:7]
    j = 0
    for r in range(k):
        if not keep[r]:
            continue
        row, geom = rows[r], pairs[r] % n_geoms
        idx_out[j, 0], idx_out[j, 1] = pairs[r] // n_geoms, owner[geom]
        d = F[j, 0] = results[row, 0]
        for c in range(3):
            N[j, c] = -results[row, 1 + c]
            P[j, c] = results[row, 4 + c]
        _fix_normal(P, N, j, centre, geom, up)
        for c in range(3):
            F[j, 7 + c] = P[j, c] - d * N[j, c]
        _jacobian_row(P, N, j, J, support, idx_out[j, 0], F[:, 10:])
        j += 1
    return True, idx_out, F
