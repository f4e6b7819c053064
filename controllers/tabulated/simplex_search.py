"""SimplexSearch: eq. (9) solved by walking Kuhn simplices of the triangulated input grid.

Paper section 3.2: the input box ``U = [0, 1]^d`` is divided into N steps per axis and
triangulated (Kuhn). From the simplex σ of the previous input, the output simplex Γ = the
(error-corrected) predictions at σ's vertices is formed, the target y^g is expressed in
barycentric coordinates of Γ's affine hull, and while a weight is negative σ is reflected
across the facet opposite the most negative one (Freudenthal pivot, :func:`kuhn.pivot`),
staying inside the box. When the target is reachable the walk ends in a simplex whose weights
are all non-negative and the input is their combination of σ's vertices.

The walk stops when all weights are non-negative (the target is reachable), when every
negative weight's pivot would leave the box or revisit a simplex, or after ``walk_steps``
pivots. Then the paper's "quasi-gradient" takes over: the affine model of the map through
the current simplex is minimised over the whole box (exactly, by active sets) and the search
jumps to the simplex of that minimiser; it walks again from there when the minimiser is
inside the box (the model reaches the target) and jumps again when it is on the boundary,
until the target is reached, the jump would stay put or come back, or a limit is met; on an
affine map the first jump lands on the box-constrained least-squares solution. An unreached
target gives the projection of the target onto the output simplex (the exact nearest point of Γ, by
Wolfe's method), the best such projection met on the way.

Bounded time (the paper's "the execution time is completely bounded"): every decision reads
the map at most ``max_evaluations`` times and makes at most ``max_jumps`` jumps, each with
one projection and one box least-squares solve of fixed size; with the walk handing over to a
jump after ``walk_steps`` pivots, a far target costs a jump rather than a long walk.

The outputs at a vertex come from :func:`controllers.tabulated.outputs.evaluate`.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any

import numpy as np

from controllers.tabulated.context import split
from controllers.tabulated.kuhn import locate, pivot, simplex_vertices
from controllers.tabulated.observer import X_SIZE
from controllers.tabulated.outputs import PackedModel, affine_model, evaluate, unpack
from quad_env.infra.jit import njit as _jit
from quad_env.infra.jit import njit_inline as _jit_inline

#: Barycentric weights above −TOL count as non-negative.
TOL = 1e-10
#: A face's nearest point is the simplex's when no vertex off it makes an angle with the way
#: back to the target whose cosine is below −TOL_OPTIMAL.
TOL_OPTIMAL = 1e-9
#: Length of the diagnostics array :func:`search` fills (see :func:`diagnostics`).
DIAGNOSTICS = 5


def diagnostics(diag: np.ndarray) -> dict[str, Any]:
    """The named diagnostics of one :func:`search`."""
    return {
        "iterations": int(diag[0]),
        "reachable": bool(diag[1]),
        "distance": float(diag[2]),
        "capped": bool(diag[3]),
        "evaluations": int(diag[4]),
    }


@_jit_inline
def _gauss_solve(a, b, n):  # pragma: no cover - compiled
    """Solve a[:n, :n] x = b[:n] in place (partial pivoting); False when singular."""
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(a[i, j]))
    if scale == 0.0:
        return False
    for col in range(n):
        best = col
        for r in range(col + 1, n):
            if abs(a[r, col]) > abs(a[best, col]):
                best = r
        if abs(a[best, col]) <= 1e-13 * scale:
            return False
        if best != col:
            for j in range(n):
                a[col, j], a[best, j] = a[best, j], a[col, j]
            b[col], b[best] = b[best], b[col]
        for r in range(col + 1, n):
            f = a[r, col] / a[col, col]
            if f != 0.0:
                for j in range(col, n):
                    a[r, j] -= f * a[col, j]
                b[r] -= f * b[col]
    for col in range(n - 1, -1, -1):
        s = b[col]
        for j in range(col + 1, n):
            s -= a[col, j] * b[j]
        b[col] = s / a[col, col]
    return True


@_jit_inline
def affine_weights(y, members, count, target, lam, mat, rhs):  # pragma: no cover - compiled
    """Least-squares barycentric weights of target on the affine hull of y[members[:count]].

    Writes lam over all rows of y (zero outside ``members``); returns False when the points
    are affinely dependent. Square systems are solved directly, others by normal equations.
    """
    m = y.shape[1]
    for i in range(y.shape[0]):
        lam[i] = 0.0
    base = members[0]
    if count == 1:
        lam[base] = 1.0
        return True
    k = count - 1
    if k == m:
        for r in range(m):
            for c in range(k):
                mat[r, c] = y[members[c + 1], r] - y[base, r]
            rhs[r] = target[r] - y[base, r]
    else:
        for r in range(k):
            for c in range(k):
                s = 0.0
                for t in range(m):
                    s += (y[members[r + 1], t] - y[base, t]) * (y[members[c + 1], t] - y[base, t])
                mat[r, c] = s
            s = 0.0
            for t in range(m):
                s += (y[members[r + 1], t] - y[base, t]) * (target[t] - y[base, t])
            rhs[r] = s
    if not _gauss_solve(mat, rhs, k):
        return False
    _set_weights(rhs, members, k, lam)
    return True


@_jit_inline
def _set_weights(rhs, members, k, lam):  # pragma: no cover - compiled
    """lam of the face's other vertices ← rhs[:k], of its base ← 1 − their sum."""
    total = 0.0
    for c in range(k):
        lam[members[c + 1]] = rhs[c]
        total += rhs[c]
    lam[members[0]] = 1.0 - total


