"""Switch friction on from a sheared frictionless state and measure overlaps, contacts and viscosity.

MODEL.md Protocol 5: start from the sheared frictionless steady state, switch the contact model on, keep shearing.
For each timestep this runs ``densesusp.simulation.run(config, out, from_state=...)`` with ``model.friction = true``
and reports, per strain window, the maximum and mean overlap, the number of contacts, the sliding fraction and the
viscosity split by force. Results go to ``--out/summary.json`` and are quoted in docs/friction.md.

    PYTHONPATH=src python bench/friction_switch.py --from RUN_DIR_OR_CHECKPOINT --rate 10 --strain 1 \\
        --dt 2e-5 1e-5 --out /tmp/friction_switch
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from densesusp import simulation
from densesusp.config import RunConfig
from densesusp.engines.native import SimulationUnstable
from densesusp.io.thermo import read_thermo


def summarise(thermo: dict, start_strain: float, rate: float, windows: int = 4) -> dict:
    strain = thermo["strain"] - start_strain
    edges = np.linspace(0.0, strain.max(), windows + 1)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (strain > lo) & (strain <= hi)
        if not sel.any():
            continue
        row = {"strain_lo": float(lo), "strain_hi": float(hi)}
        row["max_overlap"] = float(thermo["max_overlap"][sel].max())
        for key in ("mean_overlap", "contacts", "sliding_fraction", "eta_r", "temperature"):
            row[key] = float(thermo[key][sel].mean())
        for law in ("lubrication", "brownian", "contact", "friction", "stresslet", "kinetic"):
            row[f"eta_{law}"] = float(thermo[f"sigma_xz_{law}"][sel].mean() / rate)
        rows.append(row)
    return {"windows": rows}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--from", dest="start", required=True, help="run directory, checkpoint or trajectory")
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--strain", type=float, default=1.0)
    ap.add_argument("--dt", type=float, nargs="+", default=[2e-5])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    start = simulation.load_start(args.start)
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"from": str(args.start), "n": start.n, "phi": start.volume_fraction, "start_strain": start.strain,
               "rate": args.rate, "runs": {}}
    for dt in args.dt:
        cfg = RunConfig().replace(system__n_particles=start.n, system__volume_fraction=round(start.volume_fraction, 6),
                                  shear__rate=args.rate, shear__strain=args.strain, model__friction=True,
                                  run__timestep=dt, run__threads=args.threads, run__sample_every=10,
                                  run__trajectory_every=10**9, run__checkpoint_every=10**9, run__progress=False)
        out = args.out / f"dt{dt:g}"
        t0 = time.perf_counter()
        entry = {"dt": dt, "k": cfg.contact_stiffness}
        try:
            simulation.run(cfg, out, start, progress=False, prepare_log=lambda m: None)
            entry["stable"] = True
        except SimulationUnstable as exc:
            entry["stable"] = False
            entry["error"] = str(exc)
        entry["wall_s"] = time.perf_counter() - t0
        if (out / "thermo.csv").exists():
            t = read_thermo(out / "thermo.csv")
            if len(t["step"]):
                entry.update(summarise(t, start.strain, args.rate))
                entry["max_overlap"] = float(t["max_overlap"].max())
                entry["final"] = {k: float(t[k][-1]) for k in ("strain", "contacts", "sliding_fraction",
                                                               "max_overlap", "mean_overlap")}
        summary["runs"][f"{dt:g}"] = entry
        print(json.dumps(entry, indent=1), flush=True)
        (args.out / "summary.json").write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
