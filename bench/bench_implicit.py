"""Implicit (Ball–Melrose, adaptive Δt) vs explicit (velocity Verlet) native integrator: strain per wall-second.

    python bench/bench_implicit.py [--from STATE.gsd] [--n 2048] [--strain 0.5] [--threads 1] [--fractions 0.2 0.3]
    python bench/bench_implicit.py --from FRICTIONAL.gsd --rate 0.1 --friction --midpoint --dt-max 1e-3 --strain 0.01

Both integrators start from the same sheared state: ``--from`` a trajectory/checkpoint (e.g. the last frame of a
γ̇ = 10 run at φ = 0.54: a steady sheared liquid), or else a jittered fcc at φ = 0.54 sheared explicitly to
``--preshear`` (a sheared crystal: much stiffer, not representative). Frictionless model, thermo sampled every 10
steps as a run does, after a warm-up (numba compilation); the implicit runs start at the Δt their warm-up adapted
to (the ramp from the explicit 2e-5 at 10 % a step is left out). Each run covers the same strain window. Printed: Markdown table (strain per
wall-second, ratio to Verlet, mean Δt, mean CG iterations, mean viscosity over the window) for docs/implicit.md.
``--lammps`` adds LAMMPS (1 MPI rank, velocity Verlet at the same Δt, its own loop time) on the same state and window.
``--friction`` switches the frictional contact model on (start from a frictional state, e.g. the last frame of a
friction run, which carries the contact history); Verlet then runs at Δt = 2e-5, its stability limit with friction.
Below γ̇ = 10 the implicit step with friction needs ``--midpoint`` (``[run.implicit] drift = "midpoint"``) with ``--dt-max`` ≤ 1e-3,
or ``--drift`` (``drift = "rfd"``) with ``--dt-max`` ≤ 2.5e-4.
All timings in one process, interleaved, so the ratio is meaningful on a shared machine. A second table gives the
CPU (process) time, strain per CPU second and its ratio to Verlet (the clock to trust on a loaded machine), and the
window means ± block errors of P, contacts per particle (2 × pairs / N), the sliding fraction and the mean and max
overlap (with friction). Several ``--dt-max`` values run in turn (above the midpoint rule's 1e-3 the bench lifts
that rule in its own process, to measure beyond it); ``--seed`` replaces the start state's Brownian seed;
``--json`` writes the rows after every run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def sheared_state(n, rate, preshear, threads, seed=1):
    from bench_native import dense_state  # the jittered fcc at φ = 0.54 with affine velocities

    from densesusp.config import RunConfig
    from densesusp.engines.native import NativeEngine

    st = dense_state(n, rate, seed)
    cfg = RunConfig().replace(system__n_particles=n, shear__rate=rate, run__timestep=2e-5)
    eng = NativeEngine(cfg, threads=threads)
    eng.start(st)
    while st.strain < preshear:
        eng.step(st)
    st.step = 0
    return st


def _block_error(x, blocks=10):
    blocks = min(blocks, len(x) // 3)
    if blocks < 3:
        return float("nan")
    means = [b.mean() for b in np.array_split(np.asarray(x), blocks)]
    return float(np.std(means, ddof=1) / np.sqrt(blocks))


# sampled with η: pressure, contacts per particle (2 × pairs / N), sliding fraction, mean and max overlap (in d)
CONTACT_KEYS = ("pressure", "contacts", "sliding_fraction", "mean_overlap", "max_overlap")
IMPLICIT_KEYS = ("adapt_fraction", "dt_max", "cg_tolerance", "cg_preconditioner")


def run_overrides(run: dict) -> dict:
    """``run`` options as ``RunConfig.replace`` overrides, in the config format of the code on the path (the
    ``[run.implicit]`` table, or the flat keys before it: so one script times both, for before/after ratios)."""
    from densesusp.config import RunSettings

    nested = hasattr(RunSettings(), "implicit")
    out = {}
    for k, v in run.items():
        if k == "drift":
            out.update({"run__implicit__drift": v} if nested else
                       {"run__implicit_drift": v == "rfd", "run__implicit_midpoint": v == "midpoint"})
        else:
            out[f"run__implicit__{k}" if nested and k in IMPLICIT_KEYS else f"run__{k}"] = v
    return out


def implicit_of(eng):
    """The engine's implicit integrator, or None."""
    integ = getattr(eng, "integrator", None)
    if integ is not None:
        return integ if getattr(integ, "name", "") == "implicit" else None
    return getattr(eng, "_implicit", None)  # the engine before the integrators were split out