@_jit_inline
def _gram(a, v, gram, p):  # pragma: no cover - compiled
    """gram ← aᵀ a and p ← aᵀ v for a (m, n), v (m,)."""
    m, n = a.shape
    for i in range(n):
        s = 0.0
        for t in range(m):
            s += a[t, i] * v[t]
        p[i] = s
        for j in range(i, n):
            s = 0.0
            for t in range(m):
                s += a[t, i] * a[t, j]
            gram[i, j] = s
            gram[j, i] = s


@_jit_inline
def _nearest_by_faces(y, target, lam, work_lam, members, mat, rhs):  # pragma: no cover
    """The nearest point of conv(y rows) to target by trying every face (2^(d+1) − 1):
    the nearest of the faces whose affine least-squares point has non-negative weights."""
    nv, m = y.shape
    best = math.inf
    for mask in range(1, 1 << nv):
        count = 0
        for i in range(nv):
            if mask & (1 << i):
                members[count] = i
                count += 1
        if count - 1 > m:
            continue
        if not affine_weights(y, members, count, target, work_lam, mat, rhs):
            continue
        ok = True
        for i in range(count):
            if work_lam[members[i]] < -TOL:
                ok = False
        if not ok:
            continue
        dist = 0.0  # directly, not from the Gram matrix: no cancellation near the target
        for t in range(m):
            s = -target[t]
            for i in range(count):
                s += work_lam[members[i]] * y[members[i], t]
            dist += s * s
        if dist < best:
            best = dist
            for i in range(nv):
                lam[i] = 0.0
            for i in range(count):
                lam[members[i]] = max(work_lam[members[i]], 0.0)
    return best


