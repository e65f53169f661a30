"""One snapshot of a run, as the analysis layer sees it, and the GSD reader.

A :class:`Frame` holds *internal* positions (``[0, L)``, origin at the lower corner, float64), the
:class:`~densesusp.box.LeesEdwardsBox` with its accumulated strain, and optional per-particle stress
(``N × 9``, row-major αβ, ``σ^i_xz`` at index 2, units stress × volume, the summand of
``σ = Σ_i σ^i / V``), its ``xz`` split by force, and the contact network (pairs, normal and tangential
force, sliding flag) of friction runs. See docs/data_model.md for the GSD schema.

Reading prefers the full-precision internal positions ``log/particles/densesusp/position`` and the
accumulated strain ``log/densesusp/strain``; files from other tools fall back to the HOOMD positions
(centred box) and strain = tilt factor. Box conventions are validated on read: only an xz tilt (any value: a
tilt outside ``[-Lx/(2Lz), Lx/(2Lz)]`` is reduced), positions inside the box. Files are opened by the one GSD
reader, :func:`densesusp.io.gsd.open_gsd`.

Sizes (docs/model.md, Sizes): ``radii`` per particle (None: every a = ½) and ``typeid`` / ``types`` (None: one
type), read from ``log/particles/densesusp/radius`` or ``particles.diameter`` / 2 and ``particles.typeid`` /
``types``; :attr:`Frame.volume_fraction` is then Σ_i (4/3)π a_i³ / V, and :attr:`Frame.species` the type of each
particle the per-species analyses (partial g(r)) group by.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from .. import schema
from ..box import LeesEdwardsBox
from ..errors import InputError
from ..model import RADIUS
from ..state import size_types
from ..validation import check_lengths, check_points

#: relative tolerance on positions lying inside the box (round-off of float32 files)
POSITION_TOLERANCE = 1e-4

_STRESS_KEY = "log/particles/densesusp/stress"
_STRESS_PART_PREFIX = "log/particles/densesusp/stress_xz_"


@dataclass
class Frame:
    """A snapshot: internal positions in ``[0, L)`` (N×3 float64) and the Lees–Edwards box."""

    positions: np.ndarray
    box: LeesEdwardsBox
    step: int = 0
    stress: np.ndarray | None = None  # N×9, row-major αβ (σ_xz = index 2, σ_zx = index 6)
    stress_xz_parts: dict[str, np.ndarray] = field(default_factory=dict)
    contacts: np.ndarray | None = None  # Nb×2 int64
    normal_force: np.ndarray | None = None  # Nb
    tangential_force: np.ndarray | None = None  # Nb (magnitude) or Nb×3
    sliding: np.ndarray | None = None  # Nb bool
    radii: np.ndarray | None = None  # N (d); None: every a = 1/2
    typeid: np.ndarray | None = None  # N type index; None: one type
    types: list[str] | None = None  # the type names (typeid indexes them)

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64).reshape(-1, 3)
        check_lengths(self.box.lengths, "frame")
        if not np.isfinite(self.box.strain):
            raise InputError(f"frame: strain = {self.box.strain} is not finite")
        check_points(self.positions, "frame", allow_empty=True)
        n = len(self.positions)
        if self.stress is not None:
            self.stress = np.ascontiguousarray(self.stress, dtype=np.float64).reshape(n, 9)
        self.stress_xz_parts = {
            k: np.ascontiguousarray(v, dtype=np.float64).reshape(n) for k, v in self.stress_xz_parts.items()
        }
        if self.radii is not None:
            self.radii = np.ascontiguousarray(self.radii, dtype=np.float64).reshape(-1)
            if len(self.radii) != n or not np.all(np.isfinite(self.radii) & (self.radii > 0)):
                raise InputError(f"frame.radii: {n} finite radii > 0 are needed (one per particle)")
            if np.all(self.radii == RADIUS):
                self.radii = None  # the monodisperse frame: every result as before
        if self.typeid is not None:
            self.typeid = np.ascontiguousarray(self.typeid, dtype=np.int64).reshape(-1)
            if len(self.typeid) != n or (n and self.typeid.min() < 0):
                raise InputError(f"frame.typeid: {n} type indices >= 0 are needed (one per particle)")
        if self.contacts is not None:
            self.contacts = np.ascontiguousarray(self.contacts, dtype=np.int64).reshape(-1, 2)
            if len(self.contacts) and (self.contacts.min() < 0 or self.contacts.max() >= n):
                raise InputError(f"frame.contacts: particle index out of range [0, {n})")
        self._cache: dict = {}

    # ------------------------------------------------------------------ basics
    @property
    def n(self) -> int:
        return len(self.positions)

    @property
    def strain(self) -> float:
        return self.box.strain

    @property
    def volume_fraction(self) -> float:
        """φ = N (π/6) d³ / V with d = 1; with sizes Σ_i (4/3)π a_i³ / V."""
        if self.radii is None:
            return self.n * np.pi / 6.0 / self.box.volume
        return float((4.0 / 3.0) * np.pi * np.sum(self.radii**3) / self.box.volume)

    @property
    def radius(self) -> np.ndarray:
        """Each particle's radius (½ for all when the frame has no sizes)."""
        return np.full(self.n, RADIUS) if self.radii is None else self.radii

    @property
    def species(self) -> tuple[list[str], np.ndarray]:
        """(names, index per particle) of the particle kinds: the frame's types when several are in use, else one
        kind per distinct radius (up to state.MAX_SIZE_TYPES, "A", "B", ... by size), else one kind "A"."""
        if self.typeid is not None and len(np.unique(self.typeid)) > 1:
            k = int(self.typeid.max()) + 1
            names = list(self.types or [])[:k]
            names += [str(t) for t in range(len(names), k)]
            return names, self.typeid
        if self.radii is not None:  # the GSD writer's rule (state.size_types)
            names, typeid = size_types(self.radii)
            return names, typeid.astype(np.int64)
        return ["A"], np.zeros(self.n, dtype=np.int64)

    @property
    def sigma_xz(self) -> np.ndarray | None:
        """Per-particle σ^i_xz = −(Σ_j ½ r^ij_x F^ij_z + m v'_x v'_z) + S^i_xz (index 2, LAMMPS order)."""
        return None if self.stress is None else self.stress[:, 2]

    def freud_box(self):
        """``freud.box.Box`` with the same geometry (tilt factor xz = shift/Lz)."""
        import freud

        b = self.box
        return freud.box.Box(b.lx, b.ly, b.lz, 0.0, b.tilt_factor, 0.0)

    def cached(self, key, build):
        """What ``build()`` returns, built once per frame and kept under ``key`` (neighbour structures)."""
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def freud_positions(self) -> np.ndarray:
        """Positions in freud's centred convention (float32), cached."""
        return self.cached("freud_pos", lambda: self.box.to_gsd_positions(self.positions).astype(np.float32))

    def aabb_query(self):
        """A cached ``freud.locality.AABBQuery`` on the triclinic box."""
        import freud

        return self.cached("aabb", lambda: freud.locality.AABBQuery(self.freud_box(), self.freud_positions()))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        positions,
        box,
        strain: float | None = None,
        *,
        wrap: bool = True,
        step: int = 0,
        stress=None,
        stress_xz_parts=None,
        contacts=None,
        normal_force=None,
        tangential_force=None,
        sliding=None,
        radii=None,
        typeid=None,
        types=None,
    ) -> "Frame":
        """Build a frame from internal positions (any image; wrapped into ``[0, L)`` unless ``wrap=False``).

        ``box`` is a :class:`LeesEdwardsBox`, a scalar L (cubic) or ``(Lx, Ly, Lz)``; ``strain`` overrides
        the box's strain; ``radii`` (N, d), ``typeid`` and ``types`` the sizes and kinds (module docstring).
        """
        if not isinstance(box, LeesEdwardsBox):
            lengths = np.broadcast_to(np.asarray(box, dtype=float), (3,))
            box = LeesEdwardsBox(*map(float, lengths), strain=0.0 if strain is None else float(strain))
        elif strain is not None:
            box = box.with_strain(float(strain))
        pos = np.array(positions, dtype=np.float64, copy=True).reshape(-1, 3)
        if wrap:
            box.wrap(pos)
        return cls(
            pos, box, step=step, stress=stress, stress_xz_parts=dict(stress_xz_parts or {}), contacts=contacts,
            normal_force=normal_force, tangential_force=tangential_force, sliding=sliding, radii=radii, typeid=typeid,
            types=types,
        )

    def __repr__(self) -> str:
        extra = []
        if self.stress is not None:
            extra.append("stress")
        if self.contacts is not None:
            extra.append(f"{len(self.contacts)} contacts")
        return f"Frame(N={self.n}, step={self.step}, {self.box!r}{'; ' + ', '.join(extra) if extra else ''})"


