"""The tables of docs/validation.md ("The study at N = 2048") from a finished study sweep.

    PYTHONPATH=src python examples/study_tables.py runs/study [--window 5] [--every 10]
    PYTHONPATH=src python examples/study_tables.py runs/fs16k_g1 --every 10     # one run directory: its table

For each point of the sweep: η (σ_xz/η0γ̇, standard error of 10 block means) and η_nb (without the zero-mean
Brownian virial) in consecutive strain windows, with the kinetic temperature, pressure and — from the trajectory
frames in the window — the ordered fraction (ψ6 > 0.6), the contrast of ρ(z), the number of density peaks and their
spacing (meaningful where the contrast is large), and S_max/N of the last frame in the window (the largest Bragg
peak over N, with the angle of its plane normal from z); frictional
points add contacts, sliding fraction and overlaps (mean, 99th percentile and maximum over the frames' contacts).
Printed as Markdown.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def frame_stats(traj: Path, lo: float, hi: float, stiffness: float, max_frames: int = 6) -> dict:
    """Ordered fraction, layers and (friction) overlaps δ = F_n/k over up to ``max_frames`` frames in [lo, hi]."""
    from densesusp.analysis import DensityProfile, LayerBondOrder, StructureFactor, read_frames
    from densesusp.analysis.frame import gsd_length

    if not traj.exists() or gsd_length(traj) == 0:
        return {}
    frames = [f for f in read_frames(traj, validate=False) if lo <= f.strain <= hi]
    if not frames:
        return {}
    overlaps = [f.normal_force / stiffness for f in frames if f.normal_force is not None and len(f.normal_force)]
    pick = frames[:: max(1, len(frames) // max_frames)]
    dens = [DensityProfile().compute(f) for f in pick]
    spacings = [d.layer_spacing for d in dens if np.isfinite(d.layer_spacing)]
    out = {"ordered": float(np.mean([LayerBondOrder().compute(f).ordered_fraction for f in pick])),
           "layers": float(np.mean([d.n_layers for d in dens])),
           "spacing": float(np.mean(spacings)) if spacings else float("nan"),
           "contrast": float(np.mean([d.contrast for d in dens]))}
    sf = StructureFactor().compute(frames[-1])
    top = sf.peaks(1)[0]
    out.update(crystallinity=sf.crystallinity, tilt=float(np.degrees(np.arccos(min(1.0, abs(top["normal"][2]))))))
    if overlaps:
        o = np.concatenate(overlaps)
        out.update(ov_mean=float(o.mean()), ov_99=float(np.quantile(o, 0.99)), ov_max=float(o.max()))
    return out


def point_table(point: Path, window: float, every: float) -> list[str]:
    from densesusp.analysis.rheology import block_average, with_nonbrownian_viscosity
    from densesusp.config import RunConfig
    from densesusp.io.thermo import read_thermo

    stiffness = RunConfig.load(point / "config.toml").contact_stiffness

    t = with_nonbrownian_viscosity(read_thermo(point / "thermo.csv"))
    info = json.loads((point / "run.json").read_text())
    s0 = float(info.get("start_strain", 0.0))
    strain = t["strain"]
    end = strain[-1]
    edges = list(np.arange(s0, end - 1e-9, every)) + [end]
    friction = "contacts" in t
    head = "| strain | η | η_nb | T | P | ordered | ρ(z) contrast | layers (spacing) | S_max/N (tilt) |" + (
        " contacts | sliding | overlap mean / 99 % / max |" if friction else "")
    lines = [f"**{point.name}**", "", head, "|" + "---|" * (head.count("|") - 1)]
    windows = list(zip(edges[:-1], edges[1:]))
    if end - s0 > window:
        windows.append((end - window, end))  # the steady-state window of the sweep summary, last
    for lo, hi in windows:
        sel = (strain >= lo) & (strain <= hi)
        if sel.sum() < 10:
            continue
        m, e = block_average(t["eta_r"][sel] - 1.0)  # η_r − 1, the tables' η
        mn, en = block_average(t["eta_r_nonbrownian"][sel] - 1.0)
        fs = frame_stats(point / "trajectory.gsd", lo, hi, stiffness)
        row = (f"| {lo:.4g}–{hi:.4g} | {m:.2f} ± {e:.2f} | {mn:.2f} ± {en:.2f} | {np.mean(t['temperature'][sel]):.2f} "
               f"| {np.mean(t['pressure'][sel]):.1f} | {fs.get('ordered', float('nan')):.2f} | "
               f"{fs.get('contrast', float('nan')):.2f} | "
               f"{fs.get('layers', float('nan')):.0f} ({fs.get('spacing', float('nan')):.3f}) | "
               f"{fs.get('crystallinity', float('nan')):.2f} ({fs.get('tilt', float('nan')):.0f}°) |")
        if friction:
            row += (f" {np.mean(t['contacts'][sel]):.0f} | {np.mean(t['sliding_fraction'][sel]):.2f} | "
                    f"{100 * fs.get('ov_mean', np.nan):.2f} / {100 * fs.get('ov_99', np.nan):.2f} / "
                    f"{100 * fs.get('ov_max', np.nan):.2f} % |")
        lines.append(row)
    return lines + [""]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", type=Path, help="a sweep directory (its points/) or one run directory")
    ap.add_argument("--window", type=float, default=5.0, help="steady-state window at the end of each point")
    ap.add_argument("--every", type=float, nargs="+", default=[10.0],
                    help="strain per table row (one value, or one per point in sweep order)")
    args = ap.parse_args(argv)
    # a sweep's points, or one run directory
    points = sorted((args.sweep / "points").iterdir()) if (args.sweep / "points").is_dir() else [args.sweep]
    for k, p in enumerate(points):
        every = args.every[k] if len(args.every) == len(points) else args.every[0]
        print("\n".join(point_table(p, args.window, every)))


if __name__ == "__main__":
    main()
