"""η against the ordered fraction, frame by frame, for runs of any size, rate and engine: the paper's link.

    PYTHONPATH=src python examples/viscosity_vs_order.py runs/fs2048_g1 runs/fs16k_g1 runs/paper_size \\
        --png docs/figures/viscosity_vs_order.png

The paper ties the fall of the viscosity to the growth of ordered domains. For every trajectory frame of each run
directory: the ordered fraction f6 (ψ6 > 0.6 in its layer, :class:`~densesusp.analysis.LayerBondOrder`) and
η = σ_xz/(η0 γ̇) of thermo.csv averaged over the strain window [γ − w, γ + w] around the frame (weighted by the
time each sample stands for, since the implicit step's Δt varies; w = ``--half-width``, 1 by default, so the
Brownian noise of single samples averages out). If the order sets the viscosity, runs of different N at one rate
fall on one curve η(f6) whatever strain they reach it at. Prints a Markdown table (one row per frame, or with
``--at`` the η where each run first reaches the given f6, linear between frames) and, with ``--png``, draws η
against f6 with one series per run.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import numpy as np


def window_mean(strain: np.ndarray, time: np.ndarray, value: np.ndarray, lo: float, hi: float) -> float:
    """Time-weighted mean of ``value`` over lo ≤ strain ≤ hi (nan when the window holds no sample)."""
    sel = (strain >= lo) & (strain <= hi)
    if not sel.any():
        return float("nan")
    return float(np.average(value[sel], weights=np.gradient(time)[sel]))


def eta_at_order(rows: np.ndarray, level: float) -> float:
    """η where the ordered fraction first reaches ``level``, linear between the two frames around it (nan if never)."""
    strain, f6, eta = rows.T
    above = np.flatnonzero(f6 >= level)
    if not len(above):
        return float("nan")
    i = above[0]
    if i == 0:
        return float(eta[0]) if f6[0] == level else float("nan")
    w = (level - f6[i - 1]) / (f6[i] - f6[i - 1])
    return float(eta[i - 1] + w * (eta[i] - eta[i - 1]))


def run_series(run: Path, cfg: dict, half_width: float, every: int = 1) -> dict:
    """The label and the per-frame (strain, f6, η) of one run directory (``cfg``: its config.toml, parsed)."""
    from densesusp.analysis import LayerBondOrder, read_frames
    from densesusp.io.thermo import read_thermo

    thermo = read_thermo(run / "thermo.csv")
    rows = []
    for frame in read_frames(run / "trajectory.gsd", stride=every, validate=False):
        eta = window_mean(thermo["strain"], thermo["time"], thermo["eta_r"] - 1.0,
                          frame.strain - half_width, frame.strain + half_width)
        rows.append((frame.strain, LayerBondOrder().compute(frame).ordered_fraction, eta))
    engine = {"lammps": "LAMMPS"}.get(cfg["run"]["engine"], cfg["run"]["engine"])
    integrator = "implicit" if cfg["run"].get("integrator", "verlet") == "implicit" else "Verlet"
    label = f"N = {cfg['system']['n_particles']:,}, γ̇ = {cfg['shear']['rate']:g} ({engine}, {integrator})"
    return {"name": run.name, "label": label, "rows": np.array(rows, dtype=float).reshape(-1, 3)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="run directories (thermo.csv, config.toml, trajectory.gsd)")
    ap.add_argument("--half-width", type=float, default=1.0, help="η is averaged over the frame's strain ± this")
    ap.add_argument("--every", type=int, default=1, help="use every k-th frame")
    ap.add_argument("--at", type=float, nargs="+", default=None, metavar="F6",
                    help="instead of every frame, a table of η where each run first reaches these ordered fractions")
    ap.add_argument("--png", type=Path, default=None, help="draw η against the ordered fraction here")
    a = ap.parse_args(argv)
    if a.every < 1:
        ap.error(f"--every must be a whole number >= 1 (every k-th frame), got {a.every}")
    if not a.half_width > 0:
        ap.error(f"--half-width must be > 0 (strain units around each frame), got {a.half_width:g}")
    if a.at and not all(0 < level <= 1 for level in a.at):
        ap.error(f"--at takes ordered fractions in (0, 1], got {' '.join(f'{x:g}' for x in a.at)}")
    configs = []
    for run in a.runs:
        for name in ("config.toml", "thermo.csv", "trajectory.gsd"):
            if not (run / name).is_file():
                ap.error(f"run directory {str(run)!r} has no {name}")
        try:
            configs.append(tomllib.loads((run / "config.toml").read_text()))
        except tomllib.TOMLDecodeError as err:
            ap.error(f"{str(run / 'config.toml')!r} is not valid TOML ({err}); give a densesusp run directory")
    series = [run_series(run, cfg, a.half_width, a.every) for run, cfg in zip(a.runs, configs)]
    if a.at:
        print("| run | " + " | ".join(f"η at f6 = {level:g}" for level in a.at) + " | f6 reached |")
        print("|---|" + "---|" * (len(a.at) + 1))
        for s in series:
            cells = [f"{eta_at_order(s['rows'], level):.1f}" for level in a.at]
            print(f"| {s['label']} | " + " | ".join(c.replace("nan", "—") for c in cells)
                  + f" | {s['rows'][-1, 1]:.2f} |")
    else:
        print("| run | strain | ordered fraction | η (strain ± %g) |" % a.half_width)
        print("|---|---|---|---|")
        for s in series:
            for strain, f6, eta in s["rows"]:
                print(f"| {s['name']} | {strain:.1f} | {f6:.3f} | {eta:.2f} |")
    if a.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for s, marker in zip(series, "osD^vp<>"):
            strain, f6, eta = s["rows"].T
            ax.plot(f6, eta, marker=marker, ms=4, lw=0.8, label=s["label"])
        ax.set_xlabel(r"ordered fraction ($\psi_6 > 0.6$)")
        ax.set_ylabel(r"$\eta / \eta_0$ (strain window around the frame)")
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8)
        fig.tight_layout()
        a.png.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(a.png, dpi=120)


if __name__ == "__main__":
    main()
