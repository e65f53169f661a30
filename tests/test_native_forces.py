"""Physics of the native force evaluation: two-sphere analytics, Newton's third law, Lees–Edwards invariance."""

import math

import numpy as np
import pytest

from conftest import base_config, dense_state, two_sphere_state
from densesusp.engines.native import ForceSettings, NativeEngine

A = 0.5
ETA0 = 1.0


def coeffs(h, h_in=1e-4):
    """Independent restatement of the Ball–Melrose coefficients of shared/MODEL.md (gap in radii)."""
    xi = max(h / A, h_in / A)
    l = math.log(1 / xi)
    return (6 * math.pi * ETA0 * A * (1 / (4 * xi) + 9 / 40 * l), 6 * math.pi * ETA0 * A * l / 6,
            8 * math.pi * ETA0 * A**3 * 3 / 160 * l)


def evaluate(state, rate=0.0, lubrication=True, repulsion=False, drag=False, **cfg):
    config = base_config(shear__rate=max(rate, 1.0), **cfg)
    eng = NativeEngine(config, threads=1, kT=0.0, rate=rate,
                       settings=ForceSettings(lubrication=lubrication, brownian=False, repulsion=repulsion, drag=drag))
    eng.start(state)
    eng.compute_forces(state, state.step, want_virial=True, want_particle=True)
    return eng


@pytest.mark.parametrize("h", [0.3, 0.05, 0.01, 1e-3])
@pytest.mark.parametrize("direction", [(0, 0, 1), (1, 2, -0.5)])
def test_squeeze_force_and_third_law(h, direction):
    st = two_sphere_state(1.0 + h, direction)
    n = np.asarray(direction, float) / np.linalg.norm(direction)
    st.velocities[0] = 0.3 * n
    st.velocities[1] = -0.2 * n  # approaching at 0.5
    eng = evaluate(st)
    a_sq, _, _ = coeffs(h)
    expected = a_sq * (-0.5) * n  # F_i = a_sq (Δv·n) n: i is pushed back, away from j
    np.testing.assert_allclose(eng.force[0], expected, rtol=1e-12)
    np.testing.assert_allclose(eng.force[1], -expected, rtol=1e-12)
    np.testing.assert_allclose(eng.torque, 0.0, atol=1e-12)


