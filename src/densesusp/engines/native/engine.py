"""The native engine: advances a :class:`State` under a :class:`RunConfig` with numba kernels.

Three parts, each with one job: a :class:`~.forces.compute.ForceComputation` (neighbour list, pair pass, one-body
pass, contact history: forces, torques and virials at a state), an integrator over it (``run.integrator``, found
in :mod:`densesusp.registry`: :class:`~.integrators.VelocityVerlet`, :class:`~.implicit.ImplicitPairDrag` or a
plug-in's, each an :class:`~.integrators.Integrator`), and the run loop here, which hands
samples, frames and checkpoints to the observer (the contract of :mod:`densesusp.engines.base`). The strain is
advanced before the force evaluation, so the forces of step n+1 see the Lees–Edwards offset of step n+1.

Observables (:mod:`densesusp.engines.observables`) at sample steps come from the virial of the step's force
evaluation and the kinetic part of v^{n+1}; frames carry the per-particle stress and, with friction, the contact
network.

The rheometer (``shear.mode``, :mod:`densesusp.shear`, docs/rheometer.md): every step asks the protocol for its rate
and strain (``integrators.advance_flow``); under stress control the loop measures σ_xz every
``shear.control_every`` steps (a virial on those steps) and hands it to the controller, and a shear-jammed run ends
with a checkpoint. The protocol's state travels in checkpoints (``shear_*`` entries of ``saved_forces``).

Friction (``model.friction``, shared/MODEL.md Forces 5): the springs live per Verlet-list slot while stepping, are
remapped by (i, j) at every list rebuild, and are copied into ``State.contact_pairs`` / ``State.contact_springs``
at frames, checkpoints and the end of ``run`` (:meth:`NativeEngine.store_contacts`); ``start`` takes them from the
state.
"""

from __future__ import annotations

import math

import numpy as np

from ... import registry
from ...config import RunConfig
from ...errors import SimulationUnstable  # noqa: F401  (re-exported)
from ...model import ForceSettings
from ...shear import make_protocol
from ...state import State
from ..base import strain_reached
from ..observables import measure, particle_stress, shear_stress
from .forces.compute import ForceComputation, ForceResult
from .ordering import Reordering, contacts_to_ids
from .stability import stable_timestep_estimate
from .threads import ThreadGovernor, max_threads


def _per_particle(value, n: int) -> bool:
    return isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[0] == n


def _contacts_to_ids(contacts: dict, tags: np.ndarray) -> dict:
    """The contact network of the working copy with its pairs as particle IDs (ordering.contacts_to_ids)."""
    names = [k for k in contacts if k != "pairs"]
    pairs, *arrays = contacts_to_ids(contacts["pairs"], tags, *(contacts[k] for k in names))
    return {"pairs": pairs, **dict(zip(names, arrays))}


