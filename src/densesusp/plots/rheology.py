"""Rheology plots from a run directory's thermo.csv: the relative viscosity against strain, split by force.

η_r = η/η0 = 1 + σ_xz/(η0 γ̇) (thermo's ``eta_r`` column): the quantity of the sweep's η_r–Pe figure and of the
report's answer. The split shows each force's σ_xz/(η0 γ̇), which add up to η_r − 1. The y-ranges follow the
running means (:func:`robust_ylim`: percentiles, widened), so that instantaneous noise (σ/γ̇ of single samples
can be ±100× the mean) does not flatten the curve that matters; the legend says how much of the instantaneous
curve lies off the axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..rundir import RunDirectory


def robust_ylim(*series, pad: float = 0.3) -> tuple[float, float]:
    """A y-range set by the running means, not by instantaneous noise: the 1st–99th percentiles of the finite
    values of ``series`` (running means), widened by ``pad`` of that span on each side (at least 5 % of the
    largest |value|, or 1 for an all-zero series). The instantaneous curve may leave this range: it is noise."""
    v = np.concatenate([np.asarray(s, dtype=float).ravel() for s in series]) if series else np.zeros(0)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return -1.0, 1.0
    lo, hi = (float(x) for x in np.percentile(v, [1, 99]))
    margin = max(pad * (hi - lo), 0.05 * max(abs(lo), abs(hi)), 1e-12)
    if hi == lo == 0:
        margin = 1.0
    return lo - margin, hi + margin


def plain_log_labels(axis) -> None:
    """Tick labels of a log axis as plain numbers (9, 10, 20, 0.3): matplotlib's default writes 9 × 10⁰ and
    1.0325 × 10¹ when the data span less than a decade. Within a decade the ticks are evenly spaced round numbers
    (MaxNLocator), over more decades the powers of ten; minor ticks stay unlabelled."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator, NullFormatter

    lo, hi = sorted(axis.get_view_interval())
    if lo > 0 and hi / lo < 10:
        axis.set_major_locator(MaxNLocator(nbins=5))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.4g}"))
    axis.set_minor_formatter(NullFormatter())


def legend_outside(ax, **kw):
    """The legend beside the axes (right, top-aligned), never over the data."""
    if not ax.get_legend_handles_labels()[0]:
        return None
    kw.setdefault("fontsize", 8)
    return ax.legend(frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def running_mean(x: np.ndarray, window: int) -> np.ndarray:
    window = max(1, min(window, len(x)))
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = (c[window:] - c[:-window]) / window
    return np.concatenate([np.full(window - 1, np.nan), out])


def plot_viscosity_vs_strain(run_dir: str | Path, out: str | Path | None = None, *, return_figure: bool = False):
    """η_r = 1 + σ_xz/(η0 γ̇) against strain (instantaneous and running mean) and its split by force; returns the
    PNG path (or the open Figure with ``return_figure``)."""
    from .canvas import save, subplots

    run_dir = Path(run_dir)
    data = RunDirectory(run_dir).thermo()
    strain = data["strain"]
    eta = np.asarray(data["eta_r"], dtype=float)
    window = max(1, len(eta) // 50)
    rate = data["rate"] if "rate" in data else _rate(run_dir)  # the controlled or oscillating rate, row by row
    fig, (ax1, ax2) = subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    smooth = running_mean(eta, window)
    lo, hi = robust_ylim(smooth)
    clipped = np.isfinite(eta) & ((eta < lo) | (eta > hi))
    note = f"; {clipped.mean():.0%} off the axis, {np.nanmin(eta):.3g} … {np.nanmax(eta):.3g}" if clipped.any() else ""
    if window > 1:
        ax1.plot(strain, eta, color="0.8", lw=0.6, label=f"instantaneous{note}")
        ax1.plot(strain, smooth, color="C0", lw=2, label=f"running mean ({window} samples)")
    else:  # fewer than 100 samples: no running mean, the samples themselves
        ax1.plot(strain, eta, color="C0", lw=1.5, label=f"each sample ({len(eta)}: too few for a running mean)")
    ax1.set_ylim(lo, hi)
    ax1.set_xlabel("strain γ")
    ax1.set_ylabel("η_r = 1 + σ_xz / (η0 γ̇)")
    ax1.set_title("relative viscosity against strain")
    ax1.legend(frameon=False, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    parts = []
    for k, name in enumerate(("lubrication", "brownian", "repulsion", "contact", "friction", "stresslet", "kinetic")):
        col = f"sigma_xz_{name}"
        if col in data and np.any(data[col] != 0):
            parts.append(running_mean(data[col] / rate, window))
            ax2.plot(strain, parts[-1], label=name, color=f"C{k}")
    if parts:
        ax2.set_ylim(*robust_ylim(*parts))
    ax2.set_xlabel("strain γ")
    ax2.set_ylabel("σ_xz part / (η0 γ̇)  (sum: η_r − 1)")
    ax2.set_title("split by force (running mean)")
    ax2.axhline(0, color="k", lw=0.5)
    if ax2.get_legend_handles_labels()[0]:
        legend_outside(ax2)
    else:  # a thermo.csv without the split by force
        ax2.text(0.5, 0.5, "no split by force in thermo.csv", transform=ax2.transAxes, ha="center", color="0.4")
    if return_figure:
        return fig
    return save(fig, Path(out) if out else run_dir / "viscosity_vs_strain.png", dpi=120)


def _rate(run_dir: Path) -> float:
    return RunDirectory(run_dir).config().shear.rate
