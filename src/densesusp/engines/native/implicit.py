"""Implicit pair drag (Ball & Melrose 1997) with an adaptive timestep for the native engine.

``[run] integrator = "implicit"`` replaces velocity Verlet by a step that treats the whole linear resistance R
(isolated-sphere drag and the squeeze, shear and pump modes of every lubricated pair, shared/MODEL.md, Forces 1-2)
implicitly, while the conservative forces (Yukawa repulsion) and the Brownian forces stay explicit:

    (M/Δt + R(x^{n+1})) U^{n+1} = M U^n / Δt + F_cons(x^{n+1}) + F_B(x^{n+1}, step n+1) + b(x^{n+1})

U = (v_1, ω_1, ..., v_N, ω_N) holds all 6N translational and rotational velocities, M = diag(m, m, m, I, I, I).
The velocity-dependent forces of ``forces/lubrication.py`` and ``forces/drag.py`` are affine in U,

    F_lub+drag(x, U) = b(x) − R(x) U,

with b(x) the affine-flow terms: drag toward u∞(r_i) and Ω∞, the −hΓ·n shift of the lubrication and the
Lees–Edwards velocity jump of pairs that interact through a z image. The right-hand side F_cons + F_B + b is
therefore the existing force evaluation (``NativeEngine.compute_forces``) at U = 0, and R U is the linear part.

Order of one step n → n+1 (the semi-implicit, "symplectic" Euler scheme of Ball & Melrose):

    1. strain += γ̇ Δt;  x^{n+1} = x^n + Δt U^n;  wrap (a z-face crossing shifts x by ∓γLz and v_x by ∓γ̇Lz)
    2. forces F(x^{n+1}, U^n) at the old velocities: the engine's force evaluation (repulsion or contacts, the
       Brownian draw of step n+1 at the current Δt, lubrication and drag). Since F(x, U) = F(x, 0) − R U, the system
       above is (M/Δt + R) ΔU = F(x^{n+1}, U^n) for ΔU = U^{n+1} − U^n
    3. solve it by preconditioned conjugate gradients (6×6 block-Jacobi: each particle's diagonal block of
       M/Δt + R inverted; or, ``cg_preconditioner = "block_sgs"``, symmetric block Gauss–Seidel over the pairs with
       the same blocks, sequential) from ΔU = 0 (the warm start U^n) to ‖r‖ ≤ cg_tolerance ‖r₀‖, r₀ = F(x^{n+1}, U^n)
    4. on sample steps, the forces again at (x^{n+1}, U^{n+1}) with the same Brownian draw and the contact springs
       as they are: the virial (stress split by force) of exactly the forces applied in the step; the kinetic stress
       and temperatures use U^{n+1}
    5. choose Δt for the next step from U^{n+1} (below)

Friction. The contact forces (forces/contact.py) are explicit like the repulsion. Their springs advance in step 2 by
the tangential slip of U^n times Δt — the velocities that moved the pair from x^n to x^{n+1}, as velocity Verlet
advances them by the slip of v^{n+1/2} — then are projected onto the tangent plane at x^{n+1} and capped. An
explicit spring k beside an implicit resistance is stable for Δt² k ≲ 4 m_eff + 2 R Δt (inertia, and the
resistance of the mode); contacting pairs sit at the clamped gap, where the squeeze resistance is largest, so the
normal contact is far inside that bound at the paper's k = 1e4 γ̇, and the tangential springs (weaker shear-mode
resistance) are held by the adaptive step below and ``dt_max``.

Relabelled, this is v ← v + Δt F(x)/m (implicit in the drag), then x ← x + Δt v: first order in Δt, A- and
L-stable in the resistance, so Δt is limited by the explicit repulsion and by the accuracy of the drift, not by
a_sq(h_in)/m as the explicit scheme is (shared/MODEL.md, Dynamics).

Temperature. For a fixed configuration the step is a discretised Ornstein–Uhlenbeck process. With the Brownian
forces as in the explicit engine (variance 2kT R/Δt per mode) its stationary velocity covariance is, mode by mode
of the generalised eigenproblem R φ = λ M φ, ⟨(φ·M U)²⟩ = kT / (1 + λΔt/2): the position diffusion of every mode
is exact (2kT/λ per unit time, overdamped limit), the kinetic temperature of stiff modes (λΔt ≫ 2) is low.
For the drag modes (λ = 6πη0a/m = 9.4) at Δt = 1e-3 that is −0.5 %; the lubrication modes of close pairs are
colder. ``implicit_exact_kT = true`` adds R w, w a random velocity of covariance kT M⁻¹, to the Brownian force;
the noise covariance becomes kT (2R/Δt + R M⁻¹ R) and the stationary covariance exactly kT M⁻¹ for any Δt (the
price: position diffusion of mode λ overestimated by 1 + λΔt/2). The pair part of R w is a Brownian force (zero
mean given x) and is counted in the Brownian virial.

Configurations: a known bias. R depends on the configuration (a_sq ∝ 1/h). For modes with λΔt ≪ 1 the step is
inertial Langevin dynamics and samples the right distribution without a drift term (shared/MODEL.md). For modes
with λΔt ≫ 1 — the squeeze of pairs closer than ≈ 0.01 d at Δt ≈ 1e-3 — it becomes Euler–Maruyama overdamped
Brownian dynamics with the mobility taken at the start of the step (Itô), which needs the drift kT ∇·R⁻¹ to sample
the Boltzmann distribution; without it the gap density of such pairs is weighted by ≈ a_sq(h), i.e. pairs
accumulate at small gaps. With the Yukawa barrier this shows as a repulsion pressure 4–7 % high (25 % at η0 = 10);
with frictional contacts (no barrier) at low rate it is gross: at γ̇ = 0.1, 3–4× the contacts of velocity Verlet
(docs/implicit.md). ``implicit_drift = true`` adds the missing drift as a force, by a random finite difference
(Delong et al. 2014) suited to this scheme:

    F_d = −kT E_W[(∂_W R) A⁻¹ W] ≈ −(kT/δ) [R_pair(x + δW/2) − R_pair(x − δW/2)] A⁻¹ W,   A = M/Δt + R,

W a unit-variance random translation per particle (its own RNG stream), δ = 1e-5 d, the same compact pairs at the
displaced positions: one more CG solve (to min(100 cg_tolerance, 1e-2): the drift force is then within 1-2 % of
the converged one, at half the iterations) and two resistance tables per step. Then A⁻¹F_d is kT ∇·R⁻¹ for the
overdamped modes (A ≈ R) and O(Δt³) for the inertial ones (A ≈ M/Δt), where no drift is needed. Its pair virial is
booked under lubrication (it has a nonzero mean; the Brownian law stays zero-mean). Validated frictionless at
γ̇ = 1 (repulsion pressure and total stress back to Verlet's). With friction below γ̇ = 10 the contact excess that
remains is an O(Δt) error of the near-contact Brownian dynamics (the relative diffusivity of a squeeze mode ∝ h,
whose Euler–Maruyama discretisation overshoots into contact once sqrt(2kTΔt/a_sq(h)) ≈ h): +46 % contacts at
Δt = 1e-3, +7 % at 2.5e-4, so ``RunConfig`` allows implicit + friction below γ̇ = 10 only with the drift and
dt_max ≤ 2.5e-4.

``implicit_midpoint = true`` gets the same drift by Fixman's midpoint instead: predictor ΔU_p = A(x)⁻¹F(x, U^n)
(to the drift's looser tolerance), the pair table at x* = x + ½Δt (U^n + ΔU_p) (Lees–Edwards jump included),
corrector A(x*) U^{n+1} = A(x) U^n + F(x, U^n) + L(x*, 0) − L(x, 0), L the pair lubrication law, whose value at
U = 0 is its affine part (the velocity jump of pairs through a z image, the −hΓ·n shift): so the step applies
M (U^{n+1} − U^n)/Δt = F(x, U^{n+1}) + L(x*, U^{n+1}) − L(x, U^{n+1}), the whole lubrication law at x*. Since x*
is correlated with the Brownian force, E[A(x*)⁻¹ F_B] = kT ∇·A⁻¹ + O(Δt) (the mean of the midpoint expansion),
the RFD's drift. Its O(Δt) error differs: an approaching pair meets the resistance of where it is going, so the
overshoot into contact that the Itô step makes is damped (with friction at γ̇ = 0.1 the contacts stay within 3 %
of Verlet's at Δt = 1e-3, where the RFD gives +46 %). On sample steps L(x*, U^{n+1}) − L(x, U^{n+1}) is booked
under lubrication. Cost: like the RFD, one more solve and one resistance table per step.

Adaptive step (``[run] adaptive = true``). After each solve, with Δu_n the normal relative velocity of a
lubricated pair (Lees–Edwards jump included) and v' = v − u∞ the peculiar velocity,

    rate = max( max_pairs |Δu_n| / max(h, h_floor),  max_i |v'_i| / d )
    Δt_next = clip( min(grow Δt, adapt_fraction / rate), dt_min, dt_max ),   grow = 1.1

so that the next drift moves no pair by more than ``adapt_fraction`` (default 0.2) of its gap (nor any particle
by more than that fraction of d, relative to the affine flow); Δt shrinks at once and grows by at most 10 % a
step. Gaps below h_floor (``adapt_gap_floor``, default 0.05 d; 0 selects h_in) count as h_floor. The floor is
needed: the Brownian relative displacement of a squeeze mode per step is ≈ sqrt(4 kT Δt / a_sq(h)) ∝ sqrt(h Δt),
so "a fraction f of the gap itself" would force Δt ≲ f² h a_sq(h)/(4kT) → 0 for the closest pairs, below the
explicit step; and under shear at γ̇ = 10 (kinetic T ≈ 11) pairs at h < 0.01 d approach at up to ≈ 15 d/τ, which
with the floor at the Yukawa length 1/κ = 0.01 d holds Δt at ≈ 7e-5. Inside the floor the squeeze (implicit)
bounds the approach and the explicit repulsion, stiffness Aκe^(−κh), stays below a_sq(h)/Δt. The defaults are
measured, not derived: docs/implicit.md gives η at γ̇ = 10 against Verlet for floors 0.01–0.05 and f = 0.1–0.3.
The strain advances by γ̇Δt with the Δt actually used; the current Δt travels in checkpoints (``saved_forces()``)
so a resumed run continues bit for bit. With ``run.steps = 0`` the run ends at the first step that reaches
``shear.strain`` (``RunConfig.ends_by_strain``; run.json records ``end_strain``); ``run.steps`` > 0 still counts
steps. Thermo rows gain ``dt``, ``cg_iterations`` and ``cg_residual``.

The resistance action uses a per-step copy of the lubricated-pair data of the half Verlet list (unit
vector, gap, image index, three resistances), compacted to the lubricated pairs (``compact_pairs``), and, like ``forces/pair.py``, per-chunk buffers so that Newton's
third law needs no atomics and the result does not depend on the thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .forces import pair as pairmod
from .forces.lubrication import lubrication_pair, resistances
from .integrate import kick_drift
from .neighbors import minimum_image
from .rng import counter_key, unit_uniform

N_CHUNKS = pairmod.N_CHUNKS
GROW = 1.1
SGS_CHUNKS = 1
STREAM_EXACT_KT = np.uint64(0x2468ACE1)
STREAM_DRIFT = np.uint64(0x13579BDF)
RFD_DELTA = 1e-5  # d: the random-finite-difference step of the drift term
# A⁻¹W for the drift need not be as accurate as the step's solve: its tolerance is 100× cg_tolerance, at most 1e-2,
# where the drift force is within 1-2 % of the converged one (its projection on it within 0.4 %) at half the CG
# iterations (measured, N = 2048, φ = 0.54, friction, Δt = 2.5e-4 and 1e-3)
RFD_CG_LOOSER, RFD_CG_TOLERANCE = 100.0, 1e-2


# ---------------------------------------------------------------------------- pair data
@njit(parallel=True, cache=True)
def build_pairs(pos, row_start, neighbors, lx, ly, lz, shift, a, eta0, xi_in, r_lub, use_lub,
                pn, ph, pk, pres):
    """Per Verlet entry q: unit vector n (i → j), raw gap h, z-image index k and (a_sq, a_sh, a_pu).

    Entries beyond the lubrication cutoff (or with lubrication off) get a_sq = 0 and are skipped by the kernels.
    """
    n = pos.shape[0]
    r_lub2 = r_lub * r_lub
    for i in prange(n):
        for q in range(row_start[i], row_start[i + 1]):
            j = neighbors[q]
            dx, dy, dz, k = minimum_image(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1],
                                          pos[j, 2] - pos[i, 2], lx, ly, lz, shift)
            r2 = dx * dx + dy * dy + dz * dz
            if not use_lub or r2 >= r_lub2:
                pres[q, 0] = 0.0
                pres[q, 1] = 0.0
                pres[q, 2] = 0.0
                continue
            r = math.sqrt(r2)
            pn[q, 0] = dx / r
            pn[q, 1] = dy / r
            pn[q, 2] = dz / r
            h = r - 2.0 * a
            ph[q] = h
            pk[q] = k
            a_sq, a_sh, a_pu = resistances(max(h / a, xi_in), eta0, a)
            pres[q, 0] = a_sq
            pres[q, 1] = a_sh
            pres[q, 2] = a_pu


@njit(cache=True)
def compact_pairs(row_start, neighbors, pn, ph, pk, pres, cstart, cj, cn, ch, ck, cres):
    """Copy the lubricated entries (a_sq > 0) of the per-slot tables into a compact row-sorted list: row i owns
    ``cstart[i]:cstart[i+1]``. The CG kernels then touch only lubricated pairs, contiguously (≈ 30 % of the
    list entries of a dense suspension are beyond the lubrication cutoff). Returns the number of pairs."""
    n = row_start.shape[0] - 1
    m = 0
    for i in range(n):
        cstart[i] = m
        for q in range(row_start[i], row_start[i + 1]):
            if pres[q, 0] == 0.0:
                continue
            cj[m] = neighbors[q]
            for d in range(3):
                cn[m, d] = pn[q, d]
                cres[m, d] = pres[q, d]
            ch[m] = ph[q]
            ck[m] = pk[q]
            m += 1
    cstart[n] = m
    return m


@njit(inline="always", cache=True)
def _pair_action(nx, ny, nz, a_sq, a_sh, a_pu, a, x, i, j):
    """Force on i, torque on i, torque on j of the linear lubrication law at velocities x (no affine terms)."""
    return lubrication_pair(nx, ny, nz, 0.0, x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2],
                            x[i, 3], x[i, 4], x[i, 5], x[j, 3], x[j, 4], x[j, 5], a, 0.0, a_sq, a_sh, a_pu)


@njit(parallel=True, cache=True, fastmath=pairmod.FASTMATH)
def matvec(x, y, buf, row_start, neighbors, pn, pres, a, diag_t, diag_r):
    """y = (diag(diag_t I3, diag_r I3) + R_pair) x for x, y of shape (N, 6) (v then ω of each particle).

    ``diag_t`` = m/Δt + 6πη0a and ``diag_r`` = I/Δt + 8πη0a³ give the system matrix; m = I = 0 (diag_t = ζ_t,
    diag_r = ζ_r) gives R alone. R_pair x is minus the pair lubrication forces/torques at velocities x.
    """
    n = x.shape[0]
    nchunk = buf.shape[0]
    for c in prange(nchunk):
        lo = (c * n) // nchunk
        hi = ((c + 1) * n) // nchunk
        b = buf[c]
        for i in range(lo, n):  # rows of chunk c touch only particles >= lo (half list: j > i)
            for d in range(6):
                b[i, d] = 0.0
        for i in range(lo, hi):
            for q in range(row_start[i], row_start[i + 1]):
                a_sq = pres[q, 0]
                if a_sq == 0.0:
                    continue
                j = neighbors[q]
                fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz = _pair_action(
                    pn[q, 0], pn[q, 1], pn[q, 2], a_sq, pres[q, 1], pres[q, 2], a, x, i, j)
                b[i, 0] -= fx
                b[i, 1] -= fy
                b[i, 2] -= fz
                b[j, 0] += fx
                b[j, 1] += fy
                b[j, 2] += fz
                b[i, 3] -= tix
                b[i, 4] -= tiy
                b[i, 5] -= tiz
                b[j, 3] -= tjx
                b[j, 4] -= tjy
                b[j, 5] -= tjz
    for i in prange(n):
        for d in range(3):
            y[i, d] = diag_t * x[i, d]
            y[i, 3 + d] = diag_r * x[i, 3 + d]
        for c in range(nchunk):
            if (c * n) // nchunk > i:
                break
            for d in range(6):
                y[i, d] += buf[c, i, d]


N_BLOCK = 17  # per-particle sums from which its 6×6 diagonal block is built (see block_jacobi)


@njit(parallel=True, cache=True)
def block_jacobi(row_start, neighbors, pn, pres, a, diag_t, diag_r, blk_buf, inv_blocks, blocks):
    """Each particle's 6×6 diagonal block of M/Δt + R (``blocks``) and its inverse (``inv_blocks``; Gauss–Jordan,
    the blocks are SPD).

    A lubricated pair adds to the block of i (s = +1) and of j (s = −1), with P = I − nn and [n]× w = n × w:

        [[ a_sq nn + a_sh P,   −s a a_sh [n]× ],
         [ s a a_sh [n]×,      (a² a_sh + a_pu) P ]]

    so each particle needs only Σ (a_sq − a_sh) nn, Σ a_sh, Σ c nn, Σ c (c = a² a_sh + a_pu) and Σ s a a_sh n:
    17 numbers (``blk_buf[chunk, i, :]``), accumulated per chunk as in forces/pair.py.
    """
    n = inv_blocks.shape[0]
    nchunk = blk_buf.shape[0]
    for ch in prange(nchunk):
        lo = (ch * n) // nchunk
        hi = ((ch + 1) * n) // nchunk
        bb = blk_buf[ch]
        for i in range(lo, n):
            for d in range(N_BLOCK):
                bb[i, d] = 0.0
        for i in range(lo, hi):
            for q in range(row_start[i], row_start[i + 1]):
                a_sq = pres[q, 0]
                if a_sq == 0.0:
                    continue
                j = neighbors[q]
                a_sh = pres[q, 1]
                rot = a * a * a_sh + pres[q, 2]
                nx = pn[q, 0]
                ny = pn[q, 1]
                nz = pn[q, 2]
                e = a_sq - a_sh
                cpl = a * a_sh
                for t in (i, j):
                    bb[t, 0] += e * nx * nx
                    bb[t, 1] += e * nx * ny
                    bb[t, 2] += e * nx * nz
                    bb[t, 3] += e * ny * ny
                    bb[t, 4] += e * ny * nz
                    bb[t, 5] += e * nz * nz
                    bb[t, 6] += a_sh
                    bb[t, 7] += rot * nx * nx
                    bb[t, 8] += rot * nx * ny
                    bb[t, 9] += rot * nx * nz
                    bb[t, 10] += rot * ny * ny
                    bb[t, 11] += rot * ny * nz
                    bb[t, 12] += rot * nz * nz
                    bb[t, 13] += rot
                bb[i, 14] += cpl * nx
                bb[i, 15] += cpl * ny
                bb[i, 16] += cpl * nz
                bb[j, 14] -= cpl * nx
                bb[j, 15] -= cpl * ny
                bb[j, 16] -= cpl * nz
    for i in prange(n):
        acc = np.zeros(N_BLOCK)
        for ch in range(nchunk):
            if (ch * n) // nchunk > i:
                break
            for d in range(N_BLOCK):
                acc[d] += blk_buf[ch, i, d]
        m = np.zeros((6, 12))
        sym = ((0, 1, 2), (1, 3, 4), (2, 4, 5))
        for p in range(3):
            for q in range(3):
                k = sym[p][q]
                m[p, q] = acc[k]
                m[3 + p, 3 + q] = -acc[7 + k]
            m[p, p] += acc[6] + diag_t
            m[3 + p, 3 + p] += acc[13] + diag_r
        cx, cy, cz = acc[14], acc[15], acc[16]
        # upper right −[c]×, lower left +[c]×, [c]× = [[0, −cz, cy], [cz, 0, −cx], [−cy, cx, 0]]
        m[0, 4] = cz
        m[0, 5] = -cy
        m[1, 3] = -cz
        m[1, 5] = cx
        m[2, 3] = cy
        m[2, 4] = -cx
        m[3, 1] = -cz
        m[3, 2] = cy
        m[4, 0] = cz
        m[4, 2] = -cx
        m[5, 0] = -cy
        m[5, 1] = cx
        for p in range(6):
            m[p, 6 + p] = 1.0
            for q in range(6):
                blocks[i, p, q] = m[p, q]
        for p in range(6):
            piv = 1.0 / m[p, p]
            for q in range(12):
                m[p, q] *= piv
            for r in range(6):
                if r != p:
                    f = m[r, p]
                    if f != 0.0:
                        for q in range(12):
                            m[r, q] -= f * m[p, q]
        for p in range(6):
            for q in range(6):
                inv_blocks[i, p, q] = m[p, 6 + q]


@njit(parallel=True, cache=True)
def apply_blocks(inv_blocks, r, z):
    """z_i = B_i⁻¹ r_i for every particle."""
    for i in prange(r.shape[0]):
        for p in range(6):
            s = 0.0
            for q in range(6):
                s += inv_blocks[i, p, q] * r[i, q]
            z[i, p] = s


@njit(inline="always", cache=True)
def _pair_action6(nx, ny, nz, a_sq, a_sh, a_pu, a, v0, v1, v2, w0, w1, w2, sgn):
    """Force on i, torque on i and on j of the linear pair law when only one particle moves.

    ``sgn`` = +1: j moves with (v, w) and i is at rest; −1: i moves with (v, w) and j is at rest.
    """
    if sgn > 0:
        return lubrication_pair(nx, ny, nz, 0.0, v0, v1, v2, 0.0, 0.0, 0.0, w0, w1, w2, a, 0.0, a_sq, a_sh, a_pu)
    return lubrication_pair(nx, ny, nz, 0.0, -v0, -v1, -v2, w0, w1, w2, 0.0, 0.0, 0.0, a, 0.0, a_sq, a_sh, a_pu)


@njit(parallel=True, cache=True)
def sgs_apply(blocks, inv_blocks, row_start, neighbors, pn, pres, a, nchunk, r, y, acc, z):
    """z = (D + U)⁻¹ D (D + L)⁻¹ r: symmetric block Gauss–Seidel on the pairs inside each of ``nchunk`` row
    chunks (pairs across chunks are left to the outer iteration, so chunks run in parallel and the result does
    not depend on the thread count). D: the 6×6 diagonal blocks; L, U: the pair blocks, A_ji = A_ijᵀ.
    Returns r·z.
    """
    n = r.shape[0]
    s_tot = 0.0
    for c in prange(nchunk):
        lo = (c * n) // nchunk
        hi = ((c + 1) * n) // nchunk
        for i in range(lo, hi):
            for d in range(6):
                acc[i, d] = 0.0
        # forward: (D + L) y = r, pushing A_ji y_i to the later rows j of the chunk
        for i in range(lo, hi):
            for p in range(6):
                t = 0.0
                for q in range(6):
                    t += inv_blocks[i, p, q] * (r[i, q] - acc[i, q])
                y[i, p] = t
            for q in range(row_start[i], row_start[i + 1]):
                a_sq = pres[q, 0]
                j = neighbors[q]
                if a_sq == 0.0 or j >= hi:
                    continue
                fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz = _pair_action6(
                    pn[q, 0], pn[q, 1], pn[q, 2], a_sq, pres[q, 1], pres[q, 2], a,
                    y[i, 0], y[i, 1], y[i, 2], y[i, 3], y[i, 4], y[i, 5], -1.0)
                acc[j, 0] += fx
                acc[j, 1] += fy
                acc[j, 2] += fz
                acc[j, 3] -= tjx
                acc[j, 4] -= tjy
                acc[j, 5] -= tjz
        # backward: (D + U) z = D y, pulling A_ij z_j from the later rows j
        s = 0.0
        for i in range(hi - 1, lo - 1, -1):
            t6 = z[i]  # z_i is written only at the end of its row: use it as the work vector
            for p in range(6):
                t = 0.0
                for q in range(6):
                    t += blocks[i, p, q] * y[i, q]
                acc[i, p] = t
            for q in range(row_start[i], row_start[i + 1]):
                a_sq = pres[q, 0]
                j = neighbors[q]
                if a_sq == 0.0 or j >= hi:
                    continue
                fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz = _pair_action6(
                    pn[q, 0], pn[q, 1], pn[q, 2], a_sq, pres[q, 1], pres[q, 2], a,
                    z[j, 0], z[j, 1], z[j, 2], z[j, 3], z[j, 4], z[j, 5], 1.0)
                acc[i, 0] += fx
                acc[i, 1] += fy
                acc[i, 2] += fz
                acc[i, 3] += tix
                acc[i, 4] += tiy
                acc[i, 5] += tiz
            for p in range(6):
                t = 0.0
                for q in range(6):
                    t += inv_blocks[i, p, q] * acc[i, q]
                t6[p] = t
                s += r[i, p] * t
        s_tot += s
    return s_tot


@njit(parallel=True, cache=True)
def _dot(x, y):
    s = 0.0
    for i in prange(x.shape[0]):
        for d in range(6):
            s += x[i, d] * y[i, d]
    return s


@njit(parallel=True, cache=True)
def _axpy_pair(alpha, p, ap, x, r):
    """x += α p, r −= α A p; returns ‖r‖²."""
    s = 0.0
    for i in prange(x.shape[0]):
        for d in range(6):
            x[i, d] += alpha * p[i, d]
            r[i, d] -= alpha * ap[i, d]
            s += r[i, d] * r[i, d]
    return s


@njit(parallel=True, cache=True)
def _precond_dot(inv_blocks, r, z):
    """z = B⁻¹ r; returns r·z."""
    s = 0.0
    for i in prange(r.shape[0]):
        for p in range(6):
            t = 0.0
            for q in range(6):
                t += inv_blocks[i, p, q] * r[i, q]
            z[i, p] = t
            s += r[i, p] * t
    return s


@njit(parallel=True, cache=True)
def _update_direction(beta, z, p):
    for i in prange(p.shape[0]):
        for d in range(6):
            p[i, d] = z[i, d] + beta * p[i, d]


@njit(cache=True)
def _precondition(sgs, blocks, inv_blocks, row_start, neighbors, pn, pres, a, r, z, y, acc):
    if sgs:
        return sgs_apply(blocks, inv_blocks, row_start, neighbors, pn, pres, a, SGS_CHUNKS, r, y, acc, z)
    return _precond_dot(inv_blocks, r, z)


@njit(cache=True)
def pcg(rhs, x, r, z, p, ap, y, acc, buf, row_start, neighbors, pn, pres, a, diag_t, diag_r, blocks, inv_blocks,
        sgs, tol, max_it):
    """Preconditioned CG for (diag + R_pair) x = rhs from the initial x; stops at ‖r‖ ≤ tol ‖r₀‖.

    Preconditioner: 6×6 block-Jacobi, or (``sgs``) symmetric block Gauss–Seidel within row chunks.
    Returns (iterations, ‖r‖/‖r₀‖); (0, 0) when the initial guess solves the system to round-off.
    """
    matvec(x, ap, buf, row_start, neighbors, pn, pres, a, diag_t, diag_r)
    r[:, :] = rhs - ap
    r0 = math.sqrt(_dot(r, r))
    if r0 <= 1e-14 * math.sqrt(_dot(rhs, rhs)):
        return 0, 0.0
    rz = _precondition(sgs, blocks, inv_blocks, row_start, neighbors, pn, pres, a, r, z, y, acc)
    p[:, :] = z
    it = 0
    rnorm = r0
    while it < max_it:
        it += 1
        matvec(p, ap, buf, row_start, neighbors, pn, pres, a, diag_t, diag_r)
        alpha = rz / _dot(p, ap)
        rnorm = math.sqrt(_axpy_pair(alpha, p, ap, x, r))
        if rnorm <= tol * r0 or not math.isfinite(rnorm):
            break
        rz_new = _precondition(sgs, blocks, inv_blocks, row_start, neighbors, pn, pres, a, r, z, y, acc)
        _update_direction(rz_new / rz, z, p)
        rz = rz_new
    return it, rnorm / r0


@njit(parallel=True, cache=True)
def displacement_rate(u, pos, row_start, neighbors, pn, ph, pk, pres, h_floor, rate, vjump):
    """max( max_pairs |Δu_n| / max(h, h_floor),  max_i |v_i − u∞(r_i)| / d ) for the adaptive step (d = 1)."""
    n = u.shape[0]
    best = np.zeros(n)
    for i in prange(n):
        vx = u[i, 0] - rate * pos[i, 2]
        w = math.sqrt(vx * vx + u[i, 1] * u[i, 1] + u[i, 2] * u[i, 2])
        for q in range(row_start[i], row_start[i + 1]):
            if pres[q, 0] == 0.0:
                continue
            j = neighbors[q]
            dun = ((u[j, 0] - u[i, 0] - pk[q] * vjump) * pn[q, 0] + (u[j, 1] - u[i, 1]) * pn[q, 1]
                   + (u[j, 2] - u[i, 2]) * pn[q, 2])
            g = abs(dun) / max(ph[q], h_floor)
            if g > w:
                w = g
        if w != w:
            w = math.inf
        best[i] = w
    return best.max()


@njit(parallel=True, cache=True)
def thermal_velocities(seed, step, n, sd_t, sd_r, out):
    """w with ⟨w w⟩ = kT M⁻¹ (unit-variance uniform numbers of a stream of its own) for ``implicit_exact_kT``."""
    for i in prange(n):
        key = counter_key(seed, step, STREAM_EXACT_KT, i)
        for d in range(3):
            out[i, d] = sd_t * unit_uniform(key, d)
            out[i, 3 + d] = sd_r * unit_uniform(key, 3 + d)


@njit(parallel=True, cache=True)
def rfd_directions(seed, step, n, out):
    """W: unit-variance random translations (rotations 0) of a stream of its own, for the drift term."""
    for i in prange(n):
        key = counter_key(seed, step, STREAM_DRIFT, i)
        for d in range(3):
            out[i, d] = unit_uniform(key, d)
            out[i, 3 + d] = 0.0


@njit(parallel=True, cache=True)
def displaced_pairs(w, scale, vjump, cstart, cj, cn, ch, ck, a, eta0, xi_in, dn, dres):
    """Unit vectors and resistances of the compact lubricated pairs at the positions x + scale·W, from their
    separations at x, d = (h + 2a) n of the compact table (the same pairs: a pair the displacement carries across
    the hard cutoff keeps its resistances continuous). ``vjump`` = γ̇Lz when W are velocities (the midpoint): a
    pair through a z image (index k) moves apart by scale·(W_j − W_i − k γ̇Lz) in x; 0 for the RFD directions."""
    n = cstart.shape[0] - 1
    for i in prange(n):
        for q in range(cstart[i], cstart[i + 1]):
            j = cj[q]
            r0 = ch[q] + 2.0 * a
            dx = r0 * cn[q, 0] + scale * (w[j, 0] - w[i, 0] - ck[q] * vjump)
            dy = r0 * cn[q, 1] + scale * (w[j, 1] - w[i, 1])
            dz = r0 * cn[q, 2] + scale * (w[j, 2] - w[i, 2])
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            dn[q, 0] = dx / r
            dn[q, 1] = dy / r
            dn[q, 2] = dz / r
            a_sq, a_sh, a_pu = resistances(max((r - 2.0 * a) / a, xi_in), eta0, a)
            dres[q, 0] = a_sq
            dres[q, 1] = a_sh
            dres[q, 2] = a_pu


@njit(cache=True)
def lubrication_difference(u, cstart, cj, cn, ch, ck, pn1, res1, pn0, res0, a, rate, vjump, want_virial,
                           want_particle, force, virial, particle):
    """For every compact pair the full lubrication law (Lees–Edwards jump ``vjump`` and −hΓ·n shift included) at
    velocities u with the pair table (pn1, res1) minus the same with (pn0, res0): the forces/torques into ``force``
    (N, 6) and, if asked, Σ d ⊗ F_i into ``virial`` (9; half to each particle in ``particle`` (N, 9) if
    ``want_particle``), d = r_j − r_i from the table at x (cn, ch).

    Midpoint: tables x* and x; with u = 0 it is the affine part the corrector must see at x*, with u = U^{n+1} the
    lubrication the step applied beyond the evaluation at x. RFD drift: tables x + δW/2 minus x − δW/2 at
    u = A⁻¹W with rate = vjump = 0 (the linear law); times kT/δ that is the drift force."""
    n = cstart.shape[0] - 1
    force[:, :] = 0.0
    for i in range(n):
        for q in range(cstart[i], cstart[i + 1]):
            j = cj[q]
            dvx = u[j, 0] - u[i, 0] - ck[q] * vjump
            dvy = u[j, 1] - u[i, 1]
            dvz = u[j, 2] - u[i, 2]
            f1 = lubrication_pair(pn1[q, 0], pn1[q, 1], pn1[q, 2], ch[q], dvx, dvy, dvz, u[i, 3], u[i, 4], u[i, 5],
                                  u[j, 3], u[j, 4], u[j, 5], a, rate, res1[q, 0], res1[q, 1], res1[q, 2])
            f0 = lubrication_pair(pn0[q, 0], pn0[q, 1], pn0[q, 2], ch[q], dvx, dvy, dvz, u[i, 3], u[i, 4], u[i, 5],
                                  u[j, 3], u[j, 4], u[j, 5], a, rate, res0[q, 0], res0[q, 1], res0[q, 2])
            for d in range(3):
                df = f1[d] - f0[d]
                force[i, d] += df
                force[j, d] -= df
                force[i, 3 + d] += f1[3 + d] - f0[3 + d]
                force[j, 3 + d] += f1[6 + d] - f0[6 + d]
            if want_virial:
                r0 = ch[q] + 2.0 * a
                for al in range(3):
                    for be in range(3):
                        w = r0 * cn[q, al] * (f1[be] - f0[be])
                        virial[3 * al + be] += w
                        if want_particle:
                            particle[i, 3 * al + be] += 0.5 * w
                            particle[j, 3 * al + be] += 0.5 * w


# ---------------------------------------------------------------------------- the integrator
class ImplicitIntegrator:
    """Implicit pair-drag step with adaptive Δt, attached to a :class:`NativeEngine` (see module docstring)."""

    def __init__(self, engine):
        self.engine = engine
        run = engine.config.run
        self.tolerance = run.cg_tolerance
        self.max_iterations = run.cg_max_iterations
        self.sgs = run.cg_preconditioner == "block_sgs"
        self.adaptive = run.adaptive
        self.dt_min = run.dt_min
        self.dt_max = run.dt_max
        self.fraction = run.adapt_fraction
        self.gap_floor = run.adapt_gap_floor
        self.exact_kT = run.implicit_exact_kT
        self.drift = run.implicit_drift
        self.midpoint = run.implicit_midpoint
        self.dt = engine.dt
        self.cg_iterations = 0
        self.cg_residual = 0.0
        self.total_iterations = 0
        self.solves = 0
        self._n = -1
        self._npairs = -1
        self._factored = None

    # ------------------------------------------------------------------ set-up
    @property
    def mass(self):
        from .engine import INERTIA, MASS

        return MASS, INERTIA

    def _allocate(self, n: int) -> None:
        if n != self._n:
            self.buf = np.zeros((N_CHUNKS, n, 6))
            self.blk_buf = np.zeros((N_CHUNKS, n, N_BLOCK))
            self.inv_blocks = np.zeros((n, 6, 6))
            self.blocks = np.zeros((n, 6, 6))
            self.u = np.zeros((n, 6))
            self.du = np.zeros((n, 6))
            self.rhs = np.zeros((n, 6))
            self.w = np.zeros((n, 6))
            self.v_rfd = np.zeros((n, 6))
            self.y_rfd = np.zeros((n, 6))
            self.f_drift = np.zeros((n, 6))
            self.zero6 = np.zeros((n, 6))
            self._vir9 = np.zeros(9)
            self._part9 = np.zeros((1, 9))
            self._vecs = [np.zeros((n, 6)) for _ in range(6)]
            self.zero3 = np.zeros((n, 3))
            self.zero3b = np.zeros((n, 3))
            self.cstart = np.zeros(n + 1, dtype=np.int64)
            self._n = n
        m = max(self.engine.verlet.n_pairs, 1)
        if m > self._npairs:
            m = int(m * 1.2) + 16
            self.pn = np.zeros((m, 3))
            self.ph = np.zeros(m)
            self.pk = np.zeros(m)
            self.pres = np.zeros((m, 3))
            self.cj = np.zeros(m, dtype=np.int64)
            self.cn = np.zeros((m, 3))
            self.ch = np.zeros(m)
            self.ck = np.zeros(m)
            self.cres = np.zeros((m, 3))
            self.dn = np.zeros((2, m, 3))
            self.dres = np.zeros((2, m, 3))
            self._npairs = m

    def coefficients(self, dt: float | None = None, inertia: bool = True) -> tuple[float, float]:
        """(diag_t, diag_r): the one-body diagonal of M/Δt + R (``inertia=False``: of R alone)."""
        eng = self.engine
        dt = self.dt if dt is None else dt
        mass, inert = self.mass
        eta0 = eng.config.model.solvent_viscosity
        from .engine import RADIUS

        zt = 6.0 * math.pi * eta0 * RADIUS if eng.settings.drag else 0.0
        zr = 8.0 * math.pi * eta0 * RADIUS**3 if eng.settings.drag else 0.0
        if inertia:
            return mass / dt + zt, inert / dt + zr
        return zt, zr

    def prepare(self, state) -> None:
        """Neighbour list (if needed) and the per-step pair data at the state's positions."""
        eng = self.engine
        if eng.verlet.row_start is None:
            eng.rebuild(state)
        self._allocate(state.n)
        from .engine import RADIUS

        p = eng.params
        box = state.box
        build_pairs(state.positions, eng.verlet.row_start, eng.verlet.neighbors, box.lx, box.ly, box.lz, box.shift,
                    RADIUS, eng.config.model.solvent_viscosity, p[pairmod.P_XI_IN], p[pairmod.P_R_LUB],
                    bool(eng.settings.lubrication), self.pn, self.ph, self.pk, self.pres)
        self._factored = None  # the preconditioner belongs to the previous pair table
        self.n_lubricated = compact_pairs(eng.verlet.row_start, eng.verlet.neighbors, self.pn, self.ph, self.pk,
                                          self.pres, self.cstart, self.cj, self.cn, self.ch, self.ck, self.cres)

    # ------------------------------------------------------------------ linear algebra
    def apply(self, x: np.ndarray, y: np.ndarray | None = None, inertia: bool = True, dt: float | None = None):
        """y = (M/Δt + R) x (``inertia=False``: R x) for x of shape (N, 6); needs :meth:`prepare`."""
        from .engine import RADIUS

        y = np.empty_like(x) if y is None else y
        dt_, dr_ = self.coefficients(dt, inertia)
        eng = self.engine
        matvec(x, y, self.buf, self.cstart, self.cj, self.cn, self.cres, RADIUS, dt_, dr_)
        return y

    def solve(self, rhs: np.ndarray, x: np.ndarray, dt: float | None = None,
              tolerance: float | None = None, midpoint: bool = False) -> tuple[int, float]:
        """Preconditioned CG for (M/Δt + R) x = rhs, x holding the initial guess, to ‖r‖ ≤ tolerance ‖r₀‖
        (default ``run.cg_tolerance``); ``midpoint``: with R at the midpoint table (``dn[0]``, ``dres[0]``).

        Returns (iterations, ‖r‖/‖r₀‖), r₀ = rhs − A x₀ the residual of the initial guess. The 6×6 blocks are
        built once per pair table and Δt (the drift's solve and the step's share them).
        """
        from .engine import RADIUS

        dt_, dr_ = self.coefficients(dt)
        rs, nb = self.cstart, self.cj
        pn, pres = (self.dn[0], self.dres[0]) if midpoint else (self.cn, self.cres)
        if self._factored != (dt_, dr_, midpoint):
            block_jacobi(rs, nb, pn, pres, RADIUS, dt_, dr_, self.blk_buf, self.inv_blocks, self.blocks)
            self._factored = (dt_, dr_, midpoint)
        r, z, p, ap, y, acc = self._vecs
        return pcg(rhs, x, r, z, p, ap, y, acc, self.buf, rs, nb, pn, pres, RADIUS, dt_, dr_, self.blocks,
                   self.inv_blocks, self.sgs, self.tolerance if tolerance is None else tolerance,
                   self.max_iterations)

    # ------------------------------------------------------------------ stepping
    def step(self, state, want_virial: bool = False, want_particle: bool = False) -> None:
        eng = self.engine
        from .engine import INERTIA, MASS

        dt = self.dt
        eng.dt = dt
        box = state.box
        lz = box.lz
        box.strain += eng.rate * dt
        self._allocate(state.n)
        step_disp, total_disp = kick_drift(state.positions, state.velocities, state.omegas, self.zero3, self.zero3b,
                                           eng.disp, dt, 1.0 / MASS, 1.0 / INERTIA, box.lx, box.ly, lz, box.shift,
                                           eng.rate)
        state.step += 1
        state.time += dt
        limit = 0.1 + eng.rate * lz * dt
        if not step_disp < limit:
            eng._diagnose(state, step_disp)
        if eng.verlet.needs_rebuild(total_disp, box.strain):
            eng.rebuild(state)
        self.prepare(state)
        exact = self.exact_kT and eng.kT > 0 and eng.settings.brownian
        # F(x^{n+1}, U^n): the contact springs advance by the slip of U^n, the velocities of this drift
        eng.compute_forces(state, state.step)
        du, rhs = self.du, self.rhs
        rhs[:, :3] = eng.force
        rhs[:, 3:] = eng.torque
        if exact:
            thermal_velocities(state.seed, state.step, state.n, math.sqrt(eng.kT / MASS),
                               math.sqrt(eng.kT / INERTIA), self.w)
            rhs += self.apply(self.w, inertia=False)
        brownian_lub = eng.kT > 0 and eng.settings.brownian and eng.settings.lubrication
        drift = self.drift and brownian_lub
        midpoint = self.midpoint and brownian_lub
        if drift:
            rhs += self.drift_force(state)
        du[:] = 0.0
        if midpoint:
            it, res = self._midpoint_solve(state)
        else:
            it, res = self.solve(rhs, du)
            state.velocities += du[:, :3]
            state.omegas += du[:, 3:]
        self.cg_iterations, self.cg_residual = it, res
        self.total_iterations += it
        self.solves += 1
        if want_virial:
            eng.compute_forces(state, state.step, True, want_particle, update_history=False)
            if exact:
                self._exact_kT_virial(state, want_particle)
            if drift:
                self._add_drift_virial(state, want_particle)
            if midpoint:
                self._add_midpoint_virial(state, want_particle)
        if self.adaptive:
            self.u[:, :3] = state.velocities
            self.u[:, 3:] = state.omegas
            self.dt = self.next_dt(state)
        eng.steps_done += 1

    def drift_force(self, state, directions: np.ndarray | None = None) -> np.ndarray:
        """F_d = −kT E_W[(∂_W R) A⁻¹ W] by a random finite difference (see the module docstring):
        −(kT/δ) [R_pair(x + δW/2) − R_pair(x − δW/2)] A⁻¹W with one W per step (translations only); needs
        :meth:`prepare`. ``directions`` replaces the random W."""
        eng = self.engine
        from .engine import RADIUS

        p = eng.params
        if directions is None:
            rfd_directions(state.seed, state.step, state.n, self.w)
        else:  # given W (tests: the unit vectors one by one give the exact divergence term)
            self.w[:] = directions
        self.v_rfd[:] = 0.0
        self.solve(self.w, self.v_rfd, tolerance=min(RFD_CG_LOOSER * self.tolerance, RFD_CG_TOLERANCE))
        out = self.f_drift
        eta0 = eng.config.model.solvent_viscosity
        for k, sign in enumerate((1.0, -1.0)):
            displaced_pairs(self.w, 0.5 * sign * RFD_DELTA, 0.0, self.cstart, self.cj, self.cn, self.ch, self.ck,
                            RADIUS, eta0, p[pairmod.P_XI_IN], self.dn[k], self.dres[k])
            matvec(self.v_rfd, self.y_rfd, self.buf, self.cstart, self.cj, self.dn[k], self.dres[k], RADIUS, 0.0, 0.0)
            if sign > 0:
                out[:] = self.y_rfd
            else:
                out -= self.y_rfd
        out *= -eng.kT / RFD_DELTA
        return out

    def _midpoint_solve(self, state) -> tuple[int, float]:
        """The Fixman midpoint step (module docstring): predictor ΔU_p = A(x)⁻¹F(x, U^n) to the drift's looser
        tolerance, the pair table at x* = x + ½Δt(U^n + ΔU_p), corrector A(x*) U^{n+1} = A(x) U^n + F(x, U^n)
        + L(x*, 0) − L(x, 0) from U^n + ΔU_p. Leaves U^{n+1} in the state and in ``u``; returns the corrector's
        (iterations, residual)."""
        eng = self.engine
        from .engine import RADIUS

        p = eng.params
        du, rhs, u = self.du, self.rhs, self.u
        self.solve(rhs, du, tolerance=min(RFD_CG_LOOSER * self.tolerance, RFD_CG_TOLERANCE))
        u[:, :3] = state.velocities
        u[:, 3:] = state.omegas
        rhs2 = self.apply(u, self.y_rfd)  # A(x) U^n (y_rfd is free: no RFD in this scheme)
        rhs2 += rhs
        u += du
        vjump = eng.rate * state.box.lz
        displaced_pairs(u, 0.5 * self.dt, vjump, self.cstart, self.cj, self.cn, self.ch, self.ck,
                        RADIUS, eng.config.model.solvent_viscosity, p[pairmod.P_XI_IN], self.dn[0], self.dres[0])
        # the affine part (jump, −hΓ·n) of the lubrication at x* instead of x
        lubrication_difference(self.zero6, self.cstart, self.cj, self.cn, self.ch, self.ck, self.dn[0], self.dres[0],
                               self.cn, self.cres, RADIUS, eng.rate, vjump, False, False, self.f_drift, self._vir9,
                               self._part9)
        rhs2 += self.f_drift
        # relative to the corrector's own initial residual: what it must resolve is the midpoint's change to the
        # predictor's velocities, the drift; to ‖F‖ instead (7.7 instead of 10.3 iterations frictionless at γ̇ = 1)
        # the repulsion pressure moved 1.7 (1.5 combined errors) back toward the plain step's bias
        it, res = self.solve(rhs2, u, midpoint=True)
        state.velocities[:] = u[:, :3]
        state.omegas[:] = u[:, 3:]
        return it, res

    def _add_midpoint_virial(self, state, want_particle):
        """Book the lubrication law at x* minus that at x, at U^{n+1} — the part of the applied lubrication force
        that the force evaluation at x (on sample steps) does not see — under lubrication."""
        self.u[:, :3] = state.velocities
        self.u[:, 3:] = state.omegas
        rate = self.engine.rate
        self._book_lubrication_difference(state, self.u, 0, self.cn, self.cres, rate, rate * state.box.lz, 1.0,
                                          want_particle)

    def _add_drift_virial(self, state, want_particle):
        """Book the drift force's pair virial under lubrication: it is the mean force of the Brownian motion against
        the configuration dependence of the lubrication resistance, and it is not zero-mean, so keeping it out of
        the Brownian law leaves that law zero-mean (``viscosity_nonbrownian`` stays unbiased)."""
        self._book_lubrication_difference(state, self.v_rfd, 0, self.dn[1], self.dres[1], 0.0, 0.0,
                                          self.engine.kT / RFD_DELTA, want_particle)

    def _book_lubrication_difference(self, state, u, table, pn0, res0, rate, vjump, scale, want_particle):
        """Add ``scale`` × the pair virial of :func:`lubrication_difference` (table ``dn[table]`` minus (pn0, res0))
        to the lubrication law of the engine's last virial (and per-particle virial)."""
        eng = self.engine
        from .engine import RADIUS

        vir = np.zeros(9)
        part = np.zeros((state.n, 9)) if want_particle else np.zeros((1, 9))
        lubrication_difference(u, self.cstart, self.cj, self.cn, self.ch, self.ck, self.dn[table], self.dres[table],
                               pn0, res0, RADIUS, rate, vjump, True, want_particle, self.f_drift, vir, part)
        eng.last_virial[pairmod.F_LUB] += scale * vir.reshape(3, 3)
        if want_particle:
            eng.last_particle_virial[:, pairmod.F_LUB] += scale * part.reshape(state.n, 3, 3)

    def _exact_kT_virial(self, state, want_particle):
        """Move the virial of the pair part of R w from the lubrication into the Brownian law (see docstring).

        The lubrication law at velocities w with γ̇ = 0 (no jump, no affine terms) is exactly −R_pair w.
        """
        eng = self.engine
        vel, omg = state.velocities, state.omegas
        keep_v = eng.last_virial.copy()
        keep_p = eng.last_particle_virial.copy() if want_particle else None
        rate = eng.rate
        state.velocities = np.ascontiguousarray(self.w[:, :3])
        state.omegas = np.ascontiguousarray(self.w[:, 3:])
        eng.rate = 0.0
        try:
            eng.compute_forces(state, state.step, True, want_particle, update_history=False)
        finally:
            state.velocities, state.omegas = vel, omg
            eng.rate = rate
        lub, brown = pairmod.F_LUB, pairmod.F_BROWN
        keep_v[brown] -= eng.last_virial[lub]
        eng.last_virial = keep_v
        if want_particle:
            keep_p[:, brown] -= eng.last_particle_virial[:, lub]
            eng.last_particle_virial = keep_p

    def next_dt(self, state) -> float:
        eng = self.engine
        p = eng.params
        from .engine import RADIUS

        h_floor = self.gap_floor if self.gap_floor > 0 else p[pairmod.P_XI_IN] * RADIUS
        g = displacement_rate(self.u, state.positions, self.cstart, self.cj, self.cn, self.ch, self.ck, self.cres,
                              h_floor, eng.rate, eng.rate * state.box.lz)
        target = self.fraction / g if g > 0 else self.dt_max
        return float(min(max(min(GROW * self.dt, target), self.dt_min), self.dt_max))

    # ------------------------------------------------------------------ bookkeeping
    def start(self, state, forces: dict | None = None) -> None:
        if forces is not None and "dt" in forces:
            self.dt = float(np.asarray(forces["dt"]))
        self.engine.dt = self.dt

    def saved(self) -> dict:
        return {"dt": np.float64(self.dt)}

    def thermo(self) -> dict:
        return {"dt": self.engine.dt, "cg_iterations": self.cg_iterations, "cg_residual": self.cg_residual}
