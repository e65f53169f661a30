"""The preparation's start: N spheres at random in a cubic box at φ, pushed apart until no two overlap.

Positions are drawn uniformly (numpy ``default_rng(seed)``), then the soft-sphere energy

    U = Σ_{pairs, r < σ} ½ (1 − r/σ)²,     σ = (1 + margin) d,

is minimised by FIRE (Bitzek et al., PRL 97, 170201 (2006): inertial descent whose velocity is mixed toward the
force, with a step that grows while the power F·v stays positive and is halved and the velocity zeroed when it is
not) until every centre–centre distance is at least d. Below jamming of the σ-spheres (φ (1 + margin)³ < 0.64,
the harmonic spheres' φ_J) the minimum is U = 0, so the descent ends; the margin keeps the last, slowest part of the
descent (U → 0 with a vanishing gradient) away from the d-criterion. Nothing of a lattice is left, so no crystal
has to melt: a fcc start at φ = 0.54 melts at the preparation's kT = 300 (effective φ ≈ 0.49, at the hard-sphere
freezing point) only over a time that grows with the box (docs/preparation.md).

Spheres of several sizes (``radii``): the same descent with σ_ij = (1 + margin)(a_i + a_j) and U = Σ ½ (1 − r/σ_ij)²,
until every centre distance is at least the pair's contact distance a_i + a_j; the box holds the real volume,
L = (Σ_i (4/3)π a_i³ / φ)^(1/3). Without ``radii`` the monodisperse descent above runs unchanged.

The forces are summed over a Verlet half list (engines/native/neighbors.py) in index order on one thread, so the
result depends on (N, φ, seed) only, not on the thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .box import LeesEdwardsBox
from .engines.native.neighbors import build_half_list, minimum_image
from .errors import PreparationFailed

# FIRE's constants (Bitzek et al. 2006) with steps in units of sqrt(m σ²/ε) (m = 1, ε = 1)
FIRE_DT, FIRE_DT_MAX, FIRE_N_MIN, FIRE_F_INC, FIRE_F_DEC, FIRE_ALPHA, FIRE_F_ALPHA = 0.05, 0.3, 5, 1.1, 0.5, 0.1, 0.99
SKIN = 0.3
PHI_JAMMING = 0.64


@njit(cache=True)
def overlap_forces(pos, row_start, neighbors, lx, ly, lz, sigma, force, radii=None):
    """Harmonic overlap forces −∂U/∂r_i into ``force``; returns (U, smallest pair distance within the list).

    ``radii`` (several sizes; None for one: its own numba specialisation): σ_ij = ``sigma`` (a_i + a_j), and the
    smallest distance is returned as r / (a_i + a_j)."""
    force[:] = 0.0
    energy = 0.0
    r_min = np.inf
    n = pos.shape[0]
    for i in range(n):
        for q in range(row_start[i], row_start[i + 1]):
            j = neighbors[q]
            dx, dy, dz, k = minimum_image(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2],
                                          lx, ly, lz, 0.0)
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            if radii is None:
                s = sigma
                r_min = min(r_min, r)
            else:
                contact = radii[i] + radii[j]
                s = sigma * contact
                r_min = min(r_min, r / contact)
            if r >= s or r == 0.0:
                continue
            x = 1.0 - r / s
            energy += 0.5 * x * x
            f = x / (s * r)  # |F| / r, F on j along +d
            force[j, 0] += f * dx
            force[j, 1] += f * dy
            force[j, 2] += f * dz
            force[i, 0] -= f * dx
            force[i, 1] -= f * dy
            force[i, 2] -= f * dz
    return energy, r_min


def random_nonoverlapping_state_positions(n_particles: int, volume_fraction: float, seed: int | list = 1,
                                          margin: float = 0.02, max_iterations: int = 200_000, radii=None):
    """(box, positions in [0, L)) of ``n_particles`` random spheres at ``volume_fraction`` with every distance ≥ d
    (with ``radii``, N per-particle radii: every distance ≥ a_i + a_j, in the box of their real volume).

    ``seed``: numpy ``default_rng`` seed (an int, or a sequence such as [seed, attempt]).
    ``margin``: σ = (1 + margin) d; it is lowered where φ (1 + margin)³ would reach 0.62 (just below jamming).
    """
    if radii is not None:
        radii = np.ascontiguousarray(radii, dtype=np.float64)
        length = ((4.0 / 3.0) * math.pi * float(np.sum(radii**3)) / volume_fraction) ** (1.0 / 3.0)
        box = LeesEdwardsBox(length, length, length)
    else:
        box = LeesEdwardsBox.cubic(n_particles, volume_fraction)
    margin = min(margin, (0.62 / volume_fraction) ** (1.0 / 3.0) - 1.0)
    if margin <= 0.0:
        raise PreparationFailed(f"system.volume_fraction = {volume_fraction} is too dense for prepare.start = "
                                f"\"random\" (it needs < 0.62)")
    sigma = 1.0 + margin
    rng = np.random.default_rng(seed)
    pos = rng.random((n_particles, 3)) * box.lengths
    vel = np.zeros_like(pos)
    force = np.zeros_like(pos)
    reach = sigma * (1.0 if radii is None else 2.0 * float(radii.max())) + SKIN
    lx, ly, lz = box.lx, box.ly, box.lz

    def evaluate():
        return overlap_forces(pos, row_start, neighbors, lx, ly, lz, sigma, force, radii)

    def rebuild():
        box.wrap(pos)
        return (*build_half_list(pos, lx, ly, lz, 0.0, reach), pos.copy())

    row_start, neighbors, at_build = rebuild()
    energy, r_min = evaluate()  # r_min: the smallest r / d (r / (a_i + a_j) with radii)
    dt, alpha, positive = FIRE_DT, FIRE_ALPHA, 0
    for it in range(max_iterations):
        if r_min >= 1.0:
            box.wrap(pos)
            return box, pos, it
        power = float(np.vdot(force, vel))
        if power > 0.0:
            vnorm = math.sqrt(float(np.vdot(vel, vel)))
            fnorm = math.sqrt(float(np.vdot(force, force)))
            vel *= 1.0 - alpha
            vel += (alpha * vnorm / max(fnorm, 1e-300)) * force
            positive += 1
            if positive > FIRE_N_MIN:
                dt = min(dt * FIRE_F_INC, FIRE_DT_MAX)
                alpha *= FIRE_F_ALPHA
        else:
            vel[:] = 0.0
            dt *= FIRE_F_DEC
            alpha, positive = FIRE_ALPHA, 0
        # semi-implicit Euler (m = 1): v += F dt, x += v dt
        vel += dt * force
        pos += dt * vel
        moved = pos - at_build
        if 2.0 * math.sqrt(float((moved * moved).sum(axis=1).max())) > SKIN:
            row_start, neighbors, at_build = rebuild()
        energy, r_min = evaluate()
    raise PreparationFailed(f"prepare: the random start of {n_particles} spheres at volume fraction "
                         f"{volume_fraction} still overlaps after {max_iterations} descent steps (U = {energy:.3g})")
