"""Velocity Verlet for translation and rotation, as LAMMPS ``fix nve/sphere`` runs it (shared/MODEL.md, Dynamics).

    1. v^{n+½} = v^n + (Δt/2m) F^n,   ω^{n+½} = ω^n + (Δt/2I) τ^n
    2. x^{n+1} = x^n + Δt v^{n+½}; wrap; crossing a z face shifts x by ∓(γ Lz) and v_x by ∓γ̇ Lz
    3. forces at (x^{n+1}, v^{n+½}, ω^{n+½})  — done by the engine
    4. v^{n+1} = v^{n+½} + (Δt/2m) F^{n+1},  likewise ω

The drift kernel also accumulates each particle's displacement since the last neighbour-list build and returns
the largest displacement of this step (blow-up check) and the largest *peculiar* displacement (relative to the
affine flow, r − ∫γ̇ z dt x̂; continuous across the Lees–Edwards faces) since the build (list criterion).

Spheres of several sizes: ``inv_masses``/``inv_inertias`` (N,) per particle (None: the scalar ``inv_mass`` and
``inv_inertia`` of one size, a numba specialisation of its own).
"""

import math

from numba import njit, prange


@njit(inline="always", cache=True)
def _half_kick(vel, omg, force, torque, i, half, inv_mass, inv_inertia, inv_masses, inv_inertias):
    """v_i += (Δt/2m) F_i, ω_i += (Δt/2I) τ_i with the one size's scalars or (``inv_masses`` not None) the i-th."""
    if inv_masses is None:
        for d in range(3):
            vel[i, d] += half * inv_mass * force[i, d]
            omg[i, d] += half * inv_inertia * torque[i, d]
    else:
        for d in range(3):
            vel[i, d] += half * inv_masses[i] * force[i, d]
            omg[i, d] += half * inv_inertias[i] * torque[i, d]


@njit(parallel=True, cache=True)
def kick_drift(pos, vel, omg, force, torque, disp, dt, inv_mass, inv_inertia, lx, ly, lz, shift, rate,
               inv_masses=None, inv_inertias=None):
    n = pos.shape[0]
    half = 0.5 * dt
    vjump = rate * lz
    worst = 0.0
    worst_total = 0.0
    for i in prange(n):
        _half_kick(vel, omg, force, torque, i, half, inv_mass, inv_inertia, inv_masses, inv_inertias)
        dx = dt * vel[i, 0]
        dy = dt * vel[i, 1]
        dz = dt * vel[i, 2]
        disp[i, 0] += dx - dt * rate * pos[i, 2]  # peculiar: relative to the affine flow (list criterion)
        disp[i, 1] += dy
        disp[i, 2] += dz
        x = pos[i, 0] + dx
        y = pos[i, 1] + dy
        z = pos[i, 2] + dz
        kz = math.floor(z / lz)
        if kz != 0.0:
            z -= kz * lz
            x -= kz * shift
            vel[i, 0] -= kz * vjump
            if z >= lz:
                z -= lz
        x -= lx * math.floor(x / lx)
        if x >= lx:
            x -= lx
        y -= ly * math.floor(y / ly)
        if y >= ly:
            y -= ly
        pos[i, 0] = x
        pos[i, 1] = y
        pos[i, 2] = z
        step2 = dx * dx + dy * dy + dz * dz
        if step2 != step2:  # a NaN displacement must not vanish in the maximum
            step2 = math.inf
        worst = max(worst, step2)
        total2 = disp[i, 0] * disp[i, 0] + disp[i, 1] * disp[i, 1] + disp[i, 2] * disp[i, 2]
        worst_total = max(worst_total, total2)
    return math.sqrt(worst), math.sqrt(worst_total)


@njit(parallel=True, cache=True)
def kick(vel, omg, force, torque, dt, inv_mass, inv_inertia, inv_masses=None, inv_inertias=None):
    half = 0.5 * dt
    for i in prange(vel.shape[0]):
        _half_kick(vel, omg, force, torque, i, half, inv_mass, inv_inertia, inv_masses, inv_inertias)


@njit(parallel=True, cache=True)
def max_norm(disp):
    worst = 0.0
    for i in prange(disp.shape[0]):
        s = disp[i, 0] * disp[i, 0] + disp[i, 1] * disp[i, 1] + disp[i, 2] * disp[i, 2]
        worst = max(worst, s)
    return math.sqrt(worst)
