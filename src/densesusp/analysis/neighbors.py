"""Neighbour search under Lees–Edwards images, in float64 (numba cell list), and slice helpers.

:func:`pairs` finds every ordered pair (i, j), i ≠ j, whose Lees–Edwards minimum-image separation
``d_ij = r_j − r_i`` (z first: ``k = round(d_z/Lz)``, ``d_z −= k Lz``, ``d_x −= k·shift``; then x and y)
satisfies either a sphere criterion ``|d| < r`` or a layer (cylinder) criterion ``|d_z| < dz_max`` and
``d_x² + d_y² < r_xy²`` (strict, as everywhere in MODEL.md). Particles are binned in a cell grid of the
*internal* box ``[0, L)``; a cell row reached across a z face is searched at x positions shifted by the
image's ``k·shift``, so the search is exact for any strain. Cutoffs must be below half the box length in
each direction (the minimum image is then unique).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..box import LeesEdwardsBox
from ..errors import InputError


@dataclass
class PairList:
    """Ordered pairs: ``i``, ``j`` (int64) and the minimum-image separation ``d = r_j − r_i`` (float64)."""

    i: np.ndarray
    j: np.ndarray
    d: np.ndarray

    def __len__(self) -> int:
        return len(self.i)

    @property
    def r(self) -> np.ndarray:
        return np.sqrt(np.einsum("ij,ij->i", self.d, self.d))

    @property
    def r_xy(self) -> np.ndarray:
        return np.hypot(self.d[:, 0], self.d[:, 1])


@numba.njit(cache=True)
def _fdiv(a, b):
    return int(np.floor(a / b))


@numba.njit(cache=True)
def _visit(i, pos, spos, lx, ly, lz, shift, nc, cs, cell_start, cell_members, rx, ry, rz, r2, cyl,
           out_j, out_d, offset, write):
    """Count (write=False) or store the neighbours of particle i; returns the count."""
    nx, ny, nz = nc[0], nc[1], nc[2]
    xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
    izlo = _fdiv(zi - rz, cs[2])
    izhi = _fdiv(zi + rz, cs[2])
    all_z = izhi - izlo + 1 >= nz
    if all_z:
        izlo, izhi = 0, nz - 1
    count = 0
    for jz in range(izlo, izhi + 1):
        k = jz // nz
        jzw = jz - k * nz
        if all_z:
            ixlo, ixhi = 0, nx - 1
        else:
            xc = xi - k * shift
            ixlo = _fdiv(xc - rx, cs[0])
            ixhi = _fdiv(xc + rx, cs[0])
            if ixhi - ixlo + 1 >= nx:
                ixlo, ixhi = 0, nx - 1
        iylo = _fdiv(yi - ry, cs[1])
        iyhi = _fdiv(yi + ry, cs[1])
        if iyhi - iylo + 1 >= ny:
            iylo, iyhi = 0, ny - 1
        for jx in range(ixlo, ixhi + 1):
            jxw = jx % nx
            for jy in range(iylo, iyhi + 1):
                jyw = jy % ny
                c = (jxw * ny + jyw) * nz + jzw
                for p in range(cell_start[c], cell_start[c + 1]):
                    j = cell_members[p]
                    if j == i:
                        continue
                    dx = spos[p, 0] - xi
                    dy = spos[p, 1] - yi
                    dz = spos[p, 2] - zi
                    kk = np.round(dz / lz)
                    dz -= kk * lz
                    dx -= kk * shift
                    dx -= lx * np.round(dx / lx)
                    dy -= ly * np.round(dy / ly)
                    if cyl:
                        if abs(dz) >= rz or dx * dx + dy * dy >= r2:
                            continue
                    else:
                        if dx * dx + dy * dy + dz * dz >= r2:
                            continue
                    if write:
                        out_j[offset + count] = j
                        out_d[offset + count, 0] = dx
                        out_d[offset + count, 1] = dy
                        out_d[offset + count, 2] = dz
                    count += 1
    return count


@numba.njit(parallel=True, cache=True)
def _count_all(query, pos, spos, lx, ly, lz, shift, nc, cs, cell_start, cell_members, rx, ry, rz, r2, cyl):
    counts = np.zeros(len(query), dtype=np.int64)
    dummy_j = np.zeros(1, dtype=np.int64)
    dummy_d = np.zeros((1, 3))
    for q in numba.prange(len(query)):
        counts[q] = _visit(query[q], pos, spos, lx, ly, lz, shift, nc, cs, cell_start, cell_members, rx, ry, rz, r2,
                           cyl, dummy_j, dummy_d, 0, False)
    return counts


@numba.njit(parallel=True, cache=True)
def _fill_all(query, offsets, pos, spos, lx, ly, lz, shift, nc, cs, cell_start, cell_members, rx, ry, rz, r2, cyl,
              out_j, out_d):
    for q in numba.prange(len(query)):
        _visit(query[q], pos, spos, lx, ly, lz, shift, nc, cs, cell_start, cell_members, rx, ry, rz, r2, cyl,
               out_j, out_d, offsets[q], True)


class CellList:
    """A cell list of a frame's internal positions, reused for several queries."""

    def __init__(self, positions: np.ndarray, box: LeesEdwardsBox, cell_size=1.0, max_cells: int | None = None):
        self.pos = np.ascontiguousarray(positions, dtype=np.float64)
        self.box = box
        n = len(self.pos)
        lengths = box.lengths
        cell_size = np.broadcast_to(np.asarray(cell_size, dtype=float), (3,))
        nc = np.maximum(1, np.floor(lengths / cell_size)).astype(np.int64)
        max_cells = max_cells or max(27, 2 * n)
        while np.prod(nc) > max_cells:
            nc = np.maximum(1, nc // 2)
        self.nc = nc
        self.cs = lengths / nc
        idx = np.minimum((self.pos / self.cs).astype(np.int64), nc - 1)
        idx = np.maximum(idx, 0)
        lin = (idx[:, 0] * nc[1] + idx[:, 1]) * nc[2] + idx[:, 2]
        self.cell_members = np.argsort(lin, kind="stable").astype(np.int64)
        counts = np.bincount(lin, minlength=int(np.prod(nc)))
        self.cell_start = np.zeros(len(counts) + 1, dtype=np.int64)
        np.cumsum(counts, out=self.cell_start[1:])
        self.spos = np.ascontiguousarray(self.pos[self.cell_members])

    def _args(self, rx, ry, rz, r2, cyl):
        b = self.box
        for r, length, name in ((rx, b.lx, "x"), (ry, b.ly, "y"), (rz, b.lz, "z")):
            if r > 0.5 * length:
                raise InputError(f"neighbour cutoff {r} exceeds half the box length L{name}/2 = {0.5 * length}: "
                                 "give a cutoff <= half the box (or a larger system)")
        return (self.pos, self.spos, float(b.lx), float(b.ly), float(b.lz), float(b.shift), self.nc, self.cs,
                self.cell_start, self.cell_members, float(rx), float(ry), float(rz), float(r2), bool(cyl))

    def _query_args(self, r=None, r_xy=None, dz_max=None):
        if r is not None:
            return r, r, r, r * r, False
        if r_xy is None or dz_max is None:
            raise InputError("neighbour query: give r (sphere) or both r_xy and dz_max (layer)")
        return r_xy, r_xy, dz_max, r_xy * r_xy, True

    def counts(self, r=None, *, r_xy=None, dz_max=None, query=None) -> np.ndarray:
        """Number of neighbours (self excluded) of each query particle (default all)."""
        query = np.arange(len(self.pos), dtype=np.int64) if query is None else np.asarray(query, dtype=np.int64)
        return _count_all(query, *self._args(*self._query_args(r, r_xy, dz_max)))

    def pairs(self, r=None, *, r_xy=None, dz_max=None, query=None) -> PairList:
        """All ordered pairs (i in query, j any, i ≠ j) within the cutoff, grouped by i in query order."""
        query = np.arange(len(self.pos), dtype=np.int64) if query is None else np.asarray(query, dtype=np.int64)
        args = self._args(*self._query_args(r, r_xy, dz_max))
        counts = _count_all(query, *args)
        offsets = np.zeros(len(query), dtype=np.int64)
        np.cumsum(counts[:-1], out=offsets[1:])
        total = int(counts.sum())
        out_j = np.empty(total, dtype=np.int64)
        out_d = np.empty((total, 3))
        _fill_all(query, offsets, *args, out_j, out_d)
        return PairList(np.repeat(query, counts), out_j, out_d)


def cell_list(frame, cell_size=1.0) -> CellList:
    """A cached :class:`CellList` of a frame (``cell_size`` a scalar or per-axis triple)."""
    key = ("cells", tuple(np.broadcast_to(np.asarray(cell_size, dtype=float), (3,))))
    return frame.cached(key, lambda: CellList(frame.positions, frame.box, cell_size))


# ---------------------------------------------------------------------- z helpers
def sphere_cells(r: float):
    """Cell size suited to a sphere query of radius r."""
    return max(0.5 * r, 0.5)


def layer_cells(r_xy: float, dz_max: float):
    """Cell sizes suited to a layer (cylinder) query."""
    return (max(0.5 * r_xy, 0.5), max(0.5 * r_xy, 0.5), max(dz_max, 0.25))


def sphere_pairs(frame, r: float, query=None) -> PairList:
    return cell_list(frame, sphere_cells(r)).pairs(r, query=query)


def sphere_counts(frame, r: float, query=None) -> np.ndarray:
    return cell_list(frame, sphere_cells(r)).counts(r, query=query)


def layer_pairs(frame, r_xy: float, dz_max: float, query=None) -> PairList:
    return cell_list(frame, layer_cells(r_xy, dz_max)).pairs(r_xy=r_xy, dz_max=dz_max, query=query)


def layer_mate_counts(z: np.ndarray, lz: float, dz_max: float) -> np.ndarray:
    """For each particle, the number of others j with ``|z_j − z_i| < dz_max`` (z minimum image)."""
    if dz_max > 0.5 * lz:
        raise InputError(f"layer tolerance {dz_max} is not allowed: at most Lz/2 = {0.5 * lz}")
    zs = np.sort(z)
    ext = np.concatenate([zs - lz, zs, zs + lz])
    hi = np.searchsorted(ext, z + dz_max, side="left")  # strictly below z + dz
    lo = np.searchsorted(ext, z - dz_max, side="right")  # strictly above z - dz
    return (hi - lo - 1).astype(np.int64)


def slice_average(z: np.ndarray, values: np.ndarray, lz: float, centers: np.ndarray, half_width: float = 1.0):
    """Mean of ``values`` over particles with ``|z_i − c| ≤ half_width`` (z minimum image) for each centre c.

    Returns ``(mean, count)``; the mean is NaN in an empty slice.
    """
    if half_width > 0.5 * lz:
        raise InputError(f"slice half width {half_width} is not allowed: at most Lz/2 = {0.5 * lz}")
    order = np.argsort(z)
    zs = z[order]
    vs = np.asarray(values, dtype=np.float64)[order]
    ext_z = np.concatenate([zs - lz, zs, zs + lz])
    csum = np.concatenate([[0.0], np.cumsum(np.concatenate([vs, vs, vs]))])
    centers = np.asarray(centers, dtype=np.float64)
    lo = np.searchsorted(ext_z, centers - half_width, side="left")
    hi = np.searchsorted(ext_z, centers + half_width, side="right")
    count = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (csum[hi] - csum[lo]) / count
    return np.where(count > 0, mean, np.nan), count
