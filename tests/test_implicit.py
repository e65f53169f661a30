"""The implicit pair-drag integrator (engines/native/implicit.py): resistance action, SPD, CG, kT, resume, rheology."""

import math

import numba
import numpy as np
import pytest

from conftest import base_config, dense_state, run_until_killed
from densesusp import simulation
from densesusp.config import ConfigError
from densesusp.engines.native import ForceSettings, NativeEngine
from densesusp.model import INERTIA, MASS
from densesusp.io.thermo import read_thermo


def implicit_engine(n, phi=0.54, rate=0.0, kT=0.0, repulsion=False, brownian=False, dt=1e-3, threads=2, **over):
    over.setdefault("run__implicit__dt_max", max(dt, 1e-3))
    cfg = base_config(system__n_particles=n, system__volume_fraction=phi, shear__rate=max(rate, 1.0),
                      run__integrator="implicit", run__timestep=dt, run__steps=1, **over)
    return NativeEngine(cfg, threads=threads, kT=kT, rate=rate,
                        settings=ForceSettings(brownian=brownian, repulsion=repulsion))


@pytest.fixture(scope="module")
def dense():
    """A dense (φ = 0.54) configuration with random velocities and spins and the implicit engine on it."""
    st = dense_state(500, 0.54, seed=5, rate=0.0)
    eng = implicit_engine(500)
    eng.start(st)
    eng.integrator.prepare(st)
    return st, eng


def test_resistance_action_is_minus_the_lubrication_and_drag_forces(dense):
    """R U = −(F_lub + F_drag)(U) of forces/pair.py + drag.py at kT = 0, no repulsion, γ̇ = 0 (no affine terms)."""
    st, eng = dense
    imp = eng.integrator.resistance
    assert imp.pres[: eng.forces.verlet.n_pairs, 0].astype(bool).sum() > 3 * st.n  # dense: many lubricated pairs
    eng.compute_forces(st, st.step)
    u = np.hstack([st.velocities, st.omegas])
    ru = imp.apply(u, inertia=False)
    f = np.hstack([eng.force, eng.torque])
    scale = np.abs(f).max()
    np.testing.assert_allclose(ru, -f, rtol=0, atol=1e-13 * scale)
    # the system matrix adds M/Δt
    au = imp.apply(u, dt=1e-3)
    m = np.array([MASS] * 3 + [INERTIA] * 3)
    np.testing.assert_allclose(au, ru + u * m / 1e-3, rtol=0, atol=1e-13 * scale)


def test_resistance_is_symmetric_positive_definite(dense):
    st, eng = dense
    imp = eng.integrator.resistance
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=(st.n, 6))
        y = rng.normal(size=(st.n, 6))
        rx, ry = imp.apply(x, inertia=False), imp.apply(y, inertia=False)
        xry, yrx = np.vdot(x, ry), np.vdot(y, rx)
        assert xry == pytest.approx(yrx, rel=1e-12)
        assert np.vdot(x, rx) > 0
    # the lubricated-pair part vanishes on a uniform translation: only the drag 6πη0a U remains
    u = np.zeros((st.n, 6))
    u[:, 0] = 0.7
    ru = imp.apply(u, inertia=False)
    np.testing.assert_allclose(ru[:, :3], 3 * math.pi * 0.7 * np.array([1, 0, 0]) * np.ones((st.n, 1)), atol=1e-10)
    np.testing.assert_allclose(ru[:, 3:], 0.0, atol=1e-10)


@pytest.fixture(scope="module")
def small():
    """A small dense system (N = 108) whose 648 × 648 resistance matrix is assembled column by column."""
    st = dense_state(108, 0.54, seed=7, rate=0.0)
    st.positions *= 0.985  # squeezed a little (φ ≈ 0.56): closer pairs, a stiffer resistance
    st.box.lx *= 0.985
    st.box.ly *= 0.985
    st.box.lz *= 0.985
    eng = implicit_engine(108, threads=1)  # 648 tiny products: one thread avoids parallel start-up costs
    eng.start(st)
    eng.integrator.prepare(st)
    imp = eng.integrator.resistance
    n6 = 6 * st.n
    r = np.empty((n6, n6))
    e = np.zeros((st.n, 6))
    for k in range(n6):
        e.flat[k] = 1.0
        r[:, k] = imp.apply(e, inertia=False).ravel()
        e.flat[k] = 0.0
    return st, eng, r


