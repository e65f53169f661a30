"""Where one step spends its time at large N: the phases of the implicit and Verlet steps, one thread or more.

    python bench/profile_step.py --from STATE.gsd [--threads 1] [--steps 5] [--sort]

Times each phase of ``ImplicitPairDrag.step`` and ``VelocityVerlet.step`` on the given state (φ, γ̇ = 10 as the
paper-size run), after warm-up steps: the drift (incl. list rebuilds), the force evaluation, the pair table
(``build_pairs`` + ``compact_pairs``), the block-Jacobi blocks, the PCG solve (per iteration) and a bare matvec.
``--sort``: the particles in Morton order first (``engines/native/ordering.py``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def timed(fn, *args, repeat=1, **kw):
    t0 = time.perf_counter()
    for _ in range(repeat):
        out = fn(*args, **kw)
    return (time.perf_counter() - t0) / repeat, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="state", required=True)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--sort", action="store_true")
    a = ap.parse_args(argv)
    import numba

    numba.set_num_threads(a.threads)
    from densesusp.config import RunConfig
    from densesusp.engines.native import NativeEngine
    from densesusp.engines.native.integrators import drift
    from densesusp.io.gsd import read_state

    st0 = read_state(a.state)
    st0.impose_shear_rate(a.rate)  # as `densesusp run --from` does for a state at rest
    if a.sort:  # the rows in Morton order (the random numbers keep their row keys here: timing only)
        from densesusp.engines.native.ordering import Reordering

        st0 = Reordering.of(st0).working_copy(st0)
    n = st0.n
    print(f"N = {n}, threads = {a.threads}, sort = {a.sort}")
    for integ in ("implicit", "verlet"):
        dt = 4e-4 if integ == "implicit" else 2e-5
        cfg = RunConfig().replace(system__n_particles=n, shear__rate=a.rate, run__timestep=dt,
                                  run__integrator=integ, system__volume_fraction=st0.volume_fraction)
        st = st0.copy()
        eng = NativeEngine(cfg, threads=a.threads)
        eng.start(st)
        for _ in range(2):  # warm-up (compilation is cached)
            eng.step(st)
        t_step, _ = timed(eng.step, st, repeat=a.steps)
        f = eng.forces
        t_force, _ = timed(lambda: f.compute(st, st.step, rate=eng.rate, dt=eng.dt), repeat=a.steps)
        t_build, _ = timed(f.rebuild, st, repeat=2)
        print(f"[{integ}] step {t_step * 1e3:.1f} ms ({t_step / n * 1e6:.2f} us/particle-step); "
              f"force evaluation {t_force * 1e3:.1f} ms; list rebuild {t_build * 1e3:.1f} ms; "
              f"pairs/particle {f.verlet.n_pairs / n:.2f}")
        if integ != "implicit":
            continue
        res = eng.integrator.resistance
        t_prep, _ = timed(res.prepare, st, repeat=3)
        rhs = np.random.default_rng(1).normal(size=(n, 6))
        x = np.zeros((n, 6))
        res._factored = None
        t_first, (it, r) = timed(res.solve, rhs, x)
        x[:] = 0.0
        t_solve, (it, r) = timed(res.solve, rhs, x)
        y = np.zeros((n, 6))
        t_mv, _ = timed(res.apply, rhs, y, repeat=10)
        t_drift, _ = timed(drift, st, f, eng.shear, eng.integrator.zero3, eng.integrator.zero3b, 1e-12, lambda: "")
        print(f"[implicit] table {t_prep * 1e3:.1f} ms ({res.n_lubricated / n:.2f} lubricated pairs/particle); "
              f"blocks+solve {t_first * 1e3:.1f} ms; solve {t_solve * 1e3:.1f} ms for {it} iterations "
              f"({t_solve / max(it, 1) * 1e3:.1f} ms each); matvec {t_mv * 1e3:.1f} ms; drift {t_drift * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
