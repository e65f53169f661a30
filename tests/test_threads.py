"""The thread governor (engines/native/threads.py): it runs the count of least wall time per step, probes again
when the load changes, and changes no number of a run (the kernels do not depend on the thread count)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from densesusp.config import RunConfig
from densesusp.engines.native.threads import ThreadGovernor, candidates, max_threads
from densesusp.errors import ConfigError


class FakeMachine:
    """A clock and a thread setter: a step at n threads takes ``cost[n]`` seconds (changeable mid-run)."""

    def __init__(self, cost):
        self.cost, self.now, self.threads, self.steps_at = dict(cost), 0.0, None, {}

    def clock(self):
        return self.now

    def set_threads(self, n):
        self.threads = n

    def steps(self, governor, n):
        for _ in range(n):
            governor.begin()
            self.now += self.cost[self.threads]
            self.steps_at[self.threads] = self.steps_at.get(self.threads, 0) + 1
            governor.end()


def governor(machine, maximum=2, **kw):
    kw = {"probe_seconds": 0.5, "probe_steps": 5, "reprobe_seconds": 60.0, **kw}
    return ThreadGovernor(maximum, clock=machine.clock, set_threads=machine.set_threads, **kw)


def test_candidates_halve_from_the_maximum():
    assert candidates(1) == [1]
    assert candidates(2) == [2, 1]
    assert candidates(3) == [3, 1]
    assert candidates(8) == [8, 4, 2, 1]
    assert candidates(12) == [12, 6, 3, 1]


def test_it_keeps_more_threads_when_they_are_faster():
    m = FakeMachine({1: 0.010, 2: 0.006})
    g = governor(m)
    m.steps(g, 1000)
    (probe, chosen), = g.history
    assert probe == pytest.approx({2: 0.006, 1: 0.010}) and chosen == 2
    assert g.threads == 2
    assert m.steps_at[1] == 50  # the probe only: 0.5 s at 10 ms


def test_a_busy_neighbour_makes_it_drop_to_one_thread_at_once():
    m = FakeMachine({1: 0.010, 2: 0.006})
    g = governor(m)
    m.steps(g, 200)
    assert g.threads == 2
    m.cost[2] = 0.055  # a neighbour took a core: the barriers wait for the preempted thread (5.5x)
    m.steps(g, 300)
    assert g.threads == 1
    assert g.history[-1][1] == 1
    assert len(g.history) == 2  # the slowed window fired one probe at once, not a wait for the reprobe time


def test_it_probes_again_and_returns_when_the_neighbour_leaves():
    m = FakeMachine({1: 0.010, 2: 0.055})
    g = governor(m, reprobe_seconds=10.0)
    m.steps(g, 500)
    assert g.threads == 1
    m.cost[2] = 0.006
    m.steps(g, 6000)  # 60 s at one thread: past REPROBE_SHARE x the first probe's 1.05 s, a reprobe
    assert g.threads == 2 and len(g.history) >= 2


def test_over_a_long_run_probing_costs_little():
    """1 thread best: the governed run is within a few per cent of the run that used one thread throughout."""
    m = FakeMachine({1: 0.010, 2: 0.055})
    g = governor(m)
    m.steps(g, 60_000)  # 10 min of one-thread steps
    ideal = 60_000 * 0.010
    assert m.now < 1.05 * ideal, (m.now, ideal, len(g.history))


def test_a_fixed_count_is_kept():
    m = FakeMachine({1: 0.010, 2: 0.055})
    g = governor(m, adapt=False)
    m.steps(g, 500)
    assert g.threads == 2 and m.steps_at == {2: 500} and not g.history
    g1 = governor(FakeMachine({1: 0.01}), maximum=1)
    assert g1.threads == 1 and not g1.adapt


def test_max_threads_is_within_numba_pool():
    import numba

    assert max_threads(0) == min(len(os.sched_getaffinity(0)), numba.config.NUMBA_NUM_THREADS)
    assert max_threads(10_000) == numba.config.NUMBA_NUM_THREADS
    assert max_threads(1) == 1


def test_adapt_threads_must_be_a_boolean():
    with pytest.raises(ConfigError, match=r"run.adapt_threads = 'yes' is not allowed: true or false"):
        RunConfig().replace({"run.adapt_threads": "yes"})


SCRIPT = r"""
import sys
import numpy as np
import densesusp.engines.native.threads as threads
from densesusp import simulation
from densesusp.config import RunConfig
from densesusp.state import fcc_lattice_state
threads.PROBE_SECONDS, threads.PROBE_STEPS, threads.REPROBE_SECONDS = 0.0, 1, 0.0  # switch at every step
used = set()
use = threads.ThreadGovernor._use
threads.ThreadGovernor._use = lambda self, n: (used.add(n), use(self, n))[1]
cfg = RunConfig().replace({"system.n_particles": 256, "system.volume_fraction": 0.5, "shear.rate": 1.0,
                           "run.integrator": sys.argv[2], "run.timestep": 1e-4, "run.steps": 40,
                           "run.sample_every": 5, "run.threads": int(sys.argv[3]),
                           "run.adapt_threads": sys.argv[4] == "1"})
st = fcc_lattice_state(256, 0.5, 3)
rng = np.random.default_rng(3)
st.positions += rng.normal(scale=0.02, size=st.positions.shape)
st.box.wrap(st.positions)
simulation.run(cfg, sys.argv[1], st, progress=False, prepare_log=lambda m: None)
print(sorted(used))
"""


@pytest.mark.parametrize("integrator", ["verlet", "implicit"])
def test_a_governed_run_is_bit_for_bit_the_fixed_one(tmp_path, integrator):
    """The count switched at every step (2, 1, 2, …) gives the thermo of a one-thread run, byte for byte."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    outs = []
    for name, n, adapt in (("fixed", 1, 0), ("governed", 2, 1)):
        out = tmp_path / name
        done = subprocess.run([sys.executable, "-c", SCRIPT, str(out), integrator, str(n), str(adapt)], env=env,
                              check=True, capture_output=True, text=True)
        outs.append(((out / "thermo.csv").read_bytes(), done.stdout.split("\n")[-2]))
    assert outs[0][1] == "[]" and outs[1][1] == "[1, 2]"  # one thread throughout; both counts, switched
    assert outs[0][0] == outs[1][0]


def test_later_probes_measure_only_the_neighbours_of_the_count_in_use():
    m = FakeMachine({32: 0.002, 16: 0.003, 8: 0.005, 4: 0.009, 2: 0.017, 1: 0.033})
    g = governor(m, maximum=32, reprobe_seconds=1.0)
    m.steps(g, 2000)  # the first probe: 0.5 s at each of six counts
    assert set(g.history[0][0]) == {32, 16, 8, 4, 2, 1} and g.threads == 32
    m.steps(g, 200_000)  # 400 s: past 50 x the first probe's 3 s, more than once
    assert all(set(probe) == {32, 16} for probe, _ in g.history[1:]) and len(g.history) > 1
    one_thread_steps = m.steps_at[1]
    assert one_thread_steps == 16  # 0.5 s of the first probe only
    # the probes' slower counts: a small share of the whole run
    ideal = sum(m.steps_at.values()) * 0.002
    assert m.now < 1.05 * ideal
