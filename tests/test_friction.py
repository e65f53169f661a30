"""Frictional contacts of the native engine (shared/MODEL.md, Forces 5): two-sphere stick/slip against hand
computation, history life cycle, frame covariance, dissipation, Newton's third law, Verlet rebuilds, exact resume
and a short sheared dense run."""

import math

import numpy as np
import pytest

from conftest import base_config, dense_state, run_until_killed, two_sphere_state
from densesusp.engines.native import ForceSettings, NativeEngine

A = 0.5
K = 1000.0
DT = 2e-5


def friction_engine(state, mu=1.0, k=K, dt=DT, lubrication=False, brownian=False, drag=False, rate=0.0, kT=0.0,
                    threads=1, **cfg):
    config = base_config(shear__rate=cfg.pop("shear__rate", max(rate, 1.0)), model__friction=True,
                         model__friction_coefficient=mu, model__contact_stiffness=k, run__timestep=dt, **cfg)
    eng = NativeEngine(config, threads=threads, kT=kT, rate=rate,
                       settings=ForceSettings(lubrication=lubrication, brownian=brownian, repulsion=True, drag=drag))
    eng.start(state)
    return eng


def spring(eng):
    c = eng.contacts()
    return c["spring"][0] if len(c["pairs"]) else np.zeros(3)


def surface_velocity(st, n):
    """Plain relative surface velocity Δv = v_j − v_i − a (ω_i + ω_j) × n and its tangential part."""
    dv = st.velocities[1] - st.velocities[0] - A * np.cross(st.omegas[0] + st.omegas[1], n)
    return dv, dv - np.dot(dv, n) * n


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def test_hookean_normal_force_replaces_yukawa():
    delta = 0.013
    n = unit((1.0, -2.0, 0.7))
    st = two_sphere_state(1.0 - delta, n)
    eng = friction_engine(st)
    eng.compute_forces(st, 0)
    np.testing.assert_allclose(eng.force[0], -K * delta * n, rtol=1e-9)
    np.testing.assert_allclose(eng.force[1], K * delta * n, rtol=1e-9)
    np.testing.assert_allclose(eng.torque, 0.0, atol=1e-14)
    # no force at all outside contact (Yukawa would push at r < 1.1)
    st2 = two_sphere_state(1.02, n)
    eng2 = friction_engine(st2)
    eng2.compute_forces(st2, 0)
    np.testing.assert_array_equal(eng2.force, 0.0)


