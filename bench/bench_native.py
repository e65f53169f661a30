"""Native-engine benchmarks: cost per particle-step, stable timestep, peak memory at the paper's N.

    python bench/bench_native.py [--quick] [--skip-memory] [--skip-dt]

Prints Markdown tables for docs/performance.md. Costs are measured on a sheared dense state (φ = 0.54, γ̇ = 10,
Δt = 2e-5, all forces of the frictionless model, thermo sampled every 10 steps as a run does), after warm-up.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time

import numpy as np


def dense_state(n, rate, seed=1):
    from densesusp.state import fcc_lattice_state

    st = fcc_lattice_state(n, 0.54, seed)
    rng = np.random.default_rng(seed)
    st.positions += rng.normal(scale=0.02, size=st.positions.shape)
    st.box.wrap(st.positions)
    st.velocities = rng.normal(size=(n, 3))
    st.velocities[:, 0] += rate * st.positions[:, 2]
    st.omegas[:, 1] = 0.5 * rate
    return st


def cost(n, threads, steps, prepared=None):
    import numba

    from densesusp.config import RunConfig
    from densesusp.engines.native import NativeEngine

    cfg = RunConfig().replace(system__n_particles=n, shear__rate=10.0, run__timestep=2e-5)
    st = prepared.copy() if prepared is not None else dense_state(n, 10.0)
    eng = NativeEngine(cfg, threads=threads)
    eng.start(st)
    for k in range(200):
        eng.step(st)
    t0 = time.perf_counter()
    for k in range(steps):
        eng.step(st, want_virial=(k % 10 == 0))
    wall = time.perf_counter() - t0
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return wall / steps / n * 1e6, eng.forces.verlet.n_pairs / n


def stable_timestep(rate, prepared, dts, strain=0.4):
    from densesusp.config import RunConfig
    from densesusp.engines.native import NativeEngine, SimulationUnstable

    rows = []
    for dt in dts:
        cfg = RunConfig().replace(system__n_particles=prepared.n, shear__rate=rate, run__timestep=dt)
        st = prepared.copy()
        st.velocities[:, 0] += rate * st.positions[:, 2]
        st.omegas[:, 1] = 0.5 * rate
        eng = NativeEngine(cfg, threads=0)
        eng.start(st)
        steps = int(strain / (rate * dt))
        temps = []
        status = "stable"
        try:
            for k in range(steps):
                eng.step(st, want_virial=(k % 20 == 0))
                if k % 20 == 0 and k > steps // 2:
                    temps.append(eng.observables(st)["temperature"])
        except SimulationUnstable as exc:
            status = "blow-up at step " + str(exc).split("step ")[1].split(" ")[0]
        t = float(np.mean(temps)) if temps else float("nan")
        rows.append((dt, status, t))
    return rows


def peak_memory(n):
    code = f"""
import resource, sys
sys.path.insert(0, 'bench')
from bench_native import dense_state
from densesusp.config import RunConfig
from densesusp.engines.native import NativeEngine
from densesusp.engines.observables import particle_stress
cfg = RunConfig().replace(system__n_particles={n}, shear__rate=10.0, run__timestep=2e-5)
st = dense_state({n}, 10.0)
eng = NativeEngine(cfg, threads=0)
eng.start(st)
for k in range(20):
    eng.step(st, want_virial=True, want_particle=(k == 19))
ps = particle_stress(st, eng.last_particle_virial, 1.0, 10.0)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer steps (noisier)")
    ap.add_argument("--skip-memory", action="store_true")
    ap.add_argument("--skip-dt", action="store_true")
    ap.add_argument("--skip-cost", action="store_true")
    args = ap.parse_args()
    steps = 300 if args.quick else 1500
    if not args.skip_cost:
        print("## cost per particle-step (µs), φ = 0.54, γ̇ = 10, Δt = 2e-5\n")
        print("| N | threads | µs / particle-step | pairs in list / particle |")
        print("|---|---|---|---|")
        for n in (2048, 4000):
            for threads in (1, 2):
                us, pairs = cost(n, threads, steps)
                print(f"| {n} | {threads} | {us:.3f} | {pairs:.1f} |", flush=True)
    if not args.skip_dt:
        from densesusp.config import RunConfig
        from densesusp.protocol import prepare

        cfg = RunConfig().replace(system__n_particles=2048)
        prepared, _ = prepare(cfg, None, log=lambda m: None, progress=False)
        print("\n## largest stable timestep (N = 2048, φ = 0.54, strain 0.4 from the amorphous state)\n")
        print("| γ̇ | Δt | outcome | kinetic T (second half) |")
        print("|---|---|---|---|")
        for rate, dts in ((10.0, (2e-5, 3e-5, 4e-5, 6e-5, 8e-5)), (1.0, (1e-4, 2e-4, 3e-4, 4e-4))):
            for dt, status, t in stable_timestep(rate, prepared, dts):
                print(f"| {rate:g} | {dt:g} | {status} | {t:.3g} |", flush=True)
    if not args.skip_memory:
        mb = peak_memory(108000)
        print(f"\n## peak memory\n\nN = 108,000, 20 steps with per-particle stress: peak RSS {mb:.0f} MB")


if __name__ == "__main__":
    main()