class NativeEngine:
    name = "native"

    def __init__(self, config: RunConfig, threads: int | None = None, settings: ForceSettings | None = None,
                 kT: float | None = None, rate: float | None = None, timestep: float | None = None):
        self.config = config
        m = config.model
        settings = settings or ForceSettings.of_model(m)
        # numba's thread count: a ``threads`` given here is fixed; run.threads is the most the run loop uses, fewer
        # while fewer are faster when run.adapt_threads (threads.py)
        adapt = threads is None and config.run.adapt_threads
        self.governor = ThreadGovernor(max_threads(config.run.threads if threads is None else threads), adapt=adapt)
        dt = config.run.timestep if timestep is None else timestep
        timestep_key = "run.timestep" if timestep is None else "prepare.timestep"  # only prepare passes its own
        # the rheometer (shear.py): the rate and strain of each step; a given ``rate`` is a constant one (prepare)
        shear = make_protocol(config.shear, rate)
        self.forces = ForceComputation(config, settings, m.kT if kT is None else kT)
        self.shear = shear
        self.rate = shear.rate  # the rate of the last step (= state.shear_rate while running)
        self.friction = self.forces.friction
        self.steps_done = 0
        self.last = None  # the ForceResult of the last evaluation (the integrator's, with its virial bookkeeping)
        self.last_virial = None  # the last per-law virial (laws, 3, 3) and per-particle virial an evaluation had
        self.last_particle_virial = None
        self._order = None  # the spatial order of the run in progress (ordering.Reordering), None unsorted
        # run.integrator from the registry (densesusp.registry; built in: "verlet", "implicit")
        integrator = registry.integrator_entry(self.name, config.run.integrator).load()
        self.integrator = integrator(self.forces, shear, config.run, dt, timestep_key)

    # ------------------------------------------------------------------ the last evaluation
    force = property(lambda self: self.last.force)
    torque = property(lambda self: self.last.torque)

    @property
    def dt(self) -> float:
        """The Δt of the last (or, before the first step, the next) step."""
        return self.integrator.timestep

    def _record(self, result: ForceResult) -> ForceResult:
        self.last = result
        if result.virial is not None:
            self.last_virial = result.virial
        if result.particle_virial is not None:
            self.last_particle_virial = result.particle_virial
        return result

    def compute_forces(self, state: State, step: int, want_virial: bool = False, want_particle: bool = False,
                       update_history: bool = True) -> ForceResult:
        """Forces and torques at the state with the Brownian draw of ``step`` at the engine's rate and Δt
        (:meth:`ForceComputation.compute`)."""
        return self._record(self.forces.compute(state, step, rate=self.rate, dt=self.dt, virial=want_virial,
                                                particle=want_particle, update_history=update_history))

    def rebuild(self, state: State) -> None:
        self.forces.rebuild(state)

    def contacts(self) -> dict:
        """The contact network of the last force evaluation (friction; see ``ContactHistory.network``)."""
        return self.forces.contacts()

    def contact_observables(self) -> dict:
        return self.forces.history.statistics()

    def store_contacts(self, state: State) -> None:
        self.forces.history.store(state)

    # ------------------------------------------------------------------ stepping
    def start(self, state: State, saved: dict | None = None) -> None:
        """Prepare to step from ``state``: restore the forces of a checkpoint, or evaluate them at ``state.step``.
        The rows are the particles (no spatial order: that is :meth:`run`'s working copy)."""
        self._order = None
        self.forces.allocate(state.n, np.arange(state.n, dtype=np.int64))
        self._start(state, saved)

    def _start(self, state: State, saved: dict | None) -> None:
        f = self.forces
        f.start(state)
        if saved is not None:  # the protocol's own state (the controller's rate, its filtered stress, …)
            self.shear.load_state_dict({k[len("shear_"):]: v for k, v in saved.items() if k.startswith("shear_")})
            # the velocities were advanced under the state's rate; a controller's newer rate is imposed by the first
            # step, as in the uninterrupted run
            self.rate = state.shear_rate
        else:
            self.shear.begin(state.time, state.strain)
            self.rate = self.shear.rate
        state.shear_rate = self.rate
        if saved is not None and "force" in saved and saved["force"].shape == (state.n, 3):
            initial = self._record(ForceResult(saved["force"].copy(), saved["torque"].copy()))
        else:
            # the state's springs already hold the increment of its step (LAMMPS: no update at a run's first call)
            initial = self.compute_forces(state, state.step, update_history=False)
        self.integrator.start(state, saved, initial)

    def step(self, state: State, want_virial: bool = False, want_particle: bool = False) -> None:
        """One step of the integrator (velocity Verlet needs the forces of the previous evaluation)."""
        self._record(self.integrator.step(state, want_virial, want_particle))
        self.rate = state.shear_rate  # the protocol's rate of this step (integrators.advance_flow)
        self.steps_done += 1

    def next_timestep(self) -> float:
        """The Δt the next step will use (the adaptive implicit step chooses it after each step)."""
        return self.integrator.next_timestep()

    def saved_forces(self) -> dict:
        """What a checkpoint keeps beyond the state (forces in ID order), for :meth:`start` to continue from."""
        shear = {f"shear_{k}": v for k, v in self.shear.state_dict().items()}
        order = self._order
        ids = (lambda a: a.copy()) if order is None else order.to_ids
        return {"force": ids(self.force), "torque": ids(self.torque), **self.integrator.saved(), **shear}

    def stable_timestep_estimate(self) -> float:
        return stable_timestep_estimate(self.forces)

    def run(self, state: State, n_steps: int, observer, end_strain: float | None = None) -> State:
        """Advance ``n_steps`` (or, with ``end_strain``, until the strain reaches it), handing samples, frames and
        checkpoints to ``observer`` on their step triggers (:mod:`densesusp.engines.base`).

        The last step also writes a frame and a checkpoint. The neighbour list is rebuilt after every checkpoint
        so that a run resumed from it follows the uninterrupted one bit for bit; an observer's ``stop_requested``
        (SIGTERM) ends the run at the next of these checkpoints, a state the uninterrupted run passes through. With ``run.spatial_sort`` the
        steps act on a working copy in spatial order (:mod:`.ordering`), re-sorted after every checkpoint as a
        resumed run sorts at its start; ``state`` and the observer see particle-ID order, brought up to date at
        every sample, frame and checkpoint and at the end.
        """
        saved = getattr(observer, "restored_forces", None)
        sorting = self.config.run.sorts(state.n)
        work = self._begin(state, saved, sorting)
        end = state.step + n_steps if end_strain is None else math.inf
        se, te, ce = observer.sample_every, observer.trajectory_every, observer.checkpoint_every
        frames = getattr(observer, "wants_frames", True)
        try:
            while work.step < end and not self.shear.jammed:  # a resumed jammed run stops at once
                nxt = work.step + 1
                if end_strain is not None:
                    if strain_reached(work.strain, end_strain):
                        break
                    if strain_reached(work.strain + self.rate * self.next_timestep(), end_strain):
                        end = nxt  # this step reaches the strain: the last one
                want_sample = nxt % se == 0
                want_frame = frames and (nxt % te == 0 or nxt == end)
                want_stress = self.shear.wants_stress(nxt)  # stress control: σ_xz every shear.control_every steps
                self.governor.begin()
                self.step(work, want_sample or want_frame or want_stress, want_frame)
                self.governor.end()
                if want_stress:
                    self.shear.observe(work.time, shear_stress(work, self.last_virial,
                                                               self.config.model.solvent_viscosity, self.rate))
                    if self.shear.jammed:  # the rate fell below the jam rate: the run ends here, with a checkpoint
                        end = nxt
                if want_sample:
                    self._publish(work, state)
                    observer.on_sample(state, self.observables(work))
                if want_frame:
                    self._frame(work, state, observer)
                if nxt % ce == 0 or nxt == end:
                    self.store_contacts(work)
                    self._publish(work, state)
                    saved = self.saved_forces()
                    observer.on_checkpoint(state, saved)
                    if getattr(observer, "stop_requested", False):  # SIGTERM: stop at this scheduled checkpoint,
                        break  # a state the uninterrupted run passes through (its list is rebuilt here too)
                    if sorting:  # re-sort from the checkpoint, as a run resumed from it does
                        work = self._begin(state, saved, True)
                    else:
                        self.forces.verlet.invalidate()
            self.store_contacts(work)
        finally:
            self._publish(work, state)
        return state

    def _begin(self, state: State, saved: dict | None, sorting: bool) -> State:
        """:meth:`start` on the state (``sorting``: on a working copy in spatial order, ``saved`` in ID order)."""
        if not sorting:
            self.start(state, saved)
            return state
        self._order = order = Reordering.of(state)
        self.forces.allocate(state.n, order.tags)
        work = order.working_copy(state)
        if saved is not None:
            saved = {k: (v[order.tags] if _per_particle(v, state.n) else v) for k, v in saved.items()}
        self._start(work, saved)
        return work

    def _publish(self, work: State, state: State) -> None:
        """Bring ``state`` (ID order) up to date with the working copy (nothing to do unsorted)."""
        if self._order is not None:
            self._order.publish(work, state)

    def _frame(self, work: State, state: State, observer) -> None:
        """Hand a frame to the observer: per-particle stress and, with friction, the contact network, in ID order."""
        particle = particle_stress(work, self.last_particle_virial, self.config.model.solvent_viscosity, self.rate)
        contacts = None
        if self.friction:
            self.store_contacts(work)
            contacts = self.contacts()
        self._publish(work, state)
        order = self._order
        if order is not None:
            particle = {k: order.to_ids(v) for k, v in particle.items()}
            if contacts is not None:
                contacts = _contacts_to_ids(contacts, order.tags)
        if contacts is None:
            observer.on_frame(state, particle)
        else:
            observer.on_frame(state, particle, contacts)

    # ------------------------------------------------------------------ observables
    def observables(self, state: State) -> dict:
        """Stress split by force, pressure, temperatures and viscosity of the last evaluation (needs a virial)."""
        row = measure(state, self.last_virial, self.config.model.solvent_viscosity, self.rate)
        row.update(self.integrator.thermo())
        if self.friction:
            row.update(self.contact_observables())
        return row
