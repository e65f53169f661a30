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


class SteinhardtOrder:
    """Per-particle q4, q6, ŵ4, ŵ6 (see module docstring)."""

    def __init__(self, num_neighbors: int = 12):
        self.num_neighbors = int(num_neighbors)

    def compute(self, frame) -> "SteinhardtOrder":
        import freud

        aq = frame.aabb_query()
        nl = aq.query(frame.freud_positions(), dict(num_neighbors=self.num_neighbors, exclude_ii=True)).toNeighborList()
        st = freud.order.Steinhardt([4, 6], wl=True, wl_normalize=True)
        st.compute(aq, neighbors=nl)
        w = np.asarray(st.particle_order, dtype=np.float64)
        q = np.asarray(st.ql, dtype=np.float64)
        self._q4, self._q6 = q[:, 0].copy(), q[:, 1].copy()
        self._w4, self._w6 = w[:, 0].copy(), w[:, 1].copy()
        return self

    @property
    def q4(self) -> np.ndarray:
        return self._q4

    @property
    def q6(self) -> np.ndarray:
        return self._q6

    @property
    def w4hat(self) -> np.ndarray:
        return self._w4

    @property
    def w6hat(self) -> np.ndarray:
        return self._w6

    @property
    def mean_q6(self) -> float:
        return float(np.mean(self._q6))

    @property
    def mean_q4(self) -> float:
        return float(np.mean(self._q4))
