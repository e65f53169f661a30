"""Ordered and defect domains in layers: hexagonal and square-lattice clusters, their size, shape and span.

The paper's ordered state is hexagonal layers with "elongated domains of enhanced ψ4" (square-lattice defect
chains) that "do not encompass entire layers". This makes the statement measurable.

Members of a kind: particles whose coarse-grained order parameter (:class:`LayerBondOrder`: ψ̄_k = mean of ψ_k
over the particle and its first-shell layer-mates) exceeds the kind's threshold,

    hexagonal: ψ̄6 > hex_threshold (0.6, the paper's ordered threshold),
    square:    ψ̄4 > square_threshold (0.3) and ψ̄4 > ψ̄6 (the square order wins).

A perfect triangular layer has ψ6 = 1 and ψ4 ≤ 0.25 (nearest-4 mode), a perfect square one ψ4 = 1 and ψ6 ≤ 0.11.
A liquid is neither: at φ = 0.54, 8 % of its particles pass the square test (N = 2048, γ̇ = 10, strain 2) in
small domains, against 2 % in the ordered state there, so square numbers are to be read beside the liquid's.

Domains are the connected components of the members under first-shell layer-mate bonds (r_xy < r_cut,
|Δz| < layer_tolerance, both ends members of the kind), counted from ``min_size`` particles.

Span. As in :mod:`.contacts`: every bond carries its Lees–Edwards lattice image, a spanning tree gives each member
an image u_i, and a domain spans the box along a1 = (Lx, 0, 0) (flow, x), a2 = (0, Ly, 0) (vorticity, y) or
a3 = (γLz, 0, Lz) iff one of its cycles winds that way. A domain that spans x or y runs across its whole layer.

Shape (domains that do not span). With the unwrapped positions r_i + u_i·(a1, a2, a3), the in-layer gyration
tensor G = ⟨(ρ − ⟨ρ⟩)(ρ − ⟨ρ⟩)ᵀ⟩ of ρ = (x, y) has eigenvalues λ1 ≥ λ2; the domain's length and width are those
of the uniform rod or rectangle with the same G, L = √(12 λ1) and W = √(12 λ2) (W → √(12 λ2) of a one-particle-wide
chain is 0, so the elongation is L / max(W, 1 d)), and θ ∈ (−90°, 90°] is the angle of the long axis to the flow
direction x. Size-weighted over domains, the axial mean angle is ½ arg Σ_D n_D e^{2iθ_D} and its alignment
|Σ n_D e^{2iθ_D}| / Σ n_D (1: all domains parallel, 0: no preferred direction).

A layer holds N_layer = N h / Lz particles, h the layer spacing of ρ(z) (``layer_spacing``; the paper's 0.9 d
when the frame is not layered); ``size / N_layer`` is the fraction of a layer a domain covers.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import Compute, Result, as_frame
from .bond_order import LayerBondOrder
from .contacts import periodic_clusters, winding_directions

KINDS = ("hex", "square")


class LayerDomains(Compute):
    """Hexagonal and square domains in layers (see the module docstring).

    Parameters
    ----------
    hex_threshold: ψ̄6 above which a particle is hexagonal.
    square_threshold: ψ̄4 above which a particle is square.
    min_size: the fewest particles a domain has.
    shape_min_size: the fewest particles whose shape enters the elongation and angle statistics.
    layer_tolerance, r_cut: the layer-mate criterion and first shell when no ``order`` is passed.
    """

    labels = Result("Per kind, the domain id of each particle (−1: not in a domain of that kind).")
    sizes = Result("Per kind, the particles in each domain.")
    spans = Result("Per kind, (n_domains, 3) bool: the domain winds along a1 (x), a2 (y), a3 (z).")
    length = Result("Per kind, L = √(12 λ1) per domain (d; nan for spanning domains).")
    width = Result("Per kind, W = √(12 λ2) per domain (d; nan for spanning domains).")
    angle = Result("Per kind, the long axis's angle to x per domain (degrees in (−90, 90]; nan for spanning).")
    n_per_layer = Result("N h / Lz, the particles in one layer.")

    def __init__(self, hex_threshold: float = 0.6, square_threshold: float = 0.3, min_size: int = 5,
                 shape_min_size: int = 10, layer_tolerance: float = 0.45, r_cut: float = 1.3):
        for name, value in (("hex_threshold", hex_threshold), ("square_threshold", square_threshold)):
            if not 0.0 <= value < 1.0:
                raise InputError(f"LayerDomains: {name} = {value} is not allowed: a number in [0, 1)")
        if int(min_size) < 1:
            raise InputError(f"LayerDomains: min_size = {min_size} is not allowed: an integer >= 1")
        self.hex_threshold = float(hex_threshold)
        self.square_threshold = float(square_threshold)
        self.min_size = int(min_size)
        self.shape_min_size = int(shape_min_size)
        self.layer_tolerance = float(layer_tolerance)
        self.r_cut = float(r_cut)

    def compute(self, system, order: LayerBondOrder | None = None, layer_spacing: float | None = None):
        """Domains of ``system``; ``order`` reuses a computed :class:`LayerBondOrder` of the same frame."""
        return self._guarded(self._compute, as_frame(system), order, layer_spacing)

    def _compute(self, frame, order=None, layer_spacing=None) -> None:
        if order is None:
            order = LayerBondOrder(layer_tolerance=self.layer_tolerance, r_cut=self.r_cut).compute(frame)
        shell = order.shell_pairs
        psi6, psi4 = order.psi6_coarse, order.psi4_coarse
        members = {"hex": psi6 > self.hex_threshold, "square": (psi4 > self.square_threshold) & (psi4 > psi6)}
        h = 0.9 if not layer_spacing else float(layer_spacing)
        self.n_per_layer = frame.n * h / frame.box.lz
        labels, sizes, spans, length, width, angle = {}, {}, {}, {}, {}, {}
        for kind, member in members.items():
            keep = (shell.i < shell.j) & member[shell.i] & member[shell.j]
            pairs = np.stack([shell.i[keep], shell.j[keep]], axis=1)
            lab, u, wc, ww = periodic_clusters(frame, pairs)
            n_clusters = int(lab.max()) + 1 if frame.n else 0
            lab = np.where(member, lab, -1)
            counts = np.bincount(lab[lab >= 0], minlength=n_clusters)
            ids = np.flatnonzero(counts >= self.min_size)
            new_id = -np.ones(len(counts), dtype=np.int64)
            new_id[ids] = np.arange(len(ids))
            lab = np.where(lab >= 0, new_id[np.maximum(lab, 0)], -1)
            winds = winding_directions(len(counts), wc, ww)
            labels[kind], sizes[kind], spans[kind] = lab, counts[ids], winds[ids]
            length[kind], width[kind], angle[kind] = self._shapes(frame, lab, u, len(ids), winds[ids].any(axis=1))
        self.labels, self.sizes, self.spans = labels, sizes, spans
        self.length, self.width, self.angle = length, width, angle

    @staticmethod
    def _shapes(frame, lab, u, n_domains, spanning):
        """L, W and θ of every domain from the in-layer gyration tensor of its unwrapped positions."""
        box = frame.box
        sel = lab >= 0
        x = frame.positions[sel, 0] + u[sel, 0] * box.lx + u[sel, 2] * box.shift
        y = frame.positions[sel, 1] + u[sel, 1] * box.ly
        d = lab[sel]
        n = np.bincount(d, minlength=n_domains).astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            mx, my = np.bincount(d, x, n_domains) / n, np.bincount(d, y, n_domains) / n
            gxx = np.bincount(d, (x - mx[d]) ** 2, n_domains) / n
            gyy = np.bincount(d, (y - my[d]) ** 2, n_domains) / n
            gxy = np.bincount(d, (x - mx[d]) * (y - my[d]), n_domains) / n
        half_tr, diff = 0.5 * (gxx + gyy), np.hypot(0.5 * (gxx - gyy), gxy)
        lam1, lam2 = half_tr + diff, np.maximum(half_tr - diff, 0.0)
        theta = np.degrees(0.5 * np.arctan2(2.0 * gxy, gxx - gyy))
        theta = np.where(theta <= -90.0, theta + 180.0, theta)
        nan = np.where(spanning, np.nan, 1.0)
        return np.sqrt(12.0 * lam1) * nan, np.sqrt(12.0 * lam2) * nan, theta * nan

    def summary(self, kind: str) -> dict:
        """The scalars of one kind: fractions, counts, the largest domain, span, elongation and orientation."""
        if kind not in KINDS:
            raise InputError(f"LayerDomains: kind = {kind!r} is not allowed: one of {KINDS}")
        sizes, spans = self.sizes[kind], self.spans[kind].any(axis=1)
        n = len(self.labels[kind])
        shaped = ~spans & (sizes >= self.shape_min_size)
        w = sizes[shaped].astype(np.float64)
        elong = self.length[kind][shaped] / np.maximum(self.width[kind][shaped], 1.0)
        z = np.sum(w * np.exp(2j * np.radians(self.angle[kind][shaped]))) if len(w) else 0j
        largest = int(sizes.max()) if len(sizes) else 0
        return {
            f"{kind}_domain_fraction": float(sizes.sum() / n) if n else 0.0,
            f"{kind}_domains": int(len(sizes)),
            f"largest_{kind}_domain": largest,
            f"largest_{kind}_domain_layer_fraction": largest / self.n_per_layer if self.n_per_layer else 0.0,
            f"{kind}_domains_spanning": int(spans.sum()),
            f"{kind}_spanning_particle_fraction": float(sizes[spans].sum() / max(1, sizes.sum())),
            f"{kind}_domain_elongation": _weighted_median(elong, w),
            f"{kind}_domain_angle": float(0.5 * np.degrees(np.angle(z))) if len(w) else None,
            f"{kind}_domain_alignment": float(abs(z) / w.sum()) if len(w) else None,
        }


def _weighted_median(values: np.ndarray, weights: np.ndarray):
    if len(values) == 0:
        return None
    order = np.argsort(values)
    cum = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1])])
