"""Near-contact resistance functions of two unequal spheres (Jeffrey & Onishi 1984, J. Fluid Mech. 139, 261;
Kim & Karrila 1991, ch. 11; the pair laws of Ball & Melrose 1997 are their singular terms).

Sphere 1 of radius a1, sphere 2 of radius a2, size ratio β = a2/a1, surface gap h = r − a1 − a2 and the gap
scaled by the mean radius ξ = 2h/(a1 + a2) (ξ = h/a for equal spheres). To O(ξ ln ξ):

    X^A_11 = g1/ξ + g2 ln(1/ξ) + g3 ξ ln(1/ξ)     squeeze (force along n per velocity along n, / 6π η0 a1)
        g1 = 2β²/(1+β)³,  g2 = β(1 + 7β + β²)/(5(1+β)³),  g3 = (1 + 18β − 29β² + 18β³ + β⁴)/(42(1+β)³)
    Y^A_11 = g2 ln(1/ξ) + g3 ξ ln(1/ξ)               shear (tangential force per tangential velocity, / 6π η0 a1)
        g2 = 4β(2 + β + 2β²)/(15(1+β)³),  g3 = 2(16 − 45β + 58β² − 45β³ + 16β⁴)/(375(1+β)³)
    Y^C_11 = g2 ln(1/ξ) + g3 ξ ln(1/ξ)               rotation (torque per own tangential ω, / 8π η0 a1³)
        g2 = 2β/(5(1+β)),  g3 = (8 + 6β + 33β²)/(125(1+β))

For β = 1: X^A_11 = 1/(4ξ) + (9/40) ln(1/ξ) + (3/112) ξ ln(1/ξ), Y^A_11 = (1/6) ln(1/ξ), Y^C_11 = (1/5) ln(1/ξ)
+ (47/250) ξ ln(1/ξ): the model's squeeze and shear coefficients (docs/model.md). The O(1) constants of the full
functions are not included (they need the far-field series). ``singular=True``: the terms singular at contact
alone (1/ξ and ln(1/ξ)), the native engine's pair law (docs/model.md, Sizes). Used to check LAMMPS's polydisperse
styles (docs/lammps_engine.md, Sizes) and the native engine's (tests/test_native_sizes.py).
"""

from __future__ import annotations

import math


def mean_gap(h: float, a1: float, a2: float) -> float:
    """ξ = 2h/(a1 + a2)."""
    return 2.0 * h / (a1 + a2)


def xa11(xi: float, beta: float, singular: bool = False) -> float:
    """X^A_11(ξ, β): the squeeze resistance of sphere 1 in units of 6π η0 a1."""
    b = beta
    g1 = 2.0 * b * b / (1.0 + b) ** 3
    g2 = b * (1.0 + 7.0 * b + b * b) / (5.0 * (1.0 + b) ** 3)
    g3 = (1.0 + 18.0 * b - 29.0 * b**2 + 18.0 * b**3 + b**4) / (42.0 * (1.0 + b) ** 3)
    lg = math.log(1.0 / xi)
    return g1 / xi + g2 * lg + (0.0 if singular else g3 * xi * lg)


def ya11(xi: float, beta: float, singular: bool = False) -> float:
    """Y^A_11(ξ, β): the shear resistance of sphere 1 in units of 6π η0 a1."""
    b = beta
    g2 = 4.0 * b * (2.0 + b + 2.0 * b * b) / (15.0 * (1.0 + b) ** 3)
    g3 = 2.0 * (16.0 - 45.0 * b + 58.0 * b**2 - 45.0 * b**3 + 16.0 * b**4) / (375.0 * (1.0 + b) ** 3)
    lg = math.log(1.0 / xi)
    return g2 * lg + (0.0 if singular else g3 * xi * lg)


def yc11(xi: float, beta: float, singular: bool = False) -> float:
    """Y^C_11(ξ, β): the rotational resistance of sphere 1 in units of 8π η0 a1³."""
    b = beta
    g2 = 2.0 * b / (5.0 * (1.0 + b))
    g3 = (8.0 + 6.0 * b + 33.0 * b * b) / (125.0 * (1.0 + b))
    lg = math.log(1.0 / xi)
    return g2 * lg + (0.0 if singular else g3 * xi * lg)
