"""The adaptive Δt criterion of the implicit step (engines/native/dt_criterion.py): the block statistic and its cap
on crafted rates, the old maximum kept bit for bit below 2 N_ref, and a criterion that does not shrink with N on
replicated states where the maximum over all particles does; several blocks in a sorted run resume bit for bit
and give the same bits on 1 and 2 threads."""

import math

import numba
import numpy as np
import pytest
from numba import njit

from conftest import base_config, dense_state
from densesusp.box import LeesEdwardsBox
from densesusp.config import ConfigError
from densesusp.engines.native import ForceSettings, NativeEngine
from densesusp.engines.native.dt_criterion import CAP, block_maxima, criterion_rate, particle_rates
from densesusp.engines.native.ordering import spatial_order
from densesusp.state import State, fcc_lattice_state

RATE = 10.0
FLOOR = 0.05  # the default adapt_gap_floor


@njit(cache=True)
def old_displacement_rate(u, pos, row_start, neighbors, pn, ph, pk, pres, h_floor, rate, vjump):
    """The criterion before dt_criterion.py (main 317394d, implicit.displacement_rate): the maximum over all."""
    n = u.shape[0]
    best = np.zeros(n)
    for i in range(n):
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


def prepared(st, over=2048):
    """The implicit integrator on ``st`` (pair table built, U^{n+1} = the state's velocities, γ̇ = RATE)."""
    cfg = base_config(system__n_particles=st.n, system__volume_fraction=0.54, shear__rate=RATE,
                      run__integrator="implicit", run__timestep=1e-4, run__steps=1, run__implicit__adapt_over=over)
    eng = NativeEngine(cfg, threads=1, kT=0.0, rate=RATE, settings=ForceSettings(brownian=False, repulsion=False))
    eng.start(st)
    imp = eng.integrator
    imp.prepare(st)
    imp.rate = RATE
    imp.u[:, :3] = st.velocities
    imp.u[:, 3:] = st.omegas
    return imp


def rates_of(st, over=2048):
    imp = prepared(st, over)
    res = imp.resistance
    out = np.zeros(st.n)
    particle_rates(imp.u, st.positions, res.cstart, res.cj, res.cn, res.ch, res.ck, res.cres, FLOOR, RATE,
                   RATE * st.box.lz, out)
    return out


# ---------------------------------------------------------------- the statistic on crafted rates
def test_blocks_median_and_cap_on_crafted_rates():
    r = np.arange(10.0)
    # 10 // 3 = 3 blocks at rows 0, 3, 6 (sizes 3, 3, 4): maxima 2, 5, 9, median 5, 9 / CAP = 4.5 < 5
    assert block_maxima(r, 3).tolist() == [2.0, 5.0, 9.0]
    assert criterion_rate(r, 3) == 5.0
    # fewer than 2 N_ref rows, or N_ref = 0: one block, the maximum itself
    for over in (0, 6, 10, 100):
        assert block_maxima(r, over).tolist() == [9.0] and criterion_rate(r, over) == 9.0
    # even number of blocks: the mean of the middle two
    assert criterion_rate(np.array([1.0, 2.0, 3.0, 4.0]), 1) == 2.5
    # the cap: one block far above the others sets rate = its maximum / CAP
    r = np.ones(8 * 16)
    r[37] = 10.0
    assert criterion_rate(r, 16) == pytest.approx(10.0 / CAP) and CAP == 2.0
    r[37] = 1.5  # below CAP × the median: the median
    assert criterion_rate(r, 16) == 1.0
    # a non-finite rate anywhere (inf: NaN velocities) stops the step (Δt → dt_min), as the maximum did
    r[99] = math.inf
    assert criterion_rate(r, 16) == math.inf


def test_adapt_over_is_validated_in_one_line():
    base_config(run__integrator="implicit", run__implicit__adapt_over=0)
    for bad in (-1, 2.5, True):
        with pytest.raises(ConfigError, match=r"^run.implicit.adapt_over = .* is not allowed: an integer"):
            base_config(run__integrator="implicit", run__implicit__adapt_over=bad)


# ---------------------------------------------------------------- below 2 N_ref: the old criterion bit for bit
@pytest.mark.parametrize("over", [2048, 300, 0])
def test_small_systems_keep_the_old_maximum_bit_for_bit(over):
    """N = 500 < 2 N_ref (N_ref = 2048, 300) or N_ref = 0: next_dt is the old maximum's Δt, bit for bit."""
    st = dense_state(500, 0.54, seed=4, rate=RATE)
    st.velocities *= 3.0
    imp = prepared(st, over)
    res = imp.resistance
    old = old_displacement_rate(imp.u, st.positions, res.cstart, res.cj, res.cn, res.ch, res.ck, res.cres, FLOOR,
                                RATE, RATE * st.box.lz)
    for dt in (1e-5, 1e-3):  # the GROW bound, then the criterion itself
        imp.dt = dt
        expect = min(max(min(1.1 * dt, imp.fraction / old), imp.dt_min), imp.dt_max)
        assert imp.next_dt(st) == expect
    assert 1.1e-5 < imp.fraction / old < 1.1e-3 and imp.rates.max() == old


# ---------------------------------------------------------------- replicated states: no shrinking with N
N0 = 256


