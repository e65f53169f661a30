"""Steinhardt bond-order parameters q4, q6, ŵ4, ŵ6 per particle (12 nearest neighbours).

    q_lm(i) = (1/N_b) Σ_j Y_lm(r̂_ij),   q_l(i) = sqrt( 4π/(2l+1) Σ_m |q_lm(i)|² )
    ŵ_l(i) = Σ_{m1+m2+m3=0} (l l l; m1 m2 m3) q_lm1 q_lm2 q_lm3 / (Σ_m |q_lm|²)^{3/2}

computed by ``freud.order.Steinhardt([4, 6], wl=True, wl_normalize=True)`` over the N_b = 12 nearest
neighbours (``freud.locality`` query with ``num_neighbors=12``) on the triclinic freud box (tilt
xz = shift/Lz, positions in freud's centred convention via ``LeesEdwardsBox.to_gsd_positions``).
Random neighbour directions give ⟨q_l²⟩ = 1/N_b (an ideal gas: ⟨q_l²⟩ = 1/12).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import Compute, Result, computed, freud_neighbors

#: reference values (perfect lattices; fcc, hcp with their 12 nearest neighbours; bcc with its first shell of
#: 8 and with the first two shells, 14 — bcc with 12 depends on tie breaking)
REFERENCE = {
    "fcc": {"q4": 0.19094, "q6": 0.57452, "w4hat": -0.159317, "w6hat": -0.013161},
    "hcp": {"q4": 0.09722, "q6": 0.48476, "w4hat": 0.134097, "w6hat": -0.012442},
    "bcc8": {"q4": 0.50918, "q6": 0.62854, "w4hat": -0.159317, "w6hat": 0.013161},
    "bcc14": {"q4": 0.03637, "q6": 0.51069, "w4hat": 0.159317, "w6hat": 0.013161},
}
#: ideal gas (random directions) with N_b = 12: ⟨q_l²⟩ = 1/12
RANDOM_MEAN_QL2 = 1.0 / 12.0


class SteinhardtOrder(Compute):
    """Per-particle q4, q6, ŵ4, ŵ6 (see module docstring)."""

    q4 = Result("Per-particle q4 (N).")
    q6 = Result("Per-particle q6 (N).")
    w4hat = Result("Per-particle normalised ŵ4 (N).")
    w6hat = Result("Per-particle normalised ŵ6 (N).")

    def __init__(self, num_neighbors: int = 12):
        self.num_neighbors = int(num_neighbors)

    def _compute(self, frame, neighbors=None) -> None:
        """``neighbors`` (freud's: a NeighborList, query arguments or (Nb, 2) pairs) replaces the N_b nearest."""
        import freud

        aq = frame.aabb_query()
        if neighbors is None:
            nl = aq.query(frame.freud_positions(),
                          dict(num_neighbors=self.num_neighbors, exclude_ii=True)).toNeighborList()
        else:
            nl = freud_neighbors(frame, neighbors, "SteinhardtOrder")
        st = freud.order.Steinhardt([4, 6], wl=True, wl_normalize=True)
        st.compute(aq, neighbors=nl)
        w = np.asarray(st.particle_order, dtype=np.float64)
        q = np.asarray(st.ql, dtype=np.float64)
        self.q4, self.q6 = q[:, 0].copy(), q[:, 1].copy()
        self.w4hat, self.w6hat = w[:, 0].copy(), w[:, 1].copy()

    def plot(self, ax=None, pair: str = "q", bins: int = 60):
        """Draw the 2D histogram of q4–q6 (``pair="q"``) or ŵ4–ŵ6 (``pair="w"``) with the fcc, hcp and bcc
        values of :data:`REFERENCE` marked, on ``ax`` (new axes when None); returns the axes."""
        if pair not in ("q", "w"):
            raise InputError(f"SteinhardtOrder.plot: pair = {pair!r} is not allowed: 'q' (q4–q6) or 'w' (ŵ4–ŵ6)")
        keys = ("q4", "q6") if pair == "q" else ("w4hat", "w6hat")
        x, y = getattr(self, keys[0]), getattr(self, keys[1])
        ax = self._axes(ax)
        ax.hist2d(x, y, bins=bins, cmap="Greys")
        for k, (name, ref) in enumerate(REFERENCE.items()):
            if all(key in ref for key in ("q4", "q6", "w4hat", "w6hat")):
                ax.plot(ref[keys[0]], ref[keys[1]], "o", color=f"C{k}", label=name)
        ax.set_xlabel("q4" if pair == "q" else "ŵ4")
        ax.set_ylabel("q6" if pair == "q" else "ŵ6")
        return ax

    @computed
    def mean_q6(self) -> float:
        return float(np.mean(self.q6))

    @computed
    def mean_q4(self) -> float:
        return float(np.mean(self.q4))
