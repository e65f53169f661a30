"""How many numba threads the run loop uses, chosen by measurement while it runs (``run.adapt_threads``).

Why: a step is ~10 small parallel kernels (≈ 80 with the implicit step's CG iterations), each ending at a barrier
that waits for the slowest thread. When another process holds a core, the thread that shares it runs in the gaps of
its time slices, every barrier waits for it, and two threads can be several times slower than one
(docs/performance.md, "Threads on a shared machine": 5.5× at N = 1372). Which count is fastest depends on the
load, which changes during a long run and is not known at its start, so the governor measures it.

The rule: the wall time of the integrator's steps (not the observer's I/O) is timed for each candidate count
(the maximum and its halvings down to 1), each over a probe of at least ``PROBE_SECONDS`` and ``PROBE_STEPS``
steps; the run goes on with the count of least wall time per step. It probes again after ``REPROBE_SECONDS`` of
wall time and at least ``REPROBE_SHARE`` times the last probe's length, or at once when a window of steps is
``SLOWDOWN`` × slower than the chosen count's probe (a new neighbour); a later probe measures the count in use and
its two neighbours in the list only. So the slower counts cost ≲ 1/REPROBE_SHARE of the run when the load does not
change.

Every kernel of the native engine gives results independent of the thread count (fixed-order chunked reductions;
tests/test_implicit.py, tests/test_threads.py), so changing the count mid-run changes no number of the run: a run
resumed with another count, or governed, is bit for bit the fixed-count run.
"""

from __future__ import annotations

import os
import time

import numba

PROBE_SECONDS = 0.5  # wall time each candidate count is measured over (at least PROBE_STEPS steps)
PROBE_STEPS = 5
REPROBE_SECONDS = 60.0  # wall time between probes while the chosen count holds
REPROBE_SHARE = 50.0  # and at least 50 probes' lengths
SLOWDOWN = 1.5  # a step this much slower than the chosen count's probe starts a new probe at once


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, as a batch scheduler's cgroup/cpuset sets it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def max_threads(requested: int) -> int:
    """The thread count a run may use: ``run.threads`` (0: the available cores), never above numba's pool."""
    limit = numba.config.NUMBA_NUM_THREADS
    return max(1, min(requested or available_cores(), limit))


def candidates(maximum: int) -> list[int]:
    """The counts a probe measures, largest first: the maximum, then halvings down to 1 (2, 4, 8, … of many)."""
    counts, n = [maximum], maximum
    while n > 1:
        n //= 2
        counts.append(max(n, 1))
    return sorted(set(counts), reverse=True)


class ThreadGovernor:
    """Chooses numba's thread count for the next step from the timed steps (see the module docstring).

    ``begin()`` before a step, ``end()`` after it; ``threads`` is the count in use; ``history`` the
    (probe results, chosen count) of every probe, for logs and tests. ``adapt = False``: the maximum always
    (a fixed count, as ``run.threads`` alone gave). ``clock`` and ``set_threads`` are replaceable for tests."""

    def __init__(self, maximum: int, adapt: bool = True, clock=time.perf_counter, set_threads=numba.set_num_threads,
                 probe_seconds: float | None = None, probe_steps: int | None = None,
                 reprobe_seconds: float | None = None):
        self.maximum = maximum
        self.adapt = adapt and maximum > 1
        self.clock = clock
        self._set = set_threads
        self.probe_seconds = PROBE_SECONDS if probe_seconds is None else probe_seconds
        self.probe_steps = PROBE_STEPS if probe_steps is None else probe_steps
        self.reprobe_seconds = REPROBE_SECONDS if reprobe_seconds is None else reprobe_seconds
        self.history: list[tuple[dict[int, float], int]] = []
        self.threads = maximum
        self._set(maximum)
        self._queue: list[int] = []  # the counts still to probe
        self._results: dict[int, float] = {}  # count -> wall seconds per step of its probe
        self._window = [0.0, 0]  # seconds and steps at the current count since it was set
        self._chosen_at = 0.0  # when the last probe ended
        self._probing = False
        self._probe_began = 0.0
        self._interval = self.reprobe_seconds
        self._t0 = 0.0
        if self.adapt:
            self._start_probe()

    def _use(self, n: int) -> None:
        self.threads = n
        self._set(n)
        self._window = [0.0, 0]

    def _start_probe(self) -> None:
        """The first probe measures every candidate; later ones the count in use and its neighbours in the list
        (the next smaller and larger), so a many-core node does not spend its time re-measuring one thread."""
        counts = candidates(self.maximum)
        if self.history:
            k = counts.index(self.threads)
            counts = [counts[j] for j in (k, k + 1, k - 1) if 0 <= j < len(counts)]
        self._probing = True
        self._probe_began = self.clock()
        self._queue = counts
        self._results = {}
        self._use(self._queue.pop(0))

    def begin(self) -> None:
        self._t0 = self.clock()

    def end(self) -> None:
        """Book the step just timed and choose the count of the next one."""
        if not self.adapt:
            return
        now = self.clock()
        window = self._window
        window[0] += now - self._t0
        window[1] += 1
        if window[1] < self.probe_steps or window[0] < self.probe_seconds:
            return
        per_step = window[0] / window[1]
        if self._probing:
            self._results[self.threads] = per_step
            if self._queue:
                self._use(self._queue.pop(0))
                return
            best = min(self._results, key=lambda n: (self._results[n], n))
            self.history.append((dict(self._results), best))
            self._probing = False
            self._chosen_at = now
            # a probe's slower counts cost at most ≈ 1/REPROBE_SHARE of the time between probes
            self._interval = max(self.reprobe_seconds, REPROBE_SHARE * (now - self._probe_began))
            self._use(best)
            return
        # the chosen count, measured window by window: a new neighbour (or its leaving, at the next reprobe)
        if per_step > SLOWDOWN * self.history[-1][0][self.threads] or now - self._chosen_at >= self._interval:
            self._start_probe()
        else:
            self._window = [0.0, 0]