def test_shear_force_and_torques():
    h = 0.02
    st = two_sphere_state(1.0 + h, (0, 0, 1))
    st.velocities[1] = [0.4, 0.0, 0.0]  # j slides along x above i
    eng = evaluate(st)
    _, a_sh, _ = coeffs(h)
    np.testing.assert_allclose(eng.force[0], [a_sh * 0.4, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(eng.force[1], [-a_sh * 0.4, 0, 0], rtol=1e-12)
    # τ_i = τ_j = a n × F_sh,i  with n = ẑ, F = a_sh 0.4 x̂  ->  a a_sh 0.4 ŷ
    np.testing.assert_allclose(eng.torque[0], [0, A * a_sh * 0.4, 0], rtol=1e-12)
    np.testing.assert_allclose(eng.torque[1], [0, A * a_sh * 0.4, 0], rtol=1e-12)


def test_rolling_spheres_feel_no_shear_force():
    # surface velocities cancel: v_j − v_i − a(ω_i + ω_j) × n = 0 with ω_i = ω_j = (0, 0.4, 0)... sign: (ω×n)_x = ω_y n_z
    h = 0.02
    st = two_sphere_state(1.0 + h, (0, 0, 1))
    st.velocities[1] = [0.4, 0, 0]
    st.omegas[:] = [0.0, 0.4, 0.0]  # a (ω_i+ω_j) × ẑ = 0.5·0.8·x̂ = 0.4 x̂
    eng = evaluate(st)
    # what remains is the pump torque only if ω differ (they don't): all zero
    np.testing.assert_allclose(eng.force, 0.0, atol=1e-12)
    np.testing.assert_allclose(eng.torque, 0.0, atol=1e-12)


def test_pump_torque():
    h = 0.05
    st = two_sphere_state(1.0 + h, (1, 0, 0))
    st.omegas[0] = [0.0, 0.0, -0.3]
    st.omegas[1] = [0.7, 0.0, 0.2]  # ω_t = (I − nn)(ω_j − ω_i) = (0, 0, 0.5); the x part is twist (no term)
    st.velocities[:] = 0.0
    eng = evaluate(st)
    _, a_sh, a_pu = coeffs(h)
    # shear part from the rolling mismatch: Δv = −a (ω_i + ω_j) × n = −0.5 (0.7,0,−0.1) × x̂ = (0, −0.05, 0)·... compute
    s = st.omegas[0] + st.omegas[1]
    dv = -A * np.cross(s, [1, 0, 0])
    vt = dv - dv.dot([1, 0, 0]) * np.array([1, 0, 0])
    f_sh = a_sh * vt
    t_sh = A * np.cross([1, 0, 0], f_sh)
    t_pu = a_pu * np.array([0, 0, 0.5])
    np.testing.assert_allclose(eng.force[0], f_sh, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(eng.torque[0], t_sh + t_pu, rtol=1e-12)
    np.testing.assert_allclose(eng.torque[1], t_sh - t_pu, rtol=1e-12)


def test_inner_gap_regularisation_and_overlap():
    ref = two_sphere_state(1.0 + 1e-4)
    ref.velocities[1] = [0, 0, -1.0]
    f_ref = evaluate(ref).force[0].copy()
    for h in (5e-5, 0.0, -0.01):  # below h_in, at contact and overlapping: frozen at ξ_in
        st = two_sphere_state(1.0 + h)
        st.velocities[1] = [0, 0, -1.0]
        np.testing.assert_allclose(evaluate(st).force[0], f_ref, rtol=1e-12)
    a_sq, _, _ = coeffs(0.0)
    assert f_ref[2] == pytest.approx(-a_sq)


def test_overlap_shifts_affine_term_by_raw_gap():
    # Δv_lub = Δv − h Γ·n uses the raw gap (negative on overlap): two spheres at rest in a flow, n = ẑ
    for h in (0.2, -0.01):
        st = two_sphere_state(1.0 + h, (0, 0, 1))
        eng = evaluate(st, rate=2.0)
        _, a_sh, _ = coeffs(h)
        np.testing.assert_allclose(eng.force[0], [-a_sh * h * 2.0, 0, 0], rtol=1e-12)


def test_outer_cutoff_is_hard():
    inside = two_sphere_state(1.4999)
    inside.velocities[1] = [0, 0, 1.0]
    assert abs(evaluate(inside).force[0, 2]) > 0
    outside = two_sphere_state(1.5)
    outside.velocities[1] = [0, 0, 1.0]
    np.testing.assert_array_equal(evaluate(outside).force, 0.0)


def test_yukawa_force_truncated_at_cutoff():
    for h in (0.0, 0.02, 0.0999):
        st = two_sphere_state(1.0 + h, (0, 1, 0))
        eng = evaluate(st, lubrication=False, repulsion=True)
        np.testing.assert_allclose(eng.force[0], [0, -1000.0 * math.exp(-100 * h), 0], rtol=1e-12)
        np.testing.assert_allclose(eng.force[1], [0, 1000.0 * math.exp(-100 * h), 0], rtol=1e-12)
    st = two_sphere_state(1.1 + 1e-9, (0, 1, 0))
    np.testing.assert_array_equal(evaluate(st, lubrication=False, repulsion=True).force, 0.0)


def test_drag_toward_affine_flow_and_spin():
    st = two_sphere_state(5.0, (1, 0, 0))
    rate = 2.0
    st.velocities[:] = 0.0
    st.omegas[:] = 0.0
    eng = evaluate(st, rate=rate, lubrication=False, drag=True)
    z = st.positions[:, 2]
    np.testing.assert_allclose(eng.force[:, 0], 6 * math.pi * ETA0 * A * rate * z, rtol=1e-12)
    np.testing.assert_allclose(eng.torque[:, 1], 8 * math.pi * ETA0 * A**3 * rate / 2, rtol=1e-12)


def test_pair_across_lees_edwards_boundary_matches_interior_pair():
    """The same pair, straddling the sheared z face, feels the same forces as in the interior."""
    rate, strain, L = 1.5, 0.37, 10.0
    h = 0.03
    n = np.array([0.3, 0.2, 1.0])
    n /= np.linalg.norm(n)
    rel_v = np.array([0.2, -0.1, -0.3])
    interior = two_sphere_state(1.0 + h, n, L, strain, center=(5.0, 5.0, 5.0))
    interior.velocities[0] = rate * interior.positions[0, 2] * np.array([1, 0, 0])
    interior.velocities[1] = interior.velocities[0] + rel_v + rate * (interior.positions[1, 2] - interior.positions[0, 2]) * np.array([1, 0, 0])
    interior.omegas[:] = [[0.1, 0.5, -0.2], [0.3, 0.4, 0.0]]
    f_int = evaluate(interior, rate=rate)
    # move the pair to the top face: j crosses z = L, so it is stored at z − L with x − shift and v_x − γ̇ L
    edge = interior.copy()
    dz = L - 0.5 * (edge.positions[0, 2] + edge.positions[1, 2])
    edge.positions[:, 2] += dz
    edge.velocities[:, 0] += rate * dz
    edge.box.wrap(edge.positions, edge.velocities, rate)
    assert edge.positions[1, 2] < 1.0  # j now sits at the bottom
    f_edge = evaluate(edge, rate=rate)
    # forces relative to the affine drag are the same; lubrication depends only on relative motion
    np.testing.assert_allclose(f_edge.force, f_int.force, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(f_edge.torque, f_int.torque, rtol=1e-10, atol=1e-10)


def dense_eval(state, rate, drag=False):
    cfg = base_config(shear__rate=rate)
    eng = NativeEngine(cfg, threads=2, kT=1.0, rate=rate,
                       settings=ForceSettings(lubrication=True, brownian=True, repulsion=True, drag=drag))
    eng.start(state)
    eng.compute_forces(state, 17, want_virial=True, want_particle=True)
    return eng


def test_newton_third_law_and_momentum_balance_dense():
    st = dense_state(500, 0.54, rate=1.0, strain=0.31)
    eng = dense_eval(st, 1.0)
    # pair forces (lubrication + pair Brownian + Yukawa; no one-body drag or noise) sum to zero to round-off
    np.testing.assert_allclose(eng.force.sum(axis=0), 0.0, atol=1e-13 * np.abs(eng.force).sum())
    # the one-body drag is the only external force: with it on, Σ F = −6πη0a Σ (v − u∞) (+ zero-sum noise off)
    eng2 = evaluate(st, rate=1.0, repulsion=True, drag=True)
    drag = -6 * np.pi * 0.5 * (st.velocities - np.outer(st.positions[:, 2], [1.0, 0, 0])).sum(axis=0)
    np.testing.assert_allclose(eng2.force.sum(axis=0), drag, rtol=1e-9, atol=1e-10 * np.abs(eng2.force).sum())
    # (angular momentum is not a pair invariant here: Ball–Melrose shear torques a n × F act on both spheres,
    #  so τ_i + τ_j = 2a n × F ≠ d × F off contact — the solvent takes the difference)


def test_forces_unchanged_by_equivalent_tilt():
    """Strain γ and γ − Lx/Lz (a flipped box) describe the same periodic system."""
    st = dense_state(500, 0.54, rate=1.0, strain=0.31)
    e1 = dense_eval(st, 1.0, drag=False)
    f1, t1, v1 = e1.force.copy(), e1.torque.copy(), e1.last_virial.copy()
    st2 = st.copy()
    st2.box.strain = 0.31 - 1.0
    e2 = dense_eval(st2, 1.0, drag=False)
    np.testing.assert_allclose(e2.force, f1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(e2.torque, t1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(e2.last_virial, v1, rtol=1e-9, atol=1e-9)


def test_forces_unchanged_by_shift_across_boundary():
    """Translating the whole configuration by Δz (wrapping through the sheared face) changes nothing relative."""
    rate = 1.0
    st = dense_state(500, 0.54, rate=rate, strain=0.2)
    e1 = dense_eval(st, rate)
    f1, t1, v1 = e1.force.copy(), e1.torque.copy(), e1.last_virial.sum(axis=0).copy()
    st2 = st.copy()
    dz = 0.37 * st.box.lz
    st2.positions[:, 2] += dz
    st2.velocities[:, 0] += rate * dz  # the whole flow moves with the frame: relative velocities unchanged
    st2.box.wrap(st2.positions, st2.velocities, rate)
    e2 = dense_eval(st2, rate)
    np.testing.assert_allclose(e2.force, f1, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(e2.torque, t1, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(e2.last_virial.sum(axis=0), v1, rtol=1e-9, atol=1e-8)


def test_per_particle_stress_sums_to_total():
    from densesusp.engines.observables import measure, particle_stress

    rate = 1.0
    st = dense_state(500, 0.54, rate=rate, strain=0.1)
    eng = dense_eval(st, rate, drag=True)
    row = measure(st, eng.last_virial, 1.0, rate)
    parts = particle_stress(st, eng.last_particle_virial, 1.0, rate)
    total = parts["stress"].sum(axis=0) / st.box.volume
    assert total[0, 2] == pytest.approx(row["sigma_xz"], rel=1e-10)
    assert total[2, 0] == pytest.approx(row["sigma_zx"], rel=1e-10)
    assert -np.trace(total) / 3 == pytest.approx(row["pressure"], rel=1e-10)
    for law in ("lubrication", "brownian", "repulsion", "stresslet", "kinetic"):
        assert parts[f"stress_xz_{law}"].sum() / st.box.volume == pytest.approx(row[f"sigma_xz_{law}"], rel=1e-10,
                                                                                abs=1e-12)
    # the stresslet alone gives η = 2.5 φ exactly
    assert row["sigma_xz_stresslet"] / rate == pytest.approx(2.5 * st.volume_fraction, rel=1e-12)


def test_brownian_noise_is_reproducible_and_thread_independent():
    import numba

    st = dense_state(500, 0.54, rate=1.0)
    cfg = base_config(shear__rate=1.0)
    out = []
    for threads in (1, 2):
        eng = NativeEngine(cfg, threads=threads, kT=1.0, rate=1.0)
        eng.start(st)
        eng.compute_forces(st, 5)
        out.append(eng.force.copy())
        eng.compute_forces(st, 6)
        assert not np.allclose(eng.force, out[-1])  # a fresh draw every step
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    np.testing.assert_array_equal(out[0], out[1])


def test_cell_list_and_all_pairs_search_give_the_same_pairs(monkeypatch):
    """The triclinic 27-cell search and the all-pairs fallback (small boxes) find the same pairs at any tilt."""
    from densesusp.engines.native import neighbors

    st = dense_state(500, 0.54, strain=0.37)
    b = st.box

    def pairs():
        rs, nb = neighbors.build_half_list(st.positions, b.lx, b.ly, b.lz, b.shift, 1.7)
        return {(i, int(j)) for i in range(st.n) for j in nb[rs[i]:rs[i + 1]]}

    by_cells = pairs()
    monkeypatch.setattr(neighbors, "cell_counts", lambda *a: (1, 1, 1))
    assert pairs() == by_cells and len(by_cells) > 2000


def test_compute_takes_rate_dt_and_velocities_as_arguments_and_leaves_the_state_alone():
    """``ForceComputation.compute(state, step, *, rate, dt, velocities=...)``: the evaluation at given velocities is
    the evaluation of a state holding them, the state is not touched, and the result is linear in the velocities
    with γ̇ = 0 and no noise (the lubrication law at velocities w is −R w: the exact-kT virial relies on it)."""
    st = dense_state(n=300, phi=0.5, seed=4)
    eng = NativeEngine(base_config(shear__rate=1.0), threads=1, kT=0.0,
                       settings=ForceSettings(lubrication=True, brownian=False, repulsion=False, drag=True))
    eng.start(st)
    f = eng.forces
    w = np.random.default_rng(5).normal(size=(st.n, 6))
    before = st.velocities.copy(), st.omegas.copy()
    at_w = f.compute(st, 3, rate=0.0, dt=1e-4, virial=True, velocities=np.ascontiguousarray(w[:, :3]),
                     omegas=np.ascontiguousarray(w[:, 3:]))
    got = (at_w.force.copy(), at_w.torque.copy(), at_w.virial.copy())
    np.testing.assert_array_equal(st.velocities, before[0])
    np.testing.assert_array_equal(st.omegas, before[1])
    held = st.copy()
    held.velocities[:] = w[:, :3]
    held.omegas[:] = w[:, 3:]
    ref = f.compute(held, 3, rate=0.0, dt=1e-4, virial=True)
    for a, b in zip(got, (ref.force, ref.torque, ref.virial)):
        np.testing.assert_array_equal(a, b)
    doubled = f.compute(st, 3, rate=0.0, dt=1e-4, velocities=np.ascontiguousarray(2 * w[:, :3]),
                        omegas=np.ascontiguousarray(2 * w[:, 3:]))
    np.testing.assert_allclose(doubled.force, 2 * got[0], rtol=0, atol=1e-9 * np.abs(got[0]).max())
    assert np.abs(got[0]).max() > 0