@_jit_inline
def _nearest_by_wolfe(y, target, lam, work_lam, members, mat, rhs):  # pragma: no cover
    """The nearest point of conv(y rows) to target by Wolfe's method (1976): from the vertex
    nearest to target, add the vertex most against the way back to it, move to the affine
    minimiser of the face so formed, or toward it until a weight reaches zero and drop that
    vertex, until no vertex off the face is nearer along the way to the point ((y_j − x)·
    (x − target) ≥ 0: the optimality condition over the simplex). Returns the squared
    distance, or −1 when it has not converged in its iterations (rounding)."""
    nv, m = y.shape
    point = np.empty(m)
    inside = np.zeros(nv, np.bool_)
    first = 0
    near = math.inf
    for j in range(nv):
        dist = 0.0
        for t in range(m):
            gap = y[j, t] - target[t]
            dist += gap * gap
        if dist < near:
            near = dist
            first = j
    for i in range(nv):
        lam[i] = 0.0
    lam[first] = 1.0
    inside[first] = True
    count = 1
    stuck = False
    for _ in range(4 * nv):
        dist = 0.0
        for t in range(m):
            s = 0.0
            for i in range(nv):
                if inside[i]:
                    s += lam[i] * y[i, t]
            point[t] = s
            gap = s - target[t]
            dist += gap * gap
        if stuck:
            return dist
        worst = -1  # the vertex off the face most against the way back to the target
        most = 0.0
        for j in range(nv):
            if inside[j]:
                continue
            along = 0.0
            edge = 0.0
            for t in range(m):
                d = y[j, t] - point[t]
                along += d * (point[t] - target[t])
                edge += d * d
            if along < -TOL_OPTIMAL * math.sqrt(edge * dist) and along < most:
                most = along
                worst = j
        if worst < 0:
            return dist
        if count > m:
            return -1.0  # every vertex in and still not optimal: rounding
        inside[worst] = True
        count += 1
        while True:  # the affine minimiser of the face, or toward it until a weight is zero
            k = 0
            for i in range(nv):
                if inside[i]:
                    members[k] = i
                    k += 1
            solved = affine_weights(y, members, count, target, work_lam, mat, rhs)
            theta = 1.0
            drop = -1
            for i in range(count if solved else 0):
                j = members[i]
                if work_lam[j] < -TOL and lam[j] - work_lam[j] > 0.0:
                    reach = lam[j] / (lam[j] - work_lam[j])
                    if reach < theta:
                        theta = reach
                        drop = j
            if lam[worst] == 0.0 and (not solved or drop == worst):
                # the vertex that entered leaves at once, or its face is degenerate: in exact
                # arithmetic it gains weight, so this is rounding and nothing nearer is to be
                # had: the point stays
                inside[worst] = False
                count -= 1
                stuck = True
                break
            if not solved:
                return -1.0
            if drop < 0:
                for i in range(count):
                    lam[members[i]] = work_lam[members[i]]
                break
            for i in range(count):
                j = members[i]
                lam[j] += theta * (work_lam[j] - lam[j])
            lam[drop] = 0.0
            inside[drop] = False
            count -= 1
    return -1.0


@_jit
def project_on_simplex(y, target, lam, work_lam, members, mat, rhs):  # pragma: no cover
    """The point of conv(y rows) nearest to target: weights into lam, returns the distance.

    Exact: the nearest point is the affine least-squares point of one face with
    non-negative weights. Wolfe's method finds that face in a few small solves; should
    rounding keep it from converging, every face (2^(d+1) − 1 of them) is tried and the
    nearest taken. Each face's weights come from its edges from one vertex
    (:func:`affine_weights`), not from the Gram matrix of the vertices y yᵀ: P_ab − P_a0 −
    P_b0 + P_00 cancels the outputs' size (about |y|²) down to the edges' (about |y_a −
    y_0|²), and in float32 that loses the face (the C export's float build; docs/export.md).
    """
    nv = y.shape[0]
    best = _nearest_by_wolfe(y, target, lam, work_lam, members, mat, rhs)
    if best < 0.0:
        best = _nearest_by_faces(y, target, lam, work_lam, members, mat, rhs)
    total = 0.0
    for i in range(nv):
        lam[i] = max(lam[i], 0.0)
        total += lam[i]
    for i in range(nv):
        lam[i] /= total
    return math.sqrt(max(best, 0.0))


@_jit_inline
def _key(base, perm, n_div):  # pragma: no cover - compiled
    d = base.shape[0]
    k = 0
    for i in range(d):
        k = k * (n_div + 1) + base[i]
    for i in range(d):
        k = k * d + perm[i]
    return k


