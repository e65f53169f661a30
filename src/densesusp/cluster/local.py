"""The local executor: a sweep's points on this machine, a failed point isolated.

Each task is ``(name, parent, args)``; ``work(*args)`` runs it. Tasks without a parent start at once (up to
``workers`` at a time); a task starts as soon as its parent is done. A task that raises is *failed* (its message:
``describe(name, exc)``, e.g. its log's last line); its children are *held* (never started) and every other task
still runs. With ``workers > 1`` each task runs in its own spawned process (a crash of one — even a segmentation
fault — fails that task only); with one worker the tasks run in this process, in order, each parent followed by its
children.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass


@dataclass
class Outcome:
    status: str  # "done", "failed" or "held"
    error: str = ""  # the failure (failed) or which parent failed (held)


def run_tasks(tasks: list[tuple[str, str | None, tuple]], work, workers: int, describe, on_done=None) -> dict:
    """Run every task (see the module docstring); returns ``{name: Outcome}``. ``on_done(name, outcome)`` is
    called as each task finishes, fails or is held."""
    children: dict[str, list] = {}
    for task in tasks:
        if task[1] is not None:
            children.setdefault(task[1], []).append(task)
    outcomes: dict[str, Outcome] = {}

    def settle(name: str, outcome: Outcome) -> list:
        """Record an outcome; the children to start next (none when it failed: they are held, recursively)."""
        outcomes[name] = outcome
        if on_done:
            on_done(name, outcome)
        if outcome.status == "done":
            return children.get(name, [])
        for child in children.get(name, []):
            settle(child[0], Outcome("held", f"its parent {name} {outcome.status}"))
        return []

    def attempt(task) -> Outcome:
        try:
            work(*task[2])
        except Exception as exc:  # a failed point: recorded, the sweep goes on
            return Outcome("failed", describe(task[0], exc))
        return Outcome("done")

    roots = [t for t in tasks if t[1] is None]
    if workers <= 1:
        queue = list(roots)
        while queue:
            task = queue.pop(0)
            queue[:0] = settle(task[0], attempt(task))
        return outcomes
    # spawn, not fork: the parent may already run numba's OpenMP threads (it prepared the start state), and GNU
    # OpenMP aborts a forked child. One process per task: a task that kills its process fails alone.
    context = multiprocessing.get_context("spawn")
    waiting, running = list(roots), {}
    try:
        while waiting or running:
            while waiting and len(running) < workers:
                task = waiting.pop(0)
                pool = ProcessPoolExecutor(max_workers=1, mp_context=context)
                running[pool.submit(work, *task[2])] = (task, pool)
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                task, pool = running.pop(future)
                try:
                    future.result()
                    outcome = Outcome("done")
                except Exception as exc:  # BrokenProcessPool included: the process of this task died
                    outcome = Outcome("failed", describe(task[0], exc))
                pool.shutdown(wait=True)
                waiting.extend(settle(task[0], outcome))
    finally:
        for _, pool in running.values():
            pool.shutdown(wait=False, cancel_futures=True)
    return outcomes
