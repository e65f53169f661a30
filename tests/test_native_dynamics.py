"""Dynamics of the native engine: fluctuation–dissipation at rest, exact resume, blow-up diagnosis, run outputs."""

import numpy as np
import pytest

from conftest import base_config, run_until_killed
from densesusp import simulation
from densesusp.engines.native import NativeEngine, SimulationUnstable
from densesusp.io.gsd import read_state
from densesusp.io.thermo import read_thermo
from densesusp.protocol import prepare


@pytest.fixture(scope="module")
def small_prepared():
    # φ = 0.45: a 500-sphere fcc box commensurate with the lattice does not melt at φ = 0.54 within the default
    # melt (finite-size stabilised crystal); N = 2048 does (see docs/validation.md)
    cfg = base_config(system__n_particles=500, system__volume_fraction=0.45)
    state, report = prepare(cfg, None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    return state


def test_fluctuation_dissipation_at_rest(small_prepared):
    """Lubrication + Brownian (pair and one-body) + Yukawa at γ̇ = 0: T = T_rot = kT = 1 ± 0.03."""
    cfg = base_config(system__n_particles=500, shear__rate=0.0, run__steps=1, run__timestep=1e-4)
    st = small_prepared.copy()
    rng = np.random.default_rng(0)
    st.velocities = rng.normal(size=st.velocities.shape)
    st.omegas = rng.normal(size=st.omegas.shape) / np.sqrt(0.1)
    eng = NativeEngine(cfg, threads=2)
    eng.start(st)
    temps, rots = [], []
    for k in range(24000):
        eng.step(st)
        if k >= 4000 and k % 50 == 0:
            v = st.velocities - st.velocities.mean(axis=0)
            temps.append((v**2).sum() / (3 * st.n - 3))
            rots.append(0.1 * (st.omegas**2).sum() / (3 * st.n))
    assert np.mean(temps) == pytest.approx(1.0, abs=0.03)
    assert np.mean(rots) == pytest.approx(1.0, abs=0.03)


def test_brownian_pair_virial_has_zero_mean_under_shear(small_prepared):
    """σ_xz of the Brownian pair forces averages to zero under shear too (the draw of step n is independent of the
    positions it multiplies), while it is the largest fluctuating part: the basis of ``eta_r_nonbrownian``."""
    from densesusp.analysis.rheology import block_average, with_nonbrownian_viscosity

    cfg = base_config(system__n_particles=500, shear__rate=1.0, run__steps=1, run__timestep=1e-4)
    st = small_prepared.copy()
    st.impose_shear_rate(1.0)
    eng = NativeEngine(cfg, threads=2)
    eng.start(st)
    rows = []
    for k in range(6000):
        want = k % 5 == 4
        eng.step(st, want_virial=want)
        if want and k > 1000:
            rows.append(eng.observables(st))
    t = {c: np.array([r[c] for r in rows]) for c in ("eta_r", "sigma_xz", "sigma_xz_brownian")}
    brown = t["sigma_xz_brownian"] / (cfg.model.solvent_viscosity * 1.0)
    mean, se = block_average(brown, 20)
    rest = t["eta_r"] - brown
    assert abs(mean) < 4 * se
    assert np.std(brown) > 2 * np.std(rest)  # the noisiest part by far at this Pe (2.4) and Δt
    nb = with_nonbrownian_viscosity(t)["eta_r_nonbrownian"]
    np.testing.assert_allclose(nb, rest, rtol=1e-9, atol=1e-9)
    assert block_average(nb, 20)[1] < block_average(t["eta_r"], 20)[1]


def test_without_pair_noise_the_suspension_is_too_cold(small_prepared):
    """The pair Brownian forces are needed: with them off the lubrication drains kT (the FDT test can fail)."""

    cfg = base_config(system__n_particles=500, shear__rate=0.0, run__steps=1, run__timestep=1e-4)
    st = small_prepared.copy()
    eng = NativeEngine(cfg, threads=2)
    eng.start(st)
    eng.forces.pair_noise = False  # the one-body noise stays
    temps = []
    for k in range(6000):
        eng.step(st)
        if k >= 2000 and k % 50 == 0:
            temps.append((st.velocities**2).sum() / (3 * st.n - 3))
    assert np.mean(temps) < 0.9


def quick_config(tmp_path, **over):
    kw = dict(system__n_particles=500, shear__rate=10.0, shear__strain=0.08, run__timestep=2e-5,
              run__sample_every=10, run__trajectory_every=100, run__checkpoint_every=150)
    kw.update(over)
    return base_config(**kw)


def test_resume_gives_identical_trajectory(tmp_path, small_prepared, monkeypatch):
    cfg = quick_config(tmp_path)  # 400 steps
    full = simulation.run(cfg, tmp_path / "full", small_prepared, progress=False, prepare_log=lambda m: None)

    run_until_killed(monkeypatch, cfg, tmp_path / "part", small_prepared, 330)  # after the checkpoint at 300
    assert read_thermo(tmp_path / "part" / "thermo.csv")["step"][-1] == 330
    resumed = simulation.run(cfg, tmp_path / "part", progress=False, prepare_log=lambda m: None)
    assert resumed.step == full.step == 400
    np.testing.assert_array_equal(resumed.positions, full.positions)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    np.testing.assert_array_equal(resumed.omegas, full.omegas)
    a = read_thermo(tmp_path / "full" / "thermo.csv")
    b = read_thermo(tmp_path / "part" / "thermo.csv")
    np.testing.assert_array_equal(a["step"], b["step"])  # no duplicated or lost samples
    np.testing.assert_array_equal(a["sigma_xz"], b["sigma_xz"])
    import gsd.hoomd

    with gsd.hoomd.open(tmp_path / "full" / "trajectory.gsd") as fa, \
            gsd.hoomd.open(tmp_path / "part" / "trajectory.gsd") as fb:
        assert [f.configuration.step for f in fa] == [f.configuration.step for f in fb] == [100, 200, 300, 400]


def test_run_directory_outputs(tmp_path, small_prepared):
    cfg = quick_config(tmp_path)
    final = simulation.run(cfg, tmp_path / "r", small_prepared, progress=False, prepare_log=lambda m: None)
    out = tmp_path / "r"
    for name in ("config.toml", "thermo.csv", "trajectory.gsd", "checkpoint.npz", "run.json"):
        assert (out / name).exists(), name
    t = read_thermo(out / "thermo.csv")
    for col in ("step", "time", "strain", "sigma_xz", "eta_r", "pressure", "temperature", "temperature_rot",
                "sigma_xz_lubrication", "sigma_xz_brownian", "sigma_xz_repulsion", "sigma_xz_stresslet",
                "sigma_xz_kinetic"):
        assert col in t, col
    assert len(t["step"]) == 40
    # a start at rest gets the affine flow (as LAMMPS's velocity ramp): no 1000-kT peculiar velocities
    assert t["temperature"][0] < 5.0
    np.testing.assert_allclose(t["strain"], t["step"] * 2e-5 * 10.0, rtol=1e-9)
    split = sum(t[f"sigma_xz_{k}"] for k in ("lubrication", "brownian", "repulsion", "contact", "friction",
                                             "stresslet", "kinetic"))
    np.testing.assert_allclose(split, t["sigma_xz"], rtol=1e-9)
    np.testing.assert_allclose(t["eta_r"], 1.0 + t["sigma_xz"] / 10.0, rtol=1e-12)
    assert "viscosity" not in t and "viscosity_r" not in t  # one name for η_r (docs/data_model.md)
    last = read_state(out / "trajectory.gsd")
    np.testing.assert_array_equal(last.positions, final.positions)
    assert last.strain == pytest.approx(0.08)
    # --from a trajectory continues with the strain counted on
    cfg2 = quick_config(tmp_path, shear__strain=0.02)
    cont = simulation.run(cfg2, tmp_path / "c", out / "trajectory.gsd", progress=False, prepare_log=lambda m: None)
    assert cont.strain == pytest.approx(0.10)


def test_blow_up_is_diagnosed_not_nan(small_prepared):
    cfg = base_config(system__n_particles=500, shear__rate=10.0, run__timestep=1e-3)
    st = small_prepared.copy()
    st.velocities[:, 0] = 10.0 * st.positions[:, 2]
    eng = NativeEngine(cfg, threads=2)
    eng.start(st)
    with pytest.raises(SimulationUnstable, match=r"step \d+.*closest pair \(\d+, \d+\) at surface gap .*try run.timestep"):
        for _ in range(2000):
            eng.step(st)


def test_verlet_list_stays_complete_under_shear(small_prepared):
    """The list criterion (peculiar displacement + |Δγ| r_c) never misses a pair: forces from the running list equal
    those from a list built afresh, along a sheared run with many Lees–Edwards face crossings and box flips."""
    rate, dt = 10.0, 5e-5
    cfg = base_config(system__n_particles=500, shear__rate=rate, run__timestep=dt)
    st = small_prepared.copy()
    st.impose_shear_rate(rate)
    eng = NativeEngine(cfg, threads=1, kT=0.0, rate=rate)
    fresh = NativeEngine(cfg, threads=1, kT=0.0, rate=rate)
    eng.start(st)
    for k in range(1200):  # strain 0.6: several flips of the tilt, far more than skin / (Δγ r_c) per build
        eng.step(st)
        if k % 25 == 0:
            saved = eng.force.copy(), eng.torque.copy()
            eng.compute_forces(st, st.step)
            fresh.start(st)
            np.testing.assert_allclose(eng.force, fresh.force, rtol=0, atol=1e-12 * np.abs(fresh.force).max())
            np.testing.assert_allclose(eng.torque, fresh.torque, rtol=0, atol=1e-12 * np.abs(fresh.torque).max())
            eng.force[:], eng.torque[:] = saved
    assert 3 <= eng.forces.verlet.builds < 1200 // 10  # it does rebuild, and not every few steps