def missing_notes(frame: Frame, friction: bool = False) -> list[str]:
    """One line per observable family a frame cannot give because the run chose leaner frames
    (``run.frame_contents``, docs/data_model.md): analyze, the report and the view skip those and say so."""
    notes = []
    if frame.stress is None:
        notes.append("the frames hold no per-particle stress (run.frame_contents without \"stress\"): the "
                     "per-particle sigma_xz distribution, its high-stress fraction and their local phi are skipped")
    if friction and frame.contacts is None:
        notes.append("the frames hold no contacts (run.frame_contents without \"contacts\"): the contact network "
                     "is skipped")
    return notes


def run_has_friction(run_dir) -> bool:
    """Whether ``run_dir/config.toml`` switches friction on (False without a readable config)."""
    import tomllib

    try:
        with open(Path(run_dir) / schema.CONFIG, "rb") as fh:
            return bool(tomllib.load(fh).get("model", {}).get("friction", False))
    except (OSError, tomllib.TOMLDecodeError):
        return False


# ---------------------------------------------------------------------- GSD
def _check_box(box_arr) -> None:
    if len(box_arr) != 6:
        raise InputError(f"box: expected [Lx, Ly, Lz, xy, xz, yz], got {list(box_arr)}")
    lx, ly, lz, xy, xz, yz = (float(b) for b in box_arr)
    check_lengths((lx, ly, lz), "frame")
    if not np.isfinite(xz):
        raise InputError(f"box: the xz tilt is {xz}, not finite")
    if xy != 0.0 or yz != 0.0:
        raise InputError(f"box: only an xz tilt is supported (simple shear), got xy={xy:g}, yz={yz:g}")


