"""The paper's Fig. 1a (seven rates, frictionless) and Fig. 7c (friction switched on at four rates) at N = 2048:
the table of docs/validation.md and docs/figures/seven_rates_2048.png from the two sweep directories.

    densesusp sweep examples/seven_rates_2048.toml --out runs/seven_rates          # frictionless, resumable
    PYTHONPATH=src python examples/seven_rates.py runs/seven_rates [runs/seven_rates_friction] \\
        --figure docs/figures/seven_rates_2048.png

Per point: η = η_r − 1 (σ_xz/(η0 γ̇) − 1, the tables' η) and η_nb (without the zero-mean Brownian pair virial) over
the steady window of every summary (``analysis.rheology.steady_window``: the last min(5, a third) of the strain the
point travelled), each ± the standard error of 10 block means; the ordered fraction (ψ6 > 0.6 in z-slab layers)
averaged over the trajectory frames in the window (the last frame when none is); with friction the contacts per
particle. A point still running is listed with the strain it has reached ("running"). Printed as Markdown.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np


def point_row(point: Path) -> dict | None:
    from densesusp.analysis import LayerBondOrder, read_frames
    from densesusp.analysis.frame import gsd_length
    from densesusp.analysis.rheology import block_average, steady_window, with_nonbrownian_viscosity
    from densesusp.config import RunConfig
    from densesusp.io.thermo import read_thermo

    if not (point / "thermo.csv").exists():
        return None
    cfg = RunConfig.load(point / "config.toml")
    t = with_nonbrownian_viscosity(read_thermo(point / "thermo.csv"))
    if len(t["strain"]) < 20:
        return None
    info = json.loads((point / "run.json").read_text()) if (point / "run.json").exists() else {}
    s0 = float(info.get("start_strain", 0.0))
    sel = steady_window(t["strain"], s0)
    eta, eta_e = block_average(t["eta_r"][sel] - 1.0)
    nb, nb_e = block_average(t["eta_r_nonbrownian"][sel] - 1.0) if "eta_r_nonbrownian" in t else (math.nan,) * 2
    lo, hi = float(t["strain"][sel][0]), float(t["strain"][-1])
    ordered = math.nan
    traj = point / "trajectory.gsd"
    if traj.exists() and gsd_length(traj):
        frames = list(read_frames(traj, validate=False))
        inside = [f for f in frames if lo <= f.strain <= hi + 1e-9] or frames[-1:]
        ordered = float(np.mean([LayerBondOrder().compute(f).ordered_fraction for f in inside]))
    target = s0 + cfg.shear.strain
    row = {"point": point.name, "rate": cfg.shear.rate, "peclet": 0.75 * math.pi * cfg.shear.rate,
           "friction": cfg.model.friction, "eta": eta, "eta_err": eta_e, "eta_nb": nb, "eta_nb_err": nb_e,
           "window": (lo, hi), "ordered": ordered, "done": hi >= target - 0.01 * max(cfg.shear.strain, 1.0),
           "target": target, "temperature": float(np.mean(t["temperature"][sel])),
           "pressure": float(np.mean(t["pressure"][sel]))}
    if "contacts" in t:
        row["contacts"] = float(np.mean(t["contacts"][sel])) / cfg.system.n_particles
    return row


def figure(rows: list[dict], path: Path) -> None:
    from densesusp.plots.canvas import subplots

    fig, (ax, ax2) = subplots(1, 2, figsize=(10, 4))
    for friction, style in ((False, "o-"), (True, "s--")):
        rs = sorted((r for r in rows if r["friction"] == friction and np.isfinite(r["eta"])), key=lambda r: r["rate"])
        if not rs:
            continue
        pe = [r["peclet"] for r in rs]
        label = "friction (μ = 1)" if friction else "frictionless"
        ax.errorbar(pe, [r["eta"] for r in rs], yerr=[r["eta_err"] for r in rs], fmt=style, capsize=3, label=label)
        ax2.plot(pe, [r["ordered"] for r in rs], style, label=label)
        for r in rs:
            if not r["done"]:
                ax.annotate("running", (r["peclet"], r["eta"]), fontsize=7, textcoords="offset points",
                            xytext=(4, 4))
    for a in (ax, ax2):
        a.set_xscale("log")
        a.set_xlabel("Pe = (3/4)π γ̇")
        a.legend(frameon=False)
    ax.set_yscale("log")
    ax.set_ylabel("η = η_r − 1 (steady window)")
    ax.set_title("N = 2048, φ = 0.54: viscosity (Fig. 1a, 7c)")
    ax2.set_ylabel("ordered fraction (ψ6 > 0.6)")
    ax2.set_ylim(0, 1)
    ax2.set_title("ordered fraction")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweeps", type=Path, nargs="+", help="sweep directories (their points/)")
    ap.add_argument("--figure", type=Path, help="write the two-panel figure here (PNG)")
    args = ap.parse_args(argv)
    rows = []
    for sweep in args.sweeps:
        for point in sorted((sweep / "points").iterdir()):
            row = point_row(point)
            if row:
                rows.append(row)
    rows.sort(key=lambda r: (r["friction"], -r["rate"]))
    print("| γ̇ (Pe) | friction | window (strain) | η | η_nb | ordered | T | P | contacts / particle | state |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        lo, hi = r["window"]
        contacts = f"{r['contacts']:.2f}" if "contacts" in r else "–"
        state = "done" if r["done"] else f"running ({hi:.3g} of {r['target']:.3g})"
        print(f"| {r['rate']:g} ({r['peclet']:.3g}) | {'μ = 1' if r['friction'] else 'no'} | {lo:.4g}–{hi:.4g} | "
              f"{r['eta']:.2f} ± {r['eta_err']:.2f} | {r['eta_nb']:.2f} ± {r['eta_nb_err']:.2f} | {r['ordered']:.2f} | "
              f"{r['temperature']:.2f} | {r['pressure']:.1f} | {contacts} | {state} |")
    if args.figure:
        figure(rows, args.figure)


if __name__ == "__main__":
    main()
