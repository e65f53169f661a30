"""The simulation state: structure-of-arrays numpy data, everything an engine needs to continue a run exactly.

Positions are internal box coordinates in ``[0, L)`` (origin at the lower corner, so u∞ = γ̇ z x̂); velocities
``v`` and angular velocities ``ω`` are lab-frame (not peculiar). Contact history (friction) is a list of pairs
``(i, j)`` with i < j and their tangential spring ``s`` (shared/MODEL.md, Forces 5). The Brownian noise is a
counter-based hash of (seed, step, particle or pair), so (seed, step) is the whole RNG state.

Sizes (config_sizes.py, docs/model.md): ``radii`` and ``masses`` per particle (None given: every a = ½, the
monodisperse model; masses not given follow the default mass law, fixed density m = (a/½)³, so 1 for a = ½), the
moment of inertia I = (2/5) m a² (:attr:`State.inertia`) and the volume fraction of the real volumes,
φ = Σ_i (4/3)π a_i³ / V. A checkpoint holds ``radii`` and ``masses`` only when they are not the monodisperse ones,
so a monodisperse checkpoint keeps its bytes, and one without them reads as monodisperse.
:func:`size_types` names one particle type per size (GSD ``particles.types``, OVITO's colours).
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import temporary
from .box import LeesEdwardsBox
from .errors import InputError
from .model import MASS, RADIUS

CHECKPOINT_VERSION = 1
MAX_SIZE_TYPES = 26  # more distinct radii than this (a size distribution) are one type "A" with their diameters


@dataclass
class State:
    positions: np.ndarray
    velocities: np.ndarray
    omegas: np.ndarray
    box: LeesEdwardsBox
    step: int = 0
    time: float = 0.0
    seed: int = 1
    contact_pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    contact_springs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    shear_rate: float = 0.0  # the rate the velocities were advanced under (0 for a state prepared at rest)
    radii: np.ndarray | None = None  # per particle (d); None: every a = RADIUS
    masses: np.ndarray | None = None  # per particle; None: m = MASS (a / RADIUS)³ (fixed density; 1 without radii)

    def __post_init__(self):
        n = len(self.positions)
        for name in ("positions", "velocities", "omegas"):
            arr = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (n, 3):
                raise InputError(f"state.{name} has shape {arr.shape}, which is not allowed: ({n}, 3), one row per "
                                 "particle")
            setattr(self, name, arr)
        for name in ("radii", "masses"):
            value = getattr(self, name)
            if value is not None:
                arr = np.array(value, dtype=np.float64).reshape(-1)
            elif name == "radii":
                arr = np.full(n, RADIUS)
            else:  # the default mass law, fixed density: m = (a / ½)³ (1 for the model's sphere)
                arr = MASS * (self.radii / RADIUS) ** 3 if len(self.radii) == n else np.full(n, MASS)
            if arr.shape != (n,):
                raise InputError(f"state.{name} has shape {arr.shape}, which is not allowed: ({n},), one value per "
                                 "particle")
            if not np.all(np.isfinite(arr) & (arr > 0)):
                i = int(np.flatnonzero(~(np.isfinite(arr) & (arr > 0)))[0])
                raise InputError(f"state.{name} of particle {i} is {float(arr[i])!r}, which is not allowed: finite "
                                 "and > 0")
            setattr(self, name, arr)
        self.contact_pairs = np.ascontiguousarray(self.contact_pairs, dtype=np.int64).reshape(-1, 2)
        self.contact_springs = np.ascontiguousarray(self.contact_springs, dtype=np.float64).reshape(-1, 3)

    @property
    def n(self) -> int:
        return len(self.positions)

    @property
    def strain(self) -> float:
        return self.box.strain

    @property
    def uniform(self) -> bool:
        """Every sphere the model's one size and mass (a = ½, m = 1): the monodisperse suspension."""
        return bool(np.all(self.radii == RADIUS) and np.all(self.masses == MASS))

    @property
    def polydisperse(self) -> bool:
        """Spheres of several radii."""
        return bool(len(self.radii) and np.any(self.radii != self.radii[0]))

    @property
    def inertia(self) -> np.ndarray:
        """I_i = (2/5) m_i a_i² (0.1 for the model's sphere)."""
        return 0.4 * self.masses * self.radii**2

    @property
    def volume_fraction(self) -> float:
        """φ = Σ_i (4/3)π a_i³ / V (N π/6 / V, the old expression, when every a = ½)."""
        if np.all(self.radii == RADIUS):
            return self.n * np.pi / 6.0 / self.box.volume
        return float((4.0 / 3.0) * np.pi * np.sum(self.radii**3) / self.box.volume)

    def impose_shear_rate(self, rate: float) -> None:
        """Switch the state to shear rate ``rate`` by adding the change of the affine flow, u∞ = γ̇ z x̂ and
        Ω∞ = (γ̇/2) ŷ, to v and ω (as LAMMPS ``velocity ramp`` does): a state prepared at rest starts sheared."""
        change = rate - self.shear_rate
        if change:
            self.velocities[:, 0] += change * self.positions[:, 2]
            self.omegas[:, 1] += 0.5 * change
        self.shear_rate = rate

    def copy(self) -> "State":
        return State(self.positions.copy(), self.velocities.copy(), self.omegas.copy(),
                     LeesEdwardsBox(self.box.lx, self.box.ly, self.box.lz, self.box.strain),
                     self.step, self.time, self.seed, self.contact_pairs.copy(), self.contact_springs.copy(),
                     self.shear_rate, self.radii.copy(), self.masses.copy())

    def check_finite(self) -> None:
        for name in ("positions", "velocities", "omegas"):
            arr = getattr(self, name)
            if not np.all(np.isfinite(arr)):
                bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
                raise FloatingPointError(f"state.{name} is not finite for particles {bad[:10].tolist()}")

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path, extra: dict | None = None) -> None:
        """Write a checkpoint atomically (temporary file, fsync, rename); equal states give equal bytes."""
        path = Path(path)
        tmp = temporary(path)
        payload = dict(
            version=CHECKPOINT_VERSION, positions=self.positions, velocities=self.velocities, omegas=self.omegas,
            box=np.array([self.box.lx, self.box.ly, self.box.lz]), strain=np.float64(self.box.strain),
            step=np.int64(self.step), time=np.float64(self.time), seed=np.int64(self.seed),
            contact_pairs=self.contact_pairs, contact_springs=self.contact_springs,
            shear_rate=np.float64(self.shear_rate),
        )
        if not self.uniform:  # a monodisperse checkpoint keeps its bytes
            payload.update(radii=self.radii, masses=self.masses)
        for key, value in (extra or {}).items():
            payload[f"extra_{key}"] = np.asarray(value)
        try:
            with open(tmp, "xb") as fh:
                _write_npz(fh, payload)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as exc:  # a full disk: no half-written .tmp left behind, and the message names the file
            tmp.unlink(missing_ok=True)
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None

    @classmethod
    def load(cls, path: str | Path) -> "State":
        """A checkpoint written by :meth:`save`; anything else (corrupt, truncated, foreign) is an InputError."""
        try:
            with np.load(path) as data:
                version = int(data["version"])
                if version != CHECKPOINT_VERSION:
                    raise InputError(f"checkpoint {str(path)!r}: version {version}, this densesusp reads version "
                                     f"{CHECKPOINT_VERSION}; continue it with the densesusp that wrote it")
                lx, ly, lz = data["box"]
                return cls(data["positions"], data["velocities"], data["omegas"],
                           LeesEdwardsBox(float(lx), float(ly), float(lz), float(data["strain"])),
                           int(data["step"]), float(data["time"]), int(data["seed"]),
                           data["contact_pairs"], data["contact_springs"],
                           float(data["shear_rate"]) if "shear_rate" in data.files else 0.0,
                           data["radii"] if "radii" in data.files else None,  # older checkpoints: monodisperse
                           data["masses"] if "masses" in data.files else None)
        except InputError:
            raise
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise InputError(f"checkpoint {str(path)!r} is not a densesusp checkpoint ({type(exc).__name__}: {exc}); "
                             "give a checkpoint.npz written by densesusp, or remove it to start over") from exc

    @staticmethod
    def load_extra(path: str | Path) -> dict:
        with np.load(path) as data:
            return {k[len("extra_"):]: data[k] for k in data.files if k.startswith("extra_")}


