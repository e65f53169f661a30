"""Does a larger implicit Δt_max hold at low Péclet? P, η_r and contacts at dt_max against dt_max / 4.

    densesusp prepare --set system.n_particles=500 --set system.volume_fraction=0.54 --out PREP
    python bench/dt_max_low_pe.py --from PREP/prepared.gsd --out RUNS --rate 0.1 --transient 0.1 --window 2 \
        --seeds 1 2 3 4 5 6 7 8 9 10 --pairs 4e-3:1e-3
    python bench/dt_max_low_pe.py --from PREP/prepared.gsd --out RUNS --rate 0.01 --transient 0.01 --window 0.4 \
        --seeds 1 2 3 4 5 6 --pairs 4e-3:1e-3
    python bench/dt_max_low_pe.py --from PREP/prepared.gsd --out RUNS --rate 0.1 --transient 0.1 --window 1 \
        --friction --seeds 1 2 --pairs 4e-3:1e-3 1e-3:2.5e-4

From one prepared amorphous state (``densesusp prepare``), a common transient (implicit, defaults, ``--transient``
strain units at ``--rate``) is run once; from its end state each Δt_max of ``--pairs`` (``LARGE:SMALL``, the small
one four times smaller) runs the adaptive implicit integrator over the same strain window ``--window``. The
integrator's other settings are the defaults (``[run.implicit] drift = "none"`` frictionless); ``--friction``
switches the frictional contacts on at the start of the window and uses ``drift = "midpoint"``, the only drift
``RunConfig`` accepts there at Δt ≤ 1e-3 (a larger dt_max is refused by the configuration: the script reports the
refusal). Printed: a Markdown table per run — steps, mean Δt, CG iterations, P, P without the Brownian virial
(P_nb), η_r, η_r without the Brownian virial (η_nb), the repulsion and lubrication pressures, contacts, kinetic T
(means over the window, standard errors of 10 block means), wall time — and, per pair, the relative differences
and their combined errors (z), per seed and (more than one seed) the mean ± standard error of the per-seed
differences, whose scatter the block errors of one run do not contain.
One run at a time, in this process; ``--threads`` numba threads (1 by default). Runs live in ``RUNS`` by rate,
Δt_max, friction and seed (not by window): a second call with a longer ``--window`` extends them (the run
directory's extension), a shorter one summarises the first part; ``--seeds`` change the Brownian noise only (the
start state and the transient are shared). The measurement and its reading: docs/implicit.md, "The step at low
Péclet".
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def make_config(rate, strain, dt_max, friction, seed, threads):
    from densesusp.config import RunConfig

    over = {"system.seed": seed, "shear.rate": rate, "shear.strain": strain, "run.integrator": "implicit",
            "run.steps": 0, "run.timestep": dt_max, "run.sample_every": 10,
            "run.trajectory_every": 10**9, "run.checkpoint_every": 10**9, "run.threads": threads,
            "run.progress": False, "run.implicit.dt_max": dt_max}
    if friction:
        over.update({"model.friction": True, "run.implicit.drift": "midpoint"})
    return RunConfig().replace(over)


def run_one(rate, strain, dt_max, friction, start, out, seed, threads):
    """One implicit run of ``strain`` from ``start`` into ``out``; (wall seconds, None) or (None, refusal)."""
    from densesusp.config import ConfigError
    from densesusp import simulation

    try:
        cfg = make_config(rate, strain, dt_max, friction, seed, threads)
        cfg.check_runnable()
    except ConfigError as e:
        return None, str(e)
    t0 = time.perf_counter()
    simulation.run(cfg, out, from_state=start, progress=False, prepare_log=lambda *a: None)
    return time.perf_counter() - t0, None


def summarise(out, start, window, skip):
    from densesusp.analysis.rheology import block_average, with_nonbrownian_viscosity
    from densesusp.io.thermo import read_thermo

    t = with_nonbrownian_viscosity(read_thermo(Path(out) / "thermo.csv"))
    s = t["strain"] - start
    keep = (s >= skip) & (s <= window + 1e-9)  # a run extended beyond --window is cut to it
    t = {k: v[keep] for k, v in t.items()}
    row = {"P_repulsion": block_average(t["pressure_repulsion"], 10),
           "P_lubrication": block_average(t["pressure_lubrication"], 10), "rows": len(t["step"]), "steps": int(t["step"][-1] - t["step"][0]) + 10,
           "dt": float(np.mean(t["dt"])), "cg": float(np.mean(t["cg_iterations"])) if "cg_iterations" in t else
           float("nan"), "T": float(np.mean(t["temperature"]))}
    cols = {"P": t["pressure"], "P_nb": t["pressure"] - t["pressure_brownian"], "eta": t["eta_r"],
            "eta_nb": t["eta_r_nonbrownian"]}
    if "contacts" in t:  # the network builds over the first strain units: also its mean over each fifth
        cols["contacts"] = t["contacts"]
        row["contacts_by_fifth"] = [float(np.mean(c)) for c in np.array_split(t["contacts"], 5)]
    for k, v in cols.items():
        row[k] = block_average(v, 10)
    return row


def fmt(m, e):
    return f"{m:.4g} ± {e:.2g}"


def run_seed(a, seed, start, base):
    """The runs of one seed: {dt_max: summary or {"refused": message}}."""
    tag = ("friction" if a.friction else "frictionless") + (f"_seed{seed}" if seed != 1 else "")
    results = {}
    for dt in dict.fromkeys(float(x) for pair in a.pairs for x in pair.split(":")):
        out = base / f"{tag}_rate{a.rate:g}_dtmax{dt:g}"  # a longer --window extends it
        wall, refused = run_one(a.rate, a.window, dt, a.friction, start, out, seed, a.threads)
        if refused:
            results[dt] = {"refused": refused}
            print(f"seed {seed}, dt_max {dt:g}: refused: {refused}", flush=True)
            continue
        wall_file = out / "wall_s.txt"  # summed over the calls that made and extended the run
        wall += float(wall_file.read_text()) if wall_file.exists() else 0.0
        wall_file.write_text(f"{wall}")
        results[dt] = summarise(out, a.transient, a.window, a.skip) | {"wall": wall}
        print(f"seed {seed}, dt_max {dt:g}: {json.dumps(results[dt])}", flush=True)
    return results


def difference(rb, rs, k):
    """(relative difference in %, z with the block errors) of quantity k between two runs' summaries."""
    (mb, eb), (ms, es) = rb[k], rs[k]
    if ms == 0:  # e.g. the repulsion with friction (the frictional model has none)
        return float("nan"), float("nan")
    return 100 * (mb - ms) / ms, (mb - ms) / np.hypot(eb, es)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from", dest="start", required=True, help="prepared state (prepared.gsd)")
    ap.add_argument("--out", required=True, help="directory for the runs (one sub-directory each)")
    ap.add_argument("--rate", type=float, default=0.1)
    ap.add_argument("--transient", type=float, default=0.05, help="common transient strain (implicit, defaults)")
    ap.add_argument("--window", type=float, default=0.5, help="strain window of each compared run")
    ap.add_argument("--pairs", nargs="+", default=["4e-3:1e-3"], help="LARGE:SMALL dt_max pairs")
    ap.add_argument("--friction", action="store_true", help="friction on in the window (drift = midpoint)")
    ap.add_argument("--skip", type=float, default=0.0, help="strain at the start of the window left out of the means")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1], help="Brownian seeds (the same start state)")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    base = Path(a.out)
    base.mkdir(parents=True, exist_ok=True)
    tr = base / f"transient_rate{a.rate:g}_strain{a.transient:g}"
    if not (tr / "checkpoint.npz").exists():
        wall, _ = run_one(a.rate, a.transient, 1e-3, False, a.start, tr, a.seeds[0], a.threads)
        print(f"transient: {tr} ({wall:.0f} s)", flush=True)
    start = tr / "checkpoint.npz"
    results = {seed: run_seed(a, seed, start, base) for seed in a.seeds}
    keys = ["P", "P_nb", "eta", "eta_nb", "P_repulsion", "P_lubrication"] + (["contacts"] if a.friction else [])
    print(f"\nγ̇ = {a.rate:g}, {'friction' if a.friction else 'frictionless'}, window: strain "
          f"{a.transient + a.skip:g}–{a.transient + a.window:g} (after a common implicit transient of {a.transient:g})\n")
    print("| seed | dt_max | steps | mean Δt | CG its | " + " | ".join(keys) + " | kinetic T | wall s |")
    print("|---" * (len(keys) + 7) + "|")
    for seed, res in results.items():
        for dt, r in res.items():
            if "refused" in r:
                print(f"| {seed} | {dt:g} | refused by RunConfig |" + " |" * (len(keys) + 4))
                continue
            print(f"| {seed} | {dt:g} | {r['steps']} | {r['dt']:.3g} | {r['cg']:.1f} | "
                  + " | ".join(fmt(*r[k]) for k in keys) + f" | {r['T']:.3f} | {r['wall']:.0f} |")
    print()
    for seed, res in results.items():
        for dt, r in res.items():
            if "contacts_by_fifth" in r:
                print(f"seed {seed}, dt_max {dt:g}: contacts per fifth of the window "
                      + ", ".join(f"{c:.0f}" for c in r["contacts_by_fifth"]))
    for pair in a.pairs:
        big, small = (float(x) for x in pair.split(":"))
        both = [res for res in results.values() if "refused" not in res[big] and "refused" not in res[small]]
        for seed, res in results.items():
            if res in both:
                print(f"seed {seed}, dt_max {big:g} vs {small:g}: " + ", ".join(
                    f"{k} {d:+.1f} % (z = {z:+.1f})" for k, (d, z) in ((k, difference(res[big], res[small], k))
                                                                       for k in keys)))
        if len(both) > 1:  # the scatter over seeds, which the block errors of one run do not contain
            for dt in (big, small):
                means = {k: np.array([np.ravel(res[dt][k])[0] for res in both]) for k in keys + ["dt", "cg", "T", "wall"]}
                print(f"over {len(both)} seeds, dt_max {dt:g} (mean ± standard error over the seeds): " + ", ".join(
                    f"{k} {v.mean():.4g} ± {v.std(ddof=1) / np.sqrt(len(v)):.2g}" for k, v in means.items()))
            parts = []
            for k in keys:
                d = np.array([difference(res[big], res[small], k)[0] for res in both])
                parts.append(f"{k} {d.mean():+.1f} ± {d.std(ddof=1) / np.sqrt(len(d)):.1f} % (sd {d.std(ddof=1):.1f})")
            print(f"over {len(both)} seeds, dt_max {big:g} vs {small:g} (mean ± standard error of the "
                  "per-seed differences): " + ", ".join(parts))
    tag = "friction" if a.friction else "frictionless"
    (base / f"summary_{tag}_rate{a.rate:g}_win{a.window:g}_skip{a.skip:g}.json").write_text(
        json.dumps({str(seed): {str(k): v for k, v in res.items()} for seed, res in results.items()}, indent=1))


if __name__ == "__main__":
    main()
