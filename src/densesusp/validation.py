"""One validation of every start state and of every array handed to the analysis layer, before any kernel sees it.

A run's start state comes from a GSD frame (``--from``), a checkpoint (``checkpoint.npz``, a resume), the
preparation or the Python API; whatever its source, :func:`check_state` refuses, with an
:class:`~densesusp.errors.InputError` naming the source, the quantity and the particle or pair:

- a box that is not finite and positive (zero volume included) and a strain that is not finite;
- positions, velocities or angular velocities that are not finite (NaN, inf), or a time that is not finite;
- positions more than one box length outside ``[0, L)`` (a checkpoint is written wrapped; HOOMD frames are refused
  by the analysis reader when outside the tilted box); the rest are wrapped into the box, except those within
  round-off (:data:`WRAP_SLACK`) of it, which are left bit for bit as they are (resumed runs stay exact);
- a step < 0; contact pairs with an index outside ``[0, N)``, ``i >= j``, or non-finite springs;
- two spheres overlapping deeper than the model produces: the centre distance ``r < 1 − δ_max`` with
  ``δ_max`` = :data:`MAX_OVERLAP_FRICTION` (0.35 d: frictional contacts reach 9–14 % at γ̇ = 10, shared/MODEL.md,
  Forces 5, and up to 16–21 % at high stress, docs/validation.md) or :data:`MAX_OVERLAP` without friction (0.1 d:
  the Yukawa force A e^(κδ) is then already 2e7 kT/d; deeper, the first step blows up and would be blamed on the
  timestep). With spheres of several sizes the contact distance is the pair's a_i + a_j and the overlap is
  relative to it: refused when r < (1 − δ_max)(a_i + a_j) (the same test for a = ½).

:func:`check_frame_attributes` refuses what a GSD frame can hold but densesusp does not model (diameters that are
not finite and positive, several particle types in use that all have one diameter: sizes are told by
``particles.diameter``, a 2D system), and :func:`check_points` / :func:`check_lengths` the arrays and
boxes of the analysis API. Overlaps are found with a k-d tree (scipy) over the particles and their Lees–Edwards
images across the z faces, so the search is exact at any strain.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .model import RADIUS

MAX_OVERLAP = 0.1  # d, without friction
MAX_OVERLAP_FRICTION = 0.35  # d, with frictional contacts (stress control at phi = 0.58 reaches 21 %)
DIAMETER_TOLERANCE = 1e-6
WRAP_SLACK = 1e-9  # relative: positions this close outside [0, L) are round-off, left as they are


def _first_bad(arr: np.ndarray) -> int:
    return int(np.flatnonzero(~np.all(np.isfinite(arr.reshape(len(arr), -1)), axis=1))[0])


def check_lengths(lengths, what: str) -> None:
    """Box lengths finite and > 0 (the volume positive)."""
    lx, ly, lz = (float(v) for v in lengths)
    if not (np.all(np.isfinite([lx, ly, lz])) and min(lx, ly, lz) > 0):
        raise InputError(f"{what}: the box {lx:g} x {ly:g} x {lz:g} is not allowed: its lengths must be finite "
                         "and > 0 (a positive volume)")


def check_points(points, what: str, name: str = "position of particle", allow_empty: bool = False) -> np.ndarray:
    """An (N, 3) float64 array of finite values with N >= 1 (the first bad particle named)."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what}: not an (N, 3) array of numbers ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{what}: expected an (N, 3) array, got shape {arr.shape}")
    if len(arr) == 0 and not allow_empty:
        raise InputError(f"{what}: no particles (an array of shape {arr.shape}); give at least one point")
    if not np.all(np.isfinite(arr)):
        i = _first_bad(arr)
        raise InputError(f"{what}: {name} {i} is {arr[i].tolist()}, not finite (NaN or inf); give finite "
                         "coordinates")
    return arr


