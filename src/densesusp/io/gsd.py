"""trajectory.gsd in the HOOMD schema (opens in OVITO, freud and HOOMD), and reading a State back from it.

Box ``[Lx, Ly, Lz, 0, xz, 0]`` with xz the tilt factor (x-shift/Lz); positions centred, inside the tilted cell.
The accumulated strain, full-precision internal positions, velocities, angular velocities and the per-particle
stress go into ``log/`` chunks (docs/data_model.md), so the last frame restarts a run exactly (``--from``).
"""

from __future__ import annotations

from pathlib import Path

import gsd.hoomd
import numpy as np

from ..box import LeesEdwardsBox
from ..state import State

PREFIX = "densesusp"


def make_frame(state: State, rate: float, particle: dict | None = None, contacts: dict | None = None):
    frame = gsd.hoomd.Frame()
    frame.configuration.step = int(state.step)
    frame.configuration.box = state.box.gsd_box()
    frame.particles.N = state.n
    frame.particles.types = ["A"]
    frame.particles.typeid = np.zeros(state.n, dtype=np.uint32)
    frame.particles.position = state.box.to_gsd_positions(state.positions).astype(np.float32)
    frame.particles.velocity = state.velocities.astype(np.float32)
    frame.particles.diameter = np.ones(state.n, dtype=np.float32)
    frame.particles.mass = np.ones(state.n, dtype=np.float32)
    frame.particles.moment_inertia = np.full((state.n, 3), 0.1, dtype=np.float32)
    log = {
        f"{PREFIX}/strain": np.array([state.box.strain]),
        f"{PREFIX}/time": np.array([state.time]),
        f"{PREFIX}/shear_rate": np.array([state.shear_rate if rate is None else rate]),
        f"{PREFIX}/seed": np.array([state.seed], dtype=np.int64),
        f"particles/{PREFIX}/position": state.positions,
        f"particles/{PREFIX}/velocity": state.velocities,
        f"particles/{PREFIX}/omega": state.omegas,
    }
    if particle:
        for key, value in particle.items():
            value = np.ascontiguousarray(value, dtype=np.float64)
            if key == "stress":
                value = value.reshape(state.n, 9)
            log[f"particles/{PREFIX}/{key}"] = value
    if contacts is not None and len(contacts["pairs"]):
        frame.bonds.N = len(contacts["pairs"])
        frame.bonds.types = ["contact"]
        frame.bonds.typeid = np.zeros(frame.bonds.N, dtype=np.uint32)
        frame.bonds.group = np.asarray(contacts["pairs"], dtype=np.uint32)
        for key in ("normal_force", "tangential_force", "sliding", "overlap", "spring"):
            if key in contacts:
                log[f"bonds/{PREFIX}/{key}"] = np.asarray(contacts[key], dtype=np.float64)
    frame.log = log
    return frame


class TrajectoryWriter:
    """Appends frames; on resume keeps only the frames at or before the checkpoint step."""

    def __init__(self, path: str | Path, resume_step: int | None = None):
        self.path = Path(path)
        if resume_step is not None and self.path.exists():
            _truncate_after(self.path, resume_step)
            self._file = gsd.hoomd.open(self.path, "a")
        else:
            self._file = gsd.hoomd.open(self.path, "w")

    def write(self, state: State, rate: float, particle: dict | None = None, contacts: dict | None = None):
        self._file.append(make_frame(state, rate, particle, contacts))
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
    strain = float(log[f"{PREFIX}/strain"][0]) if f"{PREFIX}/strain" in log else None
    box = LeesEdwardsBox.from_gsd(frame.configuration.box, strain)
    n = frame.particles.N
    if f"particles/{PREFIX}/position" in log:
        pos = np.array(log[f"particles/{PREFIX}/position"], dtype=np.float64).reshape(n, 3)
    else:
        pos = box.from_gsd_positions(frame.particles.position)
    vel = np.array(log.get(f"particles/{PREFIX}/velocity", frame.particles.velocity), dtype=np.float64)
    omg = np.array(log.get(f"particles/{PREFIX}/omega", np.zeros((n, 3))), dtype=np.float64)
    time = float(log[f"{PREFIX}/time"][0]) if f"{PREFIX}/time" in log else 0.0
    seed = int(log[f"{PREFIX}/seed"][0]) if f"{PREFIX}/seed" in log else 1
    rate = float(log[f"{PREFIX}/shear_rate"][0]) if f"{PREFIX}/shear_rate" in log else 0.0
    pairs, springs = np.zeros((0, 2), dtype=np.int64), np.zeros((0, 3))
    nb = int(getattr(frame.bonds, "N", 0) or 0)
    if nb and f"bonds/{PREFIX}/spring" in log:  # the contact history of a friction run (exact restarts)
        pairs = np.array(frame.bonds.group, dtype=np.int64).reshape(nb, 2)
        springs = np.array(log[f"bonds/{PREFIX}/spring"], dtype=np.float64).reshape(nb, 3)
    return State(pos, vel.reshape(n, 3), omg.reshape(n, 3), box, int(frame.configuration.step), time, seed,
                 pairs, springs,
                 shear_rate=rate)


def read_state(path: str | Path, frame: int = -1) -> State:
    with gsd.hoomd.open(path, "r") as f:
        if len(f) == 0:
            raise ValueError(f"{path}: the trajectory has no frames")
        return state_from_frame(f[frame])
