"""The LAMMPS engine against the native engine (shared/MODEL.md, shared/LAMMPS.md).

Deterministic checks use kT = 0 (LAMMPS's Brownian noise is its own RNG): one force evaluation of each force law on
the same dense sheared configuration agrees to round-off (forces, torques, per-particle virial stress), and so does
a short trajectory once the native integrator is given LAMMPS's one-step tilt lag. Statistics (viscosity, pressure,
temperatures with the Brownian forces on) are compared in the slow tests and in bench/compare_engines.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import Collector, lagged_native_run, rel, sheared_lattice_state

from densesusp.config import RunConfig
from densesusp.state import State

lmp = pytest.importorskip("densesusp.engines.lammps")
if not lmp.available():  # pragma: no cover
    pytest.skip("LAMMPS (pip install 'densesusp[lammps]') is not available", allow_module_level=True)

from densesusp.engines.lammps import LammpsEngine  # noqa: E402
from densesusp.model import stresslet as stresslet_tensor  # noqa: E402
from densesusp.engines.native import ForceSettings, NativeEngine  # noqa: E402

pytestmark = pytest.mark.lammps

UPPER = np.triu_indices(3)  # LAMMPS keeps xx yy zz xy xz yz (r_x F_y, r_x F_z, r_y F_z)


def sheared_state(n=500, phi=0.5, seed=3, rate=1.0, affine=0.03, jitter=0.015) -> State:
    return sheared_lattice_state(n, phi, seed, rate, affine, jitter)


def config(n=500, phi=0.5, rate=1.0, dt=1e-4, **over) -> RunConfig:
    return RunConfig().replace(system__n_particles=n, system__volume_fraction=phi, shear__rate=rate,
                               run__timestep=dt, **over)


# --------------------------------------------------------------------------------------------- one evaluation
LAWS = {
    "yukawa": ForceSettings(lubrication=False, brownian=False, repulsion=True, drag=False),
    "lubrication": ForceSettings(lubrication=True, brownian=False, repulsion=False, drag=False),
    "drag": ForceSettings(lubrication=False, brownian=False, repulsion=False, drag=True),
    "all": ForceSettings(lubrication=True, brownian=False, repulsion=True, drag=True),
}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_forces_torques_stress_agree_to_roundoff(law):
    """Per-particle F, τ and σ^i of one evaluation, LAMMPS `run 0` vs NativeEngine.compute_forces, kT = 0.

    The rotational terms (drag toward Ω∞ = γ̇/2, shear torques) agree too: the L_z = 1 unit fixes defect 1."""
    cfg = config()
    st = sheared_state()
    settings = LAWS[law]
    native = NativeEngine(cfg, settings=settings, kT=0.0)
    native.compute_forces(st, st.step, want_virial=True, want_particle=True)
    got = LammpsEngine(cfg, settings=settings, kT=0.0).evaluate(st)
    assert np.abs(native.force).max() > 1.0
    assert rel(got["force"], native.force) < 1e-11
    if law != "yukawa":
        assert rel(got["torque"], native.torque) < 1e-11
    else:
        assert np.abs(got["torque"]).max() == 0.0
    # native per-particle virial is +½ d⊗F (d = r_j − r_i) per law, LAMMPS stress/atom −½ r^ij⊗F^ij: same sign
    expected = native.last_particle_virial.sum(axis=1)
    if settings.drag:
        expected = expected + stresslet_tensor(cfg.model.solvent_viscosity, cfg.shear.rate)
    assert rel(got["virial"][:, UPPER[0], UPPER[1]], expected[:, UPPER[0], UPPER[1]]) < 1e-11
    if settings.repulsion:
        assert rel(got["repulsion"], native.last_particle_virial[:, 2]) < 1e-11


def squeeze_reference(st: State, rate: float, eta0=1.0, h_in=1e-4, r_out=1.5):
    """Independent numpy reference of lubricate's ``flaglog 0``: squeeze a_sq = 6π η0 a / (4 ξ) only."""
    a = 0.5
    n = st.n
    f = np.zeros((n, 3))
    vir = np.zeros((n, 3, 3))
    i, j = np.triu_indices(n, 1)
    d = st.positions[j] - st.positions[i]
    dv = st.velocities[j] - st.velocities[i]
    st.box.minimum_image(d, dv, rate)
    r = np.linalg.norm(d, axis=1)
    keep = r < r_out
    i, j, d, dv, r = i[keep], j[keep], d[keep], dv[keep], r[keep]
    nvec = d / r[:, None]
    h = r - 2 * a
    xi = np.maximum(h / a, h_in / a)
    a_sq = 6 * math.pi * eta0 * a * 0.25 / xi
    # Δv − h Γ·n along n (rotations do not enter the normal component)
    u = dv.copy()
    u[:, 0] -= h * rate * nvec[:, 2]
    un = (u * nvec).sum(axis=1)
    fi = (a_sq * un)[:, None] * nvec
    np.add.at(f, i, fi)
    np.add.at(f, j, -fi)
    t = 0.5 * d[:, :, None] * fi[:, None, :]
    np.add.at(vir, i, t)
    np.add.at(vir, j, t)
    return f, vir


