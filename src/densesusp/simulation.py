"""Simulation: drives an engine through the protocol and feeds the run directory.

A run directory (docs/data_model.md, :class:`~densesusp.rundir.RunDirectory`) holds ``config.toml`` (resolved),
``thermo.csv``, ``trajectory.gsd``, ``checkpoint.npz`` and ``run.json`` (protocol bookkeeping: the step the shear
run ends at, the engine, the start state). One process at a time runs in it (``run.lock``). Calling :func:`run`
on a directory that holds a checkpoint

- *resumes* it when the configuration is the stored one: thermo rows and trajectory frames written after the
  checkpoint are dropped and recomputed, and the native engine continues bit for bit (forces of the last step are
  checkpointed; the Brownian noise is a function of (seed, step)), so every output is byte-identical to an
  uninterrupted run's;
- *extends* it when only ``shear.strain`` or ``run.steps`` changed (a finished run continues to the new end);
- *refuses* any other change (and a different ``--from``), naming the keys and both values.

A new run ``--from`` a state adopts the state's particle number and volume fraction (saying so, and writing them
to config.toml) or refuses a state the config cannot run. Every start state (``--from``, the checkpoint resumed,
the prepared state, a State from code) is first checked by :func:`densesusp.validation.check_state`, so no engine
is entered with a state that would crash it. SIGTERM (and Ctrl-C) stop the native engine at its next
scheduled checkpoint (``run.checkpoint_every``; :class:`~densesusp.errors.RunInterrupted`), a state the
uninterrupted run passes through with its neighbour list rebuilt as there, so the resumed run's outputs are
byte-identical too; a second signal stops at once, leaving the last checkpoint to resume from (as kill -9 does);
a signal in the run's last checkpoint interval lets it finish. During the preparation (no checkpoint yet) they
stop at once, with the same one line and the lock released.
Resuming keeps the thermo rows and frames up to the checkpoint; trajectory.gsd is rewritten up to it as the
uninterrupted writer laid it out (:func:`densesusp.io.gsd.rewind`).
"""

from __future__ import annotations

import math
import signal
import threading
from dataclasses import dataclass
from pathlib import Path

from . import schema
from .config import INTERACTION_RANGE, ConfigError, RunConfig
from .errors import InputError, RunDirectoryError, RunInterrupted
from .engines.base import make_engine, strain_reached  # noqa: F401  (strain_reached: re-exported)
from .io.gsd import TrajectoryWriter, read_state
from .io.thermo import ThermoWriter
from .progress import Progress
from .registry import capabilities, sizes_refusal
from .rundir import RunDirectory, with_filename
from .shear import make_protocol
from .state import MAX_SIZE_TYPES, State
from .validation import check_state

CHECKPOINT = schema.CHECKPOINT
CONFIG = schema.CONFIG
THERMO = schema.THERMO
TRAJECTORY = schema.TRAJECTORY
RUNINFO = schema.RUNINFO

# keys a rerun may change: the end of the run (extends or shortens it) and settings without effect on the results
EXTEND_KEYS = ("shear.strain", "run.steps")
FREE_KEYS = ("run.threads", "run.adapt_threads", "run.progress")
STATE_KEYS = ("system.n_particles", "system.volume_fraction")  # a run --from a state takes them from the state