def test_stick_spring_grows_by_tangential_velocity_times_dt():
    delta = 0.01
    n = unit((0.3, 1.0, -0.4))
    st = two_sphere_state(1.0 - delta, n)
    st.velocities[0] = [0.1, -0.3, 0.2]
    st.velocities[1] = [0.5, 0.2, -0.1]  # has a normal part: it must not enter s
    st.omegas[0] = [0.4, 0.0, -1.0]
    st.omegas[1] = [-0.2, 0.7, 0.3]
    dv, dvt = surface_velocity(st, n)
    assert np.linalg.norm(dvt) > 0.05 and abs(np.dot(dv, n)) > 0.05
    eng = friction_engine(st)
    np.testing.assert_array_equal(spring(eng), 0.0)  # start: no increment at the first call of a run
    for m in range(1, 6):
        eng.compute_forces(st, m, want_virial=True)
        s = spring(eng)
        np.testing.assert_allclose(s, m * dvt * DT, rtol=1e-10, atol=1e-18)
        assert np.dot(s, n) == pytest.approx(0.0, abs=1e-18)
        ft = K * s
        np.testing.assert_allclose(eng.force[0], -K * delta * n + ft, rtol=1e-9)
        np.testing.assert_allclose(eng.force[1], K * delta * n - ft, rtol=1e-9)
        np.testing.assert_allclose(eng.torque[0], A * np.cross(n, ft), rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(eng.torque[1], A * np.cross(n, ft), rtol=1e-9, atol=1e-15)
        obs = eng.observables(st)
        assert obs["contacts"] == 1 and obs["sliding_fraction"] == 0.0
        assert obs["max_overlap"] == pytest.approx(delta, rel=1e-9)
        assert obs["mean_overlap"] == pytest.approx(delta, rel=1e-9)
    assert np.linalg.norm(K * spring(eng)) < K * delta  # below the cap: it sticks


@pytest.mark.parametrize("mu", [1.0, 0.3])
def test_above_the_cap_it_slides_at_mu_times_normal_force(mu):
    delta = 0.01
    n = unit((0.0, 0.0, 1.0))
    st = two_sphere_state(1.0 - delta, n)
    st.velocities[1] = [3.0, -1.0, 0.0]
    dt = 1e-3  # |Δv_t| dt = 3.2e-3 per step: the cap μ δ is passed within a few steps
    eng = friction_engine(st, mu=mu, dt=dt)
    _, dvt = surface_velocity(st, n)
    stuck = int(mu * delta / (np.linalg.norm(dvt) * dt))
    for m in range(1, stuck + 1):
        eng.compute_forces(st, m)
        assert eng.contacts()["sliding"][0] == 0.0
    for m in range(stuck + 1, stuck + 6):
        eng.compute_forces(st, m, want_virial=True)
        c = eng.contacts()
        ft = c["tangential_force"][0]
        assert c["sliding"][0] == 1.0
        assert np.linalg.norm(ft) == pytest.approx(mu * K * delta, rel=1e-12)  # |F_t| = μ k δ
        np.testing.assert_allclose(unit(ft), unit(dvt), rtol=1e-12, atol=1e-12)  # along the sliding direction
        np.testing.assert_allclose(eng.force[0], -K * delta * n + ft, rtol=1e-12)
        assert eng.observables(st)["sliding_fraction"] == 1.0


def test_history_accumulates_in_contact_and_resets_after_separation():
    delta = 0.02
    n = unit((1.0, 1.0, 0.0))
    st = two_sphere_state(1.0 - delta, n)
    st.velocities[1] = [0.0, 0.0, 0.8]
    eng = friction_engine(st)
    for m in range(1, 11):
        eng.compute_forces(st, m)
    np.testing.assert_allclose(spring(eng), [0, 0, 10 * 0.8 * DT], rtol=1e-10)
    # open the contact (still inside the lubrication/list range): history and force vanish
    sep = two_sphere_state(1.001, n)
    st.positions[:] = sep.positions
    eng.compute_forces(st, 11)
    assert len(eng.contacts()["pairs"]) == 0
    np.testing.assert_array_equal(eng.force, 0.0)
    assert eng.contact_observables()["contacts"] == 0
    # touch again: the spring restarts from zero, not from the old value
    back = two_sphere_state(1.0 - delta, n)
    st.positions[:] = back.positions
    eng.compute_forces(st, 12)
    np.testing.assert_allclose(spring(eng), [0, 0, 0.8 * DT], rtol=1e-10)


def test_contacts_use_the_plain_surface_velocity_across_lees_edwards_images():
    """Under shear the spring grows with the plain Δv (no −hΓ·n shift, unlike lubrication), with j's velocity taken
    in i's image frame: the same pair straddling the sheared z face gets the same spring as in the interior."""
    rate, strain, L = 1.5, 0.37, 10.0
    delta = 0.02
    n = unit((0.3, 0.2, 1.0))
    rel_v = np.array([0.2, -0.1, -0.3])
    interior = two_sphere_state(1.0 - delta, n, L, strain, center=(5.0, 5.0, 5.0))
    interior.velocities[0] = rate * interior.positions[0, 2] * np.array([1, 0, 0])
    interior.velocities[1] = interior.velocities[0] + rel_v + rate * (
        interior.positions[1, 2] - interior.positions[0, 2]) * np.array([1, 0, 0])
    interior.omegas[:] = [[0.1, 0.5, -0.2], [0.3, 0.4, 0.0]]
    _, dvt = surface_velocity(interior, n)  # plain Δv in the interior (no image jump)
    e_int = friction_engine(interior, rate=rate)
    for m in range(1, 4):
        e_int.compute_forces(interior, m)
    np.testing.assert_allclose(spring(e_int), 3 * dvt * DT, rtol=1e-10)
    edge = interior.copy()
    dz = L - 0.5 * (edge.positions[0, 2] + edge.positions[1, 2])
    edge.positions[:, 2] += dz
    edge.velocities[:, 0] += rate * dz
    edge.box.wrap(edge.positions, edge.velocities, rate)
    assert edge.positions[1, 2] < 1.0  # j now sits at the bottom, its stored v_x lowered by γ̇ L
    e_edge = friction_engine(edge, rate=rate)
    for m in range(1, 4):
        e_edge.compute_forces(edge, m)
    np.testing.assert_allclose(spring(e_edge), spring(e_int), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(e_edge.force, e_int.force, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(e_edge.torque, e_int.torque, rtol=1e-9, atol=1e-9)


def rotation(axis, angle):
    ax = unit(axis)
    kx = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def test_rigid_rotation_of_a_contact_rotates_the_force_and_keeps_its_size():
    """Rotating positions, velocities, spins and the spring together: F_t, τ, s all rotate (|F_t| unchanged)."""
    delta = 0.015
    n = unit((0.2, -0.5, 1.0))
    base = two_sphere_state(1.0 - delta, n)
    rng = np.random.default_rng(4)
    base.velocities = rng.normal(size=(2, 3))
    base.omegas = rng.normal(size=(2, 3))
    s0 = rng.normal(size=3) * 3e-3
    s0 -= np.dot(s0, n) * n  # |s0| < μ δ
    assert np.linalg.norm(s0) < delta
    results = []
    for R in (np.eye(3), rotation((1.0, 2.0, 3.0), 1.1), rotation(n, 0.7)):
        st = base.copy()
        center = st.positions.mean(axis=0)
        st.positions = (st.positions - center) @ R.T + center
        st.velocities = st.velocities @ R.T
        st.omegas = st.omegas @ R.T
        st.contact_pairs = np.array([[0, 1]])
        st.contact_springs = (R @ s0)[None]
        eng = friction_engine(st)
        eng.compute_forces(st, 1)
        results.append((R, eng.force.copy(), eng.torque.copy(), spring(eng)))
    _, f0, t0, sp0 = results[0]
    assert np.linalg.norm(sp0) > 0
    for R, f, t, sp in results[1:]:
        np.testing.assert_allclose(f, f0 @ R.T, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(t, t0 @ R.T, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(sp, R @ sp0, rtol=1e-9, atol=1e-16)
        assert np.linalg.norm(K * sp) == pytest.approx(np.linalg.norm(K * sp0), rel=1e-12)


def test_twisting_about_the_normal_does_not_load_the_spring():
    """Spins about n (the pair rotating about its own axis, or twisting) give no tangential surface velocity:
    the spring, and |F_t|, stay as they are even with a normal approach velocity."""
    delta = 0.01
    n = unit((1.0, 0.5, -0.3))
    st = two_sphere_state(1.0 - delta, n)
    st.velocities[0] = 0.2 * n
    st.velocities[1] = -0.1 * n
    s0 = np.cross(n, [0.0, 0.0, 1.0]) * 4e-3
    st.contact_pairs = np.array([[0, 1]])
    st.contact_springs = s0[None]
    eng = friction_engine(st)
    for m, (wi, wj) in enumerate([(2.0, 2.0), (3.0, -3.0), (-1.0, 0.5)] * 5, start=1):
        st.omegas[0] = wi * n
        st.omegas[1] = wj * n
        eng.compute_forces(st, m)
        np.testing.assert_allclose(spring(eng), s0, rtol=1e-12, atol=1e-18)
        assert np.linalg.norm(eng.contacts()["tangential_force"][0]) == pytest.approx(K * 4e-3 * np.linalg.norm(
            np.cross(n, [0.0, 0.0, 1.0])), rel=1e-12)


def test_spring_is_projected_not_rotated_when_the_normal_turns():
    """j rolls over i without tangential surface velocity (zero velocities): the spring loses its new normal
    component, s ← s − (s·n)n, so |s| shrinks by cos θ (a rotated spring would keep its length)."""
    delta = 0.01
    n0 = np.array([0.0, 0.0, 1.0])
    s0 = np.array([5e-3, 2e-3, 0.0])
    st = two_sphere_state(1.0 - delta, n0)
    st.contact_pairs = np.array([[0, 1]])
    st.contact_springs = s0[None]
    eng = friction_engine(st)
    theta = 0.3
    n1 = np.array([math.sin(theta), 0.0, math.cos(theta)])
    st.positions[:] = two_sphere_state(1.0 - delta, n1).positions
    eng.compute_forces(st, 1)
    expected = s0 - np.dot(s0, n1) * n1
    np.testing.assert_allclose(spring(eng), expected, rtol=1e-12)
    assert np.linalg.norm(spring(eng)) < np.linalg.norm(s0) * 0.99
    np.testing.assert_allclose(eng.force[0], -K * delta * n1 + K * expected, rtol=1e-9)


def test_implicit_step_advances_the_spring_by_the_slip_of_its_drift():
    """The implicit integrator (engines/native/implicit.py): each step advances the spring by the tangential slip of
    the velocities that drifted the pair (U^n), projected at the new normal; a sample step (forces recomputed at
    U^{n+1} for the virial) does not advance it again; the solved velocities satisfy the implicit equation
    M (U^{n+1} − U^n)/Δt = F(x^{n+1}, U^{n+1}) with the contact force inside F."""
    dt = 1e-4
    n = unit((0.3, 1.0, -0.4))
    st = two_sphere_state(1.0 - 0.01, n)
    st.velocities[0] = [0.1, -0.3, 0.2]
    st.velocities[1] = [0.5, 0.2, -0.1]
    st.omegas[0] = [0.4, 0.0, -1.0]
    st.omegas[1] = [-0.2, 0.7, 0.3]
    eng = friction_engine(st, dt=dt, lubrication=True, drag=True, run__integrator="implicit", run__implicit__adaptive=False,
                          run__implicit__cg_tolerance=1e-13, shear__rate=10.0)  # the engine runs at rate 0
    expected = np.zeros(3)
    for m in range(6):
        u0, w0 = st.velocities.copy(), st.omegas.copy()
        eng.step(st, want_virial=m % 2 == 1)
        n1 = unit(st.positions[1] - st.positions[0])
        dv = u0[1] - u0[0] - A * np.cross(w0[0] + w0[1], n1)
        expected = expected + (dv - np.dot(dv, n1) * n1) * dt
        expected -= np.dot(expected, n1) * n1
        np.testing.assert_allclose(spring(eng), expected, rtol=1e-9, atol=1e-18)
        if m % 2 == 1:  # eng.force is F(x^{n+1}, U^{n+1}): the implicit equation holds to the CG tolerance
            from densesusp.model import INERTIA, MASS

            np.testing.assert_allclose(MASS * (st.velocities - u0) / dt, eng.force, rtol=0,
                                       atol=1e-9 * np.abs(eng.force).max())
            np.testing.assert_allclose(INERTIA * (st.omegas - w0) / dt, eng.torque, rtol=0,
                                       atol=1e-9 * np.abs(eng.torque).max())
            assert np.linalg.norm(eng.contacts()["tangential_force"][0]) > 0
    assert np.linalg.norm(expected) > 1e-5


def test_work_against_sliding_is_dissipated():
    """D = W − ΔE ≥ 0 at every step, W = F_t·Δv_t Δt the work of the relative motion against friction and
    E = ½k|s|² the spring energy: a sticking step dissipates exactly the ½k|Δv_t Δt|² of the explicit update, a
    sliding one more (≥ 0 however the cap moves)."""
    n = np.array([0.0, 0.0, 1.0])
    rng = np.random.default_rng(7)
    st = two_sphere_state(0.99, n)
    dt = 1e-3
    eng = friction_engine(st, dt=dt)
    work = 0.0
    energy = 0.0
    slides = 0
    for m in range(1, 400):
        delta = 0.01 + 0.008 * math.sin(0.05 * m)  # the cap changes: unloading slides too
        st.positions[:] = two_sphere_state(1.0 - delta, n).positions
        st.velocities[:] = 0.0
        st.velocities[1, :2] = rng.normal(size=2) * 2.0
        _, dvt = surface_velocity(st, n)
        eng.compute_forces(st, m)
        c = eng.contacts()
        w = np.dot(c["tangential_force"][0], dvt) * dt
        e = 0.5 * K * np.dot(c["spring"][0], c["spring"][0])
        dissipated = w - (e - energy)
        if c["sliding"][0]:
            slides += 1
            assert dissipated >= -1e-15
        else:
            assert dissipated == pytest.approx(0.5 * K * np.dot(dvt, dvt) * dt * dt, rel=1e-6, abs=1e-15)
        work += w
        energy = e
    assert 50 < slides < 350
    # steady sliding at constant velocity: exactly μ k δ |Δv_t| Δt per step
    st.positions[:] = two_sphere_state(0.99, n).positions
    st.velocities[:] = 0.0
    st.velocities[1] = [5.0, 0.0, 0.0]
    for m in range(400, 440):
        eng.compute_forces(st, m)
    before = 0.5 * K * np.dot(spring(eng), spring(eng))
    w = 0.0
    for m in range(440, 450):
        eng.compute_forces(st, m)
        w += np.dot(eng.contacts()["tangential_force"][0], [5.0, 0, 0]) * 1e-3
    after = 0.5 * K * np.dot(spring(eng), spring(eng))
    assert eng.contacts()["sliding"][0] == 1.0
    assert w - (after - before) == pytest.approx(10 * K * 0.01 * 5.0 * 1e-3, rel=1e-12)


def overlapped_state(n=500, seed=5, rate=1.0, strain=0.23):
    """Jittered fcc at φ = 0.76: every sphere overlaps its neighbours by ~1 % (many contacts)."""
    return dense_state(n, 0.76, seed=seed, rate=rate, strain=strain)


def loaded_engine(st, steps=20, **kw):
    """A frictional engine stepped ``steps`` times at fixed positions so the springs carry history."""
    eng = friction_engine(st, **kw)
    for m in range(1, steps + 1):
        eng.compute_forces(st, m, want_virial=True, want_particle=True)
    return eng


def test_newton_third_law_torques_and_stress_with_friction_dense():
    st = overlapped_state()
    # (no Brownian forces: the one-body numbers do not sum to zero)
    eng = loaded_engine(st, lubrication=True, rate=1.0, threads=2)
    c = eng.contacts()
    assert len(c["pairs"]) > 1000 and np.abs(c["tangential_force"]).max() > 0
    np.testing.assert_allclose(eng.force.sum(axis=0), 0.0, atol=1e-10 * np.abs(eng.force).sum())
    # contact-only forces and torques, rebuilt from the contact list
    eng2 = loaded_engine(st, lubrication=False, rate=1.0)
    c = eng2.contacts()
    i, j = c["pairs"].T
    d = st.positions[j] - st.positions[i]
    from densesusp.engines.native.neighbors import minimum_image

    d = np.array([minimum_image(*row, st.box.lx, st.box.ly, st.box.lz, st.box.shift)[:3] for row in d])
    r = np.linalg.norm(d, axis=1)
    nvec = d / r[:, None]
    np.testing.assert_allclose(c["overlap"], 1.0 - r, rtol=1e-12, atol=4e-16)  # 1 − r: ulps of r (fastmath)
    fi = -c["normal_force"][:, None] * nvec + c["tangential_force"]
    force = np.zeros_like(st.positions)
    np.add.at(force, i, fi)
    np.add.at(force, j, -fi)
    np.testing.assert_allclose(eng2.force, force, rtol=1e-9, atol=1e-9)
    tq = A * np.cross(nvec, c["tangential_force"])
    torque = np.zeros_like(st.positions)
    np.add.at(torque, i, tq)
    np.add.at(torque, j, tq)
    np.testing.assert_allclose(eng2.torque, torque, rtol=1e-9, atol=1e-9)
    # stress: contact (normal) and friction (tangential) laws, global = Σ per particle = Σ d ⊗ F over contacts
    from densesusp.engines.observables import measure, particle_stress

    virial = eng2.last_virial
    fn = -c["normal_force"][:, None] * nvec
    np.testing.assert_allclose(virial[3], np.einsum("pa,pb->ab", d, fn), rtol=1e-9)
    np.testing.assert_allclose(virial[4], np.einsum("pa,pb->ab", d, c["tangential_force"]), rtol=1e-9)
    assert abs(virial[4][0, 2] - virial[4][2, 0]) > 1e-6 * abs(virial[4][2, 0])  # σ_xz ≠ σ_zx for friction
    np.testing.assert_allclose(virial[2], 0.0)  # no Yukawa with friction
    row = measure(st, virial, 1.0, 1.0)
    parts = particle_stress(st, eng2.last_particle_virial, 1.0, 1.0)
    for law in ("contact", "friction"):
        assert parts[f"stress_xz_{law}"].sum() / st.box.volume == pytest.approx(row[f"sigma_xz_{law}"], rel=1e-10)


def test_history_survives_a_verlet_rebuild_bitwise():
    st = overlapped_state()
    eng = loaded_engine(st, rate=1.0, lubrication=True)
    before = eng.contacts()
    eng.compute_forces(st, 21)
    f_ref = eng.force.copy()
    s_ref = eng.contacts()["spring"].copy()
    eng2 = loaded_engine(st, rate=1.0, lubrication=True)
    moved = st.copy()  # rebuild the list at shifted positions: another slot order, same pairs in contact
    moved.positions += 0.03
    moved.box.wrap(moved.positions)
    eng2.rebuild(moved)
    eng2.rebuild(st)
    after = eng2.contacts()
    np.testing.assert_array_equal(after["pairs"], before["pairs"])
    np.testing.assert_array_equal(after["spring"], before["spring"])
    eng2.compute_forces(st, 21)
    np.testing.assert_array_equal(eng2.contacts()["spring"], s_ref)
    np.testing.assert_allclose(eng2.force, f_ref, rtol=1e-12, atol=1e-12)
    # and the history is what matters: dropping it changes the forces
    eng3 = friction_engine(st, rate=1.0, lubrication=True)
    eng3.compute_forces(st, 21)
    assert not np.allclose(eng3.force, f_ref, rtol=1e-6, atol=1e-6)


def test_state_carries_the_history():
    st = overlapped_state(strain=0.0)
    eng = loaded_engine(st, rate=1.0)
    eng.store_contacts(st)
    c = eng.contacts()
    np.testing.assert_array_equal(st.contact_pairs, c["pairs"])
    np.testing.assert_array_equal(st.contact_springs, c["spring"])
    assert np.all(st.contact_pairs[:, 0] < st.contact_pairs[:, 1])
    key = st.contact_pairs[:, 0] * st.n + st.contact_pairs[:, 1]
    assert np.all(np.diff(key) > 0)  # sorted by (i, j)
    eng.compute_forces(st, 21)
    f_ref = eng.force.copy()
    # a fresh engine started from the state continues with the same springs
    st2 = st.copy()
    eng2 = friction_engine(st2, rate=1.0)
    eng2.compute_forces(st2, 21)
    np.testing.assert_array_equal(eng2.force, f_ref)


# ---------------------------------------------------------------------------------------------- runs
@pytest.fixture(scope="module", autouse=True)
def _restore_threads():
    import numba

    yield
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


@pytest.fixture(scope="module")
def prepared_054():
    """N = 500 at φ = 0.54, amorphous: melted at φ = 0.45 (a 500-sphere fcc box does not melt at 0.54, see
    tests/test_native_dynamics.py), compressed affinely in nine steps, each relaxed by the hot Yukawa-only melt
    stage of the protocol, then quenched to kT = 1 (5 s on one core)."""
    from densesusp.box import LeesEdwardsBox
    from densesusp.protocol import _stage, amorphous_check
    from densesusp.state import fcc_lattice_state

    cfg = base_config(system__n_particles=500, system__volume_fraction=0.45, run__threads=1)
    fine = base_config(system__n_particles=500, system__volume_fraction=0.45, run__threads=1,
                       prepare__timestep=5e-5)
    state = fcc_lattice_state(500, 0.45, 1)
    _stage(state, cfg, cfg.prepare.melt_kT, 1.0, "melt", False)
    target = 0.54
    for phi in np.linspace(0.45, target, 10)[1:]:
        f = (state.volume_fraction / phi) ** (1.0 / 3.0)
        state.positions *= f
        b = state.box
        state.box = LeesEdwardsBox(b.lx * f, b.ly * f, b.lz * f, 0.0)
        _stage(state, fine, cfg.prepare.melt_kT, 0.01, "compress", False)
    _stage(state, cfg, 1.0, 0.2, "quench", False)
    state.velocities[:] = 0.0
    state.omegas[:] = 0.0
    state.step = 0
    state.time = 0.0
    assert state.volume_fraction == pytest.approx(target, rel=1e-9)
    assert amorphous_check(state)["solid_fraction"] < 0.05
    return state


def friction_run_config(**over):
    kw = dict(system__n_particles=500, system__volume_fraction=0.54, shear__rate=10.0, shear__strain=0.08,
              run__timestep=2e-5, run__sample_every=10, run__trajectory_every=100, run__checkpoint_every=150,
              model__friction=True, run__threads=1)
    kw.update(over)
    return base_config(**kw)


@pytest.mark.parametrize("integrator", ["verlet", "implicit"])
def test_sheared_dense_run_with_friction_keeps_overlaps_small(tmp_path, prepared_054, integrator):
    """φ = 0.54, γ̇ = 10, friction switched on from a frictionless state, to strain 0.3: Verlet at Δt = 2e-5
    (1500 steps), or the implicit step with its adaptive Δt."""
    from densesusp import simulation
    from densesusp.io.thermo import read_thermo

    cfg = friction_run_config(shear__strain=0.3, run__trajectory_every=500, run__integrator=integrator)
    final = simulation.run(cfg, tmp_path / "r", prepared_054, progress=False, prepare_log=lambda m: None)
    t = read_thermo(tmp_path / "r" / "thermo.csv")
    for col in ("contacts", "sliding_fraction", "max_overlap", "mean_overlap", "sigma_xz_contact",
                "sigma_xz_friction"):
        assert col in t, col
    assert final.strain == pytest.approx(0.3, abs=0.01)
    print(f"\nphi=0.54 N=500 rate=10 {integrator} friction: {final.step} steps, contacts {t['contacts'][-1]:.0f}, max overlap "
          f"{t['max_overlap'].max():.4f} d, mean overlap {t['mean_overlap'][-1]:.4f} d, sliding fraction "
          f"{t['sliding_fraction'][-1]:.2f}, eta {t['eta_r'][-5:].mean():.1f}")
    assert t["contacts"][-1] > 200 and t["contacts"][-1] > 1.5 * t["contacts"][0]  # the network builds up
    assert np.all(t["max_overlap"] < 0.06)
    assert np.all(t["sigma_xz_repulsion"] == 0.0)
    assert np.all(np.isfinite(t["eta_r"]))
    split = sum(t[f"sigma_xz_{k}"] for k in ("lubrication", "brownian", "repulsion", "contact", "friction",
                                             "stresslet", "kinetic"))
    np.testing.assert_allclose(split, t["sigma_xz"], rtol=1e-9)
    # the last frame carries the contact network as bonds, the state its history
    import gsd.hoomd

    with gsd.hoomd.open(tmp_path / "r" / "trajectory.gsd") as f:
        frame = f[-1]
    assert frame.bonds.N == len(final.contact_pairs) > 0
    np.testing.assert_array_equal(frame.bonds.group, final.contact_pairs)
    overlap = frame.log["bonds/densesusp/overlap"]
    assert overlap.max() < 0.06 and overlap.min() > 0
    np.testing.assert_allclose(frame.log["bonds/densesusp/normal_force"], cfg.contact_stiffness * overlap)
    # --from the trajectory continues with the contact history
    from densesusp.io.gsd import read_state

    back = read_state(tmp_path / "r" / "trajectory.gsd")
    np.testing.assert_array_equal(back.contact_pairs, final.contact_pairs)
    np.testing.assert_array_equal(back.contact_springs, final.contact_springs)
    assert np.abs(final.contact_springs).max() > 0


@pytest.mark.parametrize("integrator", ["verlet", "implicit"])
def test_frictional_resume_gives_identical_trajectory(tmp_path, prepared_054, monkeypatch, integrator):
    from densesusp import simulation
    from densesusp.io.thermo import read_thermo
    from densesusp.state import State

    # 400 steps, checkpoints at 150, 300, frames at 100, 200, ...: killed at 180, the run resumes from the checkpoint
    # at 150, where no frame was written (the checkpoint itself must carry the history)
    cfg = friction_run_config(run__integrator=integrator, run__steps=400)
    full = simulation.run(cfg, tmp_path / "full", prepared_054, progress=False, prepare_log=lambda m: None)

    run_until_killed(monkeypatch, cfg, tmp_path / "part", prepared_054, 180)
    ck = State.load(tmp_path / "part" / "checkpoint.npz")
    assert ck.step == 150 and len(ck.contact_pairs) > 0 and np.abs(ck.contact_springs).max() > 0
    resumed = simulation.run(cfg, tmp_path / "part", progress=False, prepare_log=lambda m: None)
    assert resumed.step == full.step == 400
    np.testing.assert_array_equal(resumed.positions, full.positions)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    np.testing.assert_array_equal(resumed.omegas, full.omegas)
    np.testing.assert_array_equal(resumed.contact_pairs, full.contact_pairs)
    np.testing.assert_array_equal(resumed.contact_springs, full.contact_springs)
    a = read_thermo(tmp_path / "full" / "thermo.csv")
    b = read_thermo(tmp_path / "part" / "thermo.csv")
    np.testing.assert_array_equal(a["step"], b["step"])
    for col in ("sigma_xz", "sigma_xz_friction", "contacts", "max_overlap"):
        np.testing.assert_array_equal(a[col], b[col])


def test_friction_is_thread_count_independent():
    st = overlapped_state()
    out = []
    for threads in (1, 2):
        eng = loaded_engine(st.copy(), steps=5, lubrication=True, rate=1.0, threads=threads)
        out.append((eng.force.copy(), eng.torque.copy(), eng.contacts()["spring"].copy(), eng.last_virial.copy()))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


def test_a_frictionless_run_drops_an_old_history(tmp_path, prepared_054):
    """Switching friction off: no Yukawa-free contacts linger, and the state's history is cleared at the end."""
    from densesusp import simulation

    st = prepared_054.copy()
    st.contact_pairs = np.array([[0, 1]])
    st.contact_springs = np.array([[1e-3, 0.0, 0.0]])
    cfg = friction_run_config(model__friction=False, shear__strain=0.002)
    final = simulation.run(cfg, tmp_path / "r", st, progress=False, prepare_log=lambda m: None)
    assert len(final.contact_pairs) == 0 and len(final.contact_springs) == 0


@pytest.mark.parametrize("separation", [1.3, 3.0])  # in the list but open / outside the list
def test_a_stored_contact_that_is_open_is_dropped(separation):
    st = two_sphere_state(separation, (0.0, 0.0, 1.0))
    st.contact_pairs = np.array([[0, 1]])
    st.contact_springs = np.array([[1e-3, 0.0, 0.0]])
    eng = friction_engine(st)
    eng.compute_forces(st, 1)
    np.testing.assert_array_equal(eng.force, 0.0)
    eng.store_contacts(st)
    assert len(st.contact_pairs) == 0


def test_frictional_blow_up_is_diagnosed(prepared_054):
    from densesusp.engines.native import SimulationUnstable

    cfg = friction_run_config(run__timestep=1e-3)
    st = prepared_054.copy()
    st.impose_shear_rate(10.0)
    eng = NativeEngine(cfg)
    eng.start(st)
    with pytest.raises(SimulationUnstable, match=r"closest pair .*lubrication squeeze.*try run.timestep"):
        for _ in range(2000):
            eng.step(st)