def test_squeeze_only_flaglog0_matches_reference():
    cfg = config()
    st = sheared_state(n=256, phi=0.45)
    got = LammpsEngine(cfg, settings=LAWS["lubrication"], kT=0.0, flaglog=0).evaluate(st)
    f, vir = squeeze_reference(st, cfg.shear.rate)
    assert rel(got["force"], f) < 1e-11
    assert np.abs(got["torque"]).max() == 0.0
    assert rel(got["virial"][:, UPPER[0], UPPER[1]], vir[:, UPPER[0], UPPER[1]]) < 1e-11


# --------------------------------------------------------------------------------------------- trajectories


def test_trajectory_matches_lagged_native_to_roundoff(tmp_path):
    """kT = 0, 60 steps in one LAMMPS `run`: positions, velocities, spins and strain agree with the native
    velocity Verlet given LAMMPS's one-step tilt lag (without the lag they differ at O(γ̇ Δt) in the forces)."""
    cfg = config()
    st0 = sheared_state()
    settings = LAWS["all"]
    ref, _ = lagged_native_run(cfg, st0, settings, 60)
    st = st0.copy()
    obs = Collector(20, 30, 1000)
    LammpsEngine(cfg, settings=settings, kT=0.0, workdir=tmp_path).run(st, 60, obs)
    assert st.step == 60 and math.isclose(st.strain, st0.strain + 60 * 1e-4, rel_tol=1e-12)
    assert np.abs(st.positions - ref.positions).max() < 1e-12  # measured 1e-14
    assert rel(st.velocities, ref.velocities) < 1e-11
    assert rel(st.omegas, ref.omegas) < 1e-11
    assert [r["step"] for r in obs.rows] == [20, 40, 60]
    assert [f[0] for f in obs.frames] == [30, 60]
    assert [c[0] for c in obs.checkpoints] == [60]
    assert (tmp_path / "run.lmp").exists() and (tmp_path / "start.data").exists()