@dataclass
class RunObserver:
    """Receives samples, frames and checkpoints from an engine and writes them to the run directory."""

    out: Path
    config: RunConfig
    end_step: int | None  # None: the run ends at ``end_strain`` (adaptive implicit step)
    resume_step: int | None = None
    progress: bool = True
    restored_forces: dict | None = None
    end_strain: float | None = None
    start_strain: float = 0.0
    start_step: int = 0
    stop_requested: bool = False  # set by a signal: the native engine stops at its next scheduled checkpoint
    log: object = None  # where the stop is announced (a print-like callable)

    def __post_init__(self):
        run = self.config.run
        self.sample_every = run.sample_every
        self.trajectory_every = run.trajectory_every
        self.checkpoint_every = run.checkpoint_every
        self.thermo = ThermoWriter(self.out / THERMO, self.resume_step)
        self.trajectory = TrajectoryWriter(self.out / TRAJECTORY, self.resume_step, run.frame_groups,
                                           run.trajectory_every)
        self.bar = None
        self._announced, self._signame = False, "a stop request"

    def request_stop(self, signame: str) -> None:
        """Ask the engine to stop at its next checkpoint (from a signal handler: announced by the next call)."""
        self.stop_requested, self._signame = True, signame

    def _announce_stop(self) -> None:
        if self.stop_requested and not self._announced and self.log is not None:
            self._announced = True
            self.log(f"{self._signame}: the run stops at its next checkpoint (every "
                     f"{self.checkpoint_every} steps); {self._signame} again stops at once (a rerun then resumes "
                     "from the last checkpoint)")

    def begin(self, state: State) -> None:
        if self.end_step is None:
            self.bar = Progress(self.end_strain - self.start_strain, state.strain - self.start_strain, self.progress,
                                unit="strain")
        else:
            self.bar = Progress(self.end_step - self.start_step, state.step - self.start_step, self.progress)

    def on_sample(self, state: State, row: dict) -> None:
        self._announce_stop()
        row = dict(row)
        row.setdefault("dt", self.config.run.timestep)
        row.setdefault("rate", state.shear_rate)  # the rate of the step (controlled or oscillating: it varies)
        try:
            self.thermo.write(row)
        except OSError as exc:
            raise with_filename(exc, self.out / THERMO) from None
        if self.bar is not None:
            self.bar.update(state.step - self.start_step if self.end_step is not None
                            else state.strain - self.start_strain, row)

    def on_frame(self, state: State, particle: dict | None = None, contacts: dict | None = None) -> None:
        self._announce_stop()
        try:
            self.trajectory.write(state, state.shear_rate, particle, contacts)
        except OSError as exc:
            raise with_filename(exc, self.out / TRAJECTORY) from None

    def on_checkpoint(self, state: State, forces: dict | None = None) -> None:
        try:
            state.save(self.out / CHECKPOINT, extra=forces or {})
        except OSError as exc:
            raise with_filename(exc, self.out / CHECKPOINT) from None

    def close(self, failed: bool = False) -> None:
        """Close the bar and the files; after a failure (``failed``) a second OS error (the full disk again) is
        dropped so that the first one is reported."""
        if self.bar is not None:
            self.bar.close()
        for writer, name in ((self.thermo, THERMO), (self.trajectory, TRAJECTORY)):
            try:
                writer.close()
            except OSError as exc:
                if not failed:
                    raise with_filename(exc, self.out / name) from None


def run(config: RunConfig, out_dir: str | Path, from_state: str | Path | State | None = None,
        progress: bool | None = None, prepare_log=print, announce=None) -> State:
    """Run, resume or extend the shear run of ``config`` in ``out_dir`` (see the module docstring); returns the
    final state.

    Without ``from_state`` the amorphous start is prepared first (:func:`densesusp.protocol.prepare`). Everything
    is checked before any expensive work; ``announce(config)`` is then called with the configuration the run uses.
    """
    config.check_runnable()
    rundir = RunDirectory(out_dir).create()
    with rundir.locked():
        rundir.refuse_kind("sweep", "prepare")  # a run never writes into a sweep or over a prepared state
        if rundir.recovered_pid:
            prepare_log(f"note: {rundir.path}: took over the lock of process {rundir.recovered_pid}, which is no "
                        "longer running")
        return _run_locked(config, rundir, from_state, config.run.progress if progress is None else progress,
                           prepare_log, announce)


