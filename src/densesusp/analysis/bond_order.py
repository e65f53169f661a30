"""Bond-orientational order in layers: per-particle ψ6 and ψ4, ψ6(z), ordered fraction, coarse-graining.

For particle a with in-layer neighbours b (layer-mates: ``|z_a − z_b| < layer_tolerance`` under the z
minimum image; xy separations under the Lees–Edwards minimum image),

    ψ_k^a = | (1/N_n) Σ_b exp(i k θ_ab) |²,        θ_ab = atan2(y_ab, x_ab)

(the paper's squared modulus, following Qi 2006; freud's Hexatic returns the complex value). Neighbour sets:

- ``mode="nearest"`` (default, the paper's wording): the N_n nearest layer-mates in xy distance, N_n = 6 for
  ψ6 and 4 for ψ4 (ties broken by index);
- ``mode="cutoff"``: all layer-mates with ``r_xy < r_cut`` (default 1.3 d, the first minimum of the in-layer
  g), the same set for both; only this set gives exactly ψ4 = 0 on a triangular and ψ6 = 0 on a square layer.

Derived: ψ6(z) = mean of ψ6^a over particles with ``|z_a − z| ≤ slice_half_width`` (slice width 2 d); the
ordered fraction = fraction with ψ6 > ``ordered_threshold`` (0.6); coarse-grained ψ̄_k^a = mean of ψ_k over a
and its first-shell layer-mates (``r_xy < r_cut``). A particle without layer-mates has ψ = 0.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import Compute, Result, computed, neighbor_bonds
from .neighbors import layer_pairs, slice_average


def _rank_within_groups(i_sorted: np.ndarray) -> np.ndarray:
    """0, 1, 2 … within runs of equal values of a sorted array."""
    n = len(i_sorted)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    start = np.r_[0, np.flatnonzero(np.diff(i_sorted)) + 1]
    first = np.repeat(start, np.diff(np.r_[start, n]))
    return np.arange(n) - first


def psi_k(i: np.ndarray, dx: np.ndarray, dy: np.ndarray, k: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """ψ_k = |mean_b exp(ikθ)|² per particle from bonds (i, dx, dy); returns (ψ_k, number of bonds)."""
    theta = np.arctan2(dy, dx)
    nb = np.bincount(i, minlength=n).astype(np.float64)
    re = np.bincount(i, weights=np.cos(k * theta), minlength=n)
    im = np.bincount(i, weights=np.sin(k * theta), minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        psi = np.where(nb > 0, (re * re + im * im) / np.maximum(nb, 1) ** 2, 0.0)
    return psi, nb.astype(np.int64)


class LayerBondOrder(Compute):
    """ψ6 and ψ4 in layers (see module docstring for the equations).

    Parameters
    ----------
    layer_tolerance: layer-mate criterion |Δz| < layer_tolerance (d), default 0.45 (paper's results; methods 0.4).
    mode: ``"nearest"`` (N_n nearest layer-mates) or ``"cutoff"`` (all layer-mates with r_xy < r_cut).
    n_neighbors: (N_n for ψ6, N_n for ψ4) in nearest mode.
    r_cut: first-shell radius in the xy plane (d): the cutoff set, and the coarse-graining shell.
    ordered_threshold: ψ6 above which a particle counts as ordered.
    slice_half_width: half the slice width of ψ6(z) (d).
    z_step: spacing of the ψ6(z) profile points (d).
    """

    psi6 = Result("Per-particle ψ6 = |⟨e^{6iθ}⟩|² (N).")
    psi4 = Result("Per-particle ψ4 = |⟨e^{4iθ}⟩|² (N).")
    n_bonds6 = Result("Bonds entering ψ6 per particle.")
    n_bonds4 = Result("Bonds entering ψ4 per particle.")
    psi6_coarse = Result("ψ6 averaged over the particle and its first-shell layer-mates.")
    psi4_coarse = Result("ψ4 averaged over the particle and its first-shell layer-mates.")
    shell_count = Result("Number of layer-mates with r_xy < r_cut (the in-layer coordination).")
    shell_pairs = Result("The first-shell layer-mate pairs (a PairList, both directions): the coarse-graining shell.")
    z = Result("Centres of the ψ(z) slices.")
    psi6_z = Result("ψ6(z): mean over |z_i − z| ≤ slice_half_width.")
    psi4_z = Result("ψ4(z): mean over |z_i − z| ≤ slice_half_width.")
    slice_count = Result("Particles in each ψ(z) slice.")

    def __init__(self, layer_tolerance: float = 0.45, mode: str = "nearest", n_neighbors=(6, 4), r_cut: float = 1.3,
                 ordered_threshold: float = 0.6, slice_half_width: float = 1.0, z_step: float = 0.1):
        if mode not in ("nearest", "cutoff"):
            raise InputError(f"LayerBondOrder: mode = {mode!r} is not allowed: 'nearest' or 'cutoff'")
        if layer_tolerance <= 0:
            raise InputError(f"LayerBondOrder: layer_tolerance = {layer_tolerance} is not allowed: a number > 0")
        self.layer_tolerance = float(layer_tolerance)
        self.mode = mode
        self.n_neighbors = tuple(int(x) for x in n_neighbors)
        self.r_cut = float(r_cut)
        self.ordered_threshold = float(ordered_threshold)
        self.slice_half_width = float(slice_half_width)
        self.z_step = float(z_step)

    def _nearest_bonds(self, frame, n_max: int):
        """The n_max nearest layer-mates of every particle (fewer if the layer has fewer), sorted by r_xy."""
        n = frame.n
        box = frame.box
        r_limit = 0.5 * min(box.lx, box.ly) * 0.999
        r_search = min(2.0, r_limit)
        query = np.arange(n, dtype=np.int64)
        chunks = []
        while len(query):
            pl = layer_pairs(frame, r_search, self.layer_tolerance, query=query)
            counts = np.bincount(pl.i, minlength=n)[query]
            done = (counts >= n_max) | (r_search >= r_limit)
            keep = np.isin(pl.i, query[done]) if not done.all() else slice(None)
            chunks.append((pl.i[keep], pl.d[keep]))
            query = query[~done]
            r_search = min(1.6 * r_search, r_limit)
        i = np.concatenate([c[0] for c in chunks])
        d = np.concatenate([c[1] for c in chunks])
        rxy2 = d[:, 0] ** 2 + d[:, 1] ** 2
        order = np.lexsort((rxy2, i))
        i, d = i[order], d[order]
        rank = _rank_within_groups(i)
        sel = rank < n_max
        return i[sel], d[sel], rank[sel]

    def _compute(self, frame, neighbors=None) -> None:
        """``neighbors`` (as freud's Hexatic takes them: a NeighborList, query arguments or (Nb, 2) pairs) replaces
        the layer-mate bonds of ψ6 and ψ4; the angles are those of the xy parts of the Lees–Edwards minimum-image
        bond vectors (float64). The coarse-graining shell stays the layer-mates within r_cut."""
        n = frame.n
        shell = layer_pairs(frame, self.r_cut, self.layer_tolerance)
        if neighbors is not None:
            i, j = neighbor_bonds(frame, neighbors, "LayerBondOrder")
            d = frame.box.minimum_image(frame.positions[j] - frame.positions[i])
            psi6, nb6 = psi_k(i, d[:, 0], d[:, 1], 6, n)
            psi4, nb4 = psi_k(i, d[:, 0], d[:, 1], 4, n)
        elif self.mode == "cutoff":
            psi6, nb6 = psi_k(shell.i, shell.d[:, 0], shell.d[:, 1], 6, n)
            psi4, nb4 = psi_k(shell.i, shell.d[:, 0], shell.d[:, 1], 4, n)
        else:
            n6, n4 = self.n_neighbors
            i, d, rank = self._nearest_bonds(frame, max(n6, n4))
            s6, s4 = rank < n6, rank < n4
            psi6, nb6 = psi_k(i[s6], d[s6, 0], d[s6, 1], 6, n)
            psi4, nb4 = psi_k(i[s4], d[s4, 0], d[s4, 1], 4, n)
        self.psi6, self.psi4, self.n_bonds6, self.n_bonds4 = psi6, psi4, nb6, nb4
        # coarse-graining over the particle and its first shell of layer-mates
        cnt = np.bincount(shell.i, minlength=n) + 1.0
        self.psi6_coarse = (psi6 + np.bincount(shell.i, weights=psi6[shell.j], minlength=n)) / cnt
        self.psi4_coarse = (psi4 + np.bincount(shell.i, weights=psi4[shell.j], minlength=n)) / cnt
        self.shell_count = cnt.astype(np.int64) - 1
        self.shell_pairs = shell
        lz = frame.box.lz
        nz = max(1, int(round(lz / self.z_step)))
        self.z = (np.arange(nz) + 0.5) * lz / nz
        self.psi6_z, self.slice_count = slice_average(frame.positions[:, 2], psi6, lz, self.z, self.slice_half_width)
        self.psi4_z, _ = slice_average(frame.positions[:, 2], psi4, lz, self.z, self.slice_half_width)

    @computed
    def ordered(self) -> np.ndarray:
        """Mask ψ6 > ordered_threshold."""
        return self.psi6 > self.ordered_threshold

    @computed
    def ordered_fraction(self) -> float:
        return float(np.mean(self.ordered))

    @computed
    def mean_psi6(self) -> float:
        return float(np.mean(self.psi6))

    @computed
    def mean_psi4(self) -> float:
        return float(np.mean(self.psi4))
