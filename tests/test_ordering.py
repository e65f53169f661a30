"""Spatial sorting (engines/native/ordering.py, ``run.spatial_sort``) changes nothing physical.

The Morton order is a permutation that does not depend on the input order; contact pairs survive the mapping to
slots and back; the forces of a permuted state, keyed by particle ID, are those of the unsorted state to round-off
(every random number the same, flipped pairs included); short runs of each integrator with and without sorting
agree to round-off in every output; and a sorted run resumed from a checkpoint follows the uninterrupted one bit
for bit.
"""

import numpy as np
import pytest

from conftest import base_config, dense_state, run_until_killed
from densesusp import simulation
from densesusp.engines.native import NativeEngine
from densesusp.engines.native.neighbors import build_half_list
from densesusp.engines.native.ordering import (Reordering, contacts_to_ids, contacts_to_slots, morton_keys,
                                               spatial_order)
from densesusp.io.gsd import open_gsd
from densesusp.io.thermo import read_thermo

N, PHI = 500, 0.5


def test_spatial_order_is_a_permutation_independent_of_the_input_order():
    st = dense_state(N, PHI)
    order = spatial_order(st.positions, st.box)
    assert sorted(order.tolist()) == list(range(N))
    shuffle = np.random.default_rng(5).permutation(N)  # the same particles listed in another order
    again = spatial_order(st.positions[shuffle], st.box, ids=shuffle)
    np.testing.assert_array_equal(again, order)
    keys = morton_keys(st.positions[order], st.box)
    assert np.all(np.diff(keys.astype(np.float64)) >= 0)


def _median_index_distance(pos, box):
    """The median |i − j| of the pairs closer than 1.3 d: how far apart in memory neighbours sit."""
    row_start, neighbors = build_half_list(pos, box.lx, box.ly, box.lz, box.shift, 1.3)
    rows = np.repeat(np.arange(len(pos)), np.diff(row_start))
    return np.median(np.abs(neighbors[:row_start[-1]] - rows))


def test_morton_order_puts_neighbours_near_in_memory():
    st = dense_state(4000, 0.54)
    order = spatial_order(st.positions, st.box)
    shuffled = st.positions[np.random.default_rng(1).permutation(4000)]
    morton = _median_index_distance(st.positions[order], st.box)
    # measured: 16 (Morton), 39 (the lattice's row order it was built in), 1168 (a random order, ≈ N/3)
    assert morton < 0.5 * _median_index_distance(st.positions, st.box)
    assert morton < 0.02 * _median_index_distance(shuffled, st.box)


def test_contact_pairs_map_to_slots_and_back_with_their_springs():
    rng = np.random.default_rng(2)
    tags = rng.permutation(50)
    pairs = np.array([[1, 7], [3, 4], [3, 40], [10, 11], [20, 49]])
    springs = rng.normal(size=(5, 3))
    overlap = rng.random(5)
    order = Reordering(tags)
    sp, ss, so = contacts_to_slots(pairs, order.slot_of, springs, overlap)
    assert np.all(sp[:, 0] < sp[:, 1])
    # a slot pair whose IDs come in the other order carries the spring of j relative to i: negated
    for (i, j), s, o in zip(sp, ss, so):
        a, b = tags[i], tags[j]
        k = np.flatnonzero((pairs[:, 0] == min(a, b)) & (pairs[:, 1] == max(a, b)))[0]
        np.testing.assert_array_equal(s, springs[k] if a < b else -springs[k])
        assert o == overlap[k]
    back = contacts_to_ids(sp, tags, ss, so)
    np.testing.assert_array_equal(back[0], pairs)
    np.testing.assert_array_equal(back[1], springs)
    np.testing.assert_array_equal(back[2], overlap)


