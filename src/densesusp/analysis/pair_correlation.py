"""Pair correlations: in-layer g(r_xy, z), the 3D g(r), and the partial g_αβ(r) of a mixture.

In-layer (MODEL.md, Observables): for particle i with n_i layer-mates (``|z_j − z_i| < layer_tolerance``, z
minimum image) in the whole box,

    g_i(r) = (Lx Ly / (2π r r_bin n_i)) Σ_{j layer-mate of i} H(r_bin/2 − |r − r_xy^ij|)
    g(r, z) = ⟨ g_i(r) ⟩ over i with |z_i − z| ≤ slice_half_width (slice width 2 d),

r_xy^ij the xy distance under the Lees–Edwards minimum image, r_bin = 0.05 d. It tends to 1 at large r and is 1
for an ideal gas (the paper's own normalisation tends to ≈ 0.45). 2π r r_bin is the exact annulus area of a bin.

3D: freud.density.RDF on the triclinic freud box (tilt xz = shift/Lz), g(r) → 1, over whole bins of the width
asked for; an r_max beyond what the box allows is refused (or, with ``clamp=True``, lowered with a note), never
cut silently.

Partial (species α, β of :attr:`Frame.species`: one per size, or the file's types), over the float64 Lees–Edwards
pair search of analysis/neighbors.py:

    g_αβ(r) = n_αβ(r) V / (N_α (N_β − δ_αβ) V_shell(r)),   V_shell = (4/3)π (r_hi³ − r_lo³)

n_αβ(r) the ordered pairs (i ∈ α, j ∈ β, i ≠ j) in the bin, so g_αβ = g_βα, every g_αβ → 1 for points placed at
random (exactly, in expectation), and Σ_αβ x_α x_β g_αβ (x_α = N_α / N) is the total g(r) up to the (N − 1)/N
of the self-pairs.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import Compute, Result, freud_neighbors
from .neighbors import layer_mate_counts, layer_pairs, sphere_pairs


class InLayerRDF(Compute):
    """g(r_xy, z) within layers.

    Parameters
    ----------
    r_max: largest r_xy (d), below min(Lx, Ly)/2.
    bin_width: r_bin (d), default 0.05.
    layer_tolerance: layer-mate criterion |Δz| < layer_tolerance (d).
    z_centers: slice centres; default ``n = max(1, floor(Lz/2))`` equally spaced slices (spacing ≈ 2 d).
    slice_half_width: half the slice width (d), default 1.
    chunk: particles per neighbour query (bounds memory).
    """

    r = Result("Bin centres r_xy (d).")
    z = Result("Slice centres (d).")
    gr = Result("g(r_xy, z): shape (n_slices, n_bins); NaN rows for empty slices.")
    gr_all = Result("g(r_xy) averaged over all particles.")
    slice_count = Result("Particles in each slice.")
    mean_layer_mates = Result("Mean number of layer-mates per particle.")

    def __init__(self, r_max: float = 5.0, bin_width: float = 0.05, layer_tolerance: float = 0.45, z_centers=None,
                 slice_half_width: float = 1.0, chunk: int = 20000):
        self.r_max = float(r_max)
        self.bin_width = float(bin_width)
        self.layer_tolerance = float(layer_tolerance)
        self.z_centers = None if z_centers is None else np.asarray(z_centers, dtype=float)
        self.slice_half_width = float(slice_half_width)
        self.chunk = int(chunk)

    def plot(self, ax=None, slices: int = 4, spacing: float = 2.0):
        """Draw g(r_xy) of ``slices`` heights (each shifted up by ``spacing``) and of all slices (shifted down by
        ``spacing``) on ``ax`` (new axes when None); returns the axes."""
        gr, z = self.gr, self.z
        ax = self._axes(ax)
        picks = np.linspace(0, len(z) - 1, min(slices, len(z))).astype(int)
        for k, idx in enumerate(picks):
            ax.plot(self.r, np.asarray(gr[idx]) + spacing * k, label=f"z = {z[idx]:.1f} (offset {spacing * k:g})")
        ax.plot(self.r, np.asarray(self.gr_all) - spacing, color="k", lw=1, label=f"all slices (offset −{spacing:g})")
        ax.set_xlabel("r_xy / d")
        ax.set_ylabel("g(r_xy, z)")
        return ax

    def _compute(self, frame) -> None:
        box = frame.box
        n = frame.n
        nbins = int(round(self.r_max / self.bin_width))
        edges = np.arange(nbins + 1) * self.bin_width
        self.r = r = 0.5 * (edges[1:] + edges[:-1])
        z = frame.positions[:, 2]
        nmates = layer_mate_counts(z, box.lz, self.layer_tolerance)
        centers = self.z_centers
        if centers is None:
            ns = max(1, int(np.floor(box.lz / 2.0)))
            centers = (np.arange(ns) + 0.5) * box.lz / ns
        self.z = centers
        # slice membership (z minimum image)
        dzc = z[None, :] - centers[:, None]
        dzc -= box.lz * np.round(dzc / box.lz)
        member = np.abs(dzc) <= self.slice_half_width  # (n_slices, N)
        weight = np.where(nmates > 0, box.lx * box.ly / np.maximum(nmates, 1), 0.0)
        acc = np.zeros((len(centers), nbins))
        acc_all = np.zeros(nbins)
        for start in range(0, n, self.chunk):
            query = np.arange(start, min(n, start + self.chunk), dtype=np.int64)
            pl = layer_pairs(frame, self.r_max, self.layer_tolerance, query=query)
            b = (pl.r_xy / self.bin_width).astype(np.int64)
            ok = b < nbins
            local = pl.i[ok] - start
            hist = np.bincount(local * nbins + b[ok], weights=weight[pl.i[ok]],
                               minlength=len(query) * nbins).reshape(len(query), nbins)
            acc += member[:, query].astype(np.float64) @ hist
            acc_all += hist.sum(axis=0)
        area = 2 * np.pi * r * self.bin_width
        count = member.sum(axis=1)
        self.slice_count = count
        with np.errstate(invalid="ignore", divide="ignore"):
            self.gr = acc / area[None, :] / count[:, None]
        self.gr_all = acc_all / area / n
        self.mean_layer_mates = float(nmates.mean())


class RDF3D(Compute):
    """3D radial distribution function g(r) via freud.density.RDF on the triclinic freud box.

    Parameters
    ----------
    r_max: largest r (d); at most :meth:`largest_r_max` of the box (below half the shortest distance between the
        box's faces): a larger one is refused, or with ``clamp=True`` lowered to the last whole bin below that
        limit, and ``note`` says so.
    bin_width: the bin width (d), kept exactly: r_max used = a whole number of bins.
    clamp: lower a too large r_max instead of refusing it.

    ``compute(system, neighbors=None)``: freud's ``neighbors`` (a NeighborList, a dict of query arguments, or an
    (Nb, 2) array of pairs) replaces the default all-pairs-within-r_max query.
    """

    r = Result("Bin centres (d).")
    gr = Result("g(r), → 1 at large r (freud's normalisation: N_query (N − 1)/V per shell).")
    r_max_used = Result("The r_max of the histogram (d): r_max, or the clamped value.")
    note = Result("Empty, or the one line saying r_max was clamped (clamp=True).")

    def __init__(self, r_max: float = 5.0, bin_width: float = 0.05, clamp: bool = False):
        if not (r_max > 0 and bin_width > 0 and bin_width <= r_max):
            raise InputError(f"RDF3D: need 0 < bin_width <= r_max, got r_max = {r_max!r}, bin_width = {bin_width!r}")
        self.r_max = float(r_max)
        self.bin_width = float(bin_width)
        self.clamp = bool(clamp)

    @staticmethod
    def largest_r_max(box) -> float:
        """The largest r_max freud accepts for ``box`` (a LeesEdwardsBox): just below half the shortest
        distance between opposite faces of the tilted box."""
        return 0.4999 * min(box.lx, box.ly, box.lz) / float(np.sqrt(1 + box.tilt_factor**2))

    def plot(self, ax=None):
        """Draw g(r) and the ideal-gas line g = 1 on ``ax`` (new axes when None); returns the axes."""
        gr = self.gr
        ax = self._axes(ax)
        ax.plot(self.r, gr, color="C0", lw=1.3)
        ax.axhline(1.0, color="k", lw=0.5)
        ax.set_xlabel("r / d")
        ax.set_ylabel("g(r)")
        return ax

    def _compute(self, frame, neighbors=None) -> None:
        import freud

        limit = self.largest_r_max(frame.box)
        nbins = int(round(self.r_max / self.bin_width))
        note = ""
        if nbins * self.bin_width > limit:
            if not self.clamp:
                raise InputError(f"RDF3D: r_max = {self.r_max:g} is more than this box allows, {limit:.4g} d "
                                 f"(half the shortest face distance of the {frame.box.lx:.4g} × {frame.box.ly:.4g} × "
                                 f"{frame.box.lz:.4g} box at tilt {frame.box.tilt_factor:.3g}): pass "
                                 f"r_max <= {limit:.4g}, or clamp=True")
            nbins = int(np.floor(limit / self.bin_width))
            note = (f"RDF3D: r_max {self.r_max:g} d lowered to {nbins * self.bin_width:.4g} d, the last whole "
                    f"{self.bin_width:g}-bin below the box's limit {limit:.4g} d")
        if nbins < 1:
            raise InputError(f"RDF3D: the box allows r_max <= {limit:.4g} d, less than one bin of {self.bin_width:g}")
        rdf = freud.density.RDF(bins=nbins, r_max=nbins * self.bin_width)
        nb = None if neighbors is None else freud_neighbors(frame, neighbors, "RDF3D")
        rdf.compute(frame.aabb_query(), neighbors=nb, reset=True)
        self.r = np.asarray(rdf.bin_centers, dtype=float)
        self.gr = np.asarray(rdf.rdf, dtype=float)
        self.r_max_used = nbins * self.bin_width
        self.note = note


class PartialRDF(Compute):
    """The partial g_αβ(r) of each pair of species (module docstring).

    Parameters
    ----------
    r_max: largest r (d), below half the shortest box length.
    bin_width: the bin width (d), default 0.05.
    chunk: particles per neighbour query (bounds memory).

    ``compute(system, species=None)``: ``species`` (N integers) replaces the frame's own kinds.
    """

    r = Result("Bin centres (d).")
    species = Result("The species' names (the frame's types, or one per size: 'A' the smallest).")
    counts = Result("N_α, the particles of each species.")
    gr = Result("g_αβ(r): shape (n_species, n_species, n_bins), symmetric in α, β.")

    def __init__(self, r_max: float = 5.0, bin_width: float = 0.05, chunk: int = 20000):
        if not (r_max > 0 and bin_width > 0 and bin_width <= r_max):
            raise InputError(f"PartialRDF: need 0 < bin_width <= r_max, got r_max = {r_max!r}, bin_width = "
                             f"{bin_width!r}")
        self.r_max, self.bin_width, self.chunk = float(r_max), float(bin_width), int(chunk)

    def pair(self, a: str, b: str) -> np.ndarray:
        """g_ab(r) of the species named ``a`` and ``b``."""
        names = list(self.species)
        for name in (a, b):
            if name not in names:
                raise InputError(f"PartialRDF.pair: species {name!r} is not one of {names}")
        return self.gr[names.index(a), names.index(b)]

    def plot(self, ax=None):
        """Draw every g_αβ(r) (α <= β) and the line g = 1 on ``ax`` (new axes when None); returns the axes."""
        gr, names = self.gr, self.species
        ax = self._axes(ax)
        for a in range(len(names)):
            for b in range(a, len(names)):
                ax.plot(self.r, gr[a, b], lw=1.2, label=f"{names[a]}{names[b]}")
        ax.axhline(1.0, color="k", lw=0.5)
        ax.set_xlabel("r / d")
        ax.set_ylabel("g_αβ(r)")
        ax.legend()
        return ax

    def _compute(self, frame, species=None) -> None:
        half = 0.5 * min(frame.box.lx, frame.box.ly, frame.box.lz)
        nbins = int(round(self.r_max / self.bin_width))
        r_max = nbins * self.bin_width
        if r_max >= half:
            raise InputError(f"PartialRDF: r_max = {self.r_max:g} d is not allowed: below half the shortest box "
                             f"length ({half:.4g} d)")
        if species is None:
            names, kind = frame.species
        else:
            kind = np.asarray(species, dtype=np.int64).reshape(-1)
            if len(kind) != frame.n or (len(kind) and kind.min() < 0):
                raise InputError(f"PartialRDF.compute: species must be {frame.n} integers >= 0 (one per particle)")
            names = [str(k) for k in range(int(kind.max()) + 1 if len(kind) else 1)]
        k = len(names)
        hist = np.zeros(k * k * nbins)
        for start in range(0, frame.n, self.chunk):
            query = np.arange(start, min(frame.n, start + self.chunk), dtype=np.int64)
            pl = sphere_pairs(frame, r_max, query=query)
            b = (pl.r / self.bin_width).astype(np.int64)
            ok = b < nbins
            flat = (kind[pl.i[ok]] * k + kind[pl.j[ok]]) * nbins + b[ok]
            hist += np.bincount(flat, minlength=k * k * nbins)
        counts = np.bincount(kind, minlength=k).astype(np.float64)
        edges = np.arange(nbins + 1) * self.bin_width
        shell = (4.0 / 3.0) * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
        pairs = counts[:, None] * (counts[None, :] - np.eye(k)) / frame.box.volume
        with np.errstate(invalid="ignore", divide="ignore"):
            self.gr = hist.reshape(k, k, nbins) / (pairs[:, :, None] * shell[None, None, :])
        self.r = 0.5 * (edges[1:] + edges[:-1])
        self.species = list(names)
        self.counts = counts.astype(np.int64)