def test_dense_resistance_spd_and_bounded_by_the_drag(small):
    st, eng, r = small
    np.testing.assert_allclose(r, r.T, rtol=0, atol=1e-12 * np.abs(r).max())
    lam = np.linalg.eigvalsh(r)
    # R = drag (6πη0a = 3π, 8πη0a³ = π) + pair part (positive semi-definite): λ_min ≥ π
    assert lam[0] >= math.pi * (1 - 1e-9)
    assert lam[-1] > 20 * lam[0]  # stiff: the lubrication is there


def test_block_jacobi_inverts_the_diagonal_blocks(small):
    st, eng, r = small
    imp = eng.integrator.resistance
    dt = 1e-3
    dt_, dr_ = imp.coefficients(dt)
    from densesusp.engines.native.resistance_kernels import block_jacobi

    block_jacobi(eng.forces.verlet.row_start, eng.forces.verlet.neighbors, imp.pn, imp.pres, 0.5, dt_, dr_, imp.blk_buf,
                 imp.inv_blocks, imp.blocks)
    a = r + np.diag(np.tile([MASS / dt] * 3 + [INERTIA / dt] * 3, st.n))
    for i in (0, 17, 55, 107):
        blk = a[6 * i:6 * i + 6, 6 * i:6 * i + 6]
        np.testing.assert_allclose(imp.blocks[i], blk, rtol=1e-12, atol=1e-12 * np.abs(blk).max())
        np.testing.assert_allclose(imp.inv_blocks[i] @ blk, np.eye(6), atol=1e-10)


@pytest.mark.parametrize("preconditioner", ["block_jacobi", "block_sgs", "forest"])
@pytest.mark.parametrize("dt", [1e-4, 1e-2])
def test_cg_solves_the_dense_system(small, dt, preconditioner):
    st, eng, r = small
    imp = eng.integrator.resistance
    imp.preconditioner = preconditioner
    a = r + np.diag(np.tile([MASS / dt] * 3 + [INERTIA / dt] * 3, st.n))
    rng = np.random.default_rng(3)
    b = rng.normal(size=(st.n, 6)) * 100
    exact = np.linalg.solve(a, b.ravel()).reshape(st.n, 6)
    imp.tolerance = 1e-12
    x = np.zeros((st.n, 6))
    it, res = imp.solve(b, x, dt=dt)
    assert res <= 1e-12 and 0 < it < 200
    np.testing.assert_allclose(x, exact, rtol=0, atol=1e-9 * np.abs(exact).max())
    # the tolerance is relative to the initial residual: a warm start near the solution needs fewer iterations to
    # the same absolute accuracy
    imp.tolerance = 1e-6
    cold = np.zeros((st.n, 6))
    it_cold, _ = imp.solve(b, cold, dt=dt)
    warm = exact + 1e-6 * np.abs(exact).max() * rng.normal(size=exact.shape)
    imp.tolerance = 1e-6 * np.linalg.norm(b) / np.linalg.norm(b - imp.apply(warm, dt=dt))
    it_warm, _ = imp.solve(b, warm, dt=dt)
    assert it_warm < it_cold
    assert np.linalg.norm(b - imp.apply(warm, dt=dt)) <= 1.01e-6 * np.linalg.norm(b)


def test_implicit_step_solves_the_discrete_equation():
    """After a step, M (U^{n+1} − U^n)/Δt equals the forces of the engine at (x^{n+1}, U^{n+1}) (the equation)."""
    st = dense_state(500, 0.5, seed=9, rate=1.0)
    eng = implicit_engine(500, phi=0.5, rate=1.0, kT=1.0, repulsion=True, brownian=True, dt=2e-4, threads=1,
                          run__implicit__adaptive=False, run__implicit__cg_tolerance=1e-12)
    eng.start(st)
    for _ in range(3):
        eng.step(st)
    v0, w0 = st.velocities.copy(), st.omegas.copy()
    from densesusp.engines.native.integrate import kick_drift  # noqa: F401  (the drift the step uses)

    eng.step(st, want_virial=True)
    # velocities jump by ∓γ̇Lz when a particle crosses a z face in the drift: undo for those
    dv = st.velocities - v0
    jump = np.abs(np.round(dv[:, 0] / (eng.rate * st.box.lz)))
    ok = jump == 0
    accel = MASS * dv[ok] / eng.dt
    np.testing.assert_allclose(accel, eng.force[ok], rtol=0, atol=1e-8 * np.abs(eng.force).max())
    np.testing.assert_allclose(INERTIA * (st.omegas - w0) / eng.dt, eng.torque, rtol=0,
                               atol=1e-8 * np.abs(eng.torque).max())
    row = eng.observables(st)
    assert row["cg_iterations"] > 0 and row["cg_residual"] <= 1e-12 and row["dt"] == 2e-4