def frame_from_gsd(gsd_frame, *, validate: bool = True) -> Frame:
    """Convert a ``gsd.hoomd.Frame`` written by densesusp (or any HOOMD tool) into a :class:`Frame`."""
    cfg = gsd_frame.configuration
    log = dict(gsd_frame.log or {})
    box_arr = np.asarray(cfg.box, dtype=np.float64)
    if validate:
        _check_box(box_arr)
    strain = log.get(schema.STRAIN)
    strain = None if strain is None else float(np.asarray(strain).ravel()[0])
    box = LeesEdwardsBox.from_gsd(box_arr, strain=strain)
    n = int(gsd_frame.particles.N)
    if validate and n == 0:
        raise InputError("the frame holds no particles (particles.N = 0)")
    tol = POSITION_TOLERANCE
    if schema.POSITION in log:
        pos = np.array(log[schema.POSITION], dtype=np.float64).reshape(n, 3)
        if validate:
            check_points(pos, "frame", "position (log/particles/densesusp/position) of particle")
            lo = -tol * box.lengths
            hi = (1 + tol) * box.lengths
            bad = np.any((pos < lo) | (pos > hi), axis=1)
            if bad.any():
                i = int(np.argmax(bad))
                raise InputError(f"position of particle {i} {pos[i].tolist()} is outside the internal box [0, L) = "
                                 f"{box.lengths.tolist()}")
        pos = box.wrap(pos)
    else:
        gpos = np.asarray(gsd_frame.particles.position, dtype=np.float64).reshape(n, 3)
        if validate:
            check_points(gpos, "frame", "particles.position of particle")
            s_z = gpos[:, 2] / box.lz
            s_x = (gpos[:, 0] - box_arr[4] * box.lz * s_z) / box.lx  # the file's tilt, reduced or not
            s_y = gpos[:, 1] / box.ly
            frac = np.stack([s_x, s_y, s_z], axis=1)
            bad = np.any(np.abs(frac) > 0.5 + tol, axis=1)
            if bad.any():
                i = int(np.argmax(bad))
                raise InputError(f"GSD position of particle {i} {gpos[i].tolist()} is outside the tilted box "
                                 f"{box_arr.tolist()}")
        pos = box.from_gsd_positions(gpos, float(box_arr[4]))
    stress = log.get(schema.STRESS)
    parts = {}
    for key, val in log.items():
        if key.startswith(schema.STRESS_XZ_PREFIX):
            parts[key[len(schema.STRESS_XZ_PREFIX):]] = np.asarray(val, dtype=np.float64)
    contacts = normal = tangential = sliding = None
    nb = int(getattr(gsd_frame.bonds, "N", 0) or 0)
    if nb > 0 or schema.BOND_PREFIX + "normal_force" in log:  # a frame of a frictional run: its contacts, or none
        contacts = np.asarray(gsd_frame.bonds.group, dtype=np.int64).reshape(nb, 2)
        normal = log.get(schema.BOND_PREFIX + "normal_force")
        tangential = log.get(schema.BOND_PREFIX + "tangential_force")
        sliding = log.get(schema.BOND_PREFIX + "sliding")
        sliding = None if sliding is None else np.asarray(sliding).astype(bool)
    radii = log.get(schema.RADIUS)
    diameter = getattr(gsd_frame.particles, "diameter", None)
    if radii is None and diameter is not None and len(diameter) == n:
        radii = 0.5 * np.asarray(diameter, dtype=np.float64)
    if radii is not None and validate and not np.all(np.isfinite(radii) & (np.asarray(radii) > 0)):
        raise InputError("particles.diameter: every diameter must be finite and > 0")
    typeid = getattr(gsd_frame.particles, "typeid", None)
    typeid = None if typeid is None or len(typeid) != n else np.asarray(typeid)
    types = list(getattr(gsd_frame.particles, "types", None) or ["A"])
    return Frame(
        pos, box, step=int(cfg.step or 0), stress=stress, stress_xz_parts=parts, contacts=contacts,
        normal_force=normal, tangential_force=tangential, sliding=sliding, radii=radii, typeid=typeid, types=types,
    )