@_jit_inline
def _seen(keys, count, key):  # pragma: no cover - compiled
    """Whether key is among keys[:count]."""
    for v in range(count):
        if keys[v] == key:
            return True
    return False


@_jit_inline
def _evaluate_vertex(ctx, vertex, n_div, u, out):  # pragma: no cover - compiled
    for i in range(vertex.shape[0]):
        u[i] = vertex[i] / n_div
    evaluate(ctx, u, out)


@_jit_inline
def _sort_by(order, count, weight):  # pragma: no cover - compiled
    """Insertion sort of order[:count] by increasing weight."""
    for a in range(1, count):
        key = order[a]
        b = a - 1
        while b >= 0 and weight[order[b]] > weight[key]:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = key


#: The arrays of a walk: the current simplex (its base vertex, permutation, vertices and
#: their outputs ``y``), an input's scratch ``u``, the keys of the simplices visited, and the
#: candidate simplex being tried (``new_*``).
Walk = namedtuple("Walk", "base perm verts y u visited new_base new_perm new_verts")


@_jit_inline
def _move(ctx, order, n_cand, walk, n_div, n_visited):  # pragma: no cover - compiled
    """Pivot across the first candidate facet that stays in the box and is new; True if done.

    ``walk`` holds the walk's arrays (:data:`Walk`). The new simplex's key goes into
    visited[n_visited]; the outputs are shifted with the vertices and only the new vertex is
    evaluated.
    """
    base, perm, verts, y, u = walk.base, walk.perm, walk.verts, walk.y, walk.u
    visited, new_base, new_perm, new_verts = (
        walk.visited,
        walk.new_base,
        walk.new_perm,
        walk.new_verts,
    )
    d = base.shape[0]
    nv = d + 1
    m = y.shape[1]
    for c in range(n_cand):
        j = order[c]
        for i in range(d):
            new_base[i] = base[i]
            new_perm[i] = perm[i]
        pivot(new_base, new_perm, j)
        simplex_vertices(new_base, new_perm, new_verts)
        inside = True
        for v in range(nv):
            for i in range(d):
                if new_verts[v, i] < 0 or new_verts[v, i] > n_div:
                    inside = False
        if not inside:
            continue
        key = _key(new_base, new_perm, n_div)
        if _seen(visited, n_visited, key):
            continue
        visited[n_visited] = key
        if j == 0:
            for v in range(nv - 1):
                for t in range(m):
                    y[v, t] = y[v + 1, t]
            fresh = nv - 1
        elif j == nv - 1:
            for v in range(nv - 1, 0, -1):
                for t in range(m):
                    y[v, t] = y[v - 1, t]
            fresh = 0
        else:
            fresh = j
        for i in range(d):
            base[i] = new_base[i]
            perm[i] = new_perm[i]
        for v in range(nv):
            for i in range(d):
                verts[v, i] = new_verts[v, i]
        _evaluate_vertex(ctx, verts[fresh], n_div, u, y[fresh])
        return True
    return False


@_jit_inline
def _affine_model(y, verts, perm, n_div, gain, offset):  # pragma: no cover - compiled
    """y ≈ gain u + offset through the simplex's vertex outputs (u = vertex / n_div).

    Along a Kuhn simplex v_j − v_{j−1} = e_{perm[j−1]}, so column perm[j−1] of the gain is
    n_div (y_j − y_{j−1}).
    """
    d = verts.shape[1]
    m = y.shape[1]
    for j in range(1, d + 1):
        col = perm[j - 1]
        for t in range(m):
            gain[t, col] = n_div * (y[j, t] - y[j - 1, t])
    for t in range(m):
        s = y[0, t]
        for i in range(d):
            s -= gain[t, i] * verts[0, i] / n_div
        offset[t] = s


