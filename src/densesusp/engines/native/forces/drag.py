"""Isolated-sphere drag toward the affine flow and the per-particle Brownian numbers (one-body terms).

    F_i = −6π η0 a (v_i − u∞(r_i)),  u∞ = γ̇ z x̂          τ_i = −8π η0 a³ (ω_i − Ω∞),  Ω∞ = (γ̇/2) ŷ
    S_i = (20/3) π η0 a³ E∞ (stresslet, E_xz = E_zx = γ̇/2; adds exactly 2.5 φ to η)

plus three force and three torque numbers of variance 2 kT (6π η0 a)/Δt and 2 kT (8π η0 a³)/Δt. One-body
forces add no virial. The kernel also sums the chunk buffers of the pair pass, completing the forces.

Spheres of several sizes (``radii``, None for one size: its own numba specialisation): each sphere's a_i in the
drag 6π η0 a_i, the torque drag 8π η0 a_i³ and their noise (the stresslet (a_i/a)³ S: engines/observables.py).
"""

import math

import numpy as np
from numba import njit, prange

from ..rng import STREAM_PARTICLE, counter_key, unit_uniform


@njit(parallel=True, cache=True)
def one_body_and_reduce(pos, vel, omg, force_buf, torque_buf, force, torque, eta0, a, rate, kT, dt, seed, step,
                        tags, drag_on, brownian_on, radii=None):
    n = pos.shape[0]
    nchunk = force_buf.shape[0]
    zeta_t = 6.0 * math.pi * eta0 * a
    zeta_r = 8.0 * math.pi * eta0 * a * a * a
    amp_t = math.sqrt(2.0 * kT * zeta_t / dt) if kT > 0.0 else 0.0
    amp_r = math.sqrt(2.0 * kT * zeta_r / dt) if kT > 0.0 else 0.0
    use_noise = brownian_on and drag_on and kT > 0.0  # the noise partner of the one-body drag (FDT)
    half_rate = 0.5 * rate
    for i in prange(n):
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        for c in range(nchunk):
            fx += force_buf[c, i, 0]
            fy += force_buf[c, i, 1]
            fz += force_buf[c, i, 2]
            tx += torque_buf[c, i, 0]
            ty += torque_buf[c, i, 1]
            tz += torque_buf[c, i, 2]
        zt, zr, at, ar = zeta_t, zeta_r, amp_t, amp_r
        if radii is not None:  # unequal spheres: each one's drag and noise
            ai = radii[i]
            zt = 6.0 * math.pi * eta0 * ai
            zr = 8.0 * math.pi * eta0 * ai * ai * ai
            at = math.sqrt(2.0 * kT * zt / dt) if kT > 0.0 else 0.0
            ar = math.sqrt(2.0 * kT * zr / dt) if kT > 0.0 else 0.0
        if drag_on:
            fx -= zt * (vel[i, 0] - rate * pos[i, 2])
            fy -= zt * vel[i, 1]
            fz -= zt * vel[i, 2]
            tx -= zr * omg[i, 0]
            ty -= zr * (omg[i, 1] - half_rate)
            tz -= zr * omg[i, 2]
        if use_noise:
            key = counter_key(seed, step, STREAM_PARTICLE, tags[i])  # by particle ID
            fx += at * unit_uniform(key, 0)
            fy += at * unit_uniform(key, 1)
            fz += at * unit_uniform(key, 2)
            tx += ar * unit_uniform(key, 3)
            ty += ar * unit_uniform(key, 4)
            tz += ar * unit_uniform(key, 5)
        force[i, 0] = fx
        force[i, 1] = fy
        force[i, 2] = fz
        torque[i, 0] = tx
        torque[i, 1] = ty
        torque[i, 2] = tz


def stresslet(eta0: float, a: float, rate: float) -> np.ndarray:
    """Per-particle stresslet S = (20/3) π η0 a³ E∞ as a 3×3 tensor."""
    s = np.zeros((3, 3))
    s[0, 2] = s[2, 0] = (20.0 / 3.0) * math.pi * eta0 * a**3 * 0.5 * rate
    return s

