"""The top-1 % per-particle σ_xz against Δt: is the paper's σ_t = 15,000 kT a matter of its timestep?

The instantaneous σ^i_xz includes the Brownian pair virial, whose variance grows as 1/Δt (shared/MODEL.md,
Observables), so its upper quantiles depend on the run's Δt while the mean (the viscosity) does not. This script
shears one ordered state with velocity Verlet at several Δt for the same small strain (0.1: the velocities of the
start relax in its first half), writes frames, and reports per Δt the 99th percentile of σ^i_xz, of its
non-Brownian part and of the Brownian part alone, and the fraction of particles above 15,000 — the numbers in
docs/validation.md ("The paper's size", the stress threshold).

    PYTHONPATH=src python bench/stress_threshold_dt.py --from runs/r2048_g10/trajectory.gsd --out runs/sigma_dt \
        --dt 4e-5 2e-5 1e-5 5e-6 2.5e-6 1e-6 5e-7 --strain 0.1 --frames 10

The start is the last frame of ``--from`` (an ordered γ̇ = 10 state); each Δt runs in OUT/dt_<Δt>.

``--predict FRICTIONLESS_RUN FRICTION_RUN --ref-dt 2e-5 --from-strain 66`` runs nothing: it pools the frames of two
Verlet runs at the same Δt and rescales only their Brownian part by √(Δt_ref/Δt) (the rest does not depend on Δt:
the table above) to predict, at each ``--dt``, the frictionless top-1 % threshold and the friction run's fraction
above 15,000 — whether one Δt gives both of the paper's numbers (1 % and ≈ 35 %).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import densesusp as ds
from densesusp.analysis.frame import gsd_length, read_frames
from densesusp.io.gsd import read_state

PAPER_SIGMA_T = 15000.0


def run_one(start, dt: float, strain: float, rate: float, out: Path, frames: int) -> dict:
    steps = int(round(strain / (rate * dt)))
    every = max(1, steps // frames)
    cfg = ds.RunConfig.from_dict({
        "system": {"n_particles": start.n, "volume_fraction": start.volume_fraction, "seed": 1},
        "shear": {"rate": rate, "strain": 0.0},
        "run": {"engine": "native", "integrator": "verlet", "timestep": dt, "steps": steps,
                "sample_every": every, "trajectory_every": every, "checkpoint_every": steps,
                "threads": 1, "frame_contents": "full"},
    })
    ds.run(cfg, out, from_state=start)
    # the second half of the frames: the velocities of the start (another integrator's) have relaxed
    total, brownian = pooled(out / "trajectory.gsd", None)
    rest = total - brownian
    return {"dt": dt, "steps": steps, "frames": len(total) // start.n,
            "p99": float(np.percentile(total, 99)), "p99_without_brownian": float(np.percentile(rest, 99)),
            "p99_brownian": float(np.percentile(brownian, 99)), "std_brownian": float(brownian.std()),
            "mean": float(total.mean()), "fraction_above_15000": float(np.mean(total > PAPER_SIGMA_T))}


def pooled(trajectory: Path, from_strain: float | None) -> tuple[np.ndarray, np.ndarray]:
    """σ^i_xz and its Brownian part over the frames at strain >= from_strain (None: the second half)."""
    start = 1 + gsd_length(trajectory) // 2 if from_strain is None else 0
    total, brownian = [], []
    for f in read_frames(trajectory, start):
        if from_strain is None or f.strain >= from_strain:
            total.append(f.sigma_xz)
            brownian.append(f.stress_xz_parts["brownian"])
    return np.concatenate(total), np.concatenate(brownian)


def predict(frictionless: Path, friction: Path, ref_dt: float, dts, from_strain: float) -> list[dict]:
    fv, fb = pooled(frictionless / "trajectory.gsd", None)
    cv, cb = pooled(friction / "trajectory.gsd", from_strain)
    rows = []
    print(f"{'dt':>9} {'frictionless p99':>17} {'> 15000':>8} {'friction > 15000':>17} {'friction median':>16}")
    for dt in dts:
        k = np.sqrt(ref_dt / dt)
        f, c = fv + (k - 1) * fb, cv + (k - 1) * cb
        r = {"dt": dt, "frictionless_p99": float(np.percentile(f, 99)),
             "frictionless_above_15000": float(np.mean(f > PAPER_SIGMA_T)),
             "friction_above_15000": float(np.mean(c > PAPER_SIGMA_T)), "friction_median": float(np.median(c))}
        rows.append(r)
        print(f"{dt:9.2g} {r['frictionless_p99']:17.0f} {r['frictionless_above_15000']:8.4f} "
              f"{r['friction_above_15000']:17.3f} {r['friction_median']:16.0f}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="start", help="trajectory whose last frame is the start")
    ap.add_argument("--out", required=True, help="directory for the runs and results.json")
    ap.add_argument("--dt", type=float, nargs="+", default=[4e-5, 2e-5, 1e-5, 5e-6, 2.5e-6, 1e-6, 5e-7])
    ap.add_argument("--strain", type=float, default=0.1, help="strain sheared at each Δt (default 0.1)")
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--frames", type=int, default=10,
                    help="frames per Δt; the second half is pooled into the percentiles")
    ap.add_argument("--predict", nargs=2, type=Path, metavar=("FRICTIONLESS_RUN", "FRICTION_RUN"),
                    help="rescale two Verlet runs' Brownian parts instead of running (see above)")
    ap.add_argument("--ref-dt", type=float, default=2e-5, help="the Δt of the --predict runs")
    ap.add_argument("--from-strain", type=float, default=0.0, help="the friction run's frames pooled from here")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.predict:
        rows = predict(*args.predict, args.ref_dt, args.dt, args.from_strain)
        (out / "prediction.json").write_text(json.dumps(rows, indent=1))
        return
    if not args.start:
        ap.error("--from is needed (or --predict)")
    start = read_state(args.start)
    rows = []
    print(f"{'dt':>9} {'p99':>8} {'p99 w/o B':>10} {'p99 B':>8} {'std B':>8} {'mean':>7} {'>15000':>8}")
    for dt in args.dt:
        r = run_one(start, dt, args.strain, args.rate, out / f"dt_{dt:g}", args.frames)
        rows.append(r)
        print(f"{dt:9.2g} {r['p99']:8.0f} {r['p99_without_brownian']:10.0f} {r['p99_brownian']:8.0f} "
              f"{r['std_brownian']:8.0f} {r['mean']:7.1f} {r['fraction_above_15000']:8.4f}", flush=True)
    (out / "results.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    try:
        main()
    except ds.DensesuspError as exc:  # a missing or unreadable trajectory, a bad value: one line
        raise SystemExit(f"stress_threshold_dt.py: {exc}") from None