def test_midpoint_step_solves_its_discrete_equation():
    """With ``implicit_midpoint`` the step solves M (U^{n+1} − U^n)/Δt = F(x, U^{n+1}) + L(x*, U^{n+1}) − L(x, U^{n+1}):
    the engine's forces at the new velocities plus the lubrication law at the midpoint x* = x + ½Δt U_pred minus
    that at x. Without shear that difference is [R(x) − R(x*)] U, the matrix-free products of the two tables."""
    from densesusp.engines.native import implicit as im
    from densesusp.engines.native import resistance_kernels as rk

    st = dense_state(500, 0.5, seed=9, rate=1.0)
    eng = implicit_engine(500, phi=0.5, rate=1.0, kT=1.0, repulsion=True, brownian=True, dt=2e-4, threads=1,
                          run__implicit__adaptive=False, run__implicit__cg_tolerance=1e-12, run__implicit__drift="midpoint")
    eng.start(st)
    for _ in range(3):
        eng.step(st)
    v0, w0 = st.velocities.copy(), st.omegas.copy()
    eng.step(st, want_virial=True)
    imp = eng.integrator.resistance
    u = np.concatenate([st.velocities, st.omegas], axis=1)
    diff = np.zeros_like(u)
    vir, part = np.zeros(9), np.zeros((1, 9))
    args = (imp.cstart, imp.cj, imp.cn, imp.ch, imp.ck, imp.dn[0], imp.dres[0], imp.cn, imp.cres, 0.5)
    im.lubrication_difference(u, *args, eng.rate, eng.rate * st.box.lz, False, False, diff, vir, part)
    dv = st.velocities - v0
    ok = np.abs(np.round(dv[:, 0] / (eng.rate * st.box.lz))) == 0  # no z-face crossing in the drift
    expected = np.concatenate([eng.force, eng.torque], axis=1) + diff
    accel = np.concatenate([MASS * dv, INERTIA * (st.omegas - w0)], axis=1) / eng.dt
    np.testing.assert_allclose(accel[ok], expected[ok], rtol=0, atol=1e-8 * np.abs(expected).max())
    # without shear the difference of the laws is the difference of the resistance products
    r_x, r_mid = np.zeros_like(u), np.zeros_like(u)
    rk.matvec(u, r_x, imp.buf, imp.cstart, imp.cj, imp.cn, imp.cres, 0.5, 0.0, 0.0)
    rk.matvec(u, r_mid, imp.buf, imp.cstart, imp.cj, imp.dn[0], imp.dres[0], 0.5, 0.0, 0.0)
    assert np.abs(r_mid - r_x).max() > 1e-4 * np.abs(r_x).max()  # the midpoint table differs from x's
    im.lubrication_difference(u, *args, 0.0, 0.0, False, False, diff, vir, part)
    np.testing.assert_allclose(diff, r_x - r_mid, rtol=0, atol=1e-10 * np.abs(r_x).max())


def rest_temperatures(exact, dt, steps=2500, adaptive=False):
    st = dense_state(500, 0.45, seed=11, rate=0.0)
    rng = np.random.default_rng(0)
    st.velocities = rng.normal(size=st.velocities.shape)
    st.omegas = rng.normal(size=st.omegas.shape) / math.sqrt(INERTIA)
    cfg = base_config(system__n_particles=500, system__volume_fraction=0.45, shear__rate=0.0, run__steps=1,
                      run__integrator="implicit", run__timestep=dt, run__implicit__dt_max=max(dt, 1e-3),
                      run__implicit__adaptive=adaptive, run__implicit__exact_kT=exact)
    eng = NativeEngine(cfg, threads=1)  # many small parallel regions per step: one thread is faster at N = 500
    eng.start(st)
    temps, rots, dts = [], [], []
    for k in range(steps):
        eng.step(st)
        dts.append(eng.dt)
        if k >= steps // 5 and k % 10 == 0:
            v = st.velocities - st.velocities.mean(axis=0)
            temps.append((v**2).sum() / (3 * st.n - 3))
            rots.append(INERTIA * (st.omegas**2).sum() / (3 * st.n))
    return np.mean(temps), np.mean(rots), np.mean(dts)