@_jit_inline
def _box_active_set(gram, g, x, state, mat, rhs, grad, step):  # pragma: no cover - compiled
    """min xᵀ G x + 2 gᵀ x over [0, 1]^d by a primal active set from the given x and state.

    ``state[i]`` is 0 (free), 1 (at 0) or 2 (at 1), on entry and on return. Each iteration
    solves the free coordinates' Newton step, stops it at the first bound it meets (which
    joins the active set) or, when their gradient or the step vanishes (the face's
    minimiser; an ill-conditioned G_FF leaves steps of rounding), releases the bound with the
    most negative multiplier. A release that leaves G_FF singular is undone and that bound held:
    in exact arithmetic a coordinate whose column the free ones span has a zero multiplier,
    so its negative one was rounding. Returns True when the KKT conditions hold; False (a
    singular G_FF at the start, or no convergence in 4d iterations) when it cannot tell.
    """
    d = x.shape[0]
    scale = 0.0
    for i in range(d):
        scale = max(scale, abs(gram[i, i]), abs(g[i]))
    tol = 1e-12 * (scale + 1.0)
    held = np.zeros(d, np.bool_)
    released = -1
    for _ in range(4 * d):
        for i in range(d):
            s = g[i]
            for j in range(d):
                s += gram[i, j] * x[j]
            grad[i] = s
        stationary = True  # the free coordinates' gradient within tol: this face's minimiser
        for i in range(d):
            if state[i] == 0 and abs(grad[i]) > tol:
                stationary = False
        size = 0.0
        if not stationary:
            k = 0
            for i in range(d):
                if state[i] == 0:
                    q = 0
                    for j in range(d):
                        if state[j] == 0:
                            mat[k, q] = gram[i, j]
                            q += 1
                    rhs[k] = -grad[i]
                    k += 1
            if not _gauss_solve(mat, rhs, k):
                if released < 0:
                    return False
                state[released] = 1 if x[released] == 0.0 else 2
                held[released] = True
                released = -1
                continue
            released = -1
            r = 0
            for i in range(d):
                step[i] = 0.0
                if state[i] == 0:
                    step[i] = rhs[r]
                    size = max(size, abs(rhs[r]))
                    r += 1
        if stationary or size <= 1e-13:  # at the minimiser of this face: the multipliers
            worst = -1
            most = -tol
            for i in range(d):
                if state[i] != 0 and not held[i]:
                    v = grad[i] if state[i] == 1 else -grad[i]
                    if v < most:
                        most = v
                        worst = i
            if worst < 0:
                return True
            state[worst] = 0
            released = worst
            continue
        alpha = 1.0
        block = -1
        for i in range(d):
            if step[i] < 0.0 and -x[i] > alpha * step[i]:
                alpha = -x[i] / step[i]
                block = i
            elif step[i] > 0.0 and 1.0 - x[i] < alpha * step[i]:
                alpha = (1.0 - x[i]) / step[i]
                block = i
        for i in range(d):
            x[i] += alpha * step[i]
        if block >= 0:
            x[block] = 0.0 if step[block] < 0.0 else 1.0
            state[block] = 1 if step[block] < 0.0 else 2
    return False


