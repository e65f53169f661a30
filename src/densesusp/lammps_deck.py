"""A LAMMPS run outside densesusp (a cluster): write the deck, run it anywhere, bring the results back.

:func:`write_deck` makes a run directory as ``densesusp run`` would (``config.toml``, ``run.json``) but, instead
of running, leaves the LAMMPS engine's deck in ``RUN/lammps/`` (``run.lmp``, ``start.data``; the exact start
state in ``start.npz``). ``cd RUN/lammps && mpiexec -n 64 lmp -in run.lmp`` then writes ``thermo.lammps``,
``frame.<step>.dump`` and ``ckpt.<step>.dump`` there (LAMMPS units: the L_z = 1 length unit of
:mod:`densesusp.engines.lammps`). :func:`import_lammps` turns those files into ``thermo.csv``,
``trajectory.gsd`` and ``checkpoint.npz`` with the engine's own output mapping
(:class:`densesusp.engines.lammps_output.OutputReader`, the same conversion as an in-process LAMMPS run), so
``densesusp analyze RUN`` and ``densesusp report RUN`` read it like any other run. The LAMMPS files are left in
place (the reader consumes hard links in a scratch folder), so an import can be repeated.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
from pathlib import Path

from . import schema
from .config import RunConfig
from .errors import InputError, RunDirectoryError
from .rundir import RunDirectory
from .state import State

SUBDIR = "lammps"
DECK = "run.lmp"
START = "start.npz"  # the exact start state (start.data holds it in LAMMPS units, 17 digits)


def _steps(config: RunConfig, state: State) -> int:
    """The number of LAMMPS steps of the run (a fixed Δt: a run by strain is the steps of Δt that reach it)."""
    if config.ends_by_strain:
        return max(0, math.ceil(config.shear.strain / (config.shear.rate * config.run.timestep) - 1e-9))
    return config.n_steps


def write_deck(config: RunConfig, out_dir: str | Path, from_state: str | Path | State | None = None,
               log=print) -> Path:
    """Write ``out_dir``'s config.toml, run.json and the deck in ``out_dir/lammps``; returns the deck's path.

    The start is ``from_state`` (a .gsd, a checkpoint, a run directory or a State) or, without it, the prepared
    amorphous state (:func:`densesusp.protocol.prepare`, run here). The configuration must use the LAMMPS engine.
    """
    from .engines.lammps import LammpsEngine
    from .simulation import adopt_start, load_start, start_label

    if config.run.engine != "lammps":
        raise InputError(f"run.engine = {config.run.engine!r}: a LAMMPS deck needs run.engine = 'lammps'")
    config.check_runnable()
    rundir = RunDirectory(out_dir).create().refuse_kind("sweep", "prepare")
    rundir.check_no_links()
    if rundir.has_run():
        raise RunDirectoryError(f"run directory {str(rundir.path)!r} already holds a run; give another --out")
    if isinstance(from_state, State):
        state = from_state.copy()
        config = adopt_start(config, state, "the start state", log, strict=False)
    elif from_state is not None:
        state = load_start(from_state)
        config = adopt_start(config, state, f"--from {str(from_state)!r}", log)
    else:
        from .protocol import prepare

        state, _ = prepare(config, rundir.path, log=log, progress=config.run.progress)
    state.seed = config.system.seed
    state.impose_shear_rate(config.shear.rate)
    n_steps = _steps(config, state)
    end_strain = state.strain + config.shear.strain if config.ends_by_strain else None
    work = rundir.path / SUBDIR
    work.mkdir(exist_ok=True)
    run = config.run
    LammpsEngine(config).write_deck(work, state, n_steps, run.sample_every, run.trajectory_every,
                                    run.checkpoint_every)
    state.save(work / START)
    rundir.write_config(config)
    rundir.write_runinfo({"start_step": state.step, "end_step": state.step + n_steps, "end_strain": end_strain,
                          "engine": "lammps", "start_strain": state.strain, "from": start_label(from_state),
                          "deck": f"{SUBDIR}/{DECK}"})
    return work / DECK


def _deck_steps(deck: Path) -> tuple[int, int]:
    """(start step, steps) from the deck's ``reset_timestep`` and ``run`` lines."""
    text = deck.read_text()
    start = re.search(r"^reset_timestep (\d+)", text, re.M)
    runs = re.findall(r"^run (\d+)", text, re.M)
    if not start or len(runs) != 1:
        raise InputError(f"{deck}: not a deck written by densesusp (needs one reset_timestep and one run line)")
    return int(start.group(1)), int(runs[0])


def import_lammps(run_dir: str | Path, log=print) -> State:
    """Turn the LAMMPS output in ``run_dir/lammps`` into thermo.csv, trajectory.gsd and checkpoint.npz (replacing
    them); returns the state of the last checkpoint dump (the start state if there is none)."""
    from .engines.lammps import THERMO, LammpsEngine, Units
    from .simulation import RunObserver

    rundir = RunDirectory(run_dir)
    if not rundir.path.is_dir():
        raise InputError(f"import-lammps: run directory {str(rundir.path)!r} does not exist")
    work = rundir.path / SUBDIR
    for need in (rundir.config_path, work / DECK, work / START):
        if not need.exists():
            raise InputError(f"{str(need)!r} does not exist: import-lammps needs a run directory made by "
                             "`densesusp lammps-deck` (config.toml, lammps/run.lmp, lammps/start.npz)")
    if not (work / THERMO).exists():
        raise InputError(f"{str(work / THERMO)!r} does not exist: run the deck first (cd {work} && mpiexec -n "
                         f"RANKS lmp -in {DECK})")
    config = rundir.stored_config()
    state = State.load(work / START)
    start, n_steps = _deck_steps(work / DECK)
    if start != state.step:
        raise InputError(f"{work / DECK}: starts at step {start}, {START} at step {state.step}: not the same run")
    end = start + n_steps
    engine = LammpsEngine(config)
    run = config.run
    units = Units.for_box(state.box.lz)
    engine.setup_commands(state, units)  # fills the engine's table of computes (the thermo and frame columns)
    engine.output_commands(start, end, run.sample_every, run.trajectory_every, run.checkpoint_every)
    for name in (schema.THERMO, schema.TRAJECTORY, schema.CHECKPOINT):
        (rundir.path / name).unlink(missing_ok=True)
    from .engines.lammps_output import OutputReader

    with rundir.locked(), tempfile.TemporaryDirectory(prefix=".import-", dir=work) as scratch:
        scratch = Path(scratch)
        for path in [work / THERMO, *work.glob("frame.*.dump"), *work.glob("ckpt.*.dump")]:
            try:  # the reader removes the dumps it has read: it gets links, the originals stay
                os.link(path, scratch / path.name)
            except OSError:
                shutil.copy2(path, scratch / path.name)
        observer = RunObserver(rundir.path, config, end, None, progress=False, start_step=start,
                               start_strain=state.strain)
        reader = OutputReader(engine, scratch, state, units, start, run.sample_every)
        try:
            reader.emit(observer, upto=end)
            last = reader.last
        finally:
            observer.close()
    if last < end:
        log(f"note: {work}: the LAMMPS output ends at step {last} of {end} (an unfinished run): imported to there")
    log(f"imported {work} (steps {start} .. {last}) into {rundir.path}: {schema.THERMO}, {schema.TRAJECTORY}"
        + (f", {schema.CHECKPOINT}" if (rundir.path / schema.CHECKPOINT).exists() else ""))
    return state