def _run_locked(config, rundir: RunDirectory, from_state, progress: bool, log, announce) -> State:
    out = rundir.path
    if rundir.has_run():
        config, state, forces, info = _resume_plan(config, rundir, from_state, log)
        end_step, end_strain = info["end_step"], info.get("end_strain")
        start_step, start_strain = int(info["start_step"]), float(info.get("start_strain", 0.0))
        resume_step = state.step
        if (state.step >= end_step) if end_step is not None else strain_reached(state.strain, end_strain):
            log(f"{out}: already complete at step {state.step} (strain {state.strain:.4g}); raise shear.strain "
                "(or run.steps) to extend it")
            return state
        if announce:
            announce(config)
        target = f"step {end_step}" if end_step is not None else f"strain {end_strain:.4g}"
        log(f"resuming {out} from step {state.step} (strain {state.strain:.4g}) to {target}")
    else:
        label = None
        if isinstance(from_state, State):
            state, label = from_state.copy(), "the start state"
        elif from_state is not None:
            state, label = load_start(from_state), f"--from {str(from_state)!r}"
        if label:
            config = adopt_start(config, state, label, log, strict=not isinstance(from_state, State))
        if announce:
            announce(config)
        if from_state is None:
            from .protocol import prepare

            with interrupt_on_signals("the preparation"):
                state, _ = prepare(config, out, log=log, progress=progress)
            check_state(state, "the prepared state", friction=config.model.friction)
        state.seed = config.system.seed
        # a start at rest gets the affine flow of the first step's rate, as LAMMPS's velocity ramp
        state.impose_shear_rate(make_protocol(config.shear).rate)
        forces = None
        resume_step = None
        start_step, start_strain = state.step, state.strain
        end_step, end_strain = _end(config, start_step, start_strain)
        rundir.write_config(config)
        rundir.write_runinfo({"start_step": start_step, "end_step": end_step, "end_strain": end_strain,
                              "engine": config.run.engine, "start_strain": start_strain,
                              "from": start_label(from_state)})
    engine = make_engine(config)
    observer = RunObserver(out, config, end_step, resume_step, progress, forces, end_strain, start_strain, start_step,
                           log=log)
    observer.begin(state)
    with _stop_on_signals(observer, stoppable=capabilities(config.run.engine).stoppable) as caught:
        try:
            if end_step is None:
                engine.run(state, 0, observer, end_strain=end_strain)
            else:
                engine.run(state, end_step - state.step, observer)
        except BaseException:
            observer.close(failed=True)
            raise
        observer.close()
    jammed = getattr(getattr(engine, "shear", None), "jammed", None)
    ended = jammed or ((state.step >= end_step) if end_step is not None else strain_reached(state.strain, end_strain))
    if caught and ended:  # the next checkpoint was the run's last
        log(f"{signal.Signals(caught[0]).name}: the run reached its end at step {state.step} first; it is complete")
    elif caught:
        name = signal.Signals(caught[0]).name
        raise RunInterrupted(f"stopped by {name} at step {state.step} (strain {state.strain:.4g}) with a checkpoint in "
                             f"{out}; run the same command again to resume", caught[0])
    if jammed:
        log(f"{out}: {jammed}; the run ends at step {state.step} (strain {state.strain:.4g})")
    return state


def _end(config: RunConfig, start_step: int, start_strain: float):
    """(end_step, end_strain) of a run of ``config`` started at ``start_step``, ``start_strain``."""
    if config.ends_by_strain:
        return None, start_strain + config.shear.strain
    return start_step + config.n_steps, None


def start_label(from_state) -> str:
    if from_state is None:
        return "prepared"
    if isinstance(from_state, State):
        return "state"
    return str(Path(from_state).resolve())


def config_differences(stored: RunConfig, given: RunConfig) -> list[tuple[str, object, object]]:
    """``(section.key, stored value, given value)`` for every key that differs."""
    a, b = stored.to_dict(), given.to_dict()
    return [(f"{sec}.{key}", a[sec][key], b[sec][key]) for sec in a for key in a[sec] if a[sec][key] != b[sec][key]]


