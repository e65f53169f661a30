"""Ball–Melrose (1997) lubrication between two spheres of radius a (shared/MODEL.md, Forces 1).

For a surface gap h < h_out (hard cutoff), with ξ = h/a and the regularised ξ_eff = max(ξ, ξ_in):

    a_sq = 6π η0 a  [ 1/(4 ξ) + (9/40) ln(1/ξ) ]     (squeeze)
    a_sh = 6π η0 a  [ (1/6) ln(1/ξ) ]                (shear)
    a_pu = 8π η0 a³ [ (3/160) ln(1/ξ) ]              (pump)

The relative surface velocity, against the affine flow across the gap (raw h, negative on overlap):

    Δv = v_j − v_i − a (ω_i + ω_j) × n,   Δv_lub = Δv − h Γ·n,  Γ·n = γ̇ n_z x̂
    v_n = (Δv_lub·n) n,  v_t = Δv_lub − v_n,  ω_t = (I − nn)(ω_j − ω_i)

    F_i = a_sq v_n + a_sh v_t = −F_j
    τ_i = τ_j = a n × (a_sh v_t)   (shear)      τ_i = −τ_j = a_pu ω_t   (pump)

Spheres of unequal radii a_i, a_j (docs/model.md, Sizes; :func:`resistances_sized`, :func:`lubrication_pair_sized`):
β = a_j/a_i, h = r − a_i − a_j, ξ = h/ā with ā = (a_i + a_j)/2, and the leading Jeffrey–Onishi (1984) terms
(densesusp/resistance.py), each symmetric in i ↔ j so the pair's forces are equal and opposite:

    a_sq = 6π η0 a_i [ 2β²/(1+β)³ /ξ + β(1 + 7β + β²)/(5(1+β)³) ln(1/ξ) ]      (X^A_11)
    a_sh = 6π η0 a_i [ 4β(2 + β + 2β²)/(15(1+β)³) ln(1/ξ) ]                    (Y^A_11)
    a_pu = 8π η0 (3/160) ln(1/ξ) · 2 a_i² a_j²/(a_i + a_j)

(the pump: the model's 3/160 with the β-dependence of the geometric mean of JO's two self coefficients
a_i³ Y^C_11(β) and a_j³ Y^C_11(1/β), (2/5) a_i² a_j²/(a_i + a_j), so τ_i = −τ_j), with the lever arms of each
sphere: Δv = v_j − v_i − (a_i ω_i + a_j ω_j) × n, τ_i = a_i n × (a_sh v_t) + a_pu ω_t, τ_j = a_j n × (a_sh v_t)
− a_pu ω_t. At β = 1 every coefficient is the equal-sphere one (to round-off).
"""

import math

from numba import njit

A_SQ_PREFACTOR = 6.0 * math.pi  # × η0 a
A_PU_PREFACTOR = 8.0 * math.pi * 3.0 / 160.0  # × η0 a³


@njit(inline="always", cache=True)
def resistances(xi_eff, eta0, a):
    """(a_sq, a_sh, a_pu) at the regularised dimensionless gap ξ_eff."""
    lnx = math.log(1.0 / xi_eff)
    base = 6.0 * math.pi * eta0 * a
    a_sq = base * (0.25 / xi_eff + 0.225 * lnx)
    a_sh = base * (lnx / 6.0)
    a_pu = 8.0 * math.pi * eta0 * a * a * a * (0.01875 * lnx)
    return a_sq, a_sh, a_pu


