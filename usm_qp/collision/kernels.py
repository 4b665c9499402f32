"""Compiled parts of the collision step (usm_qp.jit): broad phase, result rows, Jacobians.

Coal's narrow phase runs in C++ (``pin.computeDistances``); what surrounds it is one
kernel call each side of it (the broad phase writes Pinocchio's active-pair mask, the
gather reads Coal's results in place and returns the step's rows as one array), because
at ~20 pairs a step the cost of a kernel is its call: ~0.05 us per argument and ~0.35 us
per array returned, against ~30 ns of arithmetic per pair.
"""

from __future__ import annotations

import numpy as np

from usm_qp.jit import jit

NORMAL_MIN2 = 0.25  # a Coal normal with |n|^2 below this (or NaN) is degenerate
UP = (0.0, 0.0, 1.0)  # last resort for a degenerate normal (world +z)
COLUMNS = 12  # F columns before the Jacobian row (see gather)
SLACK = 1e-6  # what the broad phase's bounds give away for rounding: SLACK (1 m + lengths)
CROSSING = 1e-9  # [m] capsule axes closer than this meet: their normal is undefined


@jit
def segment_closest(P, a, i, Q, b, j):
    """(s, t, squared distance) of the closest points of the segments
    P[a, i:i+3] + s P[a, i+3:i+6] and Q[b, j:j+3] + t Q[b, j+3:j+6] (s, t in [0, 1]; a
    zero direction is a point).

    Ericson's parameters (Real-Time Collision Detection, 5.1.9): the unconstrained
    minimiser, clamped in s, then t, then s again. Rounding can make the distance an
    overestimate where the segments are nearly parallel (s is ill-conditioned there):
    measured up to ~5e-9 m per m of segment length, far under SLACK.
    """
    u0, u1, u2 = P[a, i + 3], P[a, i + 4], P[a, i + 5]
    v0, v1, v2 = Q[b, j + 3], Q[b, j + 4], Q[b, j + 5]
    r0, r1, r2 = P[a, i] - Q[b, j], P[a, i + 1] - Q[b, j + 1], P[a, i + 2] - Q[b, j + 2]
    uu = u0 * u0 + u1 * u1 + u2 * u2
    vv = v0 * v0 + v1 * v1 + v2 * v2
    f = v0 * r0 + v1 * r1 + v2 * r2
    s = t = 0.0
    if uu <= 1e-18:
        if vv > 1e-18:
            t = min(max(f / vv, 0.0), 1.0)
    else:
        c = u0 * r0 + u1 * r1 + u2 * r2
        if vv <= 1e-18:
            s = min(max(-c / uu, 0.0), 1.0)
        else:
            uv = u0 * v0 + u1 * v1 + u2 * v2
            denom = uu * vv - uv * uv
            if denom > 1e-18 * uu * vv:  # not parallel
                s = min(max((uv * f - c * vv) / denom, 0.0), 1.0)
            t = (uv * s + f) / vv
            if t < 0.0:
                t = 0.0
                s = min(max(-c / uu, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((uv - c) / uu, 0.0), 1.0)
    d0 = r0 + s * u0 - t * v0
    d1 = r1 + s * u1 - t * v1
    d2 = r2 + s * u2 - t * v2
    return s, t, d0 * d0 + d1 * d1 + d2 * d2


@jit
def collider_axis(placements, bounds, i, axis):
    """axis[0] = [start, direction] of collider i's capsule axis: its centre -/+ h z
    (``placements[i]`` = [R column-major, t], h = ``bounds[i, 1]``)."""
    h = bounds[i, 1]
    for c in range(3):
        axis[0, 3 + c] = 2.0 * h * placements[i, 6 + c]
        axis[0, c] = placements[i, 9 + c] - h * placements[i, 6 + c]


@jit
def broad_phase(placements, idx, bounds, influence, obstacles, mask, pairs, lower):
    """Mark in ``mask[i, k + g]`` (k colliders = rows of ``placements``) the pairs
    (collider idx[a], obstacle geom g) that may be closer than ``influence``; their pair
    indices i * G + g go to ``pairs[:count]`` and a lower bound of their signed distance
    to ``lower[:count]``. Returns count. Rows of colliders not in ``idx`` are cleared;
    ``idx`` holds distinct colliders.

    ``placements[i]`` = [R (column-major), t] of collider i; ``bounds[i]`` = [bounding
    sphere radius, capsule half-length along local z, capsule radius]; ``obstacles[g]`` =
    [world AABB centre (3), half sizes (3), bounding capsule axis a (3), b - a (3),
    radius, |b - a|]. A pair is kept when both lower bounds of its distance are below
    ``influence``: sphere to AABB (cheap, rejects most pairs) and capsule to capsule
    (the segment-segment distance minus both radii: the exact signed distance of the two
    capsules, which contain the shapes, so never above the shapes' own). For rounding,
    the sphere test gives away SLACK (1 m + the collider's length), the capsule test
    SLACK (1 m + both lengths).
    """
    k, G = placements.shape[0], obstacles.shape[0]
    if idx.size > k or pairs.size < idx.size * G or lower.size < pairs.size:
        raise ValueError("broad_phase: more colliders than the workspace holds")
    if idx.size != k:
        mask[:k, k:k + G] = False
    axis = np.empty((1, 6))  # the collider capsule's axis: start, direction
    count = 0
    for a in range(idx.size):
        i = idx[a]
        h = bounds[i, 1]
        reach = bounds[i, 0] + influence + SLACK * (1.0 + 2.0 * h)
        reach2 = reach * reach
        c0, c1, c2 = placements[i, 9], placements[i, 10], placements[i, 11]
        collider_axis(placements, bounds, i, axis)
        for g in range(G):
            d2 = 0.0
            gap = abs(c0 - obstacles[g, 0]) - obstacles[g, 3]
            if gap > 0.0:
                d2 += gap * gap
            gap = abs(c1 - obstacles[g, 1]) - obstacles[g, 4]
            if gap > 0.0:
                d2 += gap * gap
            gap = abs(c2 - obstacles[g, 2]) - obstacles[g, 5]
            if gap > 0.0:
                d2 += gap * gap
            near = d2 < reach2
            bound = 0.0
            if near:
                _, _, d2 = segment_closest(axis, 0, 0, obstacles, g, 6)
                bound = (np.sqrt(d2) - bounds[i, 2] - obstacles[g, 12]
                         - SLACK * (1.0 + 2.0 * h + obstacles[g, 13]))
                near = bound < influence
            mask[i, k + g] = near
            if near:
                pairs[count] = i * G + g
                lower[count] = bound
                count += 1
    return count


@jit
def _fix_normal(A, r, pc, nc, centre, g):
    """In place: a degenerate normal A[r, nc:nc + 3] (|n|^2 < NORMAL_MIN2 or NaN) becomes
    the direction from obstacle geom g's centre to the robot's witness point A[r, pc:pc +
    3], or UP."""
    if A[r, nc] ** 2 + A[r, nc + 1] ** 2 + A[r, nc + 2] ** 2 > NORMAL_MIN2:  # NaN fails too
        return
    v0, v1, v2 = A[r, pc] - centre[g, 0], A[r, pc + 1] - centre[g, 1], A[r, pc + 2] - centre[g, 2]
    norm = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if norm > 1e-12:
        A[r, nc], A[r, nc + 1], A[r, nc + 2] = v0 / norm, v1 / norm, v2 / norm
    else:
        A[r, nc], A[r, nc + 1], A[r, nc + 2] = UP[0], UP[1], UP[2]


@jit
def _jacobian_row(px, py, pz, nx, ny, nz, J, support, s, out, o, c0):
    """out[o, c0:c0 + nv] = n^T J_p(p): [n; p x n]^T [v; w] on the support columns
    ``support[s]`` (indices, not row views: a view costs a reference count)."""
    w0, w1, w2 = py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx  # p x n
    for c in range(J.shape[1]):
        if support[s, c] != 0.0:
            out[o, c0 + c] = (nx * J[0, c] + ny * J[1, c] + nz * J[2, c]
                              + w0 * J[3, c] + w1 * J[4, c] + w2 * J[5, c])
        else:
            out[o, c0 + c] = 0.0


@jit
def jacobian_rows(P, N, J, support):
    """Rows n^T J_p(p) (k, nv) from the world-frame joint Jacobians J (6, nv) (spatial
    velocity at the world origin): n^T (v + w x p) = [n; p x n]^T [v; w], on the columns
    of each collider's support mask (k, nv)."""
    rows = np.empty((P.shape[0], J.shape[1]))
    for r in range(P.shape[0]):
        _jacobian_row(P[r, 0], P[r, 1], P[r, 2], N[r, 0], N[r, 1], N[r, 2], J, support, r,
                      rows, r, 0)
    return rows


@jit
def gather(results, pairs, lower, count, epa, below, owner, centre, J, support):
    """The rows of a collision step from Coal's results of ``pairs[:count]``.

    ``results[p]`` = [signed distance, Coal normal (robot -> obstacle), robot witness
    point] of pair p = i * G + g (G = rows of ``centre``, the obstacle geoms; ``owner[g]``
    is geom g's obstacle). Keeps the pairs with d < ``below`` and, per (collider,
    obstacle), the nearest geom (an obstacle may be several geoms). Returns F (n, 12 +
    nv), one row per kept pair: [collider, obstacle, d, robot point (3), unit normal
    obstacle -> robot (3), obstacle point p - d n (3), distance Jacobian row (nv)] (one
    array: returning arrays costs more than filling them). Returns an empty (0, 0) F when
    a kept pair needs repair first (World._rows): it penetrates and either is marked in
    ``epa`` or reads deeper than its lower bound ``lower[r]`` (Coal's EPA stopped on a
    face that is not the nearest), or its witness point is not finite.
    """
    G = centre.shape[0]
    nv = J.shape[1]
    best = np.empty(G, np.int64)  # per obstacle (owner index < G): its kept pair, or -1
    keep = np.zeros(count, np.bool_)
    n = 0
    current = -1
    for r in range(count):
        p = pairs[r]
        d = results[p, 0]
        if not d < below:
            continue
        if d < 0.0 and (epa[p] or d < lower[r]):
            return np.empty((0, 0))
        if not (np.isfinite(results[p, 4]) and np.isfinite(results[p, 5])
                and np.isfinite(results[p, 6])):
            return np.empty((0, 0))  # no witness point: repaired like a failed depth
        collider = p // G
        if collider != current:  # pairs come grouped by collider
            best[:] = -1
            current = collider
        o = owner[p % G]
        b = best[o]
        if b < 0:
            n += 1
        elif d < results[pairs[b], 0]:
            keep[b] = False
        else:
            continue
        best[o] = r
        keep[r] = True
    F = np.empty((n, COLUMNS + nv))
    j = 0
    for r in range(count):
        if not keep[r]:
            continue
        p = pairs[r]
        collider, geom = p // G, p % G
        d = results[p, 0]
        F[j, 0], F[j, 1], F[j, 2] = collider, owner[geom], d
        for c in range(3):
            F[j, 3 + c] = results[p, 4 + c]  # robot point
            F[j, 6 + c] = -results[p, 1 + c]  # normal, obstacle -> robot
        _fix_normal(F, j, 3, 6, centre, geom)
        for c in range(3):
            F[j, 9 + c] = F[j, 3 + c] - d * F[j, 6 + c]
        _jacobian_row(F[j, 3], F[j, 4], F[j, 5], F[j, 6], F[j, 7], F[j, 8], J, support,
                      collider, F, j, COLUMNS)
        j += 1
    return F


@jit
def _pair_normal(F, j, placements, a, b, crossing):
    """In place: the normal F[j, 6:9] of the module pair (a, b) where the capsule axes
    meet (``crossing``: d = -(r_a + r_b), where Coal's normal is 0 or an arbitrary unit
    vector) or where it is degenerate becomes the axes' common normal turned towards
    a's centre, else the direction from b's centre to a's, else UP."""
    if not crossing and F[j, 6] ** 2 + F[j, 7] ** 2 + F[j, 8] ** 2 > NORMAL_MIN2:
        return
    ua, ub = placements[a, 6:9], placements[b, 6:9]  # the capsules' axes (local z)
    w0 = placements[a, 9] - placements[b, 9]  # centre b -> centre a
    w1 = placements[a, 10] - placements[b, 10]
    w2 = placements[a, 11] - placements[b, 11]
    n0, n1, n2 = ua[1] * ub[2] - ua[2] * ub[1], ua[2] * ub[0] - ua[0] * ub[2], \
        ua[0] * ub[1] - ua[1] * ub[0]
    norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if norm > 1e-9:
        if n0 * w0 + n1 * w1 + n2 * w2 < 0.0:
            norm = -norm
    else:
        n0, n1, n2 = w0, w1, w2
        norm = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if norm <= 1e-12:
            n0, n1, n2, norm = UP[0], UP[1], UP[2], 1.0
    F[j, 6], F[j, 7], F[j, 8] = n0 / norm, n1 / norm, n2 / norm


@jit
def self_gather(results, first, second, below, J, support, placements, radius):
    """The rows of a self-collision step from Coal's results of the module pairs.

    ``results[k]`` = [signed distance, Coal normal (first -> second), witness point on
    the first module] of pair k = (``first[k]``, ``second[k]``) (module indices; rows of
    ``support``, ``placements`` and ``radius``, the capsule radii). Keeps the pairs with
    d < ``below``, the normal repaired where the axes meet (:func:`_pair_normal`); F (n,
    12 + nv): [first, second, d, point on first (3), unit normal second -> first (3),
    point on second = point on first - d n (3), Jacobian row (nv)]. The row is
    n^T (J_p,first(p_first) - J_p,second(p_second)) on the columns that move only one of
    the two; on the columns both share it is n^T (w x (p_first - p_second)) = 0 exactly
    (p_first - p_second = d n), so it is written as 0.
    """
    nv = J.shape[1]
    n = 0
    for k in range(results.shape[0]):
        if results[k, 0] < below:
            n += 1
    F = np.empty((n, COLUMNS + nv))
    j = 0
    for k in range(results.shape[0]):
        d = results[k, 0]
        if not d < below:
            continue
        a, b = first[k], second[k]
        F[j, 0], F[j, 1], F[j, 2] = a, b, d
        for c in range(3):
            F[j, 3 + c] = results[k, 4 + c]
            F[j, 6 + c] = -results[k, 1 + c]
        crossing = d <= CROSSING - radius[a] - radius[b]
        _pair_normal(F, j, placements, a, b, crossing)
        for c in range(3):
            F[j, 9 + c] = F[j, 3 + c] - d * F[j, 6 + c]
        nx, ny, nz = F[j, 6], F[j, 7], F[j, 8]
        pa0, pa1, pa2 = F[j, 3], F[j, 4], F[j, 5]
        pb0, pb1, pb2 = F[j, 9], F[j, 10], F[j, 11]
        wa0, wa1, wa2 = pa1 * nz - pa2 * ny, pa2 * nx - pa0 * nz, pa0 * ny - pa1 * nx
        wb0, wb1, wb2 = pb1 * nz - pb2 * ny, pb2 * nx - pb0 * nz, pb0 * ny - pb1 * nx
        for c in range(nv):
            sa, sb = support[a, c] != 0.0, support[b, c] != 0.0
            v = 0.0
            if sa != sb:
                lin = nx * J[0, c] + ny * J[1, c] + nz * J[2, c]
                if sa:
                    v = lin + wa0 * J[3, c] + wa1 * J[4, c] + wa2 * J[5, c]
                else:
                    v = -(lin + wb0 * J[3, c] + wb1 * J[4, c] + wb2 * J[5, c])
            F[j, COLUMNS + c] = v
        j += 1
    return F