@pytest.mark.parametrize("friction", [False, True])
def test_forces_of_a_permuted_state_are_the_same_to_round_off(friction):
    """Every pair law and the one-body Brownian numbers, with the rows permuted and the IDs as tags: half of all pairs
    have their IDs in the other order, so the pair draw from the other end is exercised."""
    st = dense_state(N, 0.74 if friction else PHI, rate=1.0)  # 0.74: fcc sites 1 d apart, half the pairs touch
    cfg = base_config(system__n_particles=N, model__friction=friction, shear__rate=1.0, run__timestep=1e-4)
    ref = NativeEngine(cfg, threads=1)
    ref.start(st.copy())
    s0 = st.copy()
    ref.compute_forces(s0, 7, want_virial=True, want_particle=True)
    order = Reordering(np.random.default_rng(3).permutation(N))  # a worst case: no pair keeps its order
    work = order.working_copy(st.copy())
    eng = NativeEngine(cfg, threads=1)
    eng.start(work)
    eng.forces.allocate(N, order.tags)  # row i is particle tags[i] (what NativeEngine.run sets on its working copy)
    eng.compute_forces(work, 7, want_virial=True, want_particle=True)
    scale = np.abs(ref.force).max()
    np.testing.assert_allclose(order.to_ids(eng.force), ref.force, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(order.to_ids(eng.torque), ref.torque, rtol=0, atol=1e-12 * np.abs(ref.torque).max())
    np.testing.assert_allclose(eng.last_virial, ref.last_virial, rtol=0, atol=1e-12 * np.abs(ref.last_virial).max())
    np.testing.assert_allclose(order.to_ids(eng.last_particle_virial), ref.last_particle_virial, rtol=0,
                               atol=1e-12 * np.abs(ref.last_particle_virial).max())
    if friction:
        assert ref.contact_observables()["contacts"] > 100
        got, want = eng.contact_observables(), ref.contact_observables()
        assert got["contacts"] == want["contacts"]
        assert got == pytest.approx(want, rel=1e-12)  # the mean overlap is a sum in another order


# The implicit cases use block Jacobi: the forest preconditioner (the default) grows its trees in list order, so
# a sorted run builds another forest, and its CG iterates differ at the solve's tolerance, not at round-off; that
# case ("implicit_forest") is held to SOLVE_LEVEL instead.
RUNS = {
    "verlet": dict(run__timestep=2e-5, run__steps=120),
    "verlet_friction": dict(run__timestep=2e-5, run__steps=120, model__friction=True, shear__rate=10.0),
    "implicit_rfd_exact": dict(run__integrator="implicit", run__timestep=1e-4, run__steps=60,
                               run__implicit__drift="rfd", run__implicit__exact_kT=True,
                               run__implicit__cg_preconditioner="block_jacobi"),
    "implicit_midpoint": dict(run__integrator="implicit", run__timestep=1e-4, run__steps=60,
                              run__implicit__drift="midpoint", run__implicit__cg_preconditioner="block_jacobi"),
    "implicit_forest": dict(run__integrator="implicit", run__timestep=1e-4, run__steps=60,
                            run__implicit__drift="midpoint"),
}
SOLVE_LEVEL = {"implicit_forest": 1000.0}  # the tolerances below × this (cg_tolerance 1e-4: measured 1.5e-8 in x)


def _config(case, sort, **over):
    kw = dict(system__n_particles=N, system__volume_fraction=PHI, shear__rate=1.0, run__sample_every=10,
              run__trajectory_every=30, run__checkpoint_every=40, run__progress=False, run__threads=1,
              run__spatial_sort=sort)
    kw.update(RUNS[case])
    kw.update(over)
    return base_config(**kw)


def _run(cfg, out, start):
    return simulation.run(cfg, out, start, progress=False, prepare_log=lambda m: None)


@pytest.mark.parametrize("case", sorted(RUNS))
def test_sorted_runs_agree_with_unsorted_ones_to_round_off(tmp_path, case):
    """The same run with the particles in Morton order (re-sorted at every checkpoint) and in ID order: thermo
    columns and every frame (positions, velocities, per-particle stress, contacts) agree to round-off grown over
    the run (a wrong random number or a mis-mapped spring would differ at 1e-3 and more)."""
    # with friction from fcc sites 1.01 d apart (φ = 0.72): contacts from the start
    start = dense_state(N, 0.72 if "friction" in case else PHI, rate=RUNS[case].get("shear__rate", 1.0))
    a = _run(_config(case, False), tmp_path / "plain", start.copy())
    b = _run(_config(case, True), tmp_path / "sorted", start.copy())
    f = SOLVE_LEVEL.get(case, 1.0)
    for name in ("positions", "velocities", "omegas"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=f * 1e-9)
    ta, tb = read_thermo(tmp_path / "plain" / "thermo.csv"), read_thermo(tmp_path / "sorted" / "thermo.csv")
    for col in ("sigma_xz", "pressure", "temperature", "sigma_xz_lubrication", "sigma_xz_brownian"):
        np.testing.assert_allclose(tb[col], ta[col], rtol=f * 1e-7, atol=f * 1e-7 * np.abs(ta[col]).max())
    with open_gsd(tmp_path / "plain" / "trajectory.gsd") as fa, open_gsd(tmp_path / "sorted" / "trajectory.gsd") as fb:
        assert len(fa) == len(fb) >= 2
        for x, y in zip(fa, fb):
            np.testing.assert_allclose(y.particles.position, x.particles.position, rtol=0, atol=1e-5)  # float32
            for key in x.log:
                u, v = np.asarray(x.log[key], dtype=float), np.asarray(y.log[key], dtype=float)
                assert u.shape == v.shape, key
                np.testing.assert_allclose(v, u, rtol=f * 1e-6, atol=f * 1e-6 * (np.abs(u).max() + 1e-300),
                                           err_msg=key)
    if "friction" in case:
        assert len(a.contact_pairs) > 50
        np.testing.assert_array_equal(b.contact_pairs, a.contact_pairs)
        np.testing.assert_allclose(b.contact_springs, a.contact_springs, rtol=0, atol=1e-9)


def test_sorted_run_resumes_bit_for_bit(tmp_path, monkeypatch):
    """Killed after a checkpoint and resumed: the resumed run sorts at its start exactly as the uninterrupted run
    re-sorted at that checkpoint."""
    cfg = _config("verlet_friction", True, run__steps=160)
    start = dense_state(N, 0.72, rate=10.0)
    full = _run(cfg, tmp_path / "full", start.copy())
    run_until_killed(monkeypatch, cfg, tmp_path / "part", start.copy(), 90)
    resumed = _run(cfg, tmp_path / "part", None)
    for name in ("positions", "velocities", "omegas", "contact_pairs", "contact_springs"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(full, name))
    assert (tmp_path / "full" / "thermo.csv").read_bytes() == (tmp_path / "part" / "thermo.csv").read_bytes()


def test_spatial_sort_auto_switches_on_at_large_n():
    from densesusp.config import SORT_AUTO_MIN

    run = base_config().run
    assert run.spatial_sort == "auto"
    assert not run.sorts(SORT_AUTO_MIN - 1) and run.sorts(SORT_AUTO_MIN)
    assert base_config(run__spatial_sort=True).run.sorts(10)


def test_start_after_a_sorted_run_steps_the_rows_as_particles():
    """``start`` (the public stepping API) after a sorted ``run``: rows are particles again, and the saved forces
    are the engine's own (no stale permutation)."""
    from densesusp.engines.base import QuietObserver

    st = dense_state(N, PHI)
    eng = NativeEngine(_config("verlet", True), threads=1)
    eng.run(st, 20, QuietObserver())
    assert not np.array_equal(eng.forces.tags, np.arange(N))  # the run stepped a sorted working copy
    eng.start(st)
    np.testing.assert_array_equal(eng.forces.tags, np.arange(N))
    np.testing.assert_array_equal(eng.saved_forces()["force"], eng.force)
