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