@_jit
def box_least_squares(gain, offset, target, u_out, mat, rhs):  # pragma: no cover - compiled
    """argmin ||gain u + offset − target|| over u ∈ [0, 1]^d, exactly; returns its square.

    On the Gram matrix G = gainᵀ gain and g = gainᵀ (offset − target), formed once
    (``||gain u + r||² = uᵀ G u + 2 gᵀ u + rᵀ r``): first a primal active set
    (:func:`_box_active_set`, a few small solves) from the box's centre, all coordinates
    free, which ends at a point that satisfies the KKT conditions, hence the optimum of this
    convex problem. A singular G (an input with no effect, or two with the same) stops it at
    once; it then starts from a corner with no coordinate free, and releases a bound only
    where its multiplier is negative, which a coordinate whose column of ``gain`` the free
    ones span cannot have (its gradient is their residual's), so the free columns stay
    independent (as in Lawson and Hanson's NNLS). Where that too cannot (rounding), every
    assignment of each coordinate to its lower bound, upper bound or free (3^d of
    them) gives a least-squares problem in the free ones; the best candidate inside the box
    is the optimum, since the optimum itself is one of them.
    """
    m, d = gain.shape
    gram = np.empty((d, d))
    g = np.empty(d)
    c0 = 0.0
    residual = np.empty(m)
    for t in range(m):
        residual[t] = offset[t] - target[t]
        c0 += residual[t] * residual[t]
    _gram(gain, residual, gram, g)
    state = np.zeros(d, dtype=np.int64)
    cand = np.full(d, 0.5)
    grad = np.empty(d)
    solved = _box_active_set(gram, g, cand, state, mat, rhs, grad, u_out)
    if not solved:  # a singular G_FF: from the corner the centre's gradient points to
        for i in range(d):
            s = g[i]
            for j in range(d):
                s += gram[i, j] * 0.5
            cand[i] = 1.0 if s < 0.0 else 0.0
            state[i] = 2 if s < 0.0 else 1
        solved = _box_active_set(gram, g, cand, state, mat, rhs, grad, u_out)
    if solved:
        value = c0
        for i in range(d):
            u_out[i] = cand[i]
            value += 2.0 * g[i] * cand[i]
            for j in range(d):
                value += cand[i] * gram[i, j] * cand[j]
        return max(value, 0.0)
    best = math.inf
    free = np.empty(d, dtype=np.int64)
    total = 1
    for _ in range(d):
        total *= 3
    for code in range(total):
        c = code
        k = 0
        for i in range(d):
            state[i] = c % 3  # 0 free, 1 at 0, 2 at 1
            c //= 3
            if state[i] == 0:
                free[k] = i
                k += 1
            else:
                cand[i] = 0.0 if state[i] == 1 else 1.0
        if k > 0:
            for r in range(k):
                fr = free[r]
                for q in range(k):
                    mat[r, q] = gram[fr, free[q]]
                s = -g[fr]
                for i in range(d):
                    if state[i] == 2:
                        s -= gram[fr, i]
                rhs[r] = s
            if not _gauss_solve(mat, rhs, k):
                continue
            inside = True
            for r in range(k):
                if rhs[r] < -1e-12 or rhs[r] > 1.0 + 1e-12:
                    inside = False
                cand[free[r]] = min(max(rhs[r], 0.0), 1.0)
            if not inside:
                continue
        value = c0
        for i in range(d):
            value += 2.0 * g[i] * cand[i]
            for j in range(d):
                value += cand[i] * gram[i, j] * cand[j]
        if value < best:
            best = value
            for i in range(d):
                u_out[i] = cand[i]
    return best


@_jit_inline
def _combine(lam, verts, n_div, u):  # pragma: no cover - compiled
    """u ← the input at barycentric weights lam of the simplex's vertices (grid indices)."""
    for i in range(verts.shape[1]):
        s = 0.0
        for j in range(verts.shape[0]):
            s += lam[j] * verts[j, i]
        u[i] = s / n_div


