"""The spanning-forest preconditioner of the implicit step's PCG (``cg_preconditioner = "forest"``, the default).

A = M/Δt + R is stiff where gaps are small: the squeeze resistance a_sq ~ 1/(4ξ) of the closest pairs couples
their translations along n far more strongly than anything else, and 6×6 block Jacobi (one particle at a time)
does not see that coupling. The preconditioner P keeps A's 6×6 diagonal blocks D_i and, for the pairs of a spanning
forest of the pair graph that favours the strongest squeeze, their squeeze coupling alone:

    P_ii = D_i,     P_ij = −a_sq n nᵀ (translations; 0 for rotations)   for each forest edge (i, j),  0 otherwise

(A's own pair block is −K = −(a_sh I + (a_sq − a_sh) nn) plus the shear and pump couplings; the squeeze term is
the part that grows as 1/ξ). P = B + Σ_edges a_sq w wᵀ with w = (n, 0) on i and (−n, 0) on j and B_i = D_i −
Σ_edges a_sq nn ⪰ M/Δt + ζ, so P is SPD. A forest-shaped sparse matrix factors exactly without fill-in by block
elimination from the leaves: with p the parent of v in its tree,

    D̂_v = D_v − Σ_children c  a_c² γ_c n_c n_cᵀ,     γ_v = n_vᵀ [D̂_v⁻¹]_tt n_v,     g_v = D̂_v⁻¹ (n_v, 0)

(a rank-one update of the parent's block per child), and P z = r is solved leaves to roots, y_v = D̂_v⁻¹ r̂_v with
r̂_p += a_v n_v (n_v · y_v,t), then roots to leaves, z_v = y_v + a_v (n_v · z_p,t) g_v: two 6×6 products per
particle, about twice block Jacobi's cost and a small fraction of a matrix-free product.

The forest: a greedy (Kruskal) pass over the lubricated pairs from the largest a_sq down, in ``N_BINS`` bins of
half an octave of a_sq (each bin in list order: O(M), deterministic; only the ``keep`` strongest bins are
candidates, a_sq within 2^(keep/2) of the largest: the weaker pairs add iterations' worth of nothing but cost), joining two trees when their sizes sum to
at most ``cap``; each tree is rooted at its smallest particle and ordered breadth first. The trees are
independent: the factorisation and the solves run in parallel over ``CHUNKS`` fixed chunks of trees, and r·z sums
the chunks in order, so the iterates do not depend on the thread count. The forest is rebuilt from each pair table
(a function of the state and its row order alone, so a resumed run repeats it; a run in another row order, e.g.
``run.spatial_sort``, grows other trees from equal-bin pairs, and agrees to the solve's tolerance, not round-off:
tests/test_ordering.py). Measured: docs/performance.md, "Implicit step:
before and after (issue 27)".
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

N_BINS = 64  # bins of a_sq for the strongest-first greedy pass: half octaves below the largest
CHUNKS = 16  # fixed chunks of trees (parallel factorisation and solves; r·z summed in chunk order)


@njit(cache=True)
def _find(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(cache=True)
def build(cstart, cj, cres, cap, keep, uf, size, order, rows, edge, deg, adj_start, adj, tree_start, nodes, up,
          up_q, upk):
    """The forest of the compact pair table (module docstring): tree t has the particles
    ``nodes[tree_start[t]:tree_start[t+1]]`` in breadth-first order from its root; ``up[v]`` is v's parent (−1 at
    a root), ``up_q[v]`` the pair of that edge and ``upk[k]`` the place in ``nodes`` of the parent of ``nodes[k]``
    (−1 at a root). Only the pairs of the ``keep`` strongest bins are candidate edges. Returns the number of
    trees. ``uf``, ``size``, ``deg`` (N), ``adj_start`` (N + 1), ``adj``,
    ``edge`` (2N) and ``order``, ``rows`` (M) are scratch."""
    n = cstart.shape[0] - 1
    m = cstart[n]
    for i in range(n):
        uf[i] = i
        size[i] = 1
        deg[i] = 0
    ne = 0
    if m > 0:
        hi = 0.0
        for q in range(m):
            hi = max(hi, cres[q, 0])
        e_hi = math.frexp(hi)[1]
        count = np.zeros(N_BINS + 1, dtype=np.int64)
        for q in range(m):
            mant, e = math.frexp(cres[q, 0])
            b = min(2 * (e_hi - e) + (1 if mant < 0.7071067811865476 else 0), N_BINS - 1)
            if b < keep:
                rows[q] = b
                count[b + 1] += 1
            else:
                rows[q] = -1
        for b in range(N_BINS):
            count[b + 1] += count[b]
        mk = count[N_BINS]
        for q in range(m):  # counting sort: strongest bin first, list order inside a bin
            b = rows[q]
            if b >= 0:
                order[count[b]] = q
                count[b] += 1
        for i in range(n):
            for q in range(cstart[i], cstart[i + 1]):
                rows[q] = i
        for k in range(mk):
            q = order[k]
            i = rows[q]
            j = cj[q]
            ri = _find(uf, i)
            rj = _find(uf, j)
            if ri != rj and size[ri] + size[rj] <= cap:
                if rj < ri:
                    ri, rj = rj, ri
                uf[rj] = ri  # the root stays the smallest member
                size[ri] += size[rj]
                edge[ne] = q
                ne += 1
                deg[i] += 1
                deg[j] += 1
    adj_start[0] = 0
    for i in range(n):
        adj_start[i + 1] = adj_start[i] + deg[i]
        deg[i] = adj_start[i]
    for k in range(ne):
        q = edge[k]
        i = rows[q]
        j = cj[q]
        adj[deg[i]] = q
        deg[i] += 1
        adj[deg[j]] = q
        deg[j] += 1
    nt = 0
    fill = 0
    for r in range(n):
        if _find(uf, r) != r:
            continue
        tree_start[nt] = fill
        nt += 1
        nodes[fill] = r
        up[r] = -1
        up_q[r] = -1
        head = fill
        fill += 1
        while head < fill:  # breadth first from the root
            v = nodes[head]
            head += 1
            for k in range(adj_start[v], adj_start[v + 1]):
                q = adj[k]
                w = cj[q] if rows[q] == v else rows[q]
                if w != up[v]:
                    up[w] = v
                    up_q[w] = q
                    nodes[fill] = w
                    fill += 1
    tree_start[nt] = fill
    for k in range(n):  # the parent's place: deg is free again
        deg[nodes[k]] = k
    for k in range(n):
        v = nodes[k]
        upk[k] = deg[up[v]] if up[v] >= 0 else -1
    return nt


@njit(inline="always", cache=True)
def _cholesky6(m, L, v):
    """The packed lower Cholesky factor of the 6×6 SPD m into L[v] (entry (r, c) at r(r+1)/2 + c; the diagonal
    stored as 1/L_rr)."""
    for r in range(6):
        rb = r * (r + 1) // 2
        for c in range(r + 1):
            cb = c * (c + 1) // 2
            t = m[r, c]
            for u in range(c):
                t -= L[v, rb + u] * L[v, cb + u]
            if r == c:
                L[v, rb + r] = 1.0 / math.sqrt(t)
            else:
                L[v, rb + c] = t * L[v, cb + c]


@njit(inline="always", cache=True)
def _solve6(L, v, b):
    """b ← (L Lᵀ)⁻¹ b in place for the packed factor L[v] and a 6-vector b."""
    for r in range(6):
        rb = r * (r + 1) // 2
        t = b[r]
        for u in range(r):
            t -= L[v, rb + u] * b[u]
        b[r] = t * L[v, rb + r]
    for r in range(5, -1, -1):
        rb = r * (r + 1) // 2
        t = b[r] * L[v, rb + r]
        b[r] = t
        for u in range(r):
            b[u] -= L[v, rb + u] * t


@njit(parallel=True, cache=True)
def factor(nt, tree_start, nodes, upk, up_q, cn, cres, blocks, work, chol, g, ea, en):
    """For every place k of ``nodes`` (particle v = nodes[k]): the Cholesky factor of D̂_v into ``chol[k]``
    (packed, 21), g_v into ``g[k]``, the squeeze resistance and unit vector of the edge to the parent into ``ea[k]``,
    ``en[k]`` (0 at a root) (module docstring); ``work`` (N, 3, 3) holds the children's updates of each
    translational block until its particle is eliminated. Per-place arrays, so the solves stream through them."""
    for c in prange(CHUNKS):
        m = np.zeros((6, 6))
        b = np.zeros(6)
        k0 = tree_start[(c * nt) // CHUNKS]
        k1 = tree_start[((c + 1) * nt) // CHUNKS]
        for k in range(k0, k1):
            q = up_q[nodes[k]]
            for p in range(3):
                for p2 in range(3):
                    work[k, p, p2] = 0.0
            if q >= 0:
                ea[k] = cres[q, 0]
                for d in range(3):
                    en[k, d] = cn[q, d]
            else:
                ea[k] = 0.0
                for d in range(3):
                    en[k, d] = 0.0
        for k in range(k1 - 1, k0 - 1, -1):  # leaves to roots
            v = nodes[k]
            for p in range(6):
                for p2 in range(6):
                    m[p, p2] = blocks[v, p, p2]
            for p in range(3):
                for p2 in range(3):
                    m[p, p2] -= work[k, p, p2]
            _cholesky6(m, chol, k)
            kp = upk[k]
            if kp < 0:
                for d in range(6):
                    g[k, d] = 0.0
                continue
            nx, ny, nz = en[k, 0], en[k, 1], en[k, 2]
            b[0], b[1], b[2], b[3], b[4], b[5] = nx, ny, nz, 0.0, 0.0, 0.0
            _solve6(chol, k, b)
            for d in range(6):
                g[k, d] = b[d]
            s = ea[k] * ea[k] * (nx * b[0] + ny * b[1] + nz * b[2])
            nv = (nx, ny, nz)
            for p in range(3):
                for p2 in range(3):
                    work[kp, p, p2] += s * nv[p] * nv[p2]


@njit(parallel=True, cache=True)
def apply(nt, tree_start, nodes, upk, chol, g, ea, en, r, y, z):
    """z = P⁻¹ r (module docstring; ``y`` (N, 6) scratch, by place); returns r·z summed over the fixed chunks in
    order."""
    part = np.zeros(CHUNKS)
    for c in prange(CHUNKS):
        t = np.empty(6)
        k0 = tree_start[(c * nt) // CHUNKS]
        k1 = tree_start[((c + 1) * nt) // CHUNKS]
        for k in range(k0, k1):
            v = nodes[k]
            for d in range(6):
                y[k, d] = r[v, d]
        for k in range(k1 - 1, k0 - 1, -1):  # leaves to roots: y_v = D̂_v⁻¹ r̂_v, r̂_p += a_v n_v (n_v · y_v)
            for p in range(6):
                t[p] = y[k, p]
            _solve6(chol, k, t)
            for p in range(6):
                y[k, p] = t[p]
            kp = upk[k]
            if kp >= 0:
                f = ea[k] * (en[k, 0] * t[0] + en[k, 1] * t[1] + en[k, 2] * t[2])
                y[kp, 0] += f * en[k, 0]
                y[kp, 1] += f * en[k, 1]
                y[kp, 2] += f * en[k, 2]
        acc = 0.0
        for k in range(k0, k1):  # roots to leaves: z_v = y_v + a_v (n_v · z_p) g_v (z by place in y)
            v = nodes[k]
            kp = upk[k]
            f = 0.0
            if kp >= 0:
                f = ea[k] * (en[k, 0] * y[kp, 0] + en[k, 1] * y[kp, 1] + en[k, 2] * y[kp, 2])
            for d in range(6):
                w = y[k, d] + f * g[k, d]
                y[k, d] = w
                z[v, d] = w
                acc += r[v, d] * w
        part[c] = acc
    s = 0.0
    for c in range(CHUNKS):
        s += part[c]
    return s
