"""Rheology plots from a run directory's thermo.csv: the relative viscosity against strain, split by force.

η_r = η/η0 = 1 + σ_xz/(η0 γ̇) (thermo's ``eta_r`` column): the quantity of the sweep's η_r–Pe figure and of the report's answer. The split shows each force's σ_xz/(η0 γ̇), which
add up to η_r − 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.thermo import read_thermo


def running_mean(x: np.ndarray, window: int) -> np.ndarray:
    window = max(1, min(window, len(x)))
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = (c[window:] - c[:-window]) / window
    return np.concatenate([np.full(window - 1, np.nan), out])


def plot_viscosity_vs_strain(run_dir: str | Path, out: str | Path | None = None, *, return_figure: bool = False):
    """η_r = 1 + σ_xz/(η0 γ̇) against strain (instantaneous and running mean) and its split by force; returns the
    PNG path (or the open Figure with ``return_figure``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    data = read_thermo(run_dir / "thermo.csv")
    strain = data["strain"]
    eta = np.asarray(data["eta_r"], dtype=float)
    window = max(1, len(eta) // 50)
    rate = data["rate"] if "rate" in data else _rate(run_dir)  # the controlled or oscillating rate, row by row
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    ax1.plot(strain, eta, color="0.8", lw=0.6, label="instantaneous")
    ax1.plot(strain, running_mean(eta, window), color="C0", lw=2, label=f"running mean ({window} samples)")
    ax1.set_xlabel("strain γ")
    ax1.set_ylabel("η_r = 1 + σ_xz / (η0 γ̇)")
    ax1.set_title("relative viscosity against strain")
    ax1.legend(frameon=False)
    for k, name in enumerate(("lubrication", "brownian", "repulsion", "contact", "friction", "stresslet", "kinetic")):
        col = f"sigma_xz_{name}"
        if col in data and np.any(data[col] != 0):
            ax2.plot(strain, running_mean(data[col] / rate, window),
                     label=name, color=f"C{k}")
    ax2.set_xlabel("strain γ")
    ax2.set_ylabel("σ_xz part / (η0 γ̇)  (sum: η_r − 1)")
    ax2.set_title("split by force (running mean)")
    ax2.axhline(0, color="k", lw=0.5)
    if ax2.get_legend_handles_labels()[0]:
        ax2.legend(frameon=False, fontsize=8)
    else:  # a thermo.csv without the split by force
        ax2.text(0.5, 0.5, "no split by force in thermo.csv", transform=ax2.transAxes, ha="center", color="0.4")
    if return_figure:
        return fig
    out = Path(out) if out else run_dir / "viscosity_vs_strain.png"
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _rate(run_dir: Path) -> float:
    from ..config import RunConfig

    return RunConfig.load(run_dir / "config.toml").shear.rate