@_jit
def search(ctx, u_start, target, n_div, limits, u_out, diag):  # pragma: no cover
    """Walk from the simplex of ``u_start`` toward ``target``; the input goes into ``u_out``.

    ``limits`` = (most map reads, pivots before a quasi-gradient jump, most jumps), the
    :class:`SimplexSearch` settings. ``diag`` (5,) receives: iterations (pivots + jumps), 1.0
    if the target was reachable, the distance of the final output to the target, 1.0 if a
    limit stopped the search, and the number of map reads.
    """
    max_reads, walk_steps, max_jumps = limits[0], limits[1], limits[2]
    d = u_start.shape[0]
    m = target.shape[0]
    nv = d + 1
    base = np.empty(d, dtype=np.int64)
    perm = np.empty(d, dtype=np.int64)
    frac = np.empty(d)
    lo = np.zeros(d)
    step = np.full(d, 1.0 / n_div)
    npts = np.full(d, n_div + 1, dtype=np.int64)
    locate(u_start, lo, step, npts, base, frac, perm)
    verts = np.empty((nv, d), dtype=np.int64)
    simplex_vertices(base, perm, verts)
    y = np.empty((nv, m))
    u = np.empty(d)
    for j in range(nv):
        _evaluate_vertex(ctx, verts[j], n_div, u, y[j])
    reads = nv
    lam = np.empty(nv)
    plam = np.empty(nv)
    work = np.empty(nv)
    members = np.empty(nv, dtype=np.int64)
    for j in range(nv):
        members[j] = j
    mat = np.empty((max(m, d), max(m, d)))
    rhs = np.empty(max(m, d))
    visited = np.empty(max_reads + 1, dtype=np.int64)
    n_visited = 1
    visited[0] = _key(base, perm, n_div)
    jumped = np.empty(max_jumps + 1, dtype=np.int64)
    jumped[0] = visited[0]
    n_jumps = 0
    new_base = np.empty(d, dtype=np.int64)
    new_perm = np.empty(d, dtype=np.int64)
    new_verts = np.empty((nv, d), dtype=np.int64)
    best_u = np.empty(d)
    best_dist = math.inf
    reachable = False
    capped = False
    iters = 0
    order = np.empty(nv, dtype=np.int64)
    gain = np.empty((m, d))
    offset = np.empty(m)
    walk = Walk(base, perm, verts, y, u, visited, new_base, new_perm, new_verts)
    allowed = walk_steps
    while True:
        # the paper's walk: across the facet of the most negative weight, while there is one
        steps = 0
        while True:
            ok = affine_weights(y, members, nv, target, lam, mat, rhs)
            if ok:
                low = lam[0]
                for j in range(1, nv):
                    low = min(low, lam[j])
                if low >= -TOL:
                    reachable = True
                    _combine(lam, verts, n_div, best_u)
                    best_dist = 0.0
                    break
            if reads >= max_reads:
                capped = True
                break
            if steps >= allowed:  # still far: leave it to the quasi-gradient
                break
            n_cand = 0
            if ok:
                for j in range(nv):
                    if lam[j] < -TOL:
                        order[n_cand] = j
                        n_cand += 1
                _sort_by(order, n_cand, lam)
            if not _move(ctx, order, n_cand, walk, n_div, n_visited):
                break  # blocked by the box (or every way leads back)
            n_visited += 1
            reads += 1
            steps += 1
            iters += 1
        if reachable:
            break
        # the quasi-gradient: the nearest point of this output simplex, then the minimiser of
        # the simplex's affine model of the map over the whole box (exact on an affine map)
        dist = project_on_simplex(y, target, plam, work, members, mat, rhs)
        for j in range(nv):
            members[j] = j
        if dist < best_dist:
            best_dist = dist
            _combine(plam, verts, n_div, best_u)
        if capped:
            break
        _affine_model(y, verts, perm, n_div, gain, offset)
        box_least_squares(gain, offset, target, u, mat, rhs)
        # an inside minimiser means the model reaches the target: walk the rest of the way
        # from where it lands; on the boundary, jump again (the walk would only hit the box)
        allowed = walk_steps
        for i in range(d):
            if u[i] <= 1e-12 or u[i] >= 1.0 - 1e-12:
                allowed = 0
        locate(u, lo, step, npts, new_base, frac, new_perm)
        same = True
        for i in range(d):
            if new_base[i] != base[i] or new_perm[i] != perm[i]:
                same = False
        if same:
            break  # the minimiser is in this simplex: its projection is the answer
        key = _key(new_base, new_perm, n_div)
        if _seen(jumped, n_jumps + 1, key):  # the local models send the walk back and forth
            break
        if n_jumps >= max_jumps or reads + nv > max_reads:
            capped = True
            break
        n_jumps += 1
        jumped[n_jumps] = key
        iters += 1
        for i in range(d):
            base[i] = new_base[i]
            perm[i] = new_perm[i]
        simplex_vertices(base, perm, verts)
        for j in range(nv):
            _evaluate_vertex(ctx, verts[j], n_div, u, y[j])
        reads += nv
        if not _seen(visited, n_visited, key):
            visited[n_visited] = key
            n_visited += 1
    for i in range(d):
        u_out[i] = min(max(best_u[i], 0.0), 1.0)
    diag[0] = iters
    diag[1] = 1.0 if reachable else 0.0
    diag[2] = best_dist
    diag[3] = 1.0 if capped else 0.0
    diag[4] = reads


