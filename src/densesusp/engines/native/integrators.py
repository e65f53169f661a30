"""The native engine's integrators: velocity Verlet, and the shared drift that starts every step.

An integrator (:class:`Integrator`; registered by name in :mod:`densesusp.registry`, built as
``Class(forces, run, dt, timestep_key)``) sees the engine only through a
:class:`~.forces.compute.ForceComputation` (``forces``): its ``compute``, ``force``/``torque``,
``dt``/``rate``/``kT``, the Verlet list and the contact history. It has ``start(state, saved)`` (what a checkpoint
saved, or None), ``step(state, want_virial, want_particle)``, ``next_timestep()``, ``saved()`` (what a checkpoint
must keep) and ``thermo()`` (its thermo columns).

Every step begins with :func:`drift`: the rate and strain of the step from the shear protocol
(:func:`advance_flow`: strain += γ̇ Δt at a constant rate); half kick by the given force (velocity Verlet: F^n; the
implicit step: none); x += Δt v with the Lees–Edwards wrap; step and time; the blow-up check; the Verlet list
rebuilt if the displacement since its build and the strain need it (``integrate.kick_drift``).

Velocity Verlet (shared/MODEL.md, Dynamics; as LAMMPS ``fix nve/sphere``): drift with the half kick by F^n, forces
at (x^{n+1}, v^{n+½}, ω^{n+½}), second half kick by F^{n+1}.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from ...model import INERTIA, MASS
from .integrate import kick, kick_drift
from .stability import diagnose, explicit_advice, step_limit


def advance_flow(state, forces, dt: float) -> None:
    """The shear protocol's rate γ̇ and box strain for the step ahead (``forces.shear``, docs/rheometer.md). A
    change of rate adds the change of the affine flow to v and ω (``State.impose_shear_rate``), so the peculiar
    velocities carry over; at a constant rate this is strain += γ̇ Δt and nothing else."""
    rate, strain = forces.shear.advance(state.time, dt, state.box.strain)
    if rate != forces.rate:
        state.impose_shear_rate(rate)
        forces.rate = rate
    state.box.strain = strain


def drift(state, forces, force, torque, dt: float, advice) -> None:
    """The common start of a step (module docstring); ``force``/``torque`` give the half kick (zeros: none);
    ``advice()`` is the integrator's remedy, quoted if the step blows up."""
    box = state.box
    lz = box.lz
    advance_flow(state, forces, dt)
    step_disp, total_disp = kick_drift(state.positions, state.velocities, state.omegas, force, torque, forces.disp,
                                       dt, 1.0 / MASS, 1.0 / INERTIA, box.lx, box.ly, lz, box.shift, forces.rate)
    state.step += 1
    state.time += dt
    if not step_disp < step_limit(forces.rate, lz, dt):
        diagnose(state, forces, step_disp, advice)
    forces.rebuild_if_needed(state, total_disp)


@runtime_checkable
class Integrator(Protocol):
    """What the native engine's run loop asks of an integrator (module docstring)."""

    name: str

    def start(self, state, saved: dict | None) -> None: ...

    def step(self, state, want_virial: bool = False, want_particle: bool = False) -> None: ...

    def next_timestep(self) -> float: ...

    def saved(self) -> dict: ...

    def thermo(self) -> dict: ...


class VelocityVerlet:
    name = "verlet"

    def __init__(self, forces, run, dt: float, timestep_key: str = "run.timestep"):
        self.forces = forces
        self.dt = dt
        self.timestep_key = timestep_key  # the key that set dt, named in the blow-up advice

    def start(self, state, saved: dict | None) -> None:
        self.forces.dt = self.dt

    def step(self, state, want_virial: bool = False, want_particle: bool = False) -> None:
        """One velocity-Verlet step; needs the forces of the previous evaluation in ``forces.force``/``torque``."""
        f = self.forces
        drift(state, f, f.force, f.torque, self.dt, self.unstable_advice)
        f.compute(state, state.step, want_virial, want_particle)
        kick(state.velocities, state.omegas, f.force, f.torque, self.dt, 1.0 / MASS, 1.0 / INERTIA)

    def next_timestep(self) -> float:
        return self.dt

    def unstable_advice(self) -> str:
        return explicit_advice(self.forces, self.dt, self.timestep_key)

    def saved(self) -> dict:
        return {}

    def thermo(self) -> dict:
        return {}
