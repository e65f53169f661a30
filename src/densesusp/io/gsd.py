"""trajectory.gsd in the HOOMD schema (opens in OVITO, freud and HOOMD), and the one GSD reader.

:func:`open_gsd` is the only place a GSD file is opened for reading (the simulation's ``--from``, the analysis
layer, the report): a missing, empty, truncated or foreign file, or one without frames, raises
:class:`~densesusp.errors.InputError` naming the file, instead of gsd's bare ``RuntimeError``.

Box ``[Lx, Ly, Lz, 0, xz, 0]`` with xz the tilt factor (x-shift/Lz); positions centred, inside the tilted cell.
The accumulated strain, full-precision internal positions, velocities, angular velocities and the per-particle
stress go into ``log/`` chunks (docs/data_model.md), so the last frame restarts a run exactly (``--from``).
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import gsd.hoomd
import numpy as np

from .. import schema
from ..box import LeesEdwardsBox
from ..errors import InputError
from ..state import State
from ..validation import check_frame_attributes

PREFIX = schema.PREFIX


@contextmanager
def open_gsd(path: str | Path, what: str = "trajectory", require_frames: bool = True):
    """Open a GSD file for reading (``gsd.hoomd`` trajectory); every way it can be unusable is an InputError."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{what} {str(path)!r} does not exist")
    if path.is_dir():
        raise InputError(f"{what} {str(path)!r} is a directory, not a .gsd file")
    try:
        traj = gsd.hoomd.open(str(path), "r")
    except RuntimeError as exc:  # gsd: "Not a GSD file" (empty, text) or "Corrupt GSD file" (truncated)
        raise InputError(f"{what} {str(path)!r} is not a readable GSD file ({exc}); give a trajectory written "
                         "by densesusp or HOOMD") from exc
    except OSError as exc:
        raise InputError(f"{what} {str(path)!r} cannot be read: {exc.strerror or exc}") from exc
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


def make_frame(state: State, rate: float, particle: dict | None = None, contacts: dict | None = None,
               groups: tuple[str, ...] = schema.FRAME_GROUPS):
    """One HOOMD frame of ``state`` holding the groups of :data:`densesusp.schema.FRAME_GROUPS` in ``groups``
    (``run.frame_contents``; the positions group always): per-particle ``particle`` arrays (stress) and the
    ``contacts`` table are written only when their group is chosen."""
    frame = gsd.hoomd.Frame()
    frame.configuration.step = int(state.step)
    frame.configuration.box = state.box.gsd_box()
    frame.particles.N = state.n
    frame.particles.types = ["A"]
    frame.particles.typeid = np.zeros(state.n, dtype=np.uint32)
    frame.particles.position = state.box.to_gsd_positions(state.positions).astype(np.float32)
    frame.particles.diameter = np.ones(state.n, dtype=np.float32)
    log = {
        schema.STRAIN: np.array([state.box.strain]),
        schema.TIME: np.array([state.time]),
        schema.SHEAR_RATE: np.array([state.shear_rate if rate is None else rate]),
        schema.SEED: np.array([state.seed], dtype=np.int64),
        schema.POSITION: state.positions,
    }
    if "velocities" in groups:
        frame.particles.velocity = state.velocities.astype(np.float32)
        frame.particles.mass = np.ones(state.n, dtype=np.float32)
        frame.particles.moment_inertia = np.full((state.n, 3), 0.1, dtype=np.float32)
        log[schema.VELOCITY] = state.velocities
        log[schema.OMEGA] = state.omegas
    if particle and "stress" in groups:
        for key, value in particle.items():
            value = np.ascontiguousarray(value, dtype=np.float64)
            if key == "stress":
                value = value.reshape(state.n, 9)
            log[schema.PARTICLE_PREFIX + key] = value
    if contacts is not None and len(contacts["pairs"]) and "contacts" in groups:
        frame.bonds.N = len(contacts["pairs"])
        frame.bonds.types = ["contact"]
        frame.bonds.typeid = np.zeros(frame.bonds.N, dtype=np.uint32)
        frame.bonds.group = np.asarray(contacts["pairs"], dtype=np.uint32)
        for key in ("normal_force", "tangential_force", "sliding", "overlap", "spring"):
            if key in contacts:
                log[schema.BOND_PREFIX + key] = np.asarray(contacts[key], dtype=np.float64)
    frame.log = log
    return frame


class TrajectoryWriter:
    """Appends frames holding ``groups`` (``run.frame_contents``); on resume keeps only the frames at or before the
    checkpoint step."""

    def __init__(self, path: str | Path, resume_step: int | None = None,
                 groups: tuple[str, ...] = schema.FRAME_GROUPS):
        self.path = Path(path)
        self.groups = tuple(groups)
        if resume_step is not None and self.path.exists():
            _truncate_after(self.path, resume_step)
            self._file = gsd.hoomd.open(self.path, "a")
        else:
            self._file = gsd.hoomd.open(self.path, "w")

    def write(self, state: State, rate: float, particle: dict | None = None, contacts: dict | None = None):
        self._file.append(make_frame(state, rate, particle, contacts, self.groups))
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _truncate_after(path: Path, step: int) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with gsd.hoomd.open(path, "r") as src, gsd.hoomd.open(tmp, "w") as dst:
        for frame in src:
            if frame.configuration.step <= step:
                dst.append(frame)
    tmp.replace(path)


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
    return State(pos, vel.reshape(n, 3), omg.reshape(n, 3), box, int(frame.configuration.step), time, seed,
                 pairs, springs,
                 shear_rate=rate)


def read_state(path: str | Path, frame: int = -1, what: str = "trajectory") -> State:
    """The State of frame ``frame`` (default the last) of a GSD file; a file that is no usable state (or holds what
    densesusp does not model: diameters other than 1, several types, 2D) is an InputError naming it."""
    with open_gsd(path, what) as f:
        gsd_frame = read_gsd_frame(f, frame, path, what)
        check_frame_attributes(gsd_frame, f"{what} {str(path)!r}")
        try:
            return state_from_frame(gsd_frame)
        except (ValueError, KeyError, TypeError) as exc:  # a box with xy/yz tilt, arrays of the wrong shape
            raise InputError(f"{what} {str(path)!r}: frame {frame} is not a state densesusp can run ({exc})") from exc