def size_types(radii) -> tuple[list[str], np.ndarray]:
    """(type names, typeid per particle): one type per distinct radius in increasing size ("A", "B", ...), or one
    type "A" when there are more than :data:`MAX_SIZE_TYPES` (a size distribution: the diameters tell them)."""
    radii = np.asarray(radii, dtype=np.float64)
    sizes, typeid = np.unique(radii, return_inverse=True)
    if len(sizes) > MAX_SIZE_TYPES or len(sizes) == 0:
        return ["A"], np.zeros(len(radii), dtype=np.uint32)
    return [chr(ord("A") + k) for k in range(len(sizes))], typeid.astype(np.uint32).reshape(-1)


def _write_npz(fh, arrays: dict) -> None:
    """``np.savez``'s layout (``np.load`` reads it) with a fixed member timestamp: np.savez stamps the wall clock,
    so two equal checkpoints would differ in bytes."""
    with zipfile.ZipFile(fh, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        for key, value in arrays.items():
            info = zipfile.ZipInfo(key + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            with zf.open(info, "w", force_zip64=True) as out:
                np.lib.format.write_array(out, np.asanyarray(value), allow_pickle=False)


def _fcc_nearest_distance(cells, length: float) -> float:
    """Smallest site distance of an fcc lattice of ``cells`` = (nx, ny, nz) cubic cells stretched over a cube."""
    a = length / np.asarray(cells, dtype=float)  # the cell edges along x, y, z
    face = [0.5 * np.hypot(a[i], a[j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    return float(min(min(face), a.min()))


def fcc_cells(n_particles: int, length: float) -> tuple[int, int, int]:
    """fcc cells per axis holding ``n_particles`` in a cube of side ``length``: the cubic n × n × n, 4 n³ ≥ N, when
    its sites are at least 1 d apart; otherwise the stretched nx × ny × nz (4 nx ny nz ≥ N) whose sites are farthest
    apart if that is ≥ 1 d (N just above 4 n³ would put the cubic (n+1)³ sites closer than d: 0.89 d at N = 257,
    φ = 0.54), else the cubic one (no fcc of the cube is free of overlaps)."""
    n = int(np.ceil((n_particles / 4.0) ** (1.0 / 3.0) - 1e-9))
    if _fcc_nearest_distance((n, n, n), length) >= 1.0:
        return n, n, n
    best, best_key = (n, n, n), (_fcc_nearest_distance((n, n, n), length), 0)
    for nx in range(1, n + 1):
        for ny in range(nx, n + 1):
            nz = int(np.ceil(n_particles / (4.0 * nx * ny) - 1e-9))
            key = (_fcc_nearest_distance((nx, ny, nz), length), -nx * ny * nz)
            if key > best_key:
                best, best_key = (nz, ny, nx), key  # the longest cells along x (flow), the shortest along z
    return best if best_key[0] >= 1.0 else (n, n, n)


def fcc_site_distance(n_particles: int, length: float) -> float:
    """The smallest site distance of the lattice :func:`fcc_lattice_state` builds (< 1: its spheres overlap)."""
    return _fcc_nearest_distance(fcc_cells(n_particles, length), length)


def fcc_lattice_state(n_particles: int, volume_fraction: float, seed: int = 1) -> State:
    """``n_particles`` on fcc sites of a cubic box at ``volume_fraction`` (vacancies at random if N != 4 n³).

    fcc at φ = 0.54 has a nearest-neighbour distance 1.11 d, so no spheres overlap (a simple cubic lattice at
    φ > π/6 would); :func:`fcc_cells` keeps that true when N is just above 4 n³ where a stretched lattice can (where
    none can, :func:`fcc_site_distance` < 1 says so: N just above 4 n³ at φ ≳ 0.54, or φ > 0.74).
    """
    box = LeesEdwardsBox.cubic(n_particles, volume_fraction)
    cells = fcc_cells(n_particles, box.lx)
    basis = np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]])
    grid = np.stack(np.meshgrid(*(np.arange(c) for c in cells), indexing="ij"), axis=-1).reshape(-1, 3)
    sites = (grid[:, None, :] + basis[None, :, :]).reshape(-1, 3) + 0.25
    rng = np.random.default_rng(seed)
    if len(sites) > n_particles:
        sites = sites[np.sort(rng.choice(len(sites), n_particles, replace=False))]
    positions = sites * (box.lx / np.asarray(cells, dtype=float))
    zeros = np.zeros_like(positions)
    return State(positions, zeros.copy(), zeros.copy(), box, seed=seed)
