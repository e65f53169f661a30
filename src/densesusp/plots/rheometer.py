"""Rheometer figures from a run directory: what each shear mode answers, drawn against its own clock.

- :func:`lissajous`: σ_xz against γ (elastic Lissajous: a line for a solid, an ellipse whose area is the
  dissipated work π γ0² G″ per cycle) and against γ̇ (viscous Lissajous: a line for a Newtonian liquid), for
  the last cycles of an oscillatory run, with the first-harmonic fit σ_m + G′ (γ − γ_m) + (G″/ω) γ̇ of the analysis
  (analysis/rheometer.py) drawn over the samples; distortions from that ellipse are the higher harmonics.
- :func:`oscillation_series`: an oscillatory run against cycles (t − t0)/T (its strain goes back and forth, so
  nothing of it is drawn against strain): γ and γ̇/ω, σ_xz with the fit over the analysed cycles, and G′, G″ of
  each cycle with their means ± standard errors.
- :func:`controlled_rate`: a stress-controlled run: the controlled rate γ̇ against strain with ⟨γ̇⟩ ± its standard
  error over the window the analysis averages, and σ_xz against the held σ*.
- :func:`normal_stresses`: N1 = σ_xx − σ_zz, N2 = σ_zz − σ_yy and Π = −tr σ/3 against strain (against cycles when
  oscillating), running means.
- :func:`rheometer_figures`: those that apply to the run, as {name: PNG path} for the report.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .canvas import save, subplots
from .rheology import legend_outside, robust_ylim, running_mean

LISSAJOUS_CYCLES = 3


def _save(fig, out):
    return fig if out is None else save(fig, Path(out), dpi=120)


def _rate(thermo) -> np.ndarray:
    t = np.asarray(thermo["time"], dtype=float)
    return np.asarray(thermo["rate"], dtype=float) if "rate" in thermo else np.gradient(
        np.asarray(thermo["strain"], dtype=float), t)


def first_harmonic_fit(moduli: dict, strain, rate) -> np.ndarray:
    """σ_m + G′ (γ − γ_m) + (G″/ω) γ̇: the n = 1 part of the analysis's fit (γ − γ_m = γ0 sin θ, γ̇ = γ0 ω cos θ)."""
    g1, g2 = moduli["G1_storage"]["mean"], moduli["G1_loss"]["mean"]
    return (moduli["mean_stress"]["mean"] + g1 * (np.asarray(strain, dtype=float) - moduli["strain_mean"])
            + g2 / moduli["frequency"] * np.asarray(rate, dtype=float))