def test_thermo_rows_and_frames_match_native_columns():
    """Same columns and (kT = 0, 30 steps, lag-size differences only) the same values as the native engine."""
    cfg = config()
    st0 = sheared_state()
    settings = LAWS["all"]
    runs = {}
    for name, cls in (("native", NativeEngine), ("lammps", LammpsEngine)):
        st = st0.copy()
        obs = Collector(10, 15, 20)
        cls(cfg, settings=settings, kT=0.0).run(st, 30, obs)
        runs[name] = (st, obs)
    (sn, on), (sl, ol) = runs["native"], runs["lammps"]
    assert set(on.rows[0]) == set(ol.rows[0])
    assert [r["step"] for r in ol.rows] == [10, 20, 30]
    assert [f[0] for f in ol.frames] == [f[0] for f in on.frames] == [15, 30]
    assert [c[0] for c in ol.checkpoints] == [c[0] for c in on.checkpoints] == [20, 30]
    for rn, rl in zip(on.rows, ol.rows):
        assert rl["strain"] == pytest.approx(rn["strain"], rel=1e-12)
        for key in ("eta_r", "pressure", "sigma_xx", "sigma_xz_lubrication", "sigma_xz_stresslet",
                    "temperature", "temperature_rot", "pressure_kinetic"):
            assert rl[key] == pytest.approx(rn[key], rel=2e-3, abs=1e-3), key
        # LAMMPS keeps six components: sigma_zx is reported equal to sigma_xz
        assert rl["sigma_zx"] == rl["sigma_xz"]
    pn, pl = on.frames[-1][3], ol.frames[-1][3]
    assert set(pn) == set(pl)
    assert pl["stress"].shape == (sl.n, 3, 3)
    for key in pn:
        if key == "stress":
            assert rel(pl[key][:, UPPER[0], UPPER[1]], pn[key][:, UPPER[0], UPPER[1]]) < 5e-2
        else:
            assert np.abs(pl[key] - pn[key]).max() <= 5e-2 * max(np.abs(pn[key]).max(), 1e-12), key
    # Σ σ^i / V = σ, per frame
    assert pl["stress"][:, 0, 2].sum() / sl.box.volume == pytest.approx(ol.rows[-1]["sigma_xz"], rel=1e-9)


def test_box_flip_and_strain_bookkeeping(tmp_path):
    """Past half a tilt LAMMPS flips the box; the strain is ours and positions come back inside [0, L)."""
    cfg = config(rate=10.0, dt=2e-5, n=256, phi=0.3)
    st = sheared_state(n=256, phi=0.3, rate=10.0)
    st0 = st.copy()
    obs = Collector(500, 1000, 1000)
    steps = 3000  # strain 0.6 from 0.23: crosses +0.5 (a flip)
    LammpsEngine(cfg, kT=1.0).run(st, steps, obs)
    assert st.strain == pytest.approx(st0.strain + 10.0 * 2e-5 * steps, rel=1e-12)
    assert np.all(st.positions >= 0) and np.all(st.positions < st.box.lengths)
    vprime = st.velocities[:, 0] - 10.0 * st.positions[:, 2]
    assert np.abs(vprime).max() < 20.0  # velocities follow the images (no stray ±γ̇ L_z jump)
    assert [r["step"] for r in obs.rows] == list(range(500, steps + 1, 500))
    assert all(np.isfinite(r["eta_r"]) for r in obs.rows)


def test_two_ranks_deterministic_equals_one_rank(tmp_path):
    """kT = 0: `mpiexec -n 2 lmp -in run.lmp` through the engine gives the in-process 1-rank trajectory."""
    cfg = config()
    out = {}
    for ranks in (1, 2):
        st = sheared_state()
        obs = Collector(10, 50, 50)
        LammpsEngine(cfg, ranks=ranks, kT=0.0, workdir=tmp_path / f"r{ranks}").run(st, 50, obs)
        out[ranks] = (st, obs)
    (s1, o1), (s2, o2) = out[1], out[2]
    assert [r["step"] for r in o2.rows] == [r["step"] for r in o1.rows]
    assert np.abs(s1.positions - s2.positions).max() < 1e-10
    assert rel(s2.velocities, s1.velocities) < 1e-9
    for r1, r2 in zip(o1.rows, o2.rows):
        assert r2["eta_r"] == pytest.approx(r1["eta_r"], rel=1e-9)
    assert "Loop time" in (tmp_path / "r2" / "log.lammps").read_text()


def _block(x, blocks=8):
    x = np.asarray(x)
    m = len(x) // blocks
    b = x[: m * blocks].reshape(blocks, m).mean(axis=1)
    return b.mean(), b.std(ddof=1) / math.sqrt(blocks)