@njit(inline="always", cache=True)
def lubrication_pair(nx, ny, nz, h, dvx, dvy, dvz, wix, wiy, wiz, wjx, wjy, wjz, a, rate, a_sq, a_sh, a_pu):
    """Force on i, torque on i and torque on j of one lubricated pair (see module docstring).

    ``dv`` = v_j − v_i in i's image frame; ``n`` the unit vector i → j; h the raw surface gap.
    """
    sx = wix + wjx
    sy = wiy + wjy
    sz = wiz + wjz
    # Δv − h Γ·n, with a (ω_i + ω_j) × n subtracted
    ux = dvx - a * (sy * nz - sz * ny) - h * rate * nz
    uy = dvy - a * (sz * nx - sx * nz)
    uz = dvz - a * (sx * ny - sy * nx)
    un = ux * nx + uy * ny + uz * nz
    vtx = ux - un * nx
    vty = uy - un * ny
    vtz = uz - un * nz
    fx = a_sq * un * nx + a_sh * vtx
    fy = a_sq * un * ny + a_sh * vty
    fz = a_sq * un * nz + a_sh * vtz
    # shear torque a n × (a_sh v_t), equal on both spheres
    tsx = a * a_sh * (ny * vtz - nz * vty)
    tsy = a * a_sh * (nz * vtx - nx * vtz)
    tsz = a * a_sh * (nx * vty - ny * vtx)
    # pump torque a_pu (I − nn)(ω_j − ω_i), opposite on the two spheres
    dwx = wjx - wix
    dwy = wjy - wiy
    dwz = wjz - wiz
    dwn = dwx * nx + dwy * ny + dwz * nz
    tpx = a_pu * (dwx - dwn * nx)
    tpy = a_pu * (dwy - dwn * ny)
    tpz = a_pu * (dwz - dwn * nz)
    return fx, fy, fz, tsx + tpx, tsy + tpy, tsz + tpz, tsx - tpx, tsy - tpy, tsz - tpz


@njit(inline="always", cache=True)
def resistances_sized(xi_eff, eta0, ai, aj):
    """(a_sq, a_sh, a_pu) of spheres a_i, a_j at the regularised gap ξ_eff = h/ā (module docstring)."""
    lnx = math.log(1.0 / xi_eff)
    b = aj / ai
    b1 = 1.0 + b
    b13 = b1 * b1 * b1
    base = 6.0 * math.pi * eta0 * ai
    a_sq = base * (2.0 * b * b / b13 / xi_eff + b * (1.0 + 7.0 * b + b * b) / (5.0 * b13) * lnx)
    a_sh = base * (4.0 * b * (2.0 + b + 2.0 * b * b) / (15.0 * b13) * lnx)
    a_pu = 8.0 * math.pi * eta0 * (2.0 * ai * ai * aj * aj / (ai + aj)) * (0.01875 * lnx)
    return a_sq, a_sh, a_pu


@njit(inline="always", cache=True)
def lubrication_pair_sized(nx, ny, nz, h, dvx, dvy, dvz, wix, wiy, wiz, wjx, wjy, wjz, ai, aj, rate, a_sq, a_sh,
                           a_pu):
    """:func:`lubrication_pair` of unequal spheres: lever arms a_i, a_j (module docstring)."""
    sx = ai * wix + aj * wjx
    sy = ai * wiy + aj * wjy
    sz = ai * wiz + aj * wjz
    ux = dvx - (sy * nz - sz * ny) - h * rate * nz
    uy = dvy - (sz * nx - sx * nz)
    uz = dvz - (sx * ny - sy * nx)
    un = ux * nx + uy * ny + uz * nz
    vtx = ux - un * nx
    vty = uy - un * ny
    vtz = uz - un * nz
    fx = a_sq * un * nx + a_sh * vtx
    fy = a_sq * un * ny + a_sh * vty
    fz = a_sq * un * nz + a_sh * vtz
    cx = a_sh * (ny * vtz - nz * vty)  # n × (a_sh v_t)
    cy = a_sh * (nz * vtx - nx * vtz)
    cz = a_sh * (nx * vty - ny * vtx)
    dwx = wjx - wix
    dwy = wjy - wiy
    dwz = wjz - wiz
    dwn = dwx * nx + dwy * ny + dwz * nz
    tpx = a_pu * (dwx - dwn * nx)
    tpy = a_pu * (dwy - dwn * ny)
    tpz = a_pu * (dwz - dwn * nz)
    return (fx, fy, fz, ai * cx + tpx, ai * cy + tpy, ai * cz + tpz, aj * cx - tpx, aj * cy - tpy,
            aj * cz - tpz)
