"""Frictional contacts in the LAMMPS engine (``gran/hooke/history``) against the native engine (shared/MODEL.md,
Forces 5; shared/LAMMPS.md defects 1 and 2; docs/lammps_engine.md, Friction).

kT = 0 throughout (LAMMPS's noise is its own RNG). A dense jittered fcc (φ = 0.742, a lattice-consistent sheared
state: see test_lammps_engine.sheared_state) has a few hundred overlapping pairs (δ < 5 % d), random spins and
non-affine velocities. (1) The first force call of a run (LAMMPS ``setup``: no history update, springs zero) agrees
with NativeEngine.compute_forces(update_history=False) to round-off, contact law alone and with lubrication + drag.
(2) A 60-step trajectory (lubrication + drag + contacts, Δt = 2e-5) agrees with the native velocity Verlet given
LAMMPS's one-step tilt lag: this checks the spring increment with the rotation term and the Lees–Edwards image
velocity, the projection, the Coulomb cap (μ = 0.05 makes a good fraction of the contacts slide), the reset on
opening, the update order and the first-call rule, and the L_z = 1 unit (defect 1: the contacts see the absolute ω).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import Collector, lagged_native_run, rel, sheared_lattice_state

from densesusp.config import RunConfig
from densesusp.state import State

lmp = pytest.importorskip("densesusp.engines.lammps")
if not lmp.available():  # pragma: no cover
    pytest.skip("LAMMPS (pip install 'densesusp[lammps]') is not available", allow_module_level=True)

from densesusp.engines.lammps import LammpsEngine  # noqa: E402
from densesusp.engines.native import ForceSettings, NativeEngine  # noqa: E402

pytestmark = pytest.mark.lammps

N = 256
PHI = 0.742  # fcc nearest-neighbour distance 0.9993 d: with the jitter about a quarter of the pairs overlap
CONTACT = ForceSettings(lubrication=False, brownian=False, repulsion=True, drag=False)
ALL = ForceSettings(lubrication=True, brownian=False, repulsion=True, drag=True)


def dense_state(n=N, phi=PHI, seed=5, rate=1.0, affine=0.03, jitter=0.006) -> State:
    """Jittered fcc at strain 1/cells + ``affine``, consistent with the Lees–Edwards images (conftest)."""
    return sheared_lattice_state(n, phi, seed, rate, affine, jitter)


def config(mu=1.0, rate=1.0, dt=2e-5) -> RunConfig:
    # the box comes from the state: the configured φ only has to be valid
    return RunConfig().replace({"system.n_particles": N, "system.volume_fraction": 0.5, "shear.rate": rate,
                                "run.timestep": dt, "model.friction": True, "model.friction_coefficient": mu})


def test_dense_state_has_small_overlaps():
    st = dense_state()
    eng = NativeEngine(config(), settings=CONTACT, kT=0.0)
    eng.start(st.copy())
    c = eng.contact_observables()
    assert 100 < c["contacts"] < 1000 and c["max_overlap"] < 0.05, c


def test_deck_lists_the_contact_first_with_explicit_kt():
    cfg = config(mu=0.7)
    eng = LammpsEngine(cfg, settings=ALL, kT=0.0)
    st = dense_state()
    cmds = eng.setup_commands(st, lmp.Units.for_box(st.box.lz))
    style = next(c for c in cmds if c.startswith("pair_style"))
    k = cfg.contact_stiffness
    # hybrid/scaled: every style at 1 but the normal-contact probe (harmonic/cut, only read for the stress split)
    assert style.startswith(f"pair_style hybrid/scaled 1.0 gran/hooke/history {k!r} {k!r} 0.0 0.0 0.7 0 "
                            f"1.0 lubricate ")
    assert style.endswith(" 0.0 harmonic/cut")
    assert "yukawa" not in style  # the contact replaces the repulsion
    assert f"pair_coeff * * harmonic/cut {0.5 * k!r} {lmp.Units.for_box(st.box.lz).s!r}" in cmds


@pytest.mark.parametrize("name,settings", [("contact", CONTACT), ("all", ALL)])
def test_first_force_call_agrees_to_roundoff(name, settings):
    """LAMMPS `run 0` (setup: springs zero, not updated) vs the native first call (update_history=False)."""
    cfg = config()
    st = dense_state()
    native = NativeEngine(cfg, settings=settings, kT=0.0)
    native.start(st.copy())  # the first call of a run: no history update
    got = LammpsEngine(cfg, settings=settings, kT=0.0).evaluate(st)
    assert native.contact_observables()["contacts"] > 100
    assert np.abs(native.force).max() > 10.0
    assert rel(got["force"], native.force) < 1e-12
    if settings.lubrication:
        assert rel(got["torque"], native.torque) < 1e-12
    else:  # springs zero at the first call: no contact torque
        assert np.abs(got["torque"]).max() == 0.0 and np.abs(native.torque).max() == 0.0


TRAJ = {}


def _trajectories(mu):
    if mu not in TRAJ:
        cfg = config(mu=mu)
        st0 = dense_state()
        ref, eng = lagged_native_run(cfg, st0, ALL, 60)
        st = st0.copy()
        obs = Collector(20, 60, 1000)
        LammpsEngine(cfg, settings=ALL, kT=0.0).run(st, 60, obs)
        TRAJ[mu] = (st0, ref, eng, st, obs)
    return TRAJ[mu]


@pytest.mark.parametrize("mu", [1.0, 0.05])
def test_trajectory_matches_lagged_native_to_roundoff(mu):
    """kT = 0, 60 steps, lubrication + drag + contacts: positions, velocities and spins agree with the native engine
    (LAMMPS's tilt lag given to it). μ = 1: the springs stick; μ = 0.05: a good fraction slides (the cap)."""
    st0, ref, eng, st, obs = _trajectories(mu)
    c = eng.contact_observables()
    assert c["contacts"] > 100
    if mu < 1:
        assert c["sliding_fraction"] > 0.2, c
    # the tangential springs matter over these 60 steps: dropping friction changes the trajectory far above round-off
    assert np.abs(eng.contacts()["tangential_force"]).max() > 1.0
    assert np.abs(st.positions - ref.positions).max() < 1e-12
    assert rel(st.velocities, ref.velocities) < 1e-10
    assert rel(st.omegas, ref.omegas) < 1e-10
    assert obs.rows[-1]["contacts"] == c["contacts"]
    # the per-particle stress of the frame sums to the thermo σ_xz (the zero-scaled probe adds no per-atom stress)
    (step, _, _, particle), row = obs.frames[-1], obs.rows[-1]
    assert step == 60
    assert particle["stress"][:, 0, 2].sum() / st.box.volume == pytest.approx(row["sigma_xz"], rel=1e-9)
    pair = particle["stress_xz_pair"].sum() / st.box.volume
    parts = row["sigma_xz_lubrication"] + row["sigma_xz_contact"] + row["sigma_xz_friction"]
    assert pair == pytest.approx(parts, rel=1e-9)


def test_trajectory_depends_on_friction():
    """The check above can fail: the frictional trajectory differs from a μ = 0 one far beyond round-off."""
    _, _, _, st1, _ = _trajectories(1.0)
    _, ref0, _, _, _ = _trajectories_mu0()
    assert rel(st1.omegas, ref0.omegas) > 1e-4


def _trajectories_mu0():
    cfg = config(mu=0.0)
    st0 = dense_state()
    ref, eng = lagged_native_run(cfg, st0, ALL, 60)
    return st0, ref, eng, None, None


def test_thermo_contact_columns_match_native():
    """The thermo row of step 60: the contact (normal) and friction (tangential) stresses, contacts, max and mean
    overlap agree with the lagged native engine at that step (sliding_fraction is not available: NaN)."""
    cfg = config(mu=0.05)
    st0, ref, eng, st, obs = _trajectories(0.05)
    row = obs.rows[-1]
    assert row["step"] == 60
    # the native evaluation of step 60 again, with the virial (springs already advanced: no update; the contact
    # law does not depend on the velocities)
    probe = ref.copy()
    probe.box.strain -= cfg.shear.rate * cfg.run.timestep  # LAMMPS's tilt lag
    eng.compute_forces(probe, 60, want_virial=True, update_history=False)
    nat = eng.observables(ref)
    assert abs(nat["sigma_xz_friction"]) > 1e-3 * abs(nat["sigma_xz_contact"])
    for key in ("sigma_xz_contact", "sigma_xz_friction", "pressure_contact", "pressure_friction"):
        assert row[key] == pytest.approx(nat[key], rel=1e-10, abs=1e-12 * abs(nat["pressure_contact"])), key
    # (lubrication is not compared here: LAMMPS evaluated it with the half-step velocities, ref has full-step ones)
    assert row["contacts"] == nat["contacts"]
    assert row["max_overlap"] == pytest.approx(nat["max_overlap"], rel=1e-9)
    assert row["mean_overlap"] == pytest.approx(nat["mean_overlap"], rel=1e-9)
    assert math.isnan(row["sliding_fraction"])


@pytest.mark.parametrize("name,settings", [("contact", CONTACT), ("all", ALL)])
def test_segmented_run_does_not_update_springs_twice(tmp_path, name, settings):
    """A run cut into 9 `run … pre no` commands (7 steps each; a segment start must not advance the springs) gives
    the uninterrupted trajectory, contact law alone and with lubrication + drag."""
    cfg = config(mu=0.05)
    out = {}
    for seg in (None, 7):
        st = dense_state()
        LammpsEngine(cfg, settings=settings, kT=0.0, segment=seg, workdir=tmp_path / str(seg)).run(
            st, 60, Collector(20, 60, 1000))
        out[seg] = st
    ref, _ = lagged_native_run(cfg, dense_state(), settings, 60)
    assert np.abs(out[7].positions - out[None].positions).max() < 1e-13
    assert rel(out[7].velocities, out[None].velocities) < 1e-12
    assert rel(out[7].omegas, out[None].omegas) < 1e-12
    assert rel(out[None].omegas, ref.omegas) < 1e-10
    assert np.abs(out[None].omegas - dense_state().omegas).max() > 1e-3  # the springs turned the spheres


def test_two_ranks_friction_equals_one_rank(tmp_path):
    """The contact history migrates with the atoms between ranks: 2 ranks give the 1-rank trajectory."""
    cfg = config(mu=0.05)
    out = {}
    for ranks in (1, 2):
        st = dense_state()
        LammpsEngine(cfg, ranks=ranks, settings=ALL, kT=0.0, workdir=tmp_path / f"r{ranks}").run(
            st, 60, Collector(20, 60, 1000))
        out[ranks] = st
    assert np.abs(out[1].positions - out[2].positions).max() < 1e-10
    assert rel(out[2].velocities, out[1].velocities) < 1e-9
    assert rel(out[2].omegas, out[1].omegas) < 1e-9


def test_stored_springs_are_not_transferred_and_are_dropped():
    """A state with springs: LAMMPS starts from zero springs (warned) and the state leaves with none."""
    cfg = config()
    st = dense_state()
    nat = NativeEngine(cfg, settings=ALL, kT=0.0)
    nat.run(st, 5, Collector(5, 5, 5))
    assert len(st.contact_pairs) > 100 and np.abs(st.contact_springs).max() > 0
    with pytest.warns(RuntimeWarning, match="zero tangential springs"):
        LammpsEngine(cfg, settings=ALL, kT=0.0).run(st, 2, Collector(2, 2, 2))
    assert st.contact_pairs.shape == (0, 2) and st.contact_springs.shape == (0, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        LammpsEngine(cfg, settings=ALL, kT=0.0).run(st, 2, Collector(2, 2, 2))  # none stored: no warning


def test_frictional_run_directory_through_simulation(tmp_path):
    """simulation.run with run.engine = "lammps" and friction: thermo.csv with the contact columns, trajectory.gsd
    with the per-particle stress (pair part lubrication + contacts as one), a checkpoint without springs."""
    from densesusp.io.thermo import read_thermo
    from densesusp.simulation import run

    cfg = config(mu=0.05).replace({"run.engine": "lammps", "run.steps": 40, "run.sample_every": 20,
                                   "run.trajectory_every": 20, "run.checkpoint_every": 40, "run.progress": False})
    st = dense_state()
    final = run(cfg, tmp_path, from_state=st, prepare_log=lambda *a: None)
    assert final.step == 40
    thermo = read_thermo(tmp_path / "thermo.csv")
    assert list(thermo["step"]) == [20, 40]
    assert np.all(np.asarray(thermo["contacts"]) > 100)
    assert np.all(np.asarray(thermo["max_overlap"]) < 0.05)
    assert np.all(np.isfinite(thermo["eta_r"]))
    import gsd.hoomd

    with gsd.hoomd.open(tmp_path / "trajectory.gsd") as f:
        log = f[-1].log
        assert "particles/densesusp/stress_xz_pair" in log
        assert log["particles/densesusp/stress"].shape == (N, 9)
    assert State.load(tmp_path / "checkpoint.npz").contact_pairs.shape == (0, 2)


def test_history_survives_lammps_reneighboring(tmp_path):
    """A skin of 2e-4 d makes LAMMPS rebuild its lists (and move the history, fix NEIGH_HISTORY) every few steps:
    the 60-step trajectory still agrees with the native engine to round-off."""
    cfg = config(mu=0.05).replace({"run.skin": 2e-4})
    st0 = dense_state()
    ref, eng = lagged_native_run(cfg, st0, ALL, 60)
    st = st0.copy()
    lammps = LammpsEngine(cfg, settings=ALL, kT=0.0, workdir=tmp_path, segment=30)
    builds = []

    class Counting(Collector):
        def on_sample(self, state, row):
            builds.append(lammps.lmp.get_thermo("nbuild"))  # the in-process instance, between segments

    lammps.run(st, 60, Counting(30, 60, 1000))
    assert builds[-1] >= 5, builds
    # LAMMPS rebuilds once an atom has moved skin/2 (the affine flow included): here many times over
    moved = np.abs(ref.positions - st0.positions)
    moved = np.minimum(moved, ref.box.lengths - moved).max()
    assert moved > 10 * 0.5 * cfg.run.skin, moved
    assert eng.contact_observables()["sliding_fraction"] > 0.2
    assert np.abs(st.positions - ref.positions).max() < 1e-12
    assert rel(st.velocities, ref.velocities) < 1e-10
    assert rel(st.omegas, ref.omegas) < 1e-10


def test_brownian_frictional_run_is_finite():
    """The full model (Brownian on, kT = 1): finite rows with the contact columns and a Brownian part."""
    st = dense_state()
    obs = Collector(50, 1000, 1000)
    LammpsEngine(config(), kT=1.0, settings=ForceSettings(lubrication=True, brownian=True, repulsion=True,
                                                            drag=True)).run(st, 200, obs)
    row = obs.rows[-1]
    assert row["step"] == 200 and row["contacts"] > 100 and row["max_overlap"] < 0.06
    assert all(np.isfinite(row[k]) for k in ("eta_r", "temperature", "sigma_xz_contact", "sigma_xz_friction",
                                             "sigma_xz_brownian", "sigma_xz_lubrication"))
    assert row["sigma_xz_brownian"] != 0.0 and row["sigma_xz_friction"] != 0.0
