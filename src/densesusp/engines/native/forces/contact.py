"""Frictional Hookean contacts with tangential history (shared/MODEL.md, Forces 5; Mari et al. 2014).

For a pair with r < 2a, overlap δ = −h = 2a − r > 0, unit vector n (i → j), stiffness k (normal and tangential)
and friction coefficient μ:

    F_i = −k δ n + F_t,   F_j = −F_i,   τ_i = τ_j = a n × F_t,   F_t = k s

The spring s of the pair is updated at every force evaluation, in this order:

    s ← s + Δv_t Δt          Δv_t the tangential part of the plain Δv = v_j − v_i − a (ω_i + ω_j) × n
                             (j's velocity in i's Lees–Edwards image frame; no −hΓ·n shift for contacts)
    s ← s − (s·n) n          (projected onto the tangent plane, not rotated)
    k|s| > μ k δ  ⇒  s ← s μ δ / |s|     (Coulomb cap on the Hookean normal force only: the pair slides)

and s = 0 once the contact opens (r ≥ 2a). The update can be skipped (``update = False``, F_t = k s with s as
stored): the first force evaluation of a run continues from a state whose springs were already updated at its
step (LAMMPS does not update s at the first force call of a run either). The spring is then left untouched, so
the evaluation reproduces the forces of the run that wrote the state bit for bit.

Storage. During a run the springs live per slot of the half Verlet list (``springs[q]`` belongs to the pair
(i, neighbors[q]) of row i), with ``flags[q]`` (bit 0: in contact, bit 1: sliding) and ``overlaps[q]`` (δ) of the
last evaluation. Every slot belongs to one row and every row to one thread chunk, so the update has no race. When
the list is rebuilt the history is packed into a (i, j)-sorted contact list (:func:`pack`) — the form kept in
``State.contact_pairs`` / ``State.contact_springs`` and checkpoints — and scattered into the slots of the new list
(:func:`unpack`, a merge of the sorted contacts of row i with the new row; a contact without a slot is farther
apart than the list cutoff, i.e. open, and is dropped). Both are exact copies, so a rebuild does not change a
spring and a resumed run continues bit for bit.

Unequal spheres (pair.py passes them): contact at r < a_i + a_j, δ = a_i + a_j − r, the surface velocity with
a_i ω_i + a_j ω_j in place of a (ω_i + ω_j) (``ws`` weighted, ``a`` = 1), and the torques a_i n × F_t on i and
a_j n × F_t on j; k and μ as for equal spheres.

Note: ``contact_pair`` is inlined into the cached kernel of ``pair.py``; numba's cache does not track this file for
it, so after editing ``contact_pair`` delete ``forces/__pycache__/pair.*.nb[ic]`` (or touch pair.py).
"""

import math

import numpy as np
from numba import njit

from ....errors import InputError

CONTACT = np.uint8(1)
SLIDING = np.uint8(2)


@njit(inline="always", cache=True)
def contact_pair(nx, ny, nz, delta, dvx, dvy, dvz, wsx, wsy, wsz, a, k, mu, dt, springs, q, update):
    """Hookean normal and history-dependent tangential force of one overlapping pair; updates ``springs[q]``.

    ``dv`` = v_j − v_i in i's image frame, ``ws`` = ω_i + ω_j. Returns (normal force on i, tangential force on i,
    sliding) — the torque on both spheres is a n × F_t.
    """
    sx = springs[q, 0]
    sy = springs[q, 1]
    sz = springs[q, 2]
    cap = mu * delta
    if not update:  # the stored spring was projected and capped by the evaluation that produced it: use as is
        return (-k * delta * nx, -k * delta * ny, -k * delta * nz, k * sx, k * sy, k * sz,
                sx * sx + sy * sy + sz * sz >= cap * cap * (1.0 - 1e-12))
    ux = dvx - a * (wsy * nz - wsz * ny)
    uy = dvy - a * (wsz * nx - wsx * nz)
    uz = dvz - a * (wsx * ny - wsy * nx)
    un = ux * nx + uy * ny + uz * nz
    sx += (ux - un * nx) * dt
    sy += (uy - un * ny) * dt
    sz += (uz - un * nz) * dt
    sn = sx * nx + sy * ny + sz * nz
    sx -= sn * nx
    sy -= sn * ny
    sz -= sn * nz
    s2 = sx * sx + sy * sy + sz * sz
    sliding = False
    if s2 > cap * cap:
        scale = cap / math.sqrt(s2)
        sx *= scale
        sy *= scale
        sz *= scale
        sliding = True
    springs[q, 0] = sx
    springs[q, 1] = sy
    springs[q, 2] = sz
    fn = -k * delta
    return fn * nx, fn * ny, fn * nz, k * sx, k * sy, k * sz, sliding


@njit(cache=True)
def _count(flags):
    m = 0
    for q in range(flags.shape[0]):
        if flags[q] & 1:
            m += 1
    return m


