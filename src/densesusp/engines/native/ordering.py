"""Spatial ordering of the particles: cell (Morton) order for cache locality at large N.

Particles that interact should sit near each other in memory. The native engine keeps, inside ``run``, a working
copy of the state whose rows are in Morton (Z-curve) order of cells of side ≈ ``CELL`` d, and refreshes it at the
start and after every checkpoint; the caller's state, every file and every observer stay in particle-ID order.

``order = spatial_order(positions, box)`` is a permutation of the IDs: slot s holds particle ``order[s]``. The key of
a particle is the bit-interleaved (z, y, x) index of its cell (cells on the plain box axes of the wrapped internal
coordinates); ties are broken by ID, so the order is a pure function of the positions and is the same from any
input order — a run resumed from a checkpoint sorts exactly as the uninterrupted run did at that checkpoint.

What does not depend on the order: the Brownian numbers are keyed by particle ID (``tags``, and a pair's by its
two IDs, lower first), so a sorted run draws the same forces. What does: the summation order of forces and
virials, so a sorted run agrees with an unsorted one to round-off, not bit for bit (tests/test_ordering.py).

A pair (i, j) of slots with i < j may be the pair (tags[j], tags[i]) of IDs: contact pairs are mapped with their
spring negated when the order of the two flips (the spring is j's tangential displacement relative to i).
"""

from __future__ import annotations

import numpy as np

CELL = 1.0  # d: the cell side of the Morton key (about one neighbour shell)
BITS = 21  # per axis: 3 × 21 bits fit in 64; boxes up to 2 million cells per side


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Insert two zero bits between each of the low 21 bits of ``v`` (uint64)."""
    v = v & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def morton_keys(positions: np.ndarray, box, cell: float = CELL) -> np.ndarray:
    """The Morton key of each particle's cell (cells of side ≥ ``cell`` on the box axes)."""
    lengths = np.array([box.lx, box.ly, box.lz])
    counts = np.maximum((lengths / cell).astype(np.int64), 1)
    frac = positions / lengths
    frac -= np.floor(frac)
    idx = np.minimum((frac * counts).astype(np.int64), counts - 1).astype(np.uint64)
    return (_spread_bits(idx[:, 2]) << np.uint64(2)) | (_spread_bits(idx[:, 1]) << np.uint64(1)) | \
        _spread_bits(idx[:, 0])


def spatial_order(positions: np.ndarray, box, ids: np.ndarray | None = None, cell: float = CELL) -> np.ndarray:
    """The IDs in Morton order of their cells, ties by ID (module docstring); ``positions[k]`` is particle
    ``ids[k]`` (default: row k is particle k)."""
    n = len(positions)
    ids = np.arange(n, dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64)
    perm = np.lexsort((ids, morton_keys(positions, box, cell)))
    return ids[perm]


def contacts_to_ids(pairs: np.ndarray, tags: np.ndarray, *arrays: np.ndarray):
    """Slot pairs (i < j) and per-pair arrays → ID pairs (lower ID first, sorted by (i, j)) and the arrays in that
    order; (M, 3) arrays (a spring, a tangential force on i) are negated where the pair's order flips, 1-D ones
    (overlap, sliding) kept."""
    return _remap(pairs, tags, *arrays)


def contacts_to_slots(pairs: np.ndarray, slot_of: np.ndarray, *arrays: np.ndarray):
    """ID pairs → slot pairs (lower slot first, sorted), ``slot_of[id]`` the slot of each ID; as
    :func:`contacts_to_ids`."""
    return _remap(pairs, slot_of, *arrays)


def _remap(pairs, mapping, *arrays):
    if len(pairs) == 0:
        return (pairs.copy(),) + tuple(a.copy() for a in arrays)
    a = mapping[pairs[:, 0]]
    b = mapping[pairs[:, 1]]
    flip = a > b
    new = np.stack([np.where(flip, b, a), np.where(flip, a, b)], axis=1).astype(np.int64)
    order = np.lexsort((new[:, 1], new[:, 0]))
    out = [new[order]]
    for arr in arrays:
        arr = arr.copy()
        if arr.ndim == 2:  # vectors: antisymmetric under the exchange of the pair
            arr[flip] = -arr[flip]
        out.append(arr[order])
    return tuple(out)


class Reordering:
    """A state's rows in spatial order: slot s of the working copy holds particle ``tags[s]``; ``slot_of[id]``."""

    def __init__(self, tags: np.ndarray):
        self.tags = tags
        self.slot_of = np.empty_like(tags)
        self.slot_of[tags] = np.arange(len(tags), dtype=tags.dtype)

    @classmethod
    def of(cls, state) -> "Reordering":
        """The spatial order of ``state`` (rows in ID order)."""
        return cls(spatial_order(state.positions, state.box))

    def to_ids(self, rows: np.ndarray) -> np.ndarray:
        """A per-row array of the working copy in ID order."""
        out = np.empty_like(rows)
        out[self.tags] = rows
        return out

    def working_copy(self, state):
        """The state with its rows in slot order, sharing its box; contact pairs mapped to slots; radii and masses
        in slot order too."""
        from ...state import State

        pairs, springs = contacts_to_slots(state.contact_pairs, self.slot_of, state.contact_springs)
        t = self.tags
        return State(state.positions[t], state.velocities[t], state.omegas[t], state.box, state.step, state.time,
                     state.seed, pairs, springs, state.shear_rate, state.radii[t], state.masses[t])

    def publish(self, work, state) -> None:
        """Write the working copy back into ``state`` (in place, rows in ID order)."""
        t = self.tags
        state.positions[t] = work.positions
        state.velocities[t] = work.velocities
        state.omegas[t] = work.omegas
        state.step, state.time, state.seed, state.shear_rate = work.step, work.time, work.seed, work.shear_rate
        state.contact_pairs, state.contact_springs = contacts_to_ids(work.contact_pairs, t, work.contact_springs)
