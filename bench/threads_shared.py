"""Threads on a shared machine: wall time per step at 1 and 2 (or more) numba threads, fixed or governed
(``run.adapt_threads``), for each threading layer, alone and beside busy neighbours (issue 27).

    PYTHONPATH=src python bench/threads_shared.py [--n 1372] [--steps 600] [--rounds 2] [--neighbours 0 1]
        [--layers omp workqueue tbb] [--integrator verlet|implicit]

Every case is a fresh process (the threading layer and OMP_WAIT_POLICY are fixed at numba's first parallel call):
a jittered fcc state at φ = 0.54 sheared at γ̇ = 10 (Verlet Δt = 2e-5, or the implicit step at its defaults),
``--warmup`` steps, then ``--steps`` timed through ``NativeEngine.run`` (the run loop with its governor). A
neighbour is a process spinning on the CPU (``while True: pass``), started before the case and killed after;
the rounds alternate the cases so a change of the machine's load hits all of them. The tbb layer needs the tbb
wheel (``pip install tbb``) and its libraries on the loader's path: the case sets LD_LIBRARY_PATH to the
environment's lib/ (skipped when numba cannot load it). Prints a Markdown table of the median µs per
particle-step and its ratio to one thread with the same neighbours.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

CHILD = r"""
import json, sys, time
import numba
import numpy as np
from densesusp.config import RunConfig
from densesusp.engines.base import QuietObserver
from densesusp.engines.native.engine import NativeEngine
from densesusp.state import fcc_lattice_state
n, steps, warmup, threads, adapt, integrator = (int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]),
                                               int(sys.argv[4]), sys.argv[5] == "1", sys.argv[6])
over = {"system.n_particles": n, "system.volume_fraction": 0.54, "shear.rate": 10.0, "run.integrator": integrator,
        "run.timestep": 2e-5 if integrator == "verlet" else 1e-4, "run.threads": threads,
        "run.adapt_threads": adapt, "run.sample_every": 10}
cfg = RunConfig().replace(over)
st = fcc_lattice_state(n, 0.54, 5)
rng = np.random.default_rng(5)
st.positions += rng.normal(scale=0.03, size=st.positions.shape)
st.box.wrap(st.positions)
eng = NativeEngine(cfg)
eng.run(st, warmup, QuietObserver())
t0, c0 = time.perf_counter(), time.process_time()
eng.run(st, steps, QuietObserver())
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"wall": wall, "cpu": cpu, "layer": numba.threading_layer(), "threads": eng.governor.threads,
                  "probes": [[{str(k): v for k, v in r.items()}, b] for r, b in eng.governor.history]}))
"""


def case(args, layer: str, threads: int, adapt: bool, neighbours: int) -> dict | None:
    env = {**os.environ, "NUMBA_THREADING_LAYER": layer, "NUMBA_NUM_THREADS": str(max(threads, 1))}
    if layer == "tbb":
        env["LD_LIBRARY_PATH"] = str(Path(sys.prefix) / "lib") + os.pathsep + env.get("LD_LIBRARY_PATH", "")
    if args.omp_wait:
        env["OMP_WAIT_POLICY"] = args.omp_wait
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(neighbours)]
    try:
        time.sleep(0.2 if neighbours else 0.0)
        done = subprocess.run([sys.executable, "-c", CHILD, str(args.n), str(args.steps), str(args.warmup),
                               str(threads), "1" if adapt else "0", args.integrator], env=env, capture_output=True,
                              text=True)
    finally:
        for s in spinners:
            s.kill()
            s.wait()
    if done.returncode != 0:
        print(f"# {layer} {threads} adapt={adapt}: failed: {done.stderr.strip().splitlines()[-1]}", file=sys.stderr)
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1372)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2, help="the larger count (against 1)")
    ap.add_argument("--neighbours", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--layers", nargs="+", default=["omp", "workqueue", "tbb"])
    ap.add_argument("--integrator", default="verlet", choices=["verlet", "implicit"])
    ap.add_argument("--omp-wait", default="", help="OMP_WAIT_POLICY for the omp layer (passive / active)")
    args = ap.parse_args()
    cases = [(layer, t, adapt) for layer in args.layers
             for t, adapt in ((1, False), (args.threads, False), (args.threads, True))]
    results: dict = {}
    for r in range(args.rounds):
        for nb in args.neighbours:
            for layer, t, adapt in cases:
                got = case(args, layer, t, adapt, nb)
                if got is None:
                    continue
                results.setdefault((nb, layer, t, adapt), []).append(got)
                print(f"# round {r + 1}, {nb} neighbour(s), {layer} ({got['layer']}), {t} thread(s)"
                      f"{' governed -> ' + str(got['threads']) if adapt else ''}: {got['wall']:.2f} s wall, "
                      f"{got['cpu']:.2f} s CPU, load {os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)
    per = lambda v: 1e6 * statistics.median(x["wall"] for x in v) / (args.n * args.steps)  # noqa: E731
    print(f"| neighbours | layer | threads | µs / particle-step | × 1 thread | CPU s | ended at |")
    print("|---|---|---|---|---|---|---|")
    for (nb, layer, t, adapt), v in results.items():
        one = results.get((nb, layer, 1, False))
        ratio = per(v) / per(one) if one else float("nan")
        label = f"{t}, governed" if adapt else str(t)
        ended = ", ".join(str(x["threads"]) for x in v) if adapt else ""
        cpu = statistics.median(x["cpu"] for x in v)
        print(f"| {nb} | {layer} | {label} | {per(v):.3f} | {ratio:.2f} | {cpu:.1f} | {ended} |")


if __name__ == "__main__":
    main()