@njit(cache=True)
def _pack(row_start, neighbors, springs, flags, overlaps, pairs, out_springs, out_overlap, out_sliding):
    n = row_start.shape[0] - 1
    m = 0
    for i in range(n):
        first = m
        for q in range(row_start[i], row_start[i + 1]):
            if flags[q] & 1:
                pairs[m, 0] = i
                pairs[m, 1] = neighbors[q]
                out_springs[m, 0] = springs[q, 0]
                out_springs[m, 1] = springs[q, 1]
                out_springs[m, 2] = springs[q, 2]
                out_overlap[m] = overlaps[q]
                out_sliding[m] = (flags[q] & 2) != 0
                m += 1
        # insertion sort of the row's contacts by j (rows hold a handful): canonical (i, j) order
        for u in range(first + 1, m):
            v = u
            while v > first and pairs[v - 1, 1] > pairs[v, 1]:
                for c in range(2):
                    t = pairs[v - 1, c]
                    pairs[v - 1, c] = pairs[v, c]
                    pairs[v, c] = t
                for c in range(3):
                    t2 = out_springs[v - 1, c]
                    out_springs[v - 1, c] = out_springs[v, c]
                    out_springs[v, c] = t2
                t3 = out_overlap[v - 1]
                out_overlap[v - 1] = out_overlap[v]
                out_overlap[v] = t3
                t4 = out_sliding[v - 1]
                out_sliding[v - 1] = out_sliding[v]
                out_sliding[v] = t4
                v -= 1


def pack(row_start, neighbors, springs, flags, overlaps):
    """Contacts of the per-slot arrays as (pairs (M,2) i<j sorted by (i, j), springs (M,3), overlap, sliding)."""
    m = _count(flags)
    pairs = np.zeros((m, 2), dtype=np.int64)
    out_springs = np.zeros((m, 3))
    out_overlap = np.zeros(m)
    out_sliding = np.zeros(m, dtype=np.bool_)
    if m:
        _pack(row_start, neighbors, springs, flags, overlaps, pairs, out_springs, out_overlap, out_sliding)
    return pairs, out_springs, out_overlap, out_sliding


@njit(cache=True)
def _unpack(row_start, neighbors, pairs, springs, slot_springs, slot_flags):
    """Scatter (i, j)-sorted contacts into the slots of a half list; returns how many found a slot."""
    n = row_start.shape[0] - 1
    m = pairs.shape[0]
    found = 0
    p = 0
    for i in range(n):
        while p < m and pairs[p, 0] < i:
            p += 1
        lo = p
        hi = p
        while hi < m and pairs[hi, 0] == i:
            hi += 1
        if hi == lo:
            continue
        for q in range(row_start[i], row_start[i + 1]):
            j = neighbors[q]
            for c in range(lo, hi):
                if pairs[c, 1] == j:
                    slot_springs[q, 0] = springs[c, 0]
                    slot_springs[q, 1] = springs[c, 1]
                    slot_springs[q, 2] = springs[c, 2]
                    slot_flags[q] = 1
                    found += 1
                    break
        p = hi
    return found


def unpack(row_start, neighbors, pairs, springs):
    """Per-slot (springs, flags, overlaps) of a new half list, the history taken from a sorted contact list.

    A contact that finds no slot is dropped: the list holds every pair closer than its cutoff (> 2a), so such a pair
    is open and its spring is zero by the law. Returns also how many were dropped.
    """
    n_slots = len(neighbors)
    slot_springs = np.zeros((n_slots, 3))
    slot_flags = np.zeros(n_slots, dtype=np.uint8)
    overlaps = np.zeros(n_slots)
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    springs = np.ascontiguousarray(springs, dtype=np.float64).reshape(-1, 3)
    if len(pairs):
        key = pairs[:, 0] * (int(pairs.max()) + 1) + pairs[:, 1]
        if np.any(np.diff(key) <= 0):  # not (yet) canonical: sort
            order = np.argsort(key, kind="stable")
            pairs, springs = pairs[order], springs[order]
        if np.any(pairs[:, 0] >= pairs[:, 1]):
            bad = pairs[pairs[:, 0] >= pairs[:, 1]][0]
            raise InputError(f"state.contact_pairs holds ({bad[0]}, {bad[1]}), which is not allowed: each pair as "
                             "(i, j) with i < j")
        _unpack(row_start, neighbors, pairs, springs, slot_springs, slot_flags)
    return slot_springs, slot_flags, overlaps


@njit(cache=True)
def contact_statistics(flags, overlaps):
    """(contacts, sliding, max overlap, sum of overlaps) over the slots in contact at the last evaluation."""
    m = 0
    ns = 0
    mx = 0.0
    tot = 0.0
    for q in range(flags.shape[0]):
        f = flags[q]
        if f & 1:
            m += 1
            if f & 2:
                ns += 1
            d = overlaps[q]
            tot += d
            if d > mx:
                mx = d
    return m, ns, mx, tot