def gsd_length(path) -> int:
    from ..io.gsd import open_gsd

    with open_gsd(path, require_frames=False) as traj:
        return len(traj)


def read_frames(path, start: int = 0, stop: int | None = None, stride: int = 1, *, validate: bool = True) -> Iterator[Frame]:
    """Yield frames ``start:stop:stride`` (Python slice semantics, negative indices allowed) of a GSD file."""
    from ..io.gsd import open_gsd, read_gsd_frame

    path = Path(path)
    with open_gsd(path, require_frames=False) as traj:
        n = len(traj)
        if n and not -n <= start < n:
            raise InputError(f"trajectory {str(path)!r}: frame {start} does not exist ({n} frames: 0 .. {n - 1}, "
                             "or -1 for the last)")
        for idx in range(*slice(start, stop, stride).indices(n)):
            try:
                frame = frame_from_gsd(read_gsd_frame(traj, idx, path), validate=validate)
            except InputError as exc:
                raise InputError(f"trajectory {str(path)!r}: frame {idx}: {exc}") from None
            yield frame


def resolve_trajectory(path, command: str = "analyze") -> Path:
    """A run directory (holding trajectory.gsd) or a .gsd file → the .gsd path; ``command`` opens the message."""
    p = Path(path)
    if p.is_dir():
        p = p / schema.TRAJECTORY
    if not p.is_file():
        raise InputError(f"{command}: no trajectory at {p} (give a run directory or a .gsd file)")
    return p