def run_window(state, integrator, strain, threads, rate=10.0, sample_every=10, friction=False, verlet_dt=2e-5, **run):
    from densesusp.config import RunConfig
    from densesusp.engines.native import NativeEngine

    over = {"run__timestep": verlet_dt, **run_overrides(run)}
    cfg = RunConfig().replace(system__n_particles=state.n, shear__rate=rate, run__integrator=integrator,
                              model__friction=friction, **over)
    st = state.copy()
    eng = NativeEngine(cfg, threads=threads)
    eng.start(st)
    s0 = st.strain
    eta, its, dts = [], [], []
    obs = {key: [] for key in CONTACT_KEYS}
    k = 0
    t0, c0 = time.perf_counter(), time.process_time()
    while st.strain < s0 + strain:
        want = k % sample_every == sample_every - 1
        eng.step(st, want_virial=want)
        dts.append(eng.dt)
        if implicit_of(eng) is not None:
            its.append(implicit_of(eng).cg_iterations)
        if want:
            row = eng.observables(st)
            eta.append(row["eta_r"] - 1.0)  # η_r − 1, as docs/implicit.md quotes
            for key in CONTACT_KEYS:
                if key in row:
                    obs[key].append(row[key] * (2.0 / st.n if key == "contacts" else 1.0))
        k += 1
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"integrator": integrator, "steps": k, "wall": wall, "strain_per_s": (st.strain - s0) / wall,
            "dt": float(np.mean(dts)), "cg": float(np.mean(its)) if its else float("nan"),
            "eta": float(np.mean(eta)), "eta_sd": _block_error(eta), "us_per_step": 1e6 * wall / k,
            "cpu": cpu, "strain_per_cpu_s": (st.strain - s0) / cpu,
            **{key: (float(np.mean(v)), _block_error(v)) for key, v in obs.items() if v},
            "force_time": eng.forces.force_time, "dt_last": implicit_of(eng).dt if implicit_of(eng) is not None else eng.dt}


