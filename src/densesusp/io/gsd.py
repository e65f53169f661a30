"""trajectory.gsd in the HOOMD schema (opens in OVITO, freud and HOOMD), and the one GSD reader.

:func:`open_gsd` is the only place a GSD file is opened for reading (the simulation's ``--from``, the analysis
layer, the report): a missing, empty, truncated or foreign file, or one without frames, raises
:class:`~densesusp.errors.InputError` naming the file, instead of gsd's bare ``RuntimeError``.

Box ``[Lx, Ly, Lz, 0, xz, 0]`` with xz the tilt factor (x-shift/Lz); positions centred, inside the tilted cell.
The accumulated strain, full-precision internal positions, velocities, angular velocities and the per-particle
stress go into ``log/`` chunks (docs/data_model.md), so the last frame restarts a run exactly (``--from``).

Frame layout (docs/data_model.md). A reader of the HOOMD schema takes a chunk a frame lacks from frame 0, so the
writer puts every chunk that can change into every frame — the step, box, N, positions, velocities, the logs and,
in a frictional run, all bond chunks, zero-length ones when the frame has no contact — and the constant ones
(types, typeid, diameter, mass, moment of inertia, dimensions) in frame 0 only: no frame inherits anything that
is not the same in every frame. Each frame's chunks are written in sorted name order and flushed at once, so the
file's bytes are a function of its frames: :class:`TrajectoryWriter` resuming at a checkpoint rewrites the frames
up to it the same way, and the resumed file is byte-identical to an uninterrupted run's (gsd's index and name
blocks grow with the write history, which the rewrite replays).

Spheres of several sizes (or masses other than 1): frame 0 holds ``particles/diameter`` = 2 a_i, one type per size
(``particles/types`` "A", "B", ... in increasing radius, ``typeid``: OVITO colours and scales them; a size
distribution is one type "A"), ``particles/mass`` and ``moment_inertia`` (2/5) m a² whatever the frame groups, and
the exact float64 ``log/particles/densesusp/radius`` and ``.../mass``, which :func:`state_from_frame` reads back (a
file without them: its diameters and masses, HOOMD's defaults 1). A monodisperse frame is written as before.

Files of earlier versions left the bond chunks out of a frame without contacts; the reader reads such a frame as
having none (with one note per file) where gsd would raise KeyError or hand it frame 0's contacts.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from pathlib import Path

import gsd.fl
import gsd.hoomd
import numpy as np

from .. import schema
from ..atomic import temporary
from ..box import LeesEdwardsBox
from ..errors import InputError
from ..model import MASS, RADIUS
from ..state import State, size_types
from ..validation import check_frame_attributes

PREFIX = schema.PREFIX
APPLICATION = "densesusp"  # the header of the files it writes
SCHEMA, SCHEMA_VERSION = "hoomd", [2, 0]  # what gsd.hoomd.open writes
BOND_LOGS = ("normal_force", "tangential_force", "sliding", "overlap", "spring")
BOND_WIDTH = {"tangential_force": 3, "spring": 3}  # the others: one value per contact
_NOTED: dict = {}  # the warnings registry of the earlier-layout note


class _ContactsOfItsOwn:
    """A ``gsd.fl`` file as ``gsd.hoomd`` reads it, except that a frame without its own ``log/bonds/densesusp/*``
    chunks reads them as zero-length (no contacts), not as frame 0's (files of earlier writers)."""

    def __init__(self, file, path):
        self._file, self._path = file, path
        self._bond_logs = set(file.find_matching_chunk_names("log/" + schema.BOND_PREFIX))
        self._noted = False

    def __getattr__(self, name):
        return getattr(self._file, name)

    def chunk_exists(self, frame, name):
        return name in self._bond_logs or self._file.chunk_exists(frame=frame, name=name)

    def read_chunk(self, frame, name):
        if name in self._bond_logs and not self._file.chunk_exists(frame=frame, name=name):
            if not self._noted:
                self._noted = True
                # one line, once per file and process (the CLI prints it as "densesusp: note: ...")
                warnings.warn_explicit(f"note: {str(self._path)!r} was written by an earlier densesusp, which left "
                                       "the contact chunks out of frames without contacts: those frames read as "
                                       "having none", UserWarning, "densesusp", 0, module=__name__,
                                       registry=_NOTED)
            width = BOND_WIDTH.get(name.rsplit("/", 1)[-1], 1)
            return np.zeros((0, width) if width > 1 else 0)
        return self._file.read_chunk(frame=frame, name=name)


@contextmanager
def open_gsd(path: str | Path, what: str = "trajectory", require_frames: bool = True):
    """Open a GSD file for reading (``gsd.hoomd`` trajectory); every way it can be unusable is an InputError."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{what} {str(path)!r} does not exist")
    if path.is_dir():
        raise InputError(f"{what} {str(path)!r} is a directory, not a .gsd file")
    try:
        file = gsd.fl.open(str(path), "r")
    except RuntimeError as exc:  # gsd: "Not a GSD file" (empty, text) or "Corrupt GSD file" (truncated)
        raise InputError(f"{what} {str(path)!r} is not a readable GSD file ({exc}); give a trajectory written "
                         "by densesusp or HOOMD") from exc
    except OSError as exc:
        raise InputError(f"{what} {str(path)!r} cannot be read: {exc.strerror or exc}") from exc
    try:
        traj = gsd.hoomd.HOOMDTrajectory(_ContactsOfItsOwn(file, path))
    except RuntimeError as exc:  # another schema
        file.close()
        raise InputError(f"{what} {str(path)!r} is not a readable GSD file ({exc}); give a trajectory written "
                         "by densesusp or HOOMD") from exc
    try:
        if require_frames and len(traj) == 0:
            raise InputError(f"{what} {str(path)!r} has no frames (an interrupted write?); give a trajectory with "
                             "at least one frame")
        yield traj
    finally:
        traj.close()


def read_gsd_frame(traj, index: int, path: str | Path = "", what: str = "trajectory"):
    """Frame ``index`` of an open trajectory; a frame gsd cannot decode is an InputError naming the file."""
    try:
        return traj[index]
    except IndexError:
        raise InputError(f"{what} {str(path)!r}: frame {index} does not exist ({len(traj)} frames)") from None
    except (RuntimeError, KeyError, ValueError) as exc:
        raise InputError(f"{what} {str(path)!r}: frame {index} cannot be read ({exc}): the file is damaged") from exc


def frame_chunks(state: State, rate: float, particle: dict | None = None, contacts: dict | None = None,
                 groups: tuple[str, ...] = schema.FRAME_GROUPS, first: bool = True) -> dict[str, np.ndarray]:
    """The chunks (name -> array, HOOMD schema) of one frame of ``state`` holding the groups of
    :data:`densesusp.schema.FRAME_GROUPS` in ``groups`` (``run.frame_contents``; the positions group always):
    per-particle ``particle`` arrays (stress) and the ``contacts`` table (friction) only when their group is
    chosen. The constant chunks are in the ``first`` frame only (module docstring)."""
    n = state.n
    c = {
        "configuration/step": np.array([state.step], dtype=np.uint64),
        "configuration/box": np.asarray(state.box.gsd_box(), dtype=np.float32),
        "particles/N": np.array([n], dtype=np.uint32),
        "particles/position": state.box.to_gsd_positions(state.positions).astype(np.float32),
    }
    log = {
        schema.STRAIN: np.array([state.box.strain]),
        schema.TIME: np.array([state.time]),
        schema.SHEAR_RATE: np.array([state.shear_rate if rate is None else rate]),
        schema.SEED: np.array([state.seed], dtype=np.int64),
        schema.POSITION: np.ascontiguousarray(state.positions, dtype=np.float64),
    }
    sized = first and not state.uniform
    if first:
        c["configuration/dimensions"] = np.array([3], dtype=np.uint8)
        c["particles/types"] = _types(["A"])
        c["particles/typeid"] = np.zeros(n, dtype=np.uint32)
        c["particles/diameter"] = np.ones(n, dtype=np.float32)
    if sized:  # the sizes (module docstring): constant, so in frame 0 only
        names, typeid = size_types(state.radii)
        c["particles/types"] = _types(names)
        c["particles/typeid"] = typeid
        c["particles/diameter"] = (2.0 * state.radii).astype(np.float32)
        c["particles/mass"] = state.masses.astype(np.float32)
        c["particles/moment_inertia"] = np.repeat(state.inertia[:, None], 3, axis=1).astype(np.float32)
        log[schema.RADIUS] = np.ascontiguousarray(state.radii, dtype=np.float64)
        log[schema.MASS] = np.ascontiguousarray(state.masses, dtype=np.float64)
    if "velocities" in groups:
        c["particles/velocity"] = state.velocities.astype(np.float32)
        if first and not sized:
            c["particles/mass"] = np.ones(n, dtype=np.float32)
            c["particles/moment_inertia"] = np.full((n, 3), 0.1, dtype=np.float32)
        log[schema.VELOCITY] = np.ascontiguousarray(state.velocities, dtype=np.float64)
        log[schema.OMEGA] = np.ascontiguousarray(state.omegas, dtype=np.float64)
    if particle and "stress" in groups:
        for key, value in particle.items():
            value = np.ascontiguousarray(value, dtype=np.float64)
            if key == "stress":
                value = value.reshape(n, 9)
            log[schema.PARTICLE_PREFIX + key] = value
    if contacts is not None and "contacts" in groups:  # every frame of a frictional run, with or without contacts
        pairs = np.asarray(contacts["pairs"], dtype=np.uint32).reshape(-1, 2)
        nb = len(pairs)
        c["bonds/N"] = np.array([nb], dtype=np.uint32)
        c["bonds/types"] = _types(["contact"])
        c["bonds/typeid"] = np.zeros(nb, dtype=np.uint32)
        c["bonds/group"] = pairs
        for key in BOND_LOGS:
            if key in contacts:
                width = BOND_WIDTH.get(key, 1)
                value = np.asarray(contacts[key], dtype=np.float64)
                log[schema.BOND_PREFIX + key] = value.reshape((nb, width) if width > 1 else nb)
    c.update({"log/" + k: v for k, v in log.items()})
    return c


def _types(names: list[str]) -> np.ndarray:
    """Type names as gsd stores them: one NUL-terminated row of int8 per name."""
    width = max(len(s) for s in names) + 1
    return np.array(names, dtype=np.dtype((bytes, width))).view(np.int8).reshape(len(names), width)


def _write_frame(file, chunks: dict[str, np.ndarray]) -> None:
    """One frame: its chunks in sorted name order, then flushed (the layout depends on nothing else)."""
    for name in sorted(chunks):
        file.write_chunk(name, chunks[name])
    file.end_frame()
    file.flush()


class TrajectoryWriter:
    """Appends frames holding ``groups`` (``run.frame_contents``); on resume keeps only the frames at or before the
    checkpoint step, rewritten as the uninterrupted writer laid them out (:func:`rewind`; ``every``: the run's
    ``trajectory_every``, which drops an end frame off that grid at the checkpoint step, as the run goes on)."""

    def __init__(self, path: str | Path, resume_step: int | None = None,
                 groups: tuple[str, ...] = schema.FRAME_GROUPS, every: int | None = None):
        self.path = Path(path)
        self.groups = tuple(groups)
        if resume_step is not None and self.path.exists():
            rewind(self.path, resume_step, every)
            self._file = gsd.fl.open(str(self.path), "a")
        else:
            self._file = gsd.fl.open(str(self.path), "w", application=APPLICATION, schema=SCHEMA,
                                     schema_version=SCHEMA_VERSION)
        self._frames = self._file.nframes

    def write(self, state: State, rate: float, particle: dict | None = None, contacts: dict | None = None):
        _write_frame(self._file, frame_chunks(state, rate, particle, contacts, self.groups, self._frames == 0))
        self._frames += 1

    def close(self) -> None:
        self._file.close()


def rewind(path: str | Path, step: int, every: int | None = None) -> int:
    """Keep the frames of ``path`` at or before ``step``: the file is rewritten frame by frame as
    :class:`TrajectoryWriter` wrote them (each frame's own chunks in sorted order, flushed), so it holds the
    bytes the writer had left after the last kept frame; whatever was written after it (a frame past the
    checkpoint, a half-written one of a killed run) is gone. With ``every``, a frame at ``step`` itself is kept
    only on the grid of ``every`` steps: off it, it is the end frame of a run that is now extended, which the
    longer run does not write. Returns the number of frames kept."""
    path = Path(path)
    tmp = temporary(path)
    try:
        src = gsd.fl.open(str(path), "r")
    except RuntimeError as exc:
        raise InputError(f"trajectory {str(path)!r} cannot be resumed: it is not a readable GSD file ({exc}); "
                         "move it away to resume without the frames it held") from exc
    try:
        with src, gsd.fl.open(str(tmp), "w", application=src.application, schema=src.schema,
                              schema_version=list(src.schema_version)) as dst:
            kept = _replay(src, dst, step, every)
    except BaseException:  # a full disk, a signal: the trajectory stays as it was
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(path)
    return kept


def _replay(src, dst, step: int, every: int | None) -> int:
    names = src.find_matching_chunk_names("")
    first_step = _frame_step(src, 0, None) if src.nframes else None
    kept = 0
    for i in range(src.nframes):
        if i and not src.chunk_exists(frame=i, name="configuration/step"):
            break  # every frame after the first has its own step: this one was cut short
        at = _frame_step(src, i, first_step)
        if at > step or (at == step and every and at % every):
            break
        _write_frame(dst, {name: src.read_chunk(frame=i, name=name) for name in names
                           if src.chunk_exists(frame=i, name=name)})
        kept += 1
    return kept


def _frame_step(file, i: int, first_step) -> int:
    if file.chunk_exists(frame=i, name="configuration/step"):
        return int(file.read_chunk(frame=i, name="configuration/step")[0])
    return 0 if first_step is None else first_step  # the HOOMD default, or frame 0's


def state_from_frame(frame) -> State:
    """A State from one GSD frame: exact (float64 log chunks) for our files, float32 positions otherwise."""
    log = frame.log
    strain = float(log[schema.STRAIN][0]) if schema.STRAIN in log else None
    box = LeesEdwardsBox.from_gsd(frame.configuration.box, strain)
    n = frame.particles.N
    if schema.POSITION in log:
        pos = np.array(log[schema.POSITION], dtype=np.float64).reshape(n, 3)
    else:
        pos = box.from_gsd_positions(frame.particles.position, float(frame.configuration.box[4]))
    vel = np.array(log.get(schema.VELOCITY, frame.particles.velocity), dtype=np.float64)
    omg = np.array(log.get(schema.OMEGA, np.zeros((n, 3))), dtype=np.float64)
    time = float(log[schema.TIME][0]) if schema.TIME in log else 0.0
    seed = int(log[schema.SEED][0]) if schema.SEED in log else 1
    rate = float(log[schema.SHEAR_RATE][0]) if schema.SHEAR_RATE in log else 0.0
    pairs, springs = np.zeros((0, 2), dtype=np.int64), np.zeros((0, 3))
    nb = int(getattr(frame.bonds, "N", 0) or 0)
    if nb and schema.SPRING in log:  # the contact history of a friction run (exact restarts)
        pairs = np.array(frame.bonds.group, dtype=np.int64).reshape(nb, 2)
        springs = np.array(log[schema.SPRING], dtype=np.float64).reshape(nb, 3)
    radii, masses = frame_sizes(frame)
    return State(pos, vel.reshape(n, 3), omg.reshape(n, 3), box, int(frame.configuration.step), time, seed,
                 pairs, springs, shear_rate=rate, radii=radii, masses=masses)


def frame_sizes(frame):
    """(radii, masses) of a GSD frame: the float64 logs of our files, else ``particles.diameter`` / 2 and
    ``particles.mass``; None for the monodisperse ones (every d = 1; every m = 1 where every d = 1)."""
    log, n = frame.log, int(frame.particles.N)
    if schema.RADIUS in log:
        radii = np.array(log[schema.RADIUS], dtype=np.float64).reshape(n)
    else:
        d = getattr(frame.particles, "diameter", None)
        radii = None if d is None else 0.5 * np.asarray(d, dtype=np.float64).reshape(-1)
    if schema.MASS in log:
        masses = np.array(log[schema.MASS], dtype=np.float64).reshape(n)
    else:
        m = getattr(frame.particles, "mass", None)
        masses = None if m is None else np.asarray(m, dtype=np.float64).reshape(-1)
    if radii is not None and (len(radii) != n or np.all(radii == RADIUS)):
        radii = None
    if masses is not None and (len(masses) != n or (radii is None and np.all(masses == MASS))):
        masses = None  # with sizes the file's masses stand as they are (fixed mass: all 1)
    return radii, masses


def read_state(path: str | Path, frame: int = -1, what: str = "trajectory") -> State:
    """The State of frame ``frame`` (default the last) of a GSD file, with its sizes; a file that is no usable state
    (or holds what densesusp does not model: diameters that are not finite and positive, several types of one
    diameter, 2D) is an InputError naming it."""
    with open_gsd(path, what) as f:
        gsd_frame = read_gsd_frame(f, frame, path, what)
        check_frame_attributes(gsd_frame, f"{what} {str(path)!r}")
        try:
            return state_from_frame(gsd_frame)
        except (ValueError, KeyError, TypeError) as exc:  # a box with xy/yz tilt, arrays of the wrong shape
            raise InputError(f"{what} {str(path)!r}: frame {frame} is not a state densesusp can run ({exc})") from exc