def copy_draw(base, seed):
    """One copy: the fcc sites jittered by 0.03 d and thermal velocities of σ = 3 (T ≈ 9: the γ̇ = 10 transient)."""
    rng = np.random.default_rng(seed)
    return (base.positions + rng.normal(scale=0.03, size=base.positions.shape),
            rng.normal(scale=3.0, size=(base.n, 3)))


def sheared(p, v, box, morton=False):
    box.wrap(p)
    v[:, 0] += RATE * p[:, 2]
    if morton:  # the row order of a sorted run (N >= 10,000 by default)
        order = spatial_order(p, box)
        p, v = p[order], v[order]
    return State(np.ascontiguousarray(p), np.ascontiguousarray(v), np.zeros_like(v), box, seed=1)


@pytest.fixture(scope="module")
def small_rates():
    base = fcc_lattice_state(N0, 0.54, 1)
    length = base.box.lx
    rates = []
    for seed in range(64):
        p, v = copy_draw(base, seed)
        rates.append(rates_of(sheared(p, v, LeesEdwardsBox(length, length, length))).max())
    return base, np.array(rates)


@pytest.mark.parametrize("k", [3, 4])
def test_the_criterion_does_not_shrink_with_n_on_replicated_states(small_rates, k):
    """k³ periodic copies of an N0 = 256 sheared state, each with its own jitter and velocities (drawn as the small
    states'), rows in Morton order: with N_ref = N0 the criterion's Δt stays within 12 % of the median small-state
    Δt; the maximum over all particles (N_ref = 0) gives a Δt ≥ 15 % smaller, more so for more copies."""
    base, small = small_rates
    length = base.box.lx
    ps, vs = [], []
    for c, cell in enumerate(np.ndindex(k, k, k)):
        p, v = copy_draw(base, c)
        ps.append(p + length * np.array(cell))
        vs.append(v)
    big = sheared(np.vstack(ps), np.vstack(vs), LeesEdwardsBox(k * length, k * length, k * length), morton=True)
    r = rates_of(big)
    typical = np.median(small[: k ** 3])  # the same draws as the copies
    new, old = criterion_rate(r, N0), criterion_rate(r, 0)
    assert old == r.max() and old >= (1 - 1e-9) * small[: k ** 3].max()  # at least the worst copy's (round-off)
    assert 0.88 < typical / new < 1.12, typical / new  # Δt_new / Δt_small
    assert typical / old < 0.85, typical / old  # Δt_old / Δt_small
    assert new > old / CAP  # the median, not the cap, sets it


# ---------------------------------------------------------------- several blocks in a sorted run: resume, strain
def test_a_sorted_run_with_several_blocks_resumes_bit_for_bit_and_steps_further(tmp_path, monkeypatch):
    """N = 400 in spatial order with adapt_over = 64 (6 blocks of 66–67 rows, re-sorted at every checkpoint): a run
    killed after a checkpoint and resumed is bit-identical to the uninterrupted one, and over the same steps it
    covers more strain than the maximum over all particles (adapt_over = 0) would."""
    from conftest import run_until_killed
    from densesusp import simulation
    from densesusp.io.thermo import read_thermo

    def cfg(over):
        return base_config(system__n_particles=400, system__volume_fraction=0.54, shear__rate=RATE,
                           run__integrator="implicit", run__timestep=1e-4, run__steps=60, run__sample_every=10,
                           run__trajectory_every=30, run__checkpoint_every=20, run__progress=False, run__threads=1,
                           run__spatial_sort=True, run__implicit__adapt_over=over)

    start = dense_state(400, 0.54, seed=2, rate=RATE)
    start.velocities *= 3.0
    full = simulation.run(cfg(64), tmp_path / "full", start.copy(), progress=False, prepare_log=lambda m: None)
    run_until_killed(monkeypatch, cfg(64), tmp_path / "part", start.copy(), 30)
    resumed = simulation.run(cfg(64), tmp_path / "part", None, progress=False, prepare_log=lambda m: None)
    for name in ("positions", "velocities", "omegas"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(full, name))
    assert (tmp_path / "full" / "thermo.csv").read_bytes() == (tmp_path / "part" / "thermo.csv").read_bytes()
    simulation.run(cfg(0), tmp_path / "all", start.copy(), progress=False, prepare_log=lambda m: None)
    blocks, everything = (read_thermo(tmp_path / d / "thermo.csv") for d in ("full", "all"))
    assert blocks["dt"][-1] > 1.05 * everything["dt"][-1] and blocks["strain"][-1] > everything["strain"][-1]


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_the_block_criterion_does_not_depend_on_the_thread_count():
    """adapt_over = 64 at N = 400 (6 blocks): 1 and 2 threads give the same Δt sequence and the same bits."""
    from densesusp.engines.base import QuietObserver

    out = []
    for threads in (1, 2):
        st = dense_state(400, 0.54, seed=2, rate=RATE)
        st.velocities *= 3.0
        cfg = base_config(system__n_particles=400, system__volume_fraction=0.54, run__integrator="implicit",
                          run__timestep=1e-4, shear__rate=RATE, run__implicit__adapt_over=64)
        eng = NativeEngine(cfg, threads=threads)
        eng.run(st, 30, QuietObserver())
        out.append((st.positions.copy(), st.velocities.copy(), eng.integrator.dt))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