def test_rest_samples_kT_with_exact_noise_and_predicted_cooling_without():
    """At γ̇ = 0 and a fixed Δt = 2e-3 (100× the explicit step): with ``implicit_exact_kT`` T = T_rot = 1 ± 0.03;
    with the plain noise both are below kT (stiff modes sample kT/(1 + λΔt/2)), as the docstring states."""
    t, tr, _ = rest_temperatures(True, 2e-3)
    assert t == pytest.approx(1.0, abs=0.03)
    assert tr == pytest.approx(1.0, abs=0.03)
    tp, trp, _ = rest_temperatures(False, 2e-3)
    assert tp < 0.97 and trp < 0.97
    assert tp > 0.5 and trp > 0.5


def test_rest_adaptive_plain_noise_samples_kT():
    """The default (plain noise, adaptive Δt ≤ dt_max = 1e-3) at rest: T, T_rot = 1 within 4 %."""
    t, tr, mean_dt = rest_temperatures(False, 1e-4, steps=2500, adaptive=True)
    assert mean_dt > 1e-4  # the step grew (explicit: 2e-5)
    assert t == pytest.approx(1.0, abs=0.04)
    assert tr == pytest.approx(1.0, abs=0.04)


def test_adaptive_step_strain_thermo_and_exact_resume(tmp_path, monkeypatch):
    st = dense_state(500, 0.5, seed=13, rate=10.0)
    st.omegas[:] = [0.0, 5.0, 0.0]
    cfg = base_config(system__n_particles=500, system__volume_fraction=0.5, shear__rate=10.0, run__steps=300,
                      run__integrator="implicit", run__timestep=2e-5, run__sample_every=10,
                      run__trajectory_every=100, run__checkpoint_every=150, run__threads=1)
    full = simulation.run(cfg, tmp_path / "full", st, progress=False, prepare_log=lambda m: None)
    t = read_thermo(tmp_path / "full" / "thermo.csv")
    for col in ("dt", "cg_iterations", "cg_residual"):
        assert col in t
    assert np.all(t["cg_residual"] <= cfg.run.implicit.cg_tolerance)
    assert t["dt"].max() > 2e-5 and np.unique(t["dt"]).size > 3  # it adapts
    assert np.all((t["dt"] >= cfg.run.implicit.dt_min) & (t["dt"] <= cfg.run.implicit.dt_max))
    np.testing.assert_allclose(np.diff(t["time"]) * 10.0, np.diff(t["strain"]), rtol=1e-9)
    assert full.strain == pytest.approx(10.0 * full.time, rel=1e-12)

    run_until_killed(monkeypatch, cfg, tmp_path / "part", st, 230)
    resumed = simulation.run(cfg, tmp_path / "part", progress=False, prepare_log=lambda m: None)
    np.testing.assert_array_equal(resumed.positions, full.positions)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    assert resumed.strain == full.strain
    b = read_thermo(tmp_path / "part" / "thermo.csv")
    np.testing.assert_array_equal(t["dt"], b["dt"])
    np.testing.assert_array_equal(t["sigma_xz"], b["sigma_xz"])


def test_midpoint_with_friction_resumes_bit_for_bit(tmp_path, monkeypatch):
    """The midpoint step with friction below γ̇ = 10 (the combination RunConfig accepts) keeps no state beyond the
    checkpoint's: a run killed after a checkpoint resumes to the same positions, velocities and contact springs."""
    st = dense_state(500, 0.5, seed=13, rate=1.0)
    cfg = base_config(system__n_particles=500, system__volume_fraction=0.5, shear__rate=1.0, model__friction=True,
                      run__steps=200, run__integrator="implicit", run__implicit__drift="midpoint", run__timestep=1e-4,
                      run__sample_every=10, run__trajectory_every=100, run__checkpoint_every=100, run__threads=1)
    full = simulation.run(cfg, tmp_path / "full", st, progress=False, prepare_log=lambda m: None)
    run_until_killed(monkeypatch, cfg, tmp_path / "part", st, 150)
    resumed = simulation.run(cfg, tmp_path / "part", progress=False, prepare_log=lambda m: None)
    np.testing.assert_array_equal(resumed.positions, full.positions)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    np.testing.assert_array_equal(resumed.contact_springs, full.contact_springs)
    assert len(full.contact_pairs) > 0  # contacts formed, so the springs were part of the test
    t = read_thermo(tmp_path / "full" / "thermo.csv")
    assert t["dt"].max() > 1e-4  # it adapts