def _sheared_series(engine, st, steps, window_start):
    obs = Collector(10, 10**9, 10**9)
    engine.run(st, steps, obs)
    rows = [r for r in obs.rows if r["step"] > window_start]
    return {k: np.array([r[k] for r in rows]) for k in ("eta_r", "pressure", "temperature", "temperature_rot")}


@pytest.mark.slow
def test_statistics_two_ranks_match_one_rank(tmp_path):
    """Brownian on: 2 ranks (noise seeded seed + rank) and 1 rank give the same mean η, p, T within errors."""
    cfg = config(n=500, phi=0.45, rate=1.0, dt=1e-4)
    series = {}
    for ranks in (1, 2):
        st = sheared_state(n=500, phi=0.45)
        series[ranks] = _sheared_series(LammpsEngine(cfg, ranks=ranks, workdir=tmp_path / f"r{ranks}"), st,
                                        8000, 2000)
    for q in ("eta_r", "pressure", "temperature", "temperature_rot"):
        (m1, e1), (m2, e2) = _block(series[1][q]), _block(series[2][q])
        assert abs(m1 - m2) < 4.0 * math.hypot(e1, e2) + 1e-3 * abs(m1), (q, m1, e1, m2, e2)


@pytest.mark.slow
def test_statistics_match_native():
    """Brownian on, same start and strain window: mean η, p, T and T_rot of both engines within 4 combined
    standard errors (block averages). Larger sizes and both φ, γ̇: bench/compare_engines.py --stats."""
    cfg = config(n=500, phi=0.45, rate=1.0, dt=1e-4)
    series = {}
    for name, cls in (("native", NativeEngine), ("lammps", LammpsEngine)):
        st = sheared_state(n=500, phi=0.45)
        series[name] = _sheared_series(cls(cfg), st, 8000, 2000)
    for q in ("eta_r", "pressure", "temperature", "temperature_rot"):
        (m1, e1), (m2, e2) = _block(series["native"][q]), _block(series["lammps"][q])
        assert abs(m1 - m2) < 4.0 * math.hypot(e1, e2) + 1e-3 * abs(m1), (q, m1, e1, m2, e2)


@pytest.mark.parametrize("relative", [False, True])
def test_run_directory_through_simulation(tmp_path, monkeypatch, relative):
    """simulation.run with run.engine = "lammps": thermo.csv, trajectory.gsd (with per-particle stress) and a
    checkpoint the run can be read back from; the deck stays in <run dir>/lammps/. A relative run directory
    works too (the in-process run changes into the deck's directory)."""
    from densesusp.io.gsd import read_state
    from densesusp.io.thermo import read_thermo
    from densesusp.simulation import run

    cfg = config(n=256, phi=0.45, run__engine="lammps", run__steps=200, run__sample_every=20,
                 run__trajectory_every=100, run__checkpoint_every=100, run__progress=False)
    st = sheared_state(n=256, phi=0.45)
    if relative:
        monkeypatch.chdir(tmp_path)
    final = run(cfg, "." if relative else tmp_path, from_state=st, prepare_log=lambda *a: None)
    assert final.step == 200
    thermo = read_thermo(tmp_path / "thermo.csv")
    assert list(thermo["step"]) == list(range(20, 201, 20))
    assert np.all(np.isfinite(thermo["eta_r"]))
    back = read_state(tmp_path / "trajectory.gsd")
    assert back.step == 200 and np.allclose(back.positions, final.positions)
    import gsd.hoomd

    with gsd.hoomd.open(tmp_path / "trajectory.gsd") as f:
        assert len(f) == 2
        assert f[-1].log["particles/densesusp/stress"].shape == (256, 9)
    assert State.load(tmp_path / "checkpoint.npz").step == 200
    assert (tmp_path / "lammps" / "run.lmp").exists()
