"""The split of one implicit step, measured inside the real step, at a fixed Δt: the number before/after compares.

    PYTHONPATH=src NUMBA_NUM_THREADS=1 python bench/profile_implicit.py --from STATE.gsd [--dt 5e-4] [--steps 20]
        [--rate 10] [--warmup 10] [--threads 1] [--friction] [--midpoint] [--json]

The state (a prepared one at rest gets the affine profile of γ̇, as ``densesusp run --from`` does) in Morton order
(``engines/native/ordering.py``), the implicit step at a fixed Δt (``adaptive = false``: every tree takes the same
steps), ``--warmup`` steps untimed, then ``--steps`` timed. Each phase is timed by wrapping the module-level kernels
the step calls (whichever of them the source tree has, so the script drives an old tree too): the drift
(``integrators.drift``, list rebuilds included), the force evaluation (``ForceComputation.compute``), the pair table
(``build_pairs`` + ``compact_pairs``), the 6×6 diagonal blocks, the forest preconditioner (``forest.build`` +
``factor``, where the tree has it) and the PCG solve; the rest of the step is "other". Then the solve's kernels one by one on the last step's table (the matvec and
the vector passes, per call). Reports ms per step (wall and process CPU), µs per particle-step, CG iterations per
step, and with ``--json`` one JSON line (for ``bench/before_after.py --implicit``).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict

import numpy as np

TIMES: dict = defaultdict(float)


def wrap(module, name, label):
    """Replace ``module.name`` by a timed call booking its wall time under ``label`` (if the module has it)."""
    fn = getattr(module, name, None)
    if fn is None:
        return False

    def timed(*args, **kw):
        t0 = time.perf_counter()
        out = fn(*args, **kw)
        TIMES[label] += time.perf_counter() - t0
        return out

    setattr(module, name, timed)
    return True


def kernel_split(integ, n, repeat=20):
    """ms per call of the matvec and each vector pass of PCG on the integrator's current table."""
    from densesusp.engines.native import pcg as pcgmod

    res = integ.resistance
    x = np.random.default_rng(3).normal(size=(n, 6))
    y = np.zeros((n, 6))
    out = {}
    t0 = time.perf_counter()
    for _ in range(repeat):
        res.apply(x, y)
    out["matvec"] = (time.perf_counter() - t0) / repeat * 1e3
    z, p = np.zeros((n, 6)), x.copy()
    calls = {"dot": ("_dot", (x, y)), "axpy_pair": ("_axpy_pair", (1e-9, x, y, z, p)),
             "precond_dot": ("_precond_dot", (res.inv_blocks, x, z)), "update_direction": ("_update_direction",
                                                                                          (0.5, x, p))}
    for label, (name, args) in calls.items():
        fn = getattr(pcgmod, name, None)
        if fn is None:
            continue
        fn(*args)
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn(*args)
        out[label] = (time.perf_counter() - t0) / repeat * 1e3
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="state", required=True)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--dt", type=float, default=5e-4)
    ap.add_argument("--friction", action="store_true")
    ap.add_argument("--midpoint", action="store_true", help='[run.implicit] drift = "midpoint"')
    ap.add_argument("--preconditioner", default=None, help="[run.implicit] cg_preconditioner (default: the tree's)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    import numba

    numba.set_num_threads(a.threads)
    from densesusp.config import RunConfig
    from densesusp.engines.native import NativeEngine, implicit, integrators, resistance
    from densesusp.engines.native.forces import compute
    from densesusp.engines.native.ordering import Reordering
    from densesusp.io.gsd import read_state

    st0 = read_state(a.state)
    if st0.shear_rate != a.rate:
        st0.impose_shear_rate(a.rate)
    st = Reordering.of(st0).working_copy(st0)
    n = st.n
    over = {"run__implicit__adaptive": False, "run__implicit__drift": "midpoint" if a.midpoint else "none"}
    if a.preconditioner:
        over["run__implicit__cg_preconditioner"] = a.preconditioner
    cfg = RunConfig().replace(system__n_particles=n, shear__rate=a.rate, run__timestep=a.dt,
                              run__integrator="implicit", system__volume_fraction=st.volume_fraction,
                              model__friction=a.friction, **over)
    eng = NativeEngine(cfg, threads=a.threads)
    eng.start(st)
    integ = eng.integrator
    for _ in range(a.warmup):
        eng.step(st)
    wrap(implicit, "drift", "drift")
    for name in ("build_pairs", "compact_pairs"):
        wrap(resistance, name, "pair table")
    wrap(resistance, "block_jacobi", "blocks")
    wrap(resistance, "blocks_from_sums", "blocks")  # (issue 27: the sums accumulated in compact_pairs)
    if hasattr(resistance, "forest"):  # the forest preconditioner (issue 27)
        wrap(resistance.forest, "build", "forest")
        wrap(resistance.forest, "factor", "forest")
    wrap(resistance, "pcg", "solve")
    orig_compute = compute.ForceComputation.compute

    def timed_compute(self, *args, **kw):
        t0 = time.perf_counter()
        out = orig_compute(self, *args, **kw)
        TIMES["force evaluation"] += time.perf_counter() - t0
        return out

    compute.ForceComputation.compute = timed_compute
    its = 0
    c0, t0 = time.process_time(), time.perf_counter()
    for k in range(a.steps):
        eng.step(st, want_virial=(k % 10 == 9))
        its += integ.total_iterations and integ.cg_iterations
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    phases = {k: v / a.steps * 1e3 for k, v in TIMES.items()}
    phases["other"] = wall / a.steps * 1e3 - sum(phases.values())
    row = {"n": n, "threads": a.threads, "dt": a.dt, "steps": a.steps, "ms_per_step": wall / a.steps * 1e3,
           "cpu_ms_per_step": cpu / a.steps * 1e3, "us_per_particle_step": wall / a.steps / n * 1e6,
           "cg_its_per_step": integ.total_iterations / max(integ.solves, 1), "phases_ms": phases,
           "lubricated_pairs_per_particle": integ.resistance.n_lubricated / n,
           "kernels_ms": kernel_split(integ, n)}
    if a.json:
        print(json.dumps(row))
        return
    print(f"N = {n}, {a.threads} thread(s), Δt {a.dt:g} (fixed), γ̇ = {a.rate:g}, {a.steps} steps: "
          f"{row['ms_per_step']:.2f} ms/step wall ({row['cpu_ms_per_step']:.2f} CPU), "
          f"{row['us_per_particle_step']:.2f} µs/particle-step, {row['cg_its_per_step']:.1f} CG its/step "
          f"(over the run incl. warm-up), {row['lubricated_pairs_per_particle']:.2f} lubricated pairs/particle")
    for k, v in phases.items():
        print(f"  {k:18s} {v:8.2f} ms  {100 * v / row['ms_per_step']:5.1f} %")
    print("  kernels (ms/call): " + ", ".join(f"{k} {v:.3f}" for k, v in row["kernels_ms"].items()))


if __name__ == "__main__":
    main()