def lammps_window(state, strain, rate, friction, verlet_dt, sample_every=10):
    """LAMMPS (1 rank) over the same strain window; strain per second from its own loop time."""
    import tempfile
    from pathlib import Path

    from compare_engines import Collector, loop_time

    from densesusp.config import RunConfig
    from densesusp.engines.lammps import LammpsEngine

    cfg = RunConfig().replace(system__n_particles=state.n, shear__rate=rate, run__timestep=verlet_dt,
                              model__friction=friction, run__progress=False)
    steps = int(round(strain / (rate * verlet_dt)))
    st = state.copy()
    obs = Collector(sample_every, 10**9, 10**9)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        LammpsEngine(cfg, ranks=1, workdir=tmp).run(st, steps, obs)
        wall = time.perf_counter() - t0
        loop = loop_time(Path(tmp) / "log.lammps") or wall
    eta = [r["eta_r"] - 1.0 for r in obs.rows]
    return {"integrator": f"LAMMPS 1 rank, Δt {verlet_dt:g} (loop time)", "steps": steps, "wall": loop,
            "strain_per_s": strain / loop, "dt": verlet_dt, "cg": float("nan"), "eta": float(np.mean(eta)),
            "eta_sd": _block_error(eta), "us_per_step": 1e6 * loop / steps}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="start", default=None, help="start state (.gsd trajectory or .npz checkpoint)")
    ap.add_argument("--n", type=int, default=2048)
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--strain", type=float, default=0.5, help="strain window of each timed run")
    ap.add_argument("--preshear", type=float, default=0.3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.2, 0.3], help="run.adapt_fraction values")
    ap.add_argument("--dt-max", type=float, nargs="+", default=[1e-3], help="[run.implicit] dt_max values")
    ap.add_argument("--cg-tolerances", type=float, nargs="+", default=[1e-4])
    ap.add_argument("--preconditioners", nargs="+", default=[None],
                    help="[run.implicit] cg_preconditioner values (default: the tree's default)")
    ap.add_argument("--friction", action="store_true", help="frictional contacts (start from a frictional state)")
    ap.add_argument("--drift", action="store_true", help='[run.implicit] drift = "rfd" (the kT∇·R⁻¹ drift term)')
    ap.add_argument("--midpoint", action="store_true", help="[run.implicit] drift = \"midpoint\" (the drift by Fixman's "
                    "midpoint)")
    ap.add_argument("--lammps", action="store_true", help="add LAMMPS (1 rank) on the same state and window")
    ap.add_argument("--verlet-dt", type=float, default=None,
                    help="Verlet's Δt (default: 2e-5 at γ̇ >= 2 or with friction, else min(1e-4, 2e-4/γ̇))")
    ap.add_argument("--seed", type=int, default=None, help="the Brownian seed (default: the start state's)")
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    import numba

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    if args.start:
        from densesusp.simulation import load_start

        st = load_start(args.start)
        st.step = 0
        if args.seed is not None:
            st.seed = args.seed
    else:
        st = sheared_state(args.n, args.rate, args.preshear, args.threads)
    from densesusp.config import SweepConfig

    from densesusp import config_rules

    if args.midpoint and max(args.dt_max) > config_rules.IMPLICIT_FRICTION_MIDPOINT_DT_MAX:
        # measuring beyond the rule is what the rule rests on (docs/implicit.md): lift it in this process only
        print(f"note: dt_max above the midpoint rule's {config_rules.IMPLICIT_FRICTION_MIDPOINT_DT_MAX:g}, lifted here")
        config_rules.IMPLICIT_FRICTION_MIDPOINT_DT_MAX = max(args.dt_max)
    verlet_dt = args.verlet_dt or SweepConfig(rates=[args.rate]).timestep(0, args.friction)
    common = dict(friction=args.friction, verlet_dt=verlet_dt)
    # warm-up: compile everything
    run_window(st, "verlet", 20 * args.rate * verlet_dt, args.threads, args.rate, **common)
    rows = [run_window(st, "verlet", args.strain, args.threads, args.rate, **common)]
    rows[0]["integrator"] = f"verlet, Δt {verlet_dt:g}"

    def save(rows):  # after every row: a long run interrupted keeps what it measured
        if args.json:
            import json

            with open(args.json, "w") as fh:
                json.dump(rows, fh, indent=1, default=float)

    save(rows)
    if args.lammps:
        rows.append(lammps_window(st, args.strain, args.rate, args.friction, verlet_dt))
    for f, dt_max in [(f, d) for f in args.fractions for d in args.dt_max]:
        for pc in args.preconditioners:
            for tol in args.cg_tolerances:
                kw = dict(adapt_fraction=f, dt_max=dt_max, cg_tolerance=tol,
                          drift="rfd" if args.drift else "midpoint" if args.midpoint else "none", **common)
                if pc is not None:
                    kw["cg_preconditioner"] = pc
                warm = run_window(st, "implicit", 0.1 * args.strain, args.threads, args.rate, **kw)
                r = run_window(st, "implicit", args.strain, args.threads, args.rate, timestep=warm["dt_last"], **kw)
                extra = " + drift" if args.drift else " + midpoint" if args.midpoint else ""
                r["integrator"] = (f"implicit{extra}, adapt_fraction {f:g}, dt_max {dt_max:g}, "
                                   f"{pc or 'default preconditioner'}, cg_tolerance {tol:g}")
                rows.append(r)
                save(rows)
    base = rows[0]["strain_per_s"]
    print(f"N = {st.n}, φ = {st.n * np.pi / 6 / st.box.volume:.3g}, γ̇ = {args.rate:g}, "
          f"{'frictional' if args.friction else 'frictionless'}, {args.threads} thread(s), strain window "
          f"{args.strain:g} from strain {st.strain:.3g}")
    print()
    print("| integrator | steps | mean Δt | CG its/step | µs/step | strain/s | × Verlet | η (window mean ± block s.e.) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['integrator']} | {r['steps']} | {r['dt']:.3g} | {r['cg']:.1f} | {r['us_per_step']:.0f} | "
              f"{r['strain_per_s']:.4g} | {r['strain_per_s'] / base:.2f} | {r['eta']:.2f} ± {r['eta_sd']:.2f} |")
    if "cpu" not in rows[0]:
        return
    print()  # CPU time is the trustworthy clock on a shared machine; the contact network against Verlet's
    print("| integrator | CPU s | strain/CPU s | × Verlet (CPU) | P | contacts/particle | sliding fraction | "
          "mean overlap | max overlap |")
    print("|---|---|---|---|---|---|---|---|---|")
    cbase = rows[0]["strain_per_cpu_s"]

    def pm(r, key, fmt):
        m, e = r.get(key, (float("nan"), float("nan")))
        return f"{m:{fmt}} ± {e:{fmt}}"

    for r in rows:
        if "cpu" not in r:
            continue
        print(f"| {r['integrator']} | {r['cpu']:.1f} | {r['strain_per_cpu_s']:.4g} | "
              f"{r['strain_per_cpu_s'] / cbase:.2f} | {pm(r, 'pressure', '.1f')} | {pm(r, 'contacts', '.3f')} | "
              f"{pm(r, 'sliding_fraction', '.3f')} | {pm(r, 'mean_overlap', '.2e')} | {pm(r, 'max_overlap', '.3f')} |")


if __name__ == "__main__":
    main()
