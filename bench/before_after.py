"""Speed of two source trees in one run: the native cost per particle-step and the implicit strain per second.

    PYTHONPATH=src python bench/before_after.py --before /path/to/old/checkout [--rounds 3]
    PYTHONPATH=src python bench/before_after.py --before OLD --implicit STATE.gsd [STATE.gsd ...] [--dt 5e-4]

``--implicit``: instead, the implicit step at a fixed Δt on each prepared state (``bench/profile_implicit.py
--json`` in a fresh process per tree and round, alternating; ``--extra "--friction --midpoint --rate 1"`` passes
options on): ms per step (wall and CPU), CG iterations per step and the split of the step, medians over the
rounds, with after/before ratios.

Each measurement runs in a fresh process with the tree's ``src`` (and its own numba cache) first on the path,
alternating before/after, so the ratio is meaningful on a shared machine. Measured: ``bench_native.cost`` (N = 2048,
one thread, φ = 0.54, γ̇ = 10, Δt = 2e-5, 300 steps after 200 of warm-up) and ``bench_implicit.run_window`` (the
implicit step, adaptive, over a strain window of 0.3 from the same jittered state, starting at the Δt a warm-up
window adapted to). The
bench scripts of *this* tree drive both trees (they accept either config format). Wall-clock rates and the
processes' CPU time are both reported: on a machine shared with other jobs the CPU time is the steadier ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

PROBE = r"""
import json, sys, time
sys.path.insert(0, {bench!r})
import bench_native, bench_implicit
bench_native.cost(2048, 1, 20)  # compile (or load the cache) outside the timings
c0 = time.process_time()
us, _ = bench_native.cost(2048, 1, 300)
cpu_native = time.process_time() - c0
st = bench_native.dense_state(2048, 10.0)
w = bench_implicit.run_window(st, "implicit", 0.01, 1, 10.0)  # warm-up (compilation, the first Δt ramp)
c0 = time.process_time()
r = bench_implicit.run_window(st, "implicit", 0.3, 1, 10.0, timestep=w["dt_last"])
cpu_implicit = time.process_time() - c0
print(json.dumps({{"native_us": us, "native_cpu_s": cpu_native, "implicit_strain_per_s": r["strain_per_s"],
                  "implicit_cpu_s": cpu_implicit, "implicit_steps": r["steps"]}}))
"""


def measure(tree: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", PROBE.format(bench=str(HERE))], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure_implicit(tree: Path, state: str, dt: float, steps: int, extra: tuple = ()) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, str(HERE / "profile_implicit.py"), "--from", state, "--dt", str(dt),
                          "--steps", str(steps), "--json", *extra], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def implicit_table(trees: dict, states: list, dt: float, steps: int, rounds: int, extra: tuple = ()) -> None:
    for state in states:
        res = {name: [] for name in trees}
        for k in range(rounds):
            for name, tree in trees.items():
                res[name].append(measure_implicit(tree, state, dt, steps, extra))
                r = res[name][-1]
                print(f"round {k + 1} {name} N={r['n']}: {r['ms_per_step']:.2f} ms/step wall, "
                      f"{r['cpu_ms_per_step']:.2f} CPU, {r['cg_its_per_step']:.1f} its; {r['phases_ms']}", flush=True)
        med = {name: {key: statistics.median(r[key] for r in rows) for key in
                      ("ms_per_step", "cpu_ms_per_step", "us_per_particle_step", "cg_its_per_step")}
               for name, rows in res.items()}
        phases = {name: {p: statistics.median(r["phases_ms"].get(p, 0.0) for r in rows)
                         for p in dict.fromkeys(k for r in rows for k in r["phases_ms"])} for name, rows in res.items()}
        b, a = med["before"], med["after"]
        n = res["after"][0]["n"]
        print(f"\nN = {n}, Δt {dt:g} fixed, {steps} steps {' '.join(extra)}, medians of {rounds} rounds\n")
        print("| quantity | before | after | after / before |\n|---|---|---|---|")
        for key, label in (("ms_per_step", "ms / step (wall)"), ("cpu_ms_per_step", "ms / step (CPU)"),
                           ("us_per_particle_step", "µs / particle-step (wall)"),
                           ("cg_its_per_step", "CG iterations / step")):
            print(f"| {label} | {b[key]:.4g} | {a[key]:.4g} | {a[key] / b[key]:.3f} |")
        for p in dict.fromkeys(list(phases["before"]) + list(phases["after"])):
            pb, pa = phases["before"].get(p, 0.0), phases["after"].get(p, 0.0)
            print(f"| {p} (ms, wall) | {pb:.3g} | {pa:.3g} | {pa / pb if pb else float('nan'):.3f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", type=Path, required=True, help="the old checkout (its src/ is used)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--implicit", nargs="+", default=None, metavar="STATE", help="prepared states: the implicit "
                    "step at a fixed Δt (profile_implicit.py) instead of the default measurements")
    ap.add_argument("--dt", type=float, default=5e-4)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--extra", default="", help="more profile_implicit.py options, e.g. \"--friction --midpoint "
                    "--rate 1\"")
    args = ap.parse_args()
    trees = {"before": args.before.resolve(), "after": HERE.parent}
    if args.implicit:
        implicit_table(trees, args.implicit, args.dt, args.steps, args.rounds, tuple(args.extra.split()))
        return
    results = {name: [] for name in trees}
    for k in range(args.rounds):
        for name, tree in trees.items():
            results[name].append(measure(tree))
            print(f"round {k + 1} {name}: {results[name][-1]}", flush=True)
    print("\n| quantity | before | after | after / before |\n|---|---|---|---|")
    for key, label in (("native_us", "native µs / particle-step (Verlet, wall)"),
                       ("native_cpu_s", "native CPU s (Verlet: 200 warm-up + 300 timed steps, process time)"),
                       ("implicit_strain_per_s", "implicit strain / wall-second"),
                       ("implicit_cpu_s", "implicit CPU s for the strain window (process time)")):
        b = statistics.median(r[key] for r in results["before"])
        a = statistics.median(r[key] for r in results["after"])
        print(f"| {label} | {b:.4g} | {a:.4g} | {a / b:.3f} |")


if __name__ == "__main__":
    main()