def _resume_plan(config: RunConfig, rundir: RunDirectory, from_state, log):
    """The configuration, state, forces and run info to continue the run ``rundir`` holds; refuses a changed
    configuration or start state, extends the run when only its end changed."""
    out = rundir.path
    stored = rundir.stored_config()
    info = rundir.runinfo()
    if stored is None:
        raise RunDirectoryError(f"run directory {str(out)!r} holds a checkpoint but no {CONFIG}; give another --out")
    if from_state is not None and not isinstance(from_state, State):
        given, held = start_label(from_state), info.get("from", "prepared")
        if given != held:
            raise RunDirectoryError(f"run directory {str(out)!r} holds a run started from {held!r}, not from --from "
                                    f"{given!r}: rerun without --from (or with the same one) to resume it, or give "
                                    "another --out")
    diff = config_differences(stored, config)
    if info.get("from", "prepared") != "prepared":  # adopted from the start state when the run began
        diff = [d for d in diff if d[0] not in STATE_KEYS]
    fixed = [d for d in diff if d[0] not in EXTEND_KEYS + FREE_KEYS]
    if fixed:
        listed = "; ".join(f"{k} = {_show(a)} there, {_show(b)} given" for k, a, b in fixed)
        raise RunDirectoryError(f"run directory {str(out)!r} holds a run with another configuration: {listed}; "
                                "rerun with its config.toml to resume it (raising shear.strain or run.steps extends "
                                "it), or give another --out")
    # only the end and settings without effect on the results differ: those as given, the rest as stored
    config = stored.replace(**{k.replace(".", "__"): b for k, _, b in diff}) if diff else stored
    state = State.load(rundir.checkpoint_path)
    check_state(state, f"checkpoint {str(rundir.checkpoint_path)!r}", friction=config.model.friction)
    forces = State.load_extra(rundir.checkpoint_path)
    if any(k in EXTEND_KEYS for k, _, _ in diff):
        start_step, start_strain = int(info["start_step"]), float(info.get("start_strain", 0.0))
        end_step, end_strain = _end(config, start_step, start_strain)
        if (end_step is not None and end_step < state.step) or (end_strain is not None and end_strain < state.strain
                                                                and not strain_reached(state.strain, end_strain)):
            new_end = f"step {end_step}" if end_step is not None else f"strain {end_strain:.4g}"
            raise RunDirectoryError(f"run directory {str(out)!r}: the given end ({new_end}) is before the run's "
                                    f"checkpoint at step {state.step} (strain {state.strain:.4g}); a run cannot be "
                                    "shortened past its checkpoint: give another --out")
        old = f"step {info['end_step']}" if info["end_step"] is not None else f"strain {info.get('end_strain'):.4g}"
        new = f"step {end_step}" if end_step is not None else f"strain {end_strain:.4g}"
        changed = ", ".join(f"{k} {_show(a)} -> {_show(b)}" for k, a, b in diff if k in EXTEND_KEYS)
        log(f"{out}: {changed}: the run's end moves from {old} to {new}")
        info = dict(info, end_step=end_step, end_strain=end_strain)
        rundir.write_config(config)
        rundir.write_runinfo(info)
    return config, state, forces, info


def _show(value) -> str:
    return repr(value) if isinstance(value, str) else str(value).lower() if isinstance(value, bool) else f"{value}"


def adopt_start(config: RunConfig, state: State, label: str, log, strict: bool = True) -> RunConfig:
    """The config with the start state's particle number and volume fraction (noted), or an InputError when the
    config cannot run that state. ``strict=False`` (a State handed in by code, e.g. an over-compressed test state):
    a state the config cannot describe runs with a note, the config unchanged. Either way the state is first
    checked (:func:`densesusp.validation.check_state`: finite, in its box, no overlap deeper than the model's), and a
    state of spheres of several sizes (or of a size or mass other than the model's) is refused by an engine that
    does not declare ``sizes`` (or its friction or size-distribution variant)."""
    if not state.uniform:
        import numpy as np

        diameters = np.unique(2.0 * state.radii)
        shown = ", ".join(f"{d:.4g}" for d in diameters[:4]) + (", ..." if len(diameters) > 4 else "")
        refusal = sizes_refusal(config.run.engine, config.run.integrator,
                                f"{label}: a state of spheres of {len(diameters)} size(s) (particles.diameter "
                                f"{shown}; masses {state.masses.min():.4g} to {state.masses.max():.4g})",
                                friction=config.model.friction, distribution=len(diameters) > MAX_SIZE_TYPES,
                                brownian=config.model.brownian)
        if refusal:
            raise InputError(refusal)
    check_state(state, label, friction=config.model.friction)
    n, phi = state.n, state.volume_fraction
    sys_ = config.system
    if n < 2:
        raise InputError(f"{label}: the state has {n} particle(s); a run needs system.n_particles >= 2")
    lengths = state.box.lengths
    minimum = 2.0 * (INTERACTION_RANGE + config.run.skin)
    if lengths.min() < minimum:
        raise InputError(f"{label}: the state's box {lengths[0]:.4g} x {lengths[1]:.4g} x {lengths[2]:.4g} d is "
                         f"smaller than twice the interaction range plus skin ({minimum:.3g} d) in one direction; "
                         "give a larger state")
    changes = {}
    if n != sys_.n_particles:
        changes["system.n_particles"] = n
    if not math.isclose(phi, sys_.volume_fraction, rel_tol=1e-6):  # a GSD box is float32
        changes["system.volume_fraction"] = phi
    if changes:
        try:
            adopted = config.replace(changes)
        except ConfigError as exc:
            if strict:
                raise InputError(f"{label}: the state ({n} particles at volume fraction {phi:.6g}) cannot be run: "
                                 f"{exc}") from exc
            log(f"note: {label} ({n} particles at volume fraction {phi:.6g}) is outside what a config holds "
                f"({exc}); config.toml keeps the config's system section")
            return config
        said = " and ".join(f"{k} = {v:.6g} (config: {getattr(sys_, k.split('.')[1]):.6g})"
                            for k, v in changes.items())
        log(f"note: {label}: using the state's {said}; config.toml records them")
        config = adopted
    if not (lengths[0] == lengths[1] == lengths[2]):
        log(f"note: {label}: the state's box {lengths[0]:.4g} x {lengths[1]:.4g} x {lengths[2]:.4g} d is not "
            "cubic; the run uses it")
    return config


