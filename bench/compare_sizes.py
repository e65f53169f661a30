"""η against strain of runs at different N, side by side: windowed means with block errors, and one figure.

    PYTHONPATH=src python bench/compare_sizes.py runs/r2048_g10 runs/paper_size --windows 0-10 10-20 20-40 40-60 \\
        --png docs/figures/viscosity_by_size.png

For each run directory (thermo.csv): N, engine and integrator, the strain reached, and η = σ_xz/(η0 γ̇) averaged
over each strain window (weighted by the time each sample stands for, since the implicit step's Δt varies) with the
standard error of 5 block means; a Markdown table for docs/validation.md. The figure overlays η(strain), smoothed
over 0.5 strain units.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import numpy as np


def windowed(strain, time, value, lo, hi, blocks=5):
    """Time-weighted mean of ``value`` over lo ≤ strain < hi and the standard error of ``blocks`` block means."""
    sel = (strain >= lo) & (strain < hi)
    if sel.sum() < 2 * blocks:
        return None
    w = np.gradient(time)[sel]
    v = value[sel]
    means = [np.average(b, weights=c) for b, c in zip(np.array_split(v, blocks), np.array_split(w, blocks))]
    return float(np.average(v, weights=w)), float(np.std(means, ddof=1) / np.sqrt(blocks))


def main(argv=None):
    from densesusp.io.thermo import read_thermo

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--windows", nargs="+", default=["0-10", "10-20", "20-40", "40-60"])
    ap.add_argument("--png", type=Path, default=None)
    ap.add_argument("--title", default=None, help="the figure's title (e.g. the rate)")
    a = ap.parse_args(argv)
    windows = [tuple(float(x) for x in w.split("-")) for w in a.windows]
    print("| run | N | engine | strain reached | " + " | ".join(f"η, {lo:g}–{hi:g}" for lo, hi in windows) + " |")
    print("|---|---|---|---|" + "---|" * len(windows))
    curves = []
    for run in a.runs:
        t = read_thermo(run / "thermo.csv")
        cfg = tomllib.loads((run / "config.toml").read_text())
        n = cfg["system"]["n_particles"]
        implicit = cfg["run"].get("integrator", "verlet") == "implicit"
        how = f"{cfg['run']['engine']}, " + ("implicit" if implicit else "Verlet")
        cells = []
        for lo, hi in windows:
            r = windowed(t["strain"], t["time"], t["eta_r"] - 1.0, lo, hi) if t["strain"][-1] >= hi - 0.5 else None
            cells.append(f"{r[0]:.2f} ± {r[1]:.2f}" if r else "—")
        print(f"| {run.name} | {n:,} | {how} | {t['strain'][-1]:.1f} | " + " | ".join(cells) + " |")
        curves.append((f"N = {n:,} ({how})", t["strain"], t["eta_r"] - 1.0))  # η_r − 1, as quoted
    if a.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for label, s, v in curves:
            k = max(1, int(0.5 / max(np.median(np.diff(s)), 1e-9)))
            smooth = np.convolve(v, np.ones(k) / k, mode="valid")
            ax.plot(s[k - 1:], smooth, label=label)
        ax.set_xlabel("strain")
        ax.set_ylabel(r"$\eta / \eta_0$")
        ax.set_ylim(bottom=0)
        if a.title:
            ax.set_title(a.title)
        ax.legend()
        fig.tight_layout()
        a.png.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(a.png, dpi=120)


if __name__ == "__main__":
    main()
