"""Steric (Yukawa-type) repulsion of the frictionless model (shared/MODEL.md, Forces 3).

    F_i = −A e^(−κ h) n   for r < r_c (truncated, not shifted),   U = (A/κ)(e^(−κh) − e^(−κ h_c))

with h = r − 2a the raw surface gap, A = 1000 kT/d, κ = 100/d, r_c = 1.1 d (U(0) = 10 kT).
"""

import math

from numba import njit


@njit(inline="always", cache=True)
def yukawa_magnitude(h, amplitude, kappa):
    """Magnitude of the repulsive force (acts along −n on i, +n on j)."""
    return amplitude * math.exp(-kappa * h)


def yukawa_energy(h, amplitude, kappa, h_cut):
    return (amplitude / kappa) * (math.exp(-kappa * h) - math.exp(-kappa * h_cut))