class _stop_on_signals:
    """While a run steps: SIGTERM (and Ctrl-C) ask the native engine to stop at its next scheduled checkpoint; a
    second signal, or any signal with an engine that cannot stop so, interrupts at once (KeyboardInterrupt: the
    last checkpoint stays, as after kill -9)."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self, observer, stoppable: bool):
        self.observer, self.stoppable = observer, stoppable
        self.caught: list[int] = []
        self.previous = {}

    def _handle(self, signum, frame):
        if not self.stoppable or self.caught:
            raise KeyboardInterrupt
        self.caught.append(signum)
        self.observer.request_stop(signal.Signals(signum).name)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self.previous[sig] = signal.signal(sig, self._handle)
        return self.caught

    def __exit__(self, *exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False


class interrupt_on_signals:
    """While a stage that keeps no checkpoint runs (the preparation): SIGTERM (and Ctrl-C) stop it at once with a
    :class:`RunInterrupted` saying to run the command again (the preparation is set by the config alone, so it
    starts over and gives the same state); the caller's ``with`` blocks release the run directory's lock."""

    def __init__(self, what: str):
        self.what = what
        self.previous = {}
        self.caught = None

    def _interrupted(self, signum) -> RunInterrupted:
        name = signal.Signals(signum).name
        return RunInterrupted(f"stopped by {name} during {self.what}, before the shear run (no checkpoint yet); run "
                              "the same command again to start over (the preparation is set by the config: the "
                              "same state)", signum)

    def _handle(self, signum, frame):
        self.caught = signum
        raise self._interrupted(signum)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in _stop_on_signals.SIGNALS:
                self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, exc_type, exc, tb):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        if self.caught is not None and exc_type is None:  # the exception was swallowed on its way (e.g. by numba's
            raise self._interrupted(self.caught)           # cache loader): the stop is still honoured, at the end
        return False


def load_start(path: str | Path) -> State:
    """A start state from a GSD trajectory (last frame), a checkpoint, or a run directory; InputError otherwise."""
    path = Path(path)
    what = f"--from {str(path)!r}"
    if path.is_dir():
        if (path / CHECKPOINT).exists():
            return State.load(path / CHECKPOINT)
        if (path / TRAJECTORY).exists():
            return read_state(path / TRAJECTORY, what="--from trajectory")
        raise InputError(f"{what}: the directory holds neither {CHECKPOINT} nor {TRAJECTORY}")
    if not path.exists():
        raise InputError(f"{what} does not exist")
    if path.suffix == ".npz":
        return State.load(path)
    if path.suffix == ".gsd":
        return read_state(path, what="--from")
    raise InputError(f"{what}: expected a .gsd trajectory, a .npz checkpoint or a run directory")
