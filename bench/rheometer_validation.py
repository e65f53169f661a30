"""The rheometer's validation runs (issue 16; the N = 2048 tables of docs/validation.md, "The rheometer").

    python bench/rheometer_validation.py --list                  # every command, in the order they were run
    python bench/rheometer_validation.py --run NAME [NAME ...]    # run these (one after the other, one thread)
    python bench/rheometer_validation.py --table [NAME ...]       # rate, σ_xz, η, N1, N2, Π of finished runs
    python bench/rheometer_validation.py --normal NAME ...        # N1, N2, Π and their ratios to σ_xz
    python bench/rheometer_validation.py --flow NAME ...          # stress-controlled flow points (rate drift)
    python bench/rheometer_validation.py --oscillatory NAME ...   # G′, G″ by force (densesusp's own analysis)

A NAME may carry a window, ``NAME:LO-HI`` (strain since the run's start). Runs live under ``--root`` (default
runs/rheometer_validation). Each run is ``densesusp run bench/rheometer_validation/base.toml`` (N = 2048,
frictionless, implicit integrator at its defaults, rate 10) with ``--from`` a prepared state (:data:`PREPS`, made
by ``densesusp prepare``) or the end of an earlier run, and the ``--set`` overrides of :data:`RUNS`; a
``shear.stress=STRESS:RUN`` override is replaced by the time-averaged σ_xz of that finished run.

Averages are over a strain window and **weighted by time**: the adaptive implicit step samples every
``sample_every`` steps, not at equal times, and its Δt is shorter in the states with fast close pairs, so a plain
row average over-weights those (the two differ by at most 0.4 % in these runs). ± is the standard error
of 10 contiguous blocks of equal time. Under stress control the block rate is the exact Δγ/Δt of the block
(the strain is the integral of the controlled rate), and η = σ*/(η0 ⟨γ̇⟩).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BASE = HERE / "rheometer_validation" / "base.toml"

# name: (start: "prepXXX" or an earlier run's name, overrides, averaging window (strain since the run's start))
RUNS: dict[str, tuple[str, list[str], tuple[float | None, float | None]]] = {}


def add(name, start, window, *sets):
    RUNS[name] = (start, list(sets), window or (None, None))


# the prepared states: densesusp prepare --out ROOT/NAME --set ... (random start, melt, quench)
PREPS = {f"prep0{p[2:]}": ["system.n_particles=2048", f"system.volume_fraction={p}"]
         for p in ("0.45", "0.54", "0.56", "0.58")}
P45 = "system.volume_fraction=0.45"
P54 = "system.volume_fraction=0.54"
# 1. stress control against rate control (frictionless, implicit). At φ = 0.45 the rate-10 state keeps ordering
# slowly (η 13 → 7.2 over strain 70, not steady): the comparison is made at rate 1, where it stays a steady liquid.
add("r045_g10", "prep045", (5, 30), P45, "shear.strain=30")
add("r045_g10b", "r045_g10", (0, 40), P45, "shear.strain=40")
add("r045_g1", "prep045", (3, 20), P45, "shear.rate=1", "shear.strain=20")
add("s045_g1_from2", "r045_g1", (3, 20), P45, "shear.strain=20", "shear.mode=stress", "shear.rate=2",
    "shear.stress=STRESS:r045_g1")
# φ = 0.54: order at rate 10 (η 40 → 9.4 by strain ~40), then the ordered steady state under both controls
add("r054_g10", "prep054", (40, 60), P54, "shear.strain=60")
add("r054_g10b", "r054_g10", (0, 30), P54, "shear.strain=30")
add("s054_g10_from5", "r054_g10", (5, 30), P54, "shear.strain=30", "shear.mode=stress", "shear.rate=5",
    "shear.stress=STRESS:r054_g10b")
add("s054_g10_verlet", "r054_g10", (1.5, 5), P54, "shear.strain=5", "shear.mode=stress", "shear.rate=5",
    "shear.stress=STRESS:r054_g10b", "run.integrator=verlet", "run.timestep=2e-5", "run.sample_every=50",
    "run.checkpoint_every=50000")
# 2. N1, N2, Π against Pe at φ = 0.54: the sheared amorphous state (strain 1–6, before it orders) at rates 10, 3, 1,
# the ordered state at 10 (r054_g10b); with friction (k = 1e4 γ̇, μ = 1) from the prepared state
add("r054_g3", "prep054", (1, 6), P54, "shear.rate=3", "shear.strain=6")
add("r054_g1", "prep054", (1, 6), P54, "shear.rate=1", "shear.strain=6")
MID = ("run.implicit.drift=midpoint", "run.implicit.dt_max=1e-3")  # required with friction below rate 10
add("f054_g10", "prep054", (5, 8), P54, "model.friction=true", "shear.strain=8")
add("f054_g3", "prep054", (4, 6), P54, "model.friction=true", "shear.rate=3", "shear.strain=6", *MID)
add("f054_g1", "prep054", (4, 5), P54, "model.friction=true", "shear.rate=1", "shear.strain=5", *MID)
# the open small-N question (docs/rheometer.md): φ = 0.30, kT = 0, N = 128, Verlet Δt = 1e-4, both runs from the
# prepared state as in tests/test_rheometer_runs.py, but to strain 6 and from three random starts
SMALL = ("system.n_particles=128", "system.volume_fraction=0.3", "model.brownian=false", "run.integrator=verlet",
         "run.timestep=1e-4", "run.sample_every=10", "shear.rate=1")
for seed in (1, 2, 3):
    PREPS[f"prep128_s{seed}"] = ["system.n_particles=128", "system.volume_fraction=0.3", "prepare.melt_time=0.5",
                                 "prepare.quench_time=0.2", f"system.seed={seed}"]
    add(f"r128_s{seed}", f"prep128_s{seed}", (2, 6), *SMALL, f"system.seed={seed}", "shear.strain=6")
    add(f"s128_s{seed}", f"prep128_s{seed}", (2, 6), *SMALL, f"system.seed={seed}", "shear.strain=6",
        "shear.mode=stress", "shear.rate=2", f"shear.stress=STRESS:r128_s{seed}")
# 3. stress-controlled flow points at φ = 0.56, 0.58 from the prepared amorphous state, capped in steps (a point
# that slows down towards jamming would otherwise take hours to reach a strain); window: the last 2/3 of the strain
CAP = "run.steps=4000"
for phi in ("0.56", "0.58"):
    tag = phi[2:]
    # rate control at 10 for comparison (3 strain units from the same prepared state), without and with friction
    add(f"r0{tag}_g10", f"prep0{tag}", (1, 3), f"system.volume_fraction={phi}", "shear.strain=3")
    add(f"f0{tag}_g10", f"prep0{tag}", (1, 3), f"system.volume_fraction={phi}", "shear.strain=3",
        "model.friction=true")
    for stress, rate in ((100, 1.0), (400, 5.0), (1500, 20.0)):
        add(f"s0{tag}_s{stress}", f"prep0{tag}", None, f"system.volume_fraction={phi}", "shear.mode=stress",
            f"shear.stress={stress}", f"shear.rate={rate}", "shear.strain=1000", CAP)
    for stress, rate in ((100, 0.3), (300, 0.7), (1000, 2.0), (3000, 5.0), (10000, 10.0)):
        add(f"fs0{tag}_s{stress}", f"prep0{tag}", None, f"system.volume_fraction={phi}", "shear.mode=stress",
            f"shear.stress={stress}", f"shear.rate={rate}", "shear.strain=1000", CAP, "model.friction=true",
            "model.contact_stiffness=1e5", *MID)
# 4. oscillatory shear of the nearly Newtonian φ = 0.30 (N = 500, Brownian) at ω = 2, against a steady run at its peak
# rate γ0 ω = 0.4; the implicit step at a fixed Δt = 5e-4 in both (oscillation needs a fixed step)
PREPS["prep030"] = ["system.n_particles=500", "system.volume_fraction=0.3"]
OSC = ("system.n_particles=500", "system.volume_fraction=0.3", "run.implicit.adaptive=false", "run.timestep=5e-4")
add("o030_w2", "prep030", None, *OSC, "shear.mode=oscillatory", "shear.strain_amplitude=0.2", "shear.frequency=2",
    "shear.cycles=8")
add("r030_g04", "prep030", (1, 6), *OSC, "shear.rate=0.4", "shear.strain=6")


def base_cmd(root: Path, name: str) -> list[str]:
    if name in PREPS:
        return ["densesusp", "prepare", "--quiet", "--out", str(root / name)] + \
            [x for s in PREPS[name] for x in ("--set", s)]
    start, sets, _ = RUNS[name]
    src = root / start / ("prepared.gsd" if start.startswith("prep") else "")
    stress_of = None
    out = ["densesusp", "run", str(BASE), "--quiet", "--out", str(root / name), "--from", str(src)]
    for s in sets:
        if "STRESS:" in s:  # the time-averaged σ_xz of a finished rate-controlled run
            key, ref = s.split("=STRESS:")
            stress_of = ref
            s = f"{key}={summary(root, ref)['sigma_xz'][0]:.6g}" if finished(root, ref) else \
                f"{key}=<σ_xz of {ref}>"
        out += ["--set", s]
    return out


def finished(root: Path, name: str) -> bool:
    """Whether the run directory holds a run that reached its end strain."""
    import json

    info, thermo = root / name / "run.json", root / name / "thermo.csv"
    if not (info.is_file() and thermo.is_file()):
        return False
    run = json.loads(info.read_text())
    last = thermo.read_text().rstrip().rsplit("\n", 1)[-1].split(",")
    if run["end_step"] is not None:  # a run of run.steps steps (step is the first column)
        return int(last[0]) >= run["end_step"] - 100
    return float(last[2]) >= run["end_strain"] - 0.05  # the strain column (the last step need not be a sample)


def read(path: Path) -> dict:
    import pandas as pd

    t = pd.read_csv(path)
    return {c: t[c].to_numpy(dtype=float) for c in t.columns}


def blocks(t, lo, hi, n=10):
    """Row indices splitting the rows with strain in [lo, hi] into n blocks of (nearly) equal time."""
    sel = np.flatnonzero((t["strain"] >= lo) & (t["strain"] <= hi))
    time = t["time"][sel]
    edges = np.searchsorted(time, np.linspace(time[0], time[-1], n + 1))
    edges[-1] = len(sel)
    return [sel[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def weighted_ratio(t, num, den, parts):
    """⟨num⟩/⟨den⟩ (time-weighted) and the standard error of the block ratios."""
    dt = np.diff(t["time"], prepend=t["time"][0] - (t["time"][1] - t["time"][0]))
    r = np.array([np.sum(t[num][p] * dt[p]) / np.sum(t[den][p] * dt[p]) for p in parts])
    sel = np.concatenate(parts)
    return float(np.sum(t[num][sel] * dt[sel]) / np.sum(t[den][sel] * dt[sel])), \
        float(np.std(r, ddof=1) / math.sqrt(len(r)))


def weighted(t, col, parts):
    """Time-weighted block means of a column (each row stands for the time since the previous row)."""
    dt = np.diff(t["time"], prepend=t["time"][0] - (t["time"][1] - t["time"][0]))
    m = np.array([np.sum(t[col][p] * dt[p]) / np.sum(dt[p]) for p in parts])
    return float(np.sum([np.sum(t[col][p] * dt[p]) for p in parts]) / np.sum([np.sum(dt[p]) for p in parts])), \
        float(np.std(m, ddof=1) / math.sqrt(len(m)))


def summary(root: Path, name: str) -> dict:
    """Averages of one run; ``name:LO-HI`` overrides its window (strain since the run's start)."""
    name, _, window = name.partition(":")
    _, sets, (lo, hi) = RUNS[name]
    if window:
        lo, hi = map(float, window.split("-"))
    elif (lo, hi) == (None, None):  # the last 2/3 of the run
        pass
    t = read(root / name / "thermo.csv")
    import json

    s0 = json.loads((root / name / "run.json").read_text())["start_strain"]  # a continued run counts the strain on
    if lo is None:
        total = t["strain"][-1] - s0
        lo, hi = total / 3, total
    lo, hi = lo + s0, hi + s0
    t["N1"] = t["sigma_xx"] - t["sigma_zz"]
    t["N2"] = t["sigma_zz"] - t["sigma_yy"]
    t["Pi"] = -(t["sigma_xx"] + t["sigma_yy"] + t["sigma_zz"]) / 3
    parts = blocks(t, lo, hi)
    out = {"window": (float(t["strain"][parts[0][0]] - s0), float(t["strain"][parts[-1][-1]] - s0)),
           "time": float(t["time"][parts[-1][-1]] - t["time"][parts[0][0]])}
    for c in ("sigma_xz", "N1", "N2", "Pi", "temperature", "sigma_xz_repulsion", "sigma_xz_lubrication",
              "sigma_xz_contact", "sigma_xz_friction", "pressure_repulsion", "pressure_contact"):
        if c in t:
            out[c] = weighted(t, c, parts)
    for c in ("N1", "N2", "Pi"):
        out[c + "/sigma"] = weighted_ratio(t, c, "sigma_xz", parts)
    if "contacts" in t:
        out["contacts"] = weighted(t, "contacts", parts)
    # the rate: exact Δγ/Δt per block (the strain integrates the rate), and the plain row mean
    br = []
    for p in parts:
        a = max(p[0] - 1, 0)
        br.append((t["strain"][p[-1]] - t["strain"][a]) / (t["time"][p[-1]] - t["time"][a]))
    a0 = max(parts[0][0] - 1, 0)
    mean_rate = (t["strain"][parts[-1][-1]] - t["strain"][a0]) / (t["time"][parts[-1][-1]] - t["time"][a0])
    out["rate"] = (float(mean_rate), float(np.std(br, ddof=1) / math.sqrt(len(br))))
    out["block_rates"] = [float(b) for b in br]
    sel = np.concatenate(parts)
    out["rate_rows"] = float(np.mean(t["rate"][sel]))
    out["sigma_xz_rows"] = float(np.mean(t["sigma_xz"][sel]))  # unweighted, for the weighting check
    out["rate_rms"] = float(np.std(t["rate"][sel]) / np.mean(t["rate"][sel]))
    out["stress_mode"] = any(s == "shear.mode=stress" for s in sets)
    r, re = out["rate"]
    if out["stress_mode"]:
        target = float(read_config(root / name)["shear"]["stress"])
        out["target"] = target
        out["eta"] = (target / r, target / r * re / r)
    else:
        s, se = out["sigma_xz"]
        out["eta"] = (s / r, se / r)
    return out


def read_config(run_dir: Path) -> dict:
    import tomllib

    return tomllib.loads((run_dir / "config.toml").read_text())


def summaries(root: Path, names):
    """(name, summary) of the finished runs among ``names``."""
    for n in names:
        if finished(root, n.partition(":")[0]):
            yield n, summary(root, n)


def fmt(v, digits=2):
    return f"{v[0]:.{digits}f} ± {v[1]:.{digits}f}"


def normal_table(root: Path, names) -> None:
    """N1, N2, Π and their ratios to σ_xz (the Pe table of docs/validation.md)."""
    print("| run | window | γ̇ (Pe) | η | N1 | N2 | Π | N1/σ_xz | N2/σ_xz | Π/σ_xz | T | contacts |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n, s in summaries(root, names):
        c = f"{s['contacts'][0]:.0f}" if "contacts" in s else "–"
        print(f"| {n} | {s['window'][0]:.1f}–{s['window'][1]:.1f} | {s['rate'][0]:.3g} ({0.75 * math.pi * s['rate'][0]:.3g}) | "
              f"{fmt(s['eta'], 2)} | {fmt(s['N1'], 1)} | {fmt(s['N2'], 1)} | {fmt(s['Pi'], 1)} | {fmt(s['N1/sigma'], 3)} | "
              f"{fmt(s['N2/sigma'], 3)} | {fmt(s['Pi/sigma'], 3)} | {s['temperature'][0]:.2f} | {c} |")


def flow_table(root: Path, names) -> None:
    """Stress-controlled flow points: ⟨γ̇⟩ and η over the window, the rate of its first and last blocks (drift)."""
    print("| run | σ* | strain reached (window) | ⟨γ̇⟩ (Pe) | γ̇ first → last block | η = σ*/⟨γ̇⟩ | N1/σ_xz | N2/σ_xz | "
          "Π/σ_xz | T | contacts |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n, s in summaries(root, names):
        c = f"{s['contacts'][0]:.0f}" if "contacts" in s else "–"
        first, last = s["block_rates"][0], s["block_rates"][-1]
        print(f"| {n} | {s['target']:g} | {s['window'][1]:.2f} ({s['window'][0]:.2f}–{s['window'][1]:.2f}) | "
              f"{fmt(s['rate'], 3)} ({0.75 * math.pi * s['rate'][0]:.3g}) | {first:.3g} → {last:.3g} | "
              f"{fmt(s['eta'], 1)} | {fmt(s['N1/sigma'], 3)} | {fmt(s['N2/sigma'], 3)} | {fmt(s['Pi/sigma'], 3)} | {s['temperature'][0]:.1f} | {c} |")


def oscillatory(root: Path, name: str) -> None:
    """G′, G″, G″/ω (total and without the Brownian virial) and the parts, from densesusp's own analysis."""
    from densesusp.analysis.rheometer import rheometer_summary

    o = rheometer_summary(root / name)["oscillatory"]
    p = o["parts"]
    print(f"{name}: cycles used {o['cycles_used']} of {o['cycles_total']}, γ0 = {o['strain_amplitude']:.4f}, "
          f"ω = {o['frequency']:g}")
    print(f"  G''/ω = {fmt((o['dynamic_viscosity']['mean'], o['dynamic_viscosity']['sem']), 3)}, "
          f"G' = {fmt((o['G1_storage']['mean'], o['G1_storage']['sem']), 3)}, "
          f"I3/I1 = {fmt((o['I3_over_I1']['mean'], o['I3_over_I1']['sem']), 3)}")
    for k, v in p.items():
        print(f"  {k}: G''/ω = {v['G1_loss']['mean'] / o['frequency']:.3f} ± {v['G1_loss']['sem'] / o['frequency']:.3f}, "
              f"G' = {fmt((v['G1_storage']['mean'], v['G1_storage']['sem']), 3)}")


def table(root: Path, names) -> None:
    print("| run | window (strain) | ⟨γ̇⟩ | row mean γ̇ | rms γ̇/⟨γ̇⟩ | ⟨σ_xz⟩ (target) | η | N1 | N2 | Π | T |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n, s in summaries(root, names):
        tgt = f" ({s['target']:.4g})" if s["stress_mode"] else ""
        print(f"| {n} | {s['window'][0]:.1f}–{s['window'][1]:.1f} | {fmt(s['rate'], 4)} | {s['rate_rows']:.4f} | "
              f"{s['rate_rms']:.3f} | {fmt(s['sigma_xz'])}{tgt} | {fmt(s['eta'], 3)} | {fmt(s['N1'])} | "
              f"{fmt(s['N2'])} | {fmt(s['Pi'])} | {s['temperature'][0]:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("runs/rheometer_validation"), help="where the runs live")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--run", nargs="+", default=[])
    ap.add_argument("--table", nargs="*")
    ap.add_argument("--normal", nargs="*", help="the N1, N2, Π table of these runs")
    ap.add_argument("--flow", nargs="*", help="the stress-controlled flow-point table of these runs")
    ap.add_argument("--oscillatory", nargs="*", help="G', G'' of these oscillatory runs")
    a = ap.parse_args()
    if a.list:
        for n in list(PREPS) + list(RUNS):
            print(" ".join(base_cmd(a.root, n)))
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    for n in a.run:
        cmd = base_cmd(a.root, n)
        print(" ".join(cmd), flush=True)
        exe = Path(sys.executable).with_name("densesusp")
        subprocess.run(["nice", "-n", "10", str(exe)] + cmd[1:], check=True, env=env)
    for n in a.oscillatory or []:
        oscillatory(a.root, n)
    if a.flow is not None:
        flow_table(a.root, a.flow)
    if a.normal is not None:
        normal_table(a.root, a.normal)
    if a.table is not None:
        table(a.root, a.table or list(RUNS))


if __name__ == "__main__":
    main()
