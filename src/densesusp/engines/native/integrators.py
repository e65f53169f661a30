"""The native engine's integrators: velocity Verlet, and the shared drift that starts every step.

An integrator (:class:`Integrator`; registered by name in :mod:`densesusp.registry`, built as
``Class(forces, shear, run, dt, timestep_key)``) sees the engine only through a
:class:`~.forces.compute.ForceComputation` (``forces``: ``compute(state, step, *, rate, dt) -> ForceResult``, the
Verlet list and the contact history) and the shear protocol (``shear``). It has ``start(state, saved, forces)``
(what a checkpoint saved, or None, and the forces at the start state), ``step(state, want_virial, want_particle)``
returning the step's ``ForceResult`` (its virial is what the thermo row books), ``timestep`` (the Δt of the last
step), ``next_timestep()``, ``saved()`` (what a checkpoint must keep) and ``thermo()`` (its thermo columns).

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
from .forces.compute import ForceResult
from .integrate import kick, kick_drift
from .stability import diagnose, explicit_advice, step_limit


def advance_flow(state, shear, dt: float) -> float:
    """The shear protocol's rate γ̇ and box strain for the step ahead (``shear``, docs/rheometer.md); returns γ̇. A
    change of rate adds the change of the affine flow to v and ω (``State.impose_shear_rate``, which also sets
    ``state.shear_rate``), so the peculiar velocities carry over; at a constant rate this is strain += γ̇ Δt and
    nothing else."""
    rate, strain = shear.advance(state.time, dt, state.box.strain)
    if rate != state.shear_rate:
        state.impose_shear_rate(rate)
    state.box.strain = strain
    return state.shear_rate


def inverse_masses(state):
    """(1/m_i, 1/I_i) per particle for spheres of several sizes or masses, (None, None) for the model's one."""
    if state.uniform:
        return None, None
    return 1.0 / state.masses, 1.0 / state.inertia


def drift(state, forces, shear, force, torque, dt: float, advice, inverse=(None, None)) -> float:
    """The common start of a step (module docstring); ``force``/``torque`` give the half kick (zeros: none);
    ``advice()`` is the integrator's remedy, quoted if the step blows up; ``inverse``: per-particle (1/m, 1/I) of
    :func:`inverse_masses`. Returns the step's rate γ̇."""
    box = state.box
    lz = box.lz
    rate = advance_flow(state, shear, dt)
    step_disp, total_disp = kick_drift(state.positions, state.velocities, state.omegas, force, torque, forces.disp,
                                       dt, 1.0 / MASS, 1.0 / INERTIA, box.lx, box.ly, lz, box.shift, rate, *inverse)
    state.step += 1
    state.time += dt
    if not step_disp < step_limit(rate, lz, dt):
        diagnose(state, forces, step_disp, advice)
    forces.rebuild_if_needed(state, total_disp)
    return rate


@runtime_checkable
class Integrator(Protocol):
    """What the native engine's run loop asks of an integrator (module docstring)."""

    name: str
    timestep: float  # the Δt of the last step (before the first: of the next)

    def start(self, state, saved: dict | None, forces: ForceResult) -> None: ...

    def step(self, state, want_virial: bool = False, want_particle: bool = False) -> ForceResult: ...

    def next_timestep(self) -> float: ...

    def saved(self) -> dict: ...

    def thermo(self) -> dict: ...


class VelocityVerlet:
    name = "verlet"

    def __init__(self, forces, shear, run, dt: float, timestep_key: str = "run.timestep"):
        self.forces = forces
        self.shear = shear
        self.dt = self.timestep = dt
        self.timestep_key = timestep_key  # the key that set dt, named in the blow-up advice
        self.last = None  # F^n: the forces of the previous evaluation
        self.inverse = (None, None)  # per-particle (1/m, 1/I) with sizes (inverse_masses), set by start

    def start(self, state, saved: dict | None, forces: ForceResult) -> None:
        self.last = forces
        self.inverse = inverse_masses(state)  # per-particle 1/m, 1/I with sizes (the state's rows)

    def step(self, state, want_virial: bool = False, want_particle: bool = False) -> ForceResult:
        """One velocity-Verlet step from the forces of the previous evaluation."""
        f, dt = self.forces, self.dt
        rate = drift(state, f, self.shear, self.last.force, self.last.torque, dt, self.unstable_advice, self.inverse)
        self.last = out = f.compute(state, state.step, rate=rate, dt=dt, virial=want_virial, particle=want_particle)
        kick(state.velocities, state.omegas, out.force, out.torque, dt, 1.0 / MASS, 1.0 / INERTIA, *self.inverse)
        return out

    def next_timestep(self) -> float:
        return self.dt

    def unstable_advice(self) -> str:
        return explicit_advice(self.forces, self.dt, self.timestep_key)

    def saved(self) -> dict:
        return {}

    def thermo(self) -> dict:
        return {}
