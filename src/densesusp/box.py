"""The sheared periodic (Lees–Edwards) box.

Flow along x, velocity gradient along z, vorticity along y (shared/MODEL.md). The box is periodic
``Lx × Ly × Lz``; the image at ``z + Lz`` is shifted by ``+γ Lz`` in x and moves with ``+γ̇ Lz`` in x,
γ the accumulated strain. Internally positions live in ``[0, L)`` with the origin at the lower corner, so
the affine flow is ``u∞(r) = γ̇ z x̂`` (LAMMPS convention, zero at the bottom face).

Equivalently the box is triclinic with tilt factor (HOOMD/GSD/freud convention, dimensionless)

    xz = γ − (Lx/Lz) · round(γ Lz / Lx)        # x-shift / Lz, shift wrapped into [−Lx/2, Lx/2)

and LAMMPS tilt *length* ``xz_lammps = xz · Lz``. The tilt alone loses the strain, so the strain is
always carried next to it.

Minimum image of a separation ``d = r_j − r_i`` (z first, then x and y)::

    k = round(d_z / Lz);  d_z −= k Lz;  d_x −= k · shift;  v_x −= k γ̇ Lz
    d_x −= Lx round(d_x / Lx);  d_y −= Ly round(d_y / Ly)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError


def wrap_shift(strain: float, lx: float, lz: float) -> float:
    """The Lees–Edwards x-shift ``γ Lz`` wrapped into ``[−Lx/2, Lx/2)``."""
    shift = strain * lz
    return shift - lx * np.floor(shift / lx + 0.5)


@dataclass
class LeesEdwardsBox:
    """Periodic box ``lx × ly × lz`` sheared to accumulated ``strain`` (flow x, gradient z)."""

    lx: float
    ly: float
    lz: float
    strain: float = 0.0

    # ------------------------------------------------------------------ geometry
    @property
    def lengths(self) -> np.ndarray:
        return np.array([self.lx, self.ly, self.lz])

    @property
    def volume(self) -> float:
        return self.lx * self.ly * self.lz

    @property
    def shift(self) -> float:
        """x-offset of the image at z + Lz, wrapped into [−Lx/2, Lx/2)."""
        return float(wrap_shift(self.strain, self.lx, self.lz))

    @property
    def tilt_factor(self) -> float:
        """GSD/HOOMD/freud ``xz`` tilt factor (x-shift / Lz, dimensionless)."""
        return self.shift / self.lz

    @property
    def lammps_tilt(self) -> float:
        """LAMMPS ``xz`` tilt (a length: the x-shift)."""
        return self.shift

    @classmethod
    def cubic(cls, n_particles: int, volume_fraction: float, strain: float = 0.0) -> "LeesEdwardsBox":
        """Cubic box holding ``n_particles`` spheres of diameter 1 at ``volume_fraction``."""
        length = (n_particles * np.pi / 6.0 / volume_fraction) ** (1.0 / 3.0)
        return cls(length, length, length, strain)

    @classmethod
    def from_gsd(cls, box, strain: float | None = None) -> "LeesEdwardsBox":
        """From a GSD ``configuration/box`` [Lx, Ly, Lz, xy, xz, yz] (xz a tilt factor).

        Without ``strain`` (files from other tools) the strain is taken as the tilt factor itself. Any tilt is a
        valid GSD box: tilts that differ by a multiple of Lx/Lz describe the same lattice, and the box keeps the
        reduced one (``tilt_factor`` in ±Lx/(2Lz)).
        """
        lx, ly, lz, xy, xz, yz = (float(b) for b in box)
        if min(lx, ly, lz) <= 0 or not np.all(np.isfinite([lx, ly, lz, xz])):
            raise InputError(f"box: lengths {lx}, {ly}, {lz} (xz = {xz}) are not allowed: positive and finite")
        if xy != 0.0 or yz != 0.0:
            raise InputError(f"box: xy = {xy}, yz = {yz} is not allowed: only an xz tilt is supported (simple "
                             "shear); give a box with xy = yz = 0")
        if strain is None:
            strain = xz
        out = cls(lx, ly, lz, float(strain))
        period = lx / lz
        off = (out.tilt_factor - xz) / period
        if abs(off - round(off)) * period > 1e-6 * max(1.0, period):
            raise InputError(f"box: the stored strain {strain} implies tilt factor {out.tilt_factor:.8g}, the file "
                             f"has xz = {xz:.8g}: a damaged or edited frame (give strain and tilt that agree)")
        return out

    def gsd_box(self) -> list[float]:
        return [self.lx, self.ly, self.lz, 0.0, self.tilt_factor, 0.0]

    def with_strain(self, strain: float) -> "LeesEdwardsBox":
        return LeesEdwardsBox(self.lx, self.ly, self.lz, strain)

    # ------------------------------------------------------------------ images
    def wrap(self, positions: np.ndarray, velocities: np.ndarray | None = None, shear_rate: float = 0.0):
        """Wrap positions into ``[0, L)`` (in place); crossing a z face shifts x and, if given, v_x."""
        k = np.floor(positions[:, 2] / self.lz)
        positions[:, 2] -= k * self.lz
        positions[:, 0] -= k * self.shift
        if velocities is not None:
            velocities[:, 0] -= k * shear_rate * self.lz
        positions[:, 0] -= self.lx * np.floor(positions[:, 0] / self.lx)
        positions[:, 1] -= self.ly * np.floor(positions[:, 1] / self.ly)
        # round-off can leave exactly L
        for dim, length in enumerate((self.lx, self.ly, self.lz)):
            positions[positions[:, dim] >= length, dim] -= length
        return positions

    def minimum_image(self, d: np.ndarray, dv: np.ndarray | None = None, shear_rate: float = 0.0):
        """Minimum image of separations ``d`` (…, 3), in place; also corrects relative velocities ``dv``."""
        k = np.round(d[..., 2] / self.lz)
        d[..., 2] -= k * self.lz
        d[..., 0] -= k * self.shift
        if dv is not None:
            dv[..., 0] -= k * shear_rate * self.lz
        d[..., 0] -= self.lx * np.round(d[..., 0] / self.lx)
        d[..., 1] -= self.ly * np.round(d[..., 1] / self.ly)
        return d

    def affine_velocity(self, positions: np.ndarray, shear_rate: float) -> np.ndarray:
        """u∞(r) = γ̇ (z − z_lo) x̂ for internal positions (z_lo = 0)."""
        u = np.zeros_like(positions)
        u[:, 0] = shear_rate * positions[:, 2]
        return u

    # ------------------------------------------------------------------ conventions
    def to_gsd_positions(self, positions: np.ndarray) -> np.ndarray:
        """Internal ``[0, L)`` positions → HOOMD positions ``r = Σ (s_i − ½) a_i`` (box centred at 0)."""
        pos = np.asarray(positions, dtype=np.float64)
        s_z = pos[:, 2] / self.lz
        s_x = (pos[:, 0] - self.shift * s_z) / self.lx
        s_x -= np.floor(s_x)  # inside the tilted cell, as OVITO and freud expect
        out = np.empty_like(pos)
        out[:, 0] = (s_x - 0.5) * self.lx + (s_z - 0.5) * self.shift
        out[:, 1] = pos[:, 1] - 0.5 * self.ly
        out[:, 2] = (s_z - 0.5) * self.lz
        return out

    def from_gsd_positions(self, positions: np.ndarray, tilt_factor: float | None = None) -> np.ndarray:
        """HOOMD (centred) positions → internal positions, wrapped into ``[0, L)``; ``tilt_factor``: the file's xz
        when it is not the reduced one (the cell's centre, and so the offset, depends on it)."""
        shift = self.shift if tilt_factor is None else tilt_factor * self.lz
        out = np.array(positions, dtype=np.float64, copy=True)
        out[:, 0] += 0.5 * self.lx + 0.5 * shift
        out[:, 1] += 0.5 * self.ly
        out[:, 2] += 0.5 * self.lz
        return self.wrap(out)

    def __repr__(self) -> str:
        return (
            f"LeesEdwardsBox(lx={self.lx:.6g}, ly={self.ly:.6g}, lz={self.lz:.6g}, strain={self.strain:.6g}; "
            f"GSD tilt factor xz={self.tilt_factor:.6g} = shift/Lz, LAMMPS xz={self.lammps_tilt:.6g} (length))"
        )