#: A :class:`SimplexSearch`'s settings as the compiled search reads them: the grid's
#: ``divisions`` and its ``limits`` (:meth:`SimplexSearch.limits`).
SearchSettings = namedtuple("SearchSettings", "divisions limits")


@_jit
def _search_packed(model, settings, u_start, target):  # pragma: no cover - compiled
    """:func:`search` of a packed model (:attr:`PackedModel.buffer`): the input and the
    diagnostics."""
    reals, ints = split(model)
    ctx = unpack(reals, ints, np.zeros(X_SIZE), np.zeros(4), np.ones(4))
    u_out = np.empty(u_start.shape[0])
    diag = np.empty(DIAGNOSTICS)
    search(ctx, u_start, target, settings.divisions, settings.limits, u_out, diag)
    return u_out, diag


class SimplexSearch:
    """Eq. (9) over the box [0, 1]^d by walking simplices of an N-division Kuhn grid.

    | name | default | meaning |
    |------|---------|---------|
    | divisions | 8 | N steps per input axis |
    | max_evaluations | 32 | most prediction-map reads per decision (what bounds its time) |
    | walk_steps | 8 | pivots before the walk hands over to a quasi-gradient jump |
    | max_jumps | 3 | most quasi-gradient jumps per decision (each reads d + 1 vertices) |
    """

    def __init__(
        self,
        divisions: int = 8,
        max_evaluations: int = 32,
        walk_steps: int = 8,
        max_jumps: int = 3,
    ) -> None:
        if not isinstance(divisions, int) or not 1 <= divisions <= 60:
            raise ValueError(f"divisions must be an integer in [1, 60], got {divisions!r}")
        for name, value, least in (
            ("max_evaluations", max_evaluations, 1),
            ("walk_steps", walk_steps, 0),
            ("max_jumps", max_jumps, 0),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"{name} must be an integer >= {least}, got {value!r}")
        self.divisions = divisions
        self.max_evaluations = max_evaluations
        self.walk_steps = walk_steps
        self.max_jumps = max_jumps

    def limits(self) -> np.ndarray:
        """(max_evaluations, walk_steps, max_jumps), as the compiled :func:`search` reads them."""
        return np.array([self.max_evaluations, self.walk_steps, self.max_jumps], dtype=np.int64)

    def solve(
        self, model: PackedModel, u_start: np.ndarray, target: np.ndarray
    ) -> tuple[np.ndarray, dict]:
        """The input minimising ||target − outputs(u)|| over the box, and diagnostics.

        ``model`` is a packed output model from :mod:`controllers.tabulated.outputs`.
        """
        settings = SearchSettings(self.divisions, self.limits())
        u, diag = _search_packed(
            model.buffer,
            settings,
            np.asarray(u_start, dtype=float),
            np.asarray(target, dtype=float),
        )
        return u, diagnostics(diag)

    def solve_affine(
        self, a: np.ndarray, b: np.ndarray, u_start: np.ndarray, target: np.ndarray
    ) -> tuple[np.ndarray, dict]:
        """:meth:`solve` for the affine map y = A u + b."""
        return self.solve(affine_model(a, b), u_start, target)