def check_frame_attributes(frame, what: str) -> None:
    """A ``gsd.hoomd.Frame`` densesusp can model: 3D, finite positive diameters (the sizes), and several types in
    use only where the diameters tell them apart."""
    dims = int(getattr(frame.configuration, "dimensions", 3) or 3)
    if dims != 3:
        raise InputError(f"{what}: configuration.dimensions = {dims} is not allowed: densesusp models 3D "
                         "suspensions only")
    diameter = getattr(frame.particles, "diameter", None)
    d = np.ones(0) if diameter is None else np.asarray(diameter, dtype=np.float64).reshape(-1)
    if len(d):
        bad = np.flatnonzero(~(np.isfinite(d) & (d > 0)))
        if len(bad):
            i = int(bad[0])
            raise InputError(f"{what}: particles.diameter of particle {i} is {d[i]:g} ({len(bad)} such particles) "
                             "is not allowed: finite and > 0 (lengths in units of the reference diameter d = 1)")
    types = list(getattr(frame.particles, "types", None) or ["A"])
    typeid = getattr(frame.particles, "typeid", None)
    if len(types) > 1 and typeid is not None and len(np.unique(typeid)) > 1:
        if not len(d) or np.ptp(d) <= DIAMETER_TOLERANCE:
            raise InputError(f"{what}: particles.types = {types} with {len(np.unique(typeid))} types in use, all of "
                             "one diameter, is not allowed: densesusp tells kinds of sphere by their size alone; "
                             "give each type its particles.diameter")


def check_state(state, what: str, friction: bool | None = None) -> None:
    """Refuse a state no engine may be started with (see the module docstring); wraps positions into the box.

    ``friction``: the run's model.friction (which overlap it allows); None skips the overlap test."""
    box = state.box
    check_lengths((box.lx, box.ly, box.lz), what)
    if not np.isfinite(box.strain):
        raise InputError(f"{what}: strain = {box.strain} is not finite; give a state with a finite strain")
    for name, v in (("time", state.time), ("shear_rate", state.shear_rate)):
        if not np.isfinite(v):
            raise InputError(f"{what}: {name} = {v} is not finite")
    if int(state.step) < 0:
        raise InputError(f"{what}: step = {int(state.step)} is not allowed: a state's step is >= 0")
    n = state.n
    if n == 0:
        raise InputError(f"{what}: the state holds no particles")
    for name in ("positions", "velocities", "omegas"):
        arr = getattr(state, name)
        if not np.all(np.isfinite(arr)):
            i = _first_bad(arr)
            label = {"positions": "position", "velocities": "velocity", "omegas": "angular velocity (omega)"}[name]
            raise InputError(f"{what}: the {label} of particle {i} is {arr[i].tolist()}, not finite; give a state "
                             "with finite positions, velocities and angular velocities")
    lengths = box.lengths
    outside = np.any((state.positions < -lengths) | (state.positions >= 2 * lengths), axis=1)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise InputError(f"{what}: particle {i} at {state.positions[i].tolist()} is outside the box [0, L) = "
                         f"{lengths.tolist()} by more than one box length ({int(outside.sum())} particles); give "
                         "positions inside the box")
    # wrap only what lies outside the box beyond round-off: an engine's own wrap leaves e.g. -1e-17, and a resumed
    # run must see its checkpoint bit for bit
    slack = WRAP_SLACK * lengths
    rows = np.flatnonzero(np.any((state.positions < -slack) | (state.positions >= lengths + slack), axis=1))
    if len(rows):
        pos, vel = state.positions[rows], state.velocities[rows]
        box.wrap(pos, vel, state.shear_rate)
        state.positions[rows], state.velocities[rows] = pos, vel
    _check_contacts(state, what)
    if friction is not None:
        radii = getattr(state, "radii", None)
        check_overlaps(state.positions, box, what, MAX_OVERLAP_FRICTION if friction else MAX_OVERLAP,
                       "with friction" if friction else "without friction",
                       radii=None if radii is None or np.all(radii == RADIUS) else radii)


def _check_contacts(state, what: str) -> None:
    pairs, springs = state.contact_pairs, state.contact_springs
    if len(pairs) != len(springs):
        raise InputError(f"{what}: {len(pairs)} contact pairs but {len(springs)} contact springs")
    if not len(pairs):
        return
    bad = np.flatnonzero((pairs[:, 0] < 0) | (pairs[:, 1] >= state.n) | (pairs[:, 0] >= pairs[:, 1]))
    if len(bad):
        k = int(bad[0])
        raise InputError(f"{what}: contact pair {k} is ({int(pairs[k, 0])}, {int(pairs[k, 1])}), not allowed: "
                         f"contact indices i < j in [0, {state.n}) (N = {state.n})")
    if not np.all(np.isfinite(springs)):
        k = _first_bad(springs)
        raise InputError(f"{what}: the spring of contact pair {k} is {springs[k].tolist()}, not finite")


