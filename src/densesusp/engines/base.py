"""The engine contract: the :class:`Engine` and :class:`Observer` protocols and the registry of engines.

``engine.run(state, n_steps, observer, end_strain=None)`` advances ``state`` in place — by ``n_steps``, or, with
``end_strain``, until the strain reaches it (the adaptive implicit step, whose step count is not known) — and
returns it. It calls ``observer.on_sample(state, row)`` at every step that is a multiple of ``sample_every``,
``observer.on_frame(state, particle[, contacts])`` at multiples of ``trajectory_every`` and at the last step, and
``observer.on_checkpoint(state, extra)`` at multiples of ``checkpoint_every`` and at the last step; the triggers
are on absolute step numbers, so a resumed run samples the same steps. ``observer.restored_forces`` (optional)
carries what a checkpoint saved (``extra``), so an engine can resume bit for bit; ``observer.wants_frames = False``
(optional) says it keeps no frames, so an engine need not compute their per-particle stress.

Engines are found by ``run.engine`` in :mod:`densesusp.registry` (name → "module:class" with the capabilities the
engine declares, imported when first made, so an optional engine costs nothing until used);
:func:`densesusp.registry.register_engine` adds one (:func:`register` here is its short form).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from .. import registry


@runtime_checkable
class Observer(Protocol):
    sample_every: int
    trajectory_every: int
    checkpoint_every: int

    def on_sample(self, state, row: dict) -> None: ...

    def on_frame(self, state, particle: dict | None = None, contacts: dict | None = None) -> None: ...

    def on_checkpoint(self, state, extra: dict | None = None) -> None: ...


@runtime_checkable
class Engine(Protocol):
    name: str

    def run(self, state, n_steps: int, observer: Observer, end_strain: float | None = None): ...


class QuietObserver:
    """An observer that keeps nothing (the preparation stages): no samples, no frames, no checkpoints between the
    first and the last step; ``progress(step)`` (optional) is called every ``every`` steps."""

    def __init__(self, progress=None, every: int = 200):
        self.progress = progress
        self.sample_every = every if progress is not None else 2**62
        self.trajectory_every = 2**62
        self.checkpoint_every = 2**62
        self.wants_frames = False  # not even the last step's: its per-particle virial is 8 × N × 45 numbers

    def on_sample(self, state, row: dict) -> None:
        if self.progress is not None:
            self.progress(state.step)

    def on_frame(self, state, particle=None, contacts=None) -> None:
        pass

    def on_checkpoint(self, state, extra=None) -> None:
        pass


def register(name: str, target: str, capabilities: registry.EngineCapabilities | None = None) -> None:
    """Make ``run.engine = name`` build ``target`` ("package.module:Class", called as ``Class(config, **kw)``)."""
    registry.register_engine(name, target, capabilities)


def make_engine(config, **kwargs) -> Engine:
    """The engine ``run.engine`` names, built from the registry (a ConfigError for an unknown one)."""
    return registry.engine_entry(config.run.engine).load()(config, **kwargs)


def strain_reached(strain: float, end_strain: float) -> bool:
    """Whether a strain-ended run is done (round-off of the accumulated γ̇Δt allowed for)."""
    return strain >= end_strain - 1e-9 * max(1.0, abs(end_strain))