def test_adaptive_run_ends_at_the_configured_strain_and_resumes(tmp_path, monkeypatch):
    """run.steps = 0 with the adaptive step: the run covers shear.strain (not strain / (γ̇ · first Δt)), and a run
    killed on the way resumes to the same end, bit for bit."""
    import json

    st = dense_state(500, 0.5, seed=13, rate=10.0)
    st.box.strain = 1.0  # a continued run (cubic box: the same images as strain 0): strain counts on from it
    cfg = base_config(system__n_particles=500, system__volume_fraction=0.5, shear__rate=10.0, shear__strain=0.5,
                      run__steps=0, run__integrator="implicit", run__timestep=2e-5, run__sample_every=10,
                      run__trajectory_every=50, run__checkpoint_every=50, run__threads=1)
    assert cfg.ends_by_strain and cfg.n_steps == 2500
    full = simulation.run(cfg, tmp_path / "full", st, progress=False, prepare_log=lambda m: None)
    t = read_thermo(tmp_path / "full" / "thermo.csv")
    last_dt = t["dt"][-1]
    assert 1.5 <= full.strain < 1.5 + 10.0 * 1.1 * last_dt + 1e-12  # reached within the last step
    assert full.step < 1250  # far fewer steps than strain / (γ̇ · first Δt) = 2500
    info = json.loads((tmp_path / "full" / "run.json").read_text())
    assert info["end_step"] is None and info["end_strain"] == pytest.approx(1.5)
    import gsd.hoomd

    with gsd.hoomd.open(tmp_path / "full" / "trajectory.gsd") as f:
        assert f[-1].configuration.step == full.step  # the last step writes a frame
    again = simulation.run(cfg, tmp_path / "full", progress=False, prepare_log=lambda m: None)
    assert again.step == full.step  # complete: nothing more to do

    kill_at = 10 * (full.step // 15)  # a sample step past the first checkpoint, before the end
    assert 50 < kill_at < full.step

    run_until_killed(monkeypatch, cfg, tmp_path / "part", st, kill_at)
    resumed = simulation.run(cfg, tmp_path / "part", progress=False, prepare_log=lambda m: None)
    assert resumed.step == full.step
    np.testing.assert_array_equal(resumed.positions, full.positions)
    np.testing.assert_array_equal(read_thermo(tmp_path / "part" / "thermo.csv")["sigma_xz"], t["sigma_xz"])


def test_config_validation():
    with pytest.raises(ConfigError, match="run.integrator"):
        base_config(run__integrator="euler")
    with pytest.raises(ConfigError, match="run.timestep"):
        base_config(run__integrator="implicit", run__timestep=5e-3, run__implicit__dt_max=1e-3)
    # friction below γ̇ = 10: only with the drift term and a small step (Brownian pairs pile up at contact)
    fric = dict(run__integrator="implicit", model__friction=True, shear__rate=1.0)
    with pytest.raises(ConfigError, match="model.friction = true at shear.rate = 1 .*run.implicit.drift = 'midpoint'"):
        base_config(**fric)
    with pytest.raises(ConfigError, match="run.implicit.dt_max = 0.001"):
        base_config(**fric, run__implicit__drift="rfd")
    with pytest.raises(ConfigError, match="run.timestep = 0.0005"):
        base_config(**fric, run__implicit__drift="rfd", run__implicit__adaptive=False, run__timestep=5e-4)
    with pytest.raises(ConfigError, match="run.implicit.dt_max = 0.002"):
        base_config(**fric, run__implicit__drift="midpoint", run__implicit__dt_max=2e-3)
    # the drift is one choice now; the old flat keys are refused, naming the new one
    with pytest.raises(ConfigError, match=r"run.implicit_midpoint .*\[run.implicit\] drift = \"midpoint\""):
        base_config(**fric, run__implicit_midpoint=True)
    with pytest.raises(ConfigError, match="run.implicit.drift = 'both'"):
        base_config(**fric, run__implicit__drift="both")
    base_config(**fric, run__implicit__drift="rfd", run__implicit__dt_max=2.5e-4, run__timestep=1e-4)
    base_config(**fric, run__implicit__drift="midpoint")  # dt_max = 1e-3
    base_config(run__integrator="implicit", model__friction=True, shear__rate=10.0)
    with pytest.raises(ConfigError, match="run.implicit.cg_tolerance"):
        base_config(run__integrator="implicit", run__implicit__cg_tolerance=0.0)
    with pytest.raises(ConfigError, match="run.implicit.dt_min"):
        base_config(run__integrator="implicit", run__implicit__dt_min=1e-2, run__implicit__dt_max=1e-3)
    base_config(run__integrator="implicit", run__timestep=5e-3, run__implicit__dt_max=1e-3, run__implicit__adaptive=False)


# ---------------------------------------------------------------------------- long comparisons with Verlet
def _mean_and_error(x, blocks=8):
    x = np.asarray(x)
    b = np.array_split(x, blocks)
    means = np.array([v.mean() for v in b])
    return x.mean(), means.std(ddof=1) / math.sqrt(blocks)


@pytest.fixture(scope="module")
def prepared_045():
    from densesusp.protocol import prepare

    cfg = base_config(system__n_particles=500, system__volume_fraction=0.45)
    state, report = prepare(cfg, None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    return state


@pytest.mark.slow
def test_rest_pressure_matches_verlet(prepared_045):
    """Same prepared state at rest: pressure (and T) of the implicit run and the explicit run agree."""
    results = {}
    for integ, steps, dt in (("verlet", 30000, 1e-4), ("implicit", 6000, 1e-4)):
        cfg = base_config(system__n_particles=500, system__volume_fraction=0.45, shear__rate=0.0, run__steps=1,
                          run__integrator=integ, run__timestep=dt)
        st = prepared_045.copy()
        eng = NativeEngine(cfg, threads=1)
        eng.start(st)
        p, t = [], []
        for k in range(steps):
            want = k > steps // 5 and k % 10 == 0
            eng.step(st, want_virial=want)
            if want:
                row = eng.observables(st)
                p.append(row["pressure"] - row["pressure_brownian"])  # the Brownian virial: zero mean, ∝ 1/Δt noise
                t.append(row["temperature"])
        results[integ] = (_mean_and_error(p), np.mean(t))
    print("rest pressure (mean, error), T:", results)
    (pe, se), te = results["verlet"]
    (pi, si), ti = results["implicit"]
    assert abs(pi - pe) < 3 * math.hypot(se, si) + 0.02 * abs(pe), results
    assert abs(ti - 1) < 0.04 and abs(te - 1) < 0.03


@pytest.mark.slow
def test_sheared_viscosity_matches_verlet():
    """γ̇ = 10, φ = 0.54, N = 2048 prepared (amorphous), sheared explicitly to strain 1, then both integrators over
    the same strain window 1 → 2.5 from that state: η agrees within 3 combined block errors (plus 5 %)."""
    from densesusp.protocol import prepare

    cfg = base_config(system__n_particles=2048, system__volume_fraction=0.54)
    st0, report = prepare(cfg, None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    cfg = base_config(system__n_particles=2048, shear__rate=10.0, run__steps=1, run__timestep=2e-5)
    st0.velocities[:, 0] += 10.0 * st0.positions[:, 2]
    st0.omegas[:, 1] += 5.0
    eng = NativeEngine(cfg, threads=1)
    eng.start(st0)
    while st0.strain < 1.0:
        eng.step(st0)
    out = {}
    for integ in ("verlet", "implicit"):
        cfg = base_config(system__n_particles=2048, shear__rate=10.0, run__steps=1, run__timestep=2e-5,
                          run__integrator=integ)
        st = st0.copy()
        eng = NativeEngine(cfg, threads=1)
        eng.start(st)
        eta, k = [], 0
        while st.strain < 2.5:
            want = k % 10 == 0
            eng.step(st, want_virial=want)
            if want:
                eta.append(eng.observables(st)["eta_r"])
            k += 1
        out[integ] = _mean_and_error(eta, blocks=10)
    print("viscosity (mean, error):", out)
    (ee, se), (ei, si) = out["verlet"], out["implicit"]
    assert abs(ee - ei) < 3 * math.hypot(se, si) + 0.05 * abs(ee), out


def test_drift_term_is_minus_kT_times_the_divergence_contraction():
    """``drift_force`` with W = each translational unit vector e_k in turn sums to −kT Σ_k (∂_k R) A⁻¹ e_k, computed
    here from the dense matrices at displaced positions; for two close spheres it pushes them apart along n."""
    from conftest import two_sphere_state

    n = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    st = two_sphere_state(1.0 + 0.01, n)
    cfg = base_config(shear__rate=1.0, run__integrator="implicit", run__timestep=1e-3, run__steps=1,
                      run__implicit__adaptive=False, run__implicit__drift="rfd", run__implicit__cg_tolerance=1e-14)
    eng = NativeEngine(cfg, threads=1, kT=1.0, rate=0.0, settings=ForceSettings(repulsion=False))
    eng.start(st)
    imp = eng.integrator.resistance
    imp.prepare(st)

    def dense(inertia, positions=None):
        s = st.copy()
        if positions is not None:
            s.positions = positions
        imp.prepare(s)
        m = np.zeros((12, 12))
        for k in range(12):
            e = np.zeros((2, 6))
            e.flat[k] = 1.0
            m[:, k] = imp.apply(e, inertia=inertia).ravel()
        return m

    a_inv = np.linalg.inv(dense(True))
    exact = np.zeros(12)
    h = 1e-6
    for k in [c for c in range(12) if c % 6 < 3]:  # translations only: R does not depend on orientations
        dp = np.zeros((2, 3))
        dp[k // 6, k % 6] = h
        d_r = (dense(False, st.positions + dp) - dense(False, st.positions - dp)) / (2 * h)
        e = np.zeros(12)
        e[k] = 1.0
        exact -= d_r @ (a_inv @ e)
    imp.prepare(st)
    total = np.zeros((2, 6))
    for k in [c for c in range(12) if c % 6 < 3]:
        w = np.zeros((2, 6))
        w.flat[k] = 1.0
        total += eng.integrator.drift_force(st, w)
    np.testing.assert_allclose(total.ravel(), exact, rtol=1e-4, atol=1e-9 * np.abs(exact).max())
    assert np.dot(total[1, :3], n) > 0 and np.dot(total[0, :3], n) < 0  # apart
    np.testing.assert_allclose(total[0, :3], -total[1, :3], rtol=1e-9)  # a pair force


def test_drift_solve_at_its_looser_tolerance_gives_nearly_the_converged_drift():
    """The drift's A⁻¹W is solved 100× looser than the step (at most 1e-2): on a dense state the drift force for one
    W stays within 2 % of the converged one, its projection on it within 1 % (at 1e-1 both fail), at fewer CG
    iterations. The lattice is jittered so that pairs come as close as 0.017 d (on the perfect one CG converges
    at once)."""
    st = dense_state(500, 0.54, seed=5, rate=0.0)
    st.positions += np.random.default_rng(1).normal(0.0, 0.015, st.positions.shape)
    forces = {}
    for tol in (1e-4, 1e-12):  # drift solves to 1e-2 and 1e-10
        eng = implicit_engine(500, kT=1.0, brownian=True, threads=1, run__implicit__cg_tolerance=tol, run__implicit__drift="rfd")
        s = st.copy()
        eng.start(s)
        imp = eng.integrator.resistance
        imp.prepare(s)
        w = np.zeros((s.n, 6))
        w[:, :3] = np.random.default_rng(3).normal(size=(s.n, 3))
        forces[tol] = eng.integrator.drift_force(s, w).copy()
        forces[tol, "its"] = imp.solve(w, np.zeros_like(w), tolerance=min(100 * tol, 1e-2))[0]
    loose, tight = forces[1e-4], forces[1e-12]
    assert np.linalg.norm(loose - tight) < 0.02 * np.linalg.norm(tight)
    assert abs(np.sum(loose * tight) / np.sum(tight * tight) - 1.0) < 0.01
    assert forces[1e-4, "its"] < forces[1e-12, "its"] / 2


@pytest.mark.slow
def test_low_rate_friction_contacts_match_verlet_only_with_the_drift(monkeypatch):
    """γ̇ = 0.1 with friction switched on at a prepared (amorphous) φ = 0.54, N = 2048 state: over strain
    0.025–0.05 the implicit step with the drift (RFD at Δt = 2.5e-4, or the midpoint at 1e-3) forms nearly Verlet's
    number of contacts, the plain implicit step at 2.5e-4 about 3× as many (so RunConfig refuses it). Measured
    (two noise seeds for the first two): Verlet 316, 335; RFD 371, 359 (+12 %: the O(Δt) error of this collapse of
    the pairs the Yukawa barrier held; at Δt = 1.25e-4 it is 307); midpoint 309; plain 1078. The bound, 25 %, is
    the RFD's error plus the run-to-run noise (≈ 4 %)."""
    import densesusp.config as config_module
    from densesusp.protocol import prepare

    cfg = base_config(system__n_particles=2048, system__volume_fraction=0.54)
    st0, report = prepare(cfg, None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    st0.velocities[:, 0] += 0.1 * st0.positions[:, 2]
    st0.omegas[:, 1] += 0.05
    monkeypatch.setattr(config_module, "IMPLICIT_FRICTION_MIN_RATE", 0.0)  # the plain step, refused, as control
    runs = {"verlet": dict(run__timestep=2e-5),
            "drift": dict(run__integrator="implicit", run__implicit__drift="rfd", run__implicit__adaptive=False,
                          run__timestep=2.5e-4),
            "midpoint": dict(run__integrator="implicit", run__implicit__drift="midpoint", run__implicit__adaptive=False,
                             run__timestep=1e-3),
            "plain": dict(run__integrator="implicit", run__implicit__adaptive=False, run__timestep=2.5e-4)}
    contacts = {}
    for name, over in runs.items():
        cfg = base_config(system__n_particles=2048, shear__rate=0.1, model__friction=True, run__steps=1, **over)
        st = st0.copy()
        eng = NativeEngine(cfg, threads=1)
        eng.start(st)
        counts, k = [], 0
        while st.strain < 0.05:
            eng.step(st)
            if k % 10 == 0 and st.strain >= 0.025:
                counts.append(eng.contact_observables()["contacts"])
            k += 1
        contacts[name] = float(np.mean(counts))
    print("mean contacts, strain 0.025-0.05:", contacts)
    assert contacts["verlet"] > 100  # the network has begun to form
    assert abs(contacts["drift"] / contacts["verlet"] - 1.0) < 0.25, contacts
    assert abs(contacts["midpoint"] / contacts["verlet"] - 1.0) < 0.25, contacts
    assert contacts["plain"] > 1.8 * contacts["verlet"], contacts


def _relative_normal_velocities(draws, gap=0.01, dt=2e-3, **run):
    """Two spheres at rest at surface gap ``gap`` (η0 = 10: the squeeze mode overdamped at this Δt, its Brownian
    displacement per step ≪ the gap): the relative normal velocity after one implicit step from zero velocities,
    for the Brownian draws of steps 0 … draws − 1 (the same draws for every ``run``)."""
    from conftest import two_sphere_state

    n = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    st0 = two_sphere_state(1.0 + gap, n)
    cfg = base_config(shear__rate=1.0, model__solvent_viscosity=10.0, run__integrator="implicit", run__timestep=dt,
                      run__steps=1, run__implicit__adaptive=False, **run)
    eng = NativeEngine(cfg, threads=1, kT=1.0, rate=0.0, settings=ForceSettings(repulsion=False))
    st = st0.copy()
    eng.start(st)
    out = np.empty(draws)
    for k in range(draws):
        st.positions[:] = st0.positions
        st.velocities[:] = 0.0
        st.omegas[:] = 0.0
        st.step = k
        eng.step(st)
        out[k] = np.dot(st.velocities[1] - st.velocities[0], n)
    return out


def test_midpoint_step_supplies_the_same_drift_as_the_random_finite_difference():
    """Fixman's midpoint (R at x + ½Δt U) gives two close Brownian spheres the mean separating velocity kT∇·R⁻¹
    that the RFD drift force gives (within 3 combined errors + 10 %); the plain step gives none. The three runs
    share their Brownian draws, so the drift is measured as the mean difference to the plain step."""
    draws = 3000
    plain = _relative_normal_velocities(draws)
    rfd = _relative_normal_velocities(draws, run__implicit__drift="rfd") - plain
    mid = _relative_normal_velocities(draws, run__implicit__drift="midpoint") - plain
    m_r, e_r = rfd.mean(), rfd.std(ddof=1) / math.sqrt(draws)
    m_m, e_m = mid.mean(), mid.std(ddof=1) / math.sqrt(draws)
    print(f"drift velocity: rfd {m_r:.4f} ± {e_r:.4f}, midpoint {m_m:.4f} ± {e_m:.4f}; plain mean {plain.mean():.4f}")
    assert m_r > 10 * e_r and m_m > 10 * e_m  # apart
    assert abs(m_m - m_r) < 3 * math.hypot(e_m, e_r) + 0.1 * m_r


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
@pytest.mark.parametrize("drift", ["none", "rfd"])
def test_the_implicit_step_does_not_depend_on_the_thread_count(drift):
    """The CG reductions sum fixed row chunks in a fixed order (pcg.py): 1 and 2 threads give the same bits."""
    from densesusp.engines.base import QuietObserver

    out = []
    for threads in (1, 2):
        st = dense_state(500, 0.5)
        cfg = base_config(system__n_particles=500, system__volume_fraction=0.5, run__integrator="implicit",
                          run__timestep=1e-4, shear__rate=1.0, run__implicit__drift=drift)
        NativeEngine(cfg, threads=threads).run(st, 30, QuietObserver())
        out.append((st.positions.copy(), st.velocities.copy(), st.omegas.copy()))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
