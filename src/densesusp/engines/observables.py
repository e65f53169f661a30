"""The thermo row and the per-particle stress, one definition for both engines (shared/MODEL.md, Observables).

    σ = (1/V) [ Σ_laws Σ_pairs ½ d ⊗ F  +  N S  −  Σ_i m v' ⊗ v' ],   v' = v − u∞(r),  ω' = ω − Ω∞

A row holds ``step``, ``time``, ``strain``, the total stress components ``sigma_αβ``, ``pressure`` = −tr σ/3,
``temperature`` (Σ m v'² / (3N − 3)), ``temperature_rot`` (Σ I ω'² / 3N), ``eta_r`` = 1 + σ_xz / (η0 γ̇) (the
relative viscosity η/η0; NaN at rest), and per part (each force law of :data:`densesusp.model.FORCE_LAWS`,
``stresslet``, ``kinetic``) ``sigma_xz_<part>`` and ``pressure_<part>``. Each engine supplies the parts as
stress × volume tensors; the native engine computes the temperatures here, LAMMPS has its own.

Per particle (frames): σ^i (stress × volume) = Σ_laws virial^i + S − m v'_i ⊗ v'_i.

Spheres of several sizes or masses (the native engine's; ``state.uniform`` false): each sphere's mass m_i in the
kinetic stress and T, its inertia I_i in T_rot, and its stresslet (a_i/a)³ S (the real volumes' 2.5 φ), so the
per-particle stresses still sum to the total.
"""

from __future__ import annotations

import numpy as np

from ..model import FORCE_LAW_NAMES, INERTIA, MASS, RADIUS, stresslet


def peculiar_velocities(state, rate: float) -> np.ndarray:
    """v' = v − γ̇ z x̂."""
    vprime = state.velocities.copy()
    vprime[:, 0] -= rate * state.positions[:, 2]
    return vprime


def particle_kinetic(vprime: np.ndarray) -> np.ndarray:
    """−m v' ⊗ v' per particle, (N, 3, 3)."""
    return -MASS * vprime[:, :, None] * vprime[:, None, :]


def _sized(state) -> bool:
    return not state.uniform


def _stresslet_weights(state) -> np.ndarray:
    """Each sphere's stresslet relative to the model sphere's, (a_i/a)³."""
    return (state.radii / RADIUS) ** 3


def stress_row(state, total: np.ndarray, parts: dict, eta0: float, rate: float, temperature: float,
               temperature_rot: float) -> dict:
    """The row from the total stress tensor and the parts (stress × volume); see the module docstring."""
    volume = state.box.volume
    row = {
        "step": state.step, "time": state.time, "strain": state.box.strain,
        "sigma_xx": total[0, 0], "sigma_yy": total[1, 1], "sigma_zz": total[2, 2],
        "sigma_xz": total[0, 2], "sigma_zx": total[2, 0], "sigma_xy": total[0, 1], "sigma_yz": total[1, 2],
        "pressure": -np.trace(total) / 3.0,
        "temperature": temperature,
        "temperature_rot": temperature_rot,
    }
    row["eta_r"] = 1.0 + total[0, 2] / (eta0 * rate) if rate > 0 else float("nan")
    for name, tensor in parts.items():
        row[f"sigma_xz_{name}"] = tensor[0, 2] / volume
    for name, tensor in parts.items():
        row[f"pressure_{name}"] = -np.trace(tensor) / volume / 3.0
    return row


def shear_stress(state, pair_virial: np.ndarray, eta0: float, rate: float) -> float:
    """σ_xz alone, as :func:`measure` has it (pair virials, stresslet, kinetic part, over V): the stress
    controller's measurement (docs/rheometer.md), without building the whole row."""
    v = float(pair_virial[:, 0, 2].sum())
    if _sized(state):
        kinetic = -float((state.masses * (state.velocities[:, 0] - rate * state.positions[:, 2]))
                         @ state.velocities[:, 2])
        share = float(_stresslet_weights(state).sum())
        return (v + kinetic + share * stresslet(eta0, rate)[0, 2]) / state.box.volume
    kinetic = -MASS * float((state.velocities[:, 0] - rate * state.positions[:, 2]) @ state.velocities[:, 2])
    return (v + kinetic + state.n * stresslet(eta0, rate)[0, 2]) / state.box.volume


def measure(state, pair_virial: np.ndarray, eta0: float, rate: float) -> dict:
    """Thermo row from the per-law pair virial Σ ½ d⊗F (shape (laws, 3, 3)) and the state's velocities."""
    volume = state.box.volume
    n = state.n
    vprime = peculiar_velocities(state, rate)
    wprime = state.omegas.copy()
    wprime[:, 1] -= 0.5 * rate
    parts = {name: pair_virial[k] for k, name in enumerate(FORCE_LAW_NAMES)}
    dof = max(3 * n - 3, 1)
    if _sized(state):
        m = state.masses
        parts["stresslet"] = float(_stresslet_weights(state).sum()) * stresslet(eta0, rate)
        parts["kinetic"] = -((m[:, None] * vprime).T @ vprime)
        total = sum(parts.values()) / volume
        return stress_row(state, total, parts, eta0, rate, float((m * (vprime**2).sum(axis=1)).sum() / dof),
                          float((state.inertia * (wprime**2).sum(axis=1)).sum() / (3 * n)))
    kinetic = -MASS * (vprime.T @ vprime)
    parts["stresslet"] = n * stresslet(eta0, rate)
    parts["kinetic"] = kinetic
    total = sum(parts.values()) / volume
    return stress_row(state, total, parts, eta0, rate, float((vprime**2).sum() * MASS / dof),
                      float((wprime**2).sum() * INERTIA / (3 * n)))


def particle_stress(state, particle_virial: np.ndarray, eta0: float, rate: float) -> dict:
    """Per-particle stress σ^i (stress × volume), total (N, 3, 3) and the xz part of every law (shared/MODEL.md)."""
    kinetic = particle_kinetic(peculiar_velocities(state, rate))
    s = stresslet(eta0, rate)
    if _sized(state):
        kinetic = kinetic * (state.masses / MASS)[:, None, None]
        w = _stresslet_weights(state)
        total = particle_virial.sum(axis=1) + kinetic + w[:, None, None] * s[None]
    else:
        w = 1.0
        total = particle_virial.sum(axis=1) + kinetic + s[None]
    out = {"stress": total}
    for k, name in enumerate(FORCE_LAW_NAMES):
        out[f"stress_xz_{name}"] = particle_virial[:, k, 0, 2]
    out["stress_xz_stresslet"] = w * np.full(state.n, s[0, 2])
    out["stress_xz_kinetic"] = kinetic[:, 0, 2]
    return out