def check_overlaps(positions: np.ndarray, box, what: str, max_overlap: float, model: str = "",
                   radii=None) -> None:
    """Refuse two spheres whose centre distance is below ``1 − max_overlap`` (internal positions in [0, L)); with
    ``radii`` (N), below ``(1 − max_overlap)(a_i + a_j)``."""
    if radii is not None:
        pair = deepest_sized_pair(positions, box, radii, 1.0 - max_overlap)
        if pair is None:
            return
        i, j, r = pair
        contact = float(radii[i] + radii[j])
        raise InputError(f"{what}: particles {i} and {j} (radii {radii[i]:g}, {radii[j]:g}) overlap by "
                         f"{1.0 - r / contact:.3g} of their contact distance {contact:.4g} d (centre distance "
                         f"{r:.3g} d); the model {model + ' ' if model else ''}allows overlaps up to {max_overlap:g} "
                         "of it: give a state without such overlaps (densesusp prepare builds one)")
    pair = deepest_pair(positions, box, 1.0 - max_overlap)
    if pair is None:
        return
    i, j, r = pair
    raise InputError(f"{what}: particles {i} and {j} overlap by {1.0 - r:.3g} d (centre distance {r:.3g} d); the "
                     f"model {model + ' ' if model else ''}allows overlaps up to {max_overlap:g} d: give a state "
                     "without such overlaps (densesusp prepare builds one)")


def deepest_pair(positions: np.ndarray, box, cutoff: float):
    """(i, j, r) of the closest pair with centre distance r < ``cutoff`` under Lees–Edwards images, or None."""
    found = close_pairs(positions, box, cutoff)
    if found is None:
        return None
    a, b, r = found
    k = int(np.argmin(r))
    i, j = sorted((int(a[k]), int(b[k])))
    return i, j, float(r[k])


def deepest_sized_pair(positions: np.ndarray, box, radii, ratio: float):
    """(i, j, r) of the pair with the smallest r / (a_i + a_j) below ``ratio``, or None."""
    radii = np.asarray(radii, dtype=np.float64)
    found = close_pairs(positions, box, ratio * 2.0 * float(radii.max()))
    if found is None:
        return None
    a, b, r = found
    scaled = r / (radii[a] + radii[b])
    k = int(np.argmin(scaled))
    if scaled[k] >= ratio:
        return None
    i, j = sorted((int(a[k]), int(b[k])))
    return i, j, float(r[k])


def close_pairs(positions: np.ndarray, box, cutoff: float):
    """(i, j, r) arrays of the pairs (each once) with centre distance r < ``cutoff`` under Lees–Edwards images, or
    None (a k-d tree over the particles and their images across the z faces)."""
    from scipy.spatial import cKDTree

    n = len(positions)
    if n < 2 or cutoff <= 0:
        return None
    rc = float(cutoff)
    lx, ly, lz = box.lx, box.ly, box.lz
    pos = positions
    low, high = np.flatnonzero(pos[:, 2] < rc), np.flatnonzero(pos[:, 2] >= lz - rc)
    up = pos[low] + np.array([box.shift, 0.0, lz])  # the image above the top face of a particle near the bottom
    down = pos[high] - np.array([box.shift, 0.0, lz])
    pts = np.concatenate([pos, up, down])
    ids = np.concatenate([np.arange(n), low, high])
    pts[:, 0] %= lx
    pts[:, 1] %= ly
    pts[:, 2] += rc  # z in [0, lz + 2 rc); the period below leaves a gap of 2 rc: no false neighbour across it
    pts[:, 0] = np.where(pts[:, 0] >= lx, 0.0, pts[:, 0])
    pts[:, 1] = np.where(pts[:, 1] >= ly, 0.0, pts[:, 1])
    tree = cKDTree(pts, boxsize=[lx, ly, lz + 4 * rc])
    found = tree.query_pairs(rc, output_type="ndarray")
    if not len(found):
        return None
    a, b = ids[found[:, 0]], ids[found[:, 1]]
    keep = a != b
    if not keep.any():
        return None
    found, a, b = found[keep], a[keep], b[keep]
    d = pts[found[:, 1]] - pts[found[:, 0]]
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    d[:, 1] -= ly * np.round(d[:, 1] / ly)
    return a, b, np.sqrt(np.einsum("ij,ij->i", d, d))
