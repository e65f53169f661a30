"""Native engine vs LAMMPS engine: cost per particle-step, and (``--stats``) the sheared steady-state statistics.

Performance (default): the same prepared amorphous state, settings and strain on both engines; µs per
particle-step of the native engine with 1 and 2 numba threads and of LAMMPS with 1 and 2 MPI ranks, measured in one
run and printed as ratios to LAMMPS on 1 rank. LAMMPS times are its own ``Loop time`` (log.lammps) and the engine's
wall time (deck, data file and output parsing included); native times are the wall time of ``engine.run``.

    PYTHONPATH=src python bench/compare_engines.py --n 1000 --phi 0.54 --rate 1 --steps 2000

Statistics (``--stats``): from one amorphous state per φ (densesusp.protocol.prepare), shear on both engines with
the Brownian forces on; mean viscosity, pressure and kinetic temperature over the same strain window, with block
averages (``--blocks``) for the statistical errors, and z = Δ / sqrt(err₁² + err₂²). ``--ranks2`` adds LAMMPS on
2 MPI ranks (its noise stream is seeded seed + rank, so it is a third independent sample).

    PYTHONPATH=src python bench/compare_engines.py --stats --n 1000 --phis 0.45 0.54 --rates 1 10 \\
        --strain 2 --window 0.5 2
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from densesusp.config import RunConfig
from densesusp.state import State

DT = {1.0: 1e-4, 10.0: 2e-5}


class Collector:
    def __init__(self, sample_every, trajectory_every, checkpoint_every, out=None):
        self.sample_every, self.trajectory_every, self.checkpoint_every = (sample_every, trajectory_every,
                                                                           checkpoint_every)
        self.rows = []
        if out is not None:
            self.out = Path(out)

    def on_sample(self, state, row):
        self.rows.append(row)

    def on_frame(self, state, particle=None, contacts=None):
        pass

    def on_checkpoint(self, state, forces=None):
        pass


def make_config(n, phi, rate, dt, seed=1) -> RunConfig:
    return RunConfig().replace(system__n_particles=n, system__volume_fraction=phi, shear__rate=rate,
                               run__timestep=dt, system__seed=seed, run__progress=False)


def prepared_state(cfg: RunConfig, cache: Path | None) -> State:
    if cache is not None and cache.exists():
        return State.load(cache)
    from densesusp.protocol import prepare

    state, _ = prepare(cfg, None, log=lambda *a: print(*a, file=sys.stderr), progress=False)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        state.save(cache)
    return state


def affine_start(state: State, rate: float) -> State:
    """Start the shear from the affine profile, spins at Ω∞ (both engines get the same copy)."""
    st = state.copy()
    if hasattr(st, "impose_shear_rate"):
        st.impose_shear_rate(rate)
    else:
        st.velocities[:, 0] += rate * st.positions[:, 2]
        st.omegas[:, 1] += 0.5 * rate
    return st


def loop_time(log: Path) -> float:
    text = log.read_text() if log.exists() else ""
    return sum(float(m) for m in re.findall(r"Loop time of ([0-9.eE+-]+) on", text))


# ------------------------------------------------------------------------------------------------ performance
def performance(args) -> dict:
    import numba

    from densesusp.engines.lammps import LammpsEngine
    from densesusp.engines.native import NativeEngine

    dt = DT.get(args.rate, 1e-4)
    cfg = make_config(args.n, args.phi, args.rate, dt)
    cache = Path(args.cache) / f"prep_N{args.n}_phi{args.phi}.npz" if args.cache else None
    start = affine_start(prepared_state(cfg, cache), args.rate)
    steps = args.steps
    se = 10
    results = {}
    # warm-up: numba compilation and the first LAMMPS start
    warm = start.copy()
    NativeEngine(cfg).run(warm, 20, Collector(se, 10**9, 10**9))
    for threads in (1, 2):
        if threads > numba.config.NUMBA_NUM_THREADS:
            continue
        st = start.copy()
        eng = NativeEngine(cfg, threads=threads)
        t0 = time.perf_counter()
        eng.run(st, steps, Collector(se, 10**9, 10**9))
        wall = time.perf_counter() - t0
        results[f"native_{threads}t"] = {"us": 1e6 * wall / (st.n * steps), "wall_s": wall}
        print(f"native {threads} thread(s): {results[f'native_{threads}t']['us']:.3f} µs/particle-step",
              file=sys.stderr)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for ranks in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            st = start.copy()
            eng = LammpsEngine(cfg, ranks=ranks, workdir=tmp)
            t0 = time.perf_counter()
            eng.run(st, steps, Collector(se, 10**9, 10**9))
            wall = time.perf_counter() - t0
            loop = loop_time(Path(tmp) / "log.lammps")
        results[f"lammps_{ranks}r"] = {"us": 1e6 * loop / (st.n * steps), "us_wall": 1e6 * wall / (st.n * steps),
                                       "wall_s": wall, "loop_s": loop}
        print(f"lammps {ranks} rank(s): {results[f'lammps_{ranks}r']['us']:.3f} µs/particle-step (loop), "
              f"{results[f'lammps_{ranks}r']['us_wall']:.3f} (wall)", file=sys.stderr)
    base = results["lammps_1r"]["us"]
    for v in results.values():
        v["ratio_to_lammps_1r"] = v["us"] / base
    return {"n": start.n, "phi": args.phi, "rate": args.rate, "dt": dt, "steps": steps, "results": results}


def segment_overhead(args) -> dict:
    """In-process LAMMPS: one `run` command for the whole run vs one per sample interval (`pre no post no`)."""
    from densesusp.engines.lammps import LammpsEngine

    dt = DT.get(args.rate, 1e-4)
    cfg = make_config(args.n, args.phi, args.rate, dt)
    cache = Path(args.cache) / f"prep_N{args.n}_phi{args.phi}.npz" if args.cache else None
    start = affine_start(prepared_state(cfg, cache), args.rate)
    out = {}
    for label, segment in (("single run", None), ("run per 10 steps", 10)):
        with tempfile.TemporaryDirectory() as tmp:
            st = start.copy()
            eng = LammpsEngine(cfg, ranks=1, workdir=tmp, segment=segment)
            t0 = time.perf_counter()
            eng.run(st, args.steps, Collector(10, 10**9, 10**9))
            out[label] = 1e6 * (time.perf_counter() - t0) / (st.n * args.steps)
    return out


# ------------------------------------------------------------------------------------------------ statistics
def block_stats(x: np.ndarray, blocks: int) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    m = len(x) // blocks
    means = x[: m * blocks].reshape(blocks, m).mean(axis=1)
    return float(means.mean()), float(means.std(ddof=1) / math.sqrt(blocks))


def sheared(engine_name, cfg, start: State, steps, se, ranks=1):
    from densesusp.engines.lammps import LammpsEngine
    from densesusp.engines.native import NativeEngine

    st = start.copy()
    with tempfile.TemporaryDirectory() as tmp:
        obs = Collector(se, 10**9, 10**9)
        eng = NativeEngine(cfg) if engine_name == "native" else LammpsEngine(cfg, ranks=ranks, workdir=tmp)
        t0 = time.perf_counter()
        eng.run(st, steps, obs)
        wall = time.perf_counter() - t0
    cols = {k: np.array([r[k] for r in obs.rows], dtype=float) for k in obs.rows[0]}
    return cols, wall


def statistics(args) -> list[dict]:
    out = []
    for phi in args.phis:
        base_cfg = make_config(args.n, phi, 1.0, 1e-4, seed=args.seed)
        cache = Path(args.cache) / f"prep_N{args.n}_phi{phi}.npz" if args.cache else None
        state = prepared_state(base_cfg, cache)
        for rate in args.rates:
            dt = DT.get(rate, 1e-4)
            cfg = make_config(args.n, phi, rate, dt, seed=args.seed)
            steps = int(round(args.strain / (rate * dt)))
            se = 10
            start = affine_start(state, rate)
            engines = [("native", 1), ("lammps", 1)] + ([("lammps", 2)] if args.ranks2 else [])
            rec = {"n": state.n, "phi": phi, "rate": rate, "dt": dt, "strain": args.strain, "window": args.window}
            for name, ranks in engines:
                cols, wall = sheared(name, cfg, start, steps, se, ranks)
                sel = (cols["strain"] - start.strain >= args.window[0]) & (cols["strain"] - start.strain
                                                                           <= args.window[1])
                key = name if ranks == 1 else f"{name}_{ranks}r"
                rec[key] = {q: block_stats(cols[q][sel], args.blocks)
                            for q in ("eta_r", "pressure", "temperature", "temperature_rot",
                                      "sigma_xz_lubrication", "sigma_xz_brownian", "sigma_xz_repulsion")}
                rec[key]["wall_s"] = wall
                print(f"phi={phi} rate={rate} {key}: wall {wall:.0f} s, " + ", ".join(
                    f"{q}={v[0]:.4g}±{v[1]:.2g}" for q, v in rec[key].items() if q != "wall_s"), file=sys.stderr,
                    flush=True)
            for other in [k for k in ("lammps", "lammps_2r") if k in rec]:
                rec[f"z_{other}"] = {q: (rec[other][q][0] - rec["native"][q][0])
                                     / math.hypot(rec[other][q][1], rec["native"][q][1])
                                     for q in ("eta_r", "pressure", "temperature")}
            out.append(rec)
            print(json.dumps(rec), flush=True)
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--phi", type=float, default=0.54)
    p.add_argument("--rate", type=float, default=1.0)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--stats", action="store_true")
    p.add_argument("--segments", action="store_true", help="measure the cost of one `run` per sample interval")
    p.add_argument("--phis", type=float, nargs="+", default=[0.45, 0.54])
    p.add_argument("--rates", type=float, nargs="+", default=[1.0, 10.0])
    p.add_argument("--strain", type=float, default=2.0)
    p.add_argument("--window", type=float, nargs=2, default=[0.5, 2.0])
    p.add_argument("--blocks", type=int, default=10)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--ranks2", action="store_true")
    p.add_argument("--cache", default="bench/.cache", help="prepared states are kept here ('' to disable)")
    p.add_argument("--json", default=None, help="write the results here")
    args = p.parse_args(argv)
    if args.stats:
        res = statistics(args)
    elif args.segments:
        res = segment_overhead(args)
        print(json.dumps(res, indent=2))
    else:
        res = performance(args)
        print(json.dumps(res, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