def lissajous(thermo: dict, frequency: float, out: str | Path | None, cycles: int = LISSAJOUS_CYCLES,
              moduli: dict | None = None):
    """σ_xz against γ and against γ̇ over the last ``cycles`` periods 2π/ω of ``thermo``, with the first-harmonic fit
    of ``moduli`` (:func:`~densesusp.analysis.rheometer.oscillatory_moduli`) when given; returns the PNG (the
    Figure for ``out=None``)."""
    from matplotlib.ticker import MaxNLocator

    t = np.asarray(thermo["time"], dtype=float)
    sigma = np.asarray(thermo["sigma_xz"], dtype=float)
    strain = np.asarray(thermo["strain"], dtype=float)
    rate = _rate(thermo)
    period = 2.0 * math.pi / frequency
    sel = t > t[-1] - cycles * period
    fit = first_harmonic_fit(moduli, strain[sel], rate[sel]) if moduli and "G1_loss" in moduli else None
    fig, (ax1, ax2) = subplots(1, 2, figsize=(10.5, 4.4), constrained_layout=True)
    phase = ((t[sel] - t[sel][0]) / period)
    for ax, x, label in ((ax1, strain[sel] - strain[sel].mean(), "strain γ − ⟨γ⟩"),
                         (ax2, rate[sel], "shear rate γ̇ (1/τ)")):
        sc = ax.scatter(x, sigma[sel], c=phase, s=4, cmap="viridis")
        if fit is not None:
            ax.plot(x, fit, color="C3", lw=1.2, label="first harmonic: σ_m + G′(γ − γ_m) + (G″/ω) γ̇")
        ax.set_xlabel(label)
        ax.set_ylabel("σ_xz (kT/d³)")
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5, symmetric=True))  # few ticks: labels never touch
    ax1.set_title("elastic Lissajous: σ against γ")
    ax2.set_title("viscous Lissajous: σ against γ̇")
    if fit is not None:
        ax1.legend(frameon=False, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    fig.colorbar(sc, ax=ax2, label="cycles from the first shown")
    return _save(fig, out)


def oscillation_series(thermo: dict, frequency: float, out: str | Path | None, moduli: dict | None = None):
    """An oscillatory run against cycles (see the module docstring); returns the PNG (the Figure for
    ``out=None``)."""
    from ..analysis.rheometer import cycles_elapsed

    t = np.asarray(thermo["time"], dtype=float)
    cyc = cycles_elapsed(t, frequency)
    strain = np.asarray(thermo["strain"], dtype=float)
    sigma = np.asarray(thermo["sigma_xz"], dtype=float)
    rate = _rate(thermo)
    have = bool(moduli) and "G1_loss" in moduli
    fig, axes = subplots(3 if have else 2, 1, figsize=(9, 8.4 if have else 5.8), sharex=True,
                             constrained_layout=True)
    ax1, ax2 = axes[0], axes[1]
    ax1.plot(cyc, strain, color="C0", label="strain γ")
    ax1.plot(cyc, rate / frequency, color="C1", lw=0.8, label="γ̇ / ω")
    ax1.set_ylabel("strain")
    ax1.set_title(f"oscillatory shear: γ0 = {np.ptp(strain) / 2:.3g}, ω = {frequency:g} rad/τ, "
                  f"period {2 * math.pi / frequency:.3g} τ")
    legend_outside(ax1)
    ax2.plot(cyc, sigma, color="0.6", lw=0.7, label="σ_xz (samples)")
    if have:
        lo_c, hi_c = moduli["transient_cycles"], moduli["cycles_total"]
        used = (cyc > lo_c) & (cyc <= hi_c)
        ax2.plot(cyc[used], first_harmonic_fit(moduli, strain[used], rate[used]), color="C3", lw=1.3,
                 label="first-harmonic fit")
        for ax in axes:
            ax.axvspan(0, lo_c, color="0.92", zorder=0)
        ax2.text(0.5 * lo_c, 0.02, "transient\n(not used)", transform=ax2.get_xaxis_transform(), ha="center",
                 va="bottom", fontsize=7, color="0.4")
        ax3 = axes[2]
        k = np.arange(lo_c, lo_c + moduli["cycles_used"]) + 0.5
        for name, key, color in (("G′", "G1_storage", "C0"), ("G″", "G1_loss", "C3")):
            per = np.asarray(moduli["per_cycle"][key], dtype=float)
            m, e = moduli[key]["mean"], moduli[key]["sem"]
            ax3.plot(k, per, "o", color=color, label=f"{name} of each cycle")
            ax3.axhline(m, color=color, lw=1, label=f"{name} = {m:.4g} ± {e:.2g}")
            if np.isfinite(e):
                ax3.axhspan(m - e, m + e, color=color, alpha=0.15, lw=0)
        ax3.axhline(0, color="k", lw=0.5)
        ax3.set_ylabel("modulus (kT/d³)")
        legend_outside(ax3)
    ax2.set_ylabel("σ_xz (kT/d³)")
    ax2.axhline(0, color="k", lw=0.5)
    legend_outside(ax2)
    axes[-1].set_xlabel("cycles (t − t0)/T")
    axes[-1].set_xlim(0, max(float(cyc[-1]), 1e-9))
    return _save(fig, out)


def controlled_rate(thermo: dict, summary: dict, out: str | Path | None):
    """The controlled rate against strain with ⟨γ̇⟩ ± s.e. over the analysed window, and σ_xz against the held σ*
    (``summary``: :func:`~densesusp.analysis.rheometer.stress_control_summary`); the PNG (Figure for None)."""
    strain = np.asarray(thermo["strain"], dtype=float)
    rate = _rate(thermo)
    sigma = np.asarray(thermo["sigma_xz"], dtype=float)
    window = max(1, len(strain) // 50)
    fig, (ax1, ax2) = subplots(2, 1, figsize=(9, 6.4), sharex=True, constrained_layout=True)
    r_smooth = running_mean(rate, window)
    ax1.plot(strain, rate, color="0.75", lw=0.6, label="γ̇ of each sample")
    ax1.plot(strain, r_smooth, color="C0", lw=1.8, label=f"running mean ({window} samples)")
    m, e, s0 = summary["rate"]["mean"], summary["rate"]["sem"], summary["strain_window"][0]
    ax1.hlines(m, s0, strain[-1], color="C3", lw=1.5, label=f"⟨γ̇⟩ = {m:.4g} ± {e:.2g} (from γ = {s0:.3g})")
    if np.isfinite(e):
        ax1.fill_between([s0, strain[-1]], m - e, m + e, color="C3", alpha=0.2, lw=0)
    ax1.axvline(s0, color="C3", ls=":", lw=1)
    ax1.set_ylim(*robust_ylim(r_smooth, [m]))
    ax1.set_ylabel("controlled rate γ̇ (1/τ)")
    ax1.set_title(f"stress control at σ* = {summary['target_stress']:g} kT/d³: the rate the controller chose")
    legend_outside(ax1)
    s_smooth = running_mean(sigma, window)
    ax2.plot(strain, s_smooth, color="C2", lw=1.5, label=f"σ_xz running mean ({window} samples)")
    ax2.axhline(summary["target_stress"], color="k", ls="--", lw=1, label=f"σ* = {summary['target_stress']:g}")
    ax2.set_ylim(*robust_ylim(s_smooth, [summary["target_stress"]]))
    ax2.set_ylabel("σ_xz (kT/d³)")
    ax2.set_xlabel("strain γ")
    legend_outside(ax2)
    return _save(fig, out)


def normal_stresses(thermo: dict, out: str | Path | None, frequency: float | None = None):
    """N1, N2 and Π against strain (against cycles when ``frequency`` is given: an oscillation), running means over
    1/50 of the run; returns the PNG (the Figure for ``out=None``)."""
    from ..analysis.rheometer import cycles_elapsed, with_normal_stresses

    data = with_normal_stresses(thermo)
    if frequency:
        x, xlabel = cycles_elapsed(data["time"], frequency), "cycles (t − t0)/T"
    else:
        x, xlabel = np.asarray(data["strain"], dtype=float), "strain γ"
    window = max(1, len(x) // 50)
    fig, (ax1, ax2) = subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
    curves = []
    for k, (name, label) in enumerate((("N1", "N1 = σ_xx − σ_zz"), ("N2", "N2 = σ_zz − σ_yy"),
                                       ("sigma_xz", "σ_xz"))):
        curves.append(running_mean(np.asarray(data[name], dtype=float), window))
        ax1.plot(x, curves[-1], color=f"C{k}", label=label)
    ax1.set_ylim(*robust_ylim(*curves))
    ax1.axhline(0, color="k", lw=0.5)
    ax1.set_xlabel(xlabel)
    ax1.set_ylabel("stress (kT/d³)")
    ax1.set_title(f"normal stress differences (running mean, {window} samples)")
    legend_outside(ax1)
    curves = [running_mean(np.asarray(data["particle_pressure"], dtype=float), window)]
    ax2.plot(x, curves[0], color="k", lw=2, label="Π total")
    for k, c in enumerate(sorted(c for c in data if c.startswith("particle_pressure_"))):
        v = np.asarray(data[c], dtype=float)
        if np.any(v != 0):
            curves.append(running_mean(v, window))
            ax2.plot(x, curves[-1], color=f"C{k}", label=c[len("particle_pressure_"):])
    ax2.set_ylim(*robust_ylim(*curves))
    ax2.axhline(0, color="k", lw=0.5)
    ax2.set_xlabel(xlabel)
    ax2.set_ylabel("Π = −tr σ / 3 (kT/d³)")
    ax2.set_title("particle pressure split by force")
    legend_outside(ax2)
    return _save(fig, out)


def rheometer_figures(run_dir: str | Path, out: str | Path, summary: dict | None = None) -> dict[str, Path]:
    """The rheometer figures that apply to a run directory: normal stresses always; oscillating, the time series
    against cycles and the Lissajous loops; under stress control the controlled rate. ``summary``: the run's
    :func:`~densesusp.analysis.rheometer.rheometer_summary` (computed when not given)."""
    from ..analysis.rheometer import rheometer_summary
    from ..rundir import RunDirectory

    run_dir, out = Path(run_dir), Path(out)
    rd = RunDirectory(run_dir)
    thermo = rd.thermo()
    figs: dict[str, Path] = {}
    if len(thermo.get("strain", ())) < 2:
        return figs
    shear = rd.config().shear if rd.config_path.is_file() else None
    mode = shear.mode if shear is not None else "rate"
    if mode != "rate" and summary is None:
        summary = rheometer_summary(run_dir)
    if mode == "oscillatory":
        moduli = summary.get("oscillatory", {})
        figs["oscillation_series"] = oscillation_series(thermo, shear.frequency, out / "oscillation_series.png",
                                                        moduli)
        figs["lissajous"] = lissajous(thermo, shear.frequency, out / "lissajous.png", moduli=moduli)
    elif mode == "stress" and "rate" in summary.get("stress_control", {}):
        figs["controlled_rate"] = controlled_rate(thermo, summary["stress_control"], out / "controlled_rate.png")
    if {"sigma_xx", "sigma_yy", "sigma_zz"} <= set(thermo):
        figs["normal_stresses"] = normal_stresses(thermo, out / "normal_stresses.png",
                                                  shear.frequency if mode == "oscillatory" else None)
    return figs
