"""Rheometer observables from thermo.csv: normal stresses, particle pressure, oscillatory moduli, stress control.

Sign conventions (docs/rheometer.md): σ is the particle contribution to the Cauchy stress (tension positive,
σ_xz = η0 γ̇ (η_r − 1) > 0 in shear), flow x (1), gradient z (2), vorticity y (3):

    N1 = σ_xx − σ_zz = σ_11 − σ_22,      N2 = σ_zz − σ_yy = σ_22 − σ_33,
    Π  = −(σ_xx + σ_yy + σ_zz)/3         (the particle pressure: positive when the particles push outwards),

Π split by force from the ``pressure_<law>`` columns (−tr σ^law / 3; they add up to Π). Steady values are
block averages (:func:`densesusp.analysis.rheology.block_average`) over the same strain window as the viscosity
(:func:`densesusp.analysis.rheology.steady_window`, its start from run.json).

Oscillatory shear, γ(t) = γ_m + γ0 sin(ωt + φ): over each whole cycle after a transient the stress is fitted by
least squares with ``σ_m + Σ_{n=1..5} p_n sin nωt + q_n cos nωt`` (for a cycle sampled uniformly and completely
this is the Fourier projection (2/T)∫σ sin nωt dt, and it stays exact when the period is not a whole number of
samples); the strain's own fit gives γ0 and φ, and

    G′_n + i G″_n = (p_n + i q_n) e^{−inφ} / γ0,   so that   σ − σ_m = γ0 Σ_n [G′_n sin n(ωt+φ) + G″_n cos n(ωt+φ)]

(n = 1: the storage and loss moduli; n = 3: the leading nonlinearity, Ewoldt's G′_3, G″_3; I3/I1 = |G*_3|/|G*_1|).
Values are means over cycles, errors the standard error of the cycle-to-cycle scatter; η′ = G″_1/ω. Each force's
σ_xz gets its own G′_1, G″_1 (``parts``), and so does σ_xz without the Brownian pair virial (``nonbrownian``: the
same mean, as for ``viscosity_nonbrownian``, with smaller errors).

Stress control: the flow-curve viscosity is η = σ*/(η0 ⟨γ̇⟩) (σ* the target, ⟨γ̇⟩ the block-averaged rate; the
particle part, ``viscosity``) and η_r = 1 + η (``eta_r``; the summary row's ``flow_eta_r``); the mean of the row-wise
σ_xz/γ̇ is biased by the rate's fluctuations and is not used.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .rheology import STRAIN_WINDOW, Rheology, block_average, read_thermo, start_strain_of, steady_window

HARMONICS = 5  # highest harmonic in the cycle fits
MIN_SAMPLES_PER_CYCLE = 4 * HARMONICS + 2


def with_normal_stresses(thermo: dict) -> dict:
    """``thermo`` with ``N1``, ``N2``, ``particle_pressure`` and ``particle_pressure_<law>`` columns added."""
    if not {"sigma_xx", "sigma_yy", "sigma_zz"} <= set(thermo):
        return thermo
    out = dict(thermo)
    sxx, syy, szz = (np.asarray(thermo[c], dtype=float) for c in ("sigma_xx", "sigma_yy", "sigma_zz"))
    out["N1"] = sxx - szz
    out["N2"] = szz - syy
    out["particle_pressure"] = -(sxx + syy + szz) / 3.0
    for c in thermo:
        if c.startswith("pressure_"):
            out["particle_" + c] = np.asarray(thermo[c], dtype=float)
    return out


def _block_ratio(num, den, n_blocks: int = 10) -> tuple[float, float]:
    """Mean and standard error of ⟨num⟩/⟨den⟩ from block means (the covariance of the two is kept)."""
    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    ok = np.isfinite(num) & np.isfinite(den)
    num, den = num[ok], den[ok]
    nb = max(1, min(n_blocks, len(num)))
    if len(num) == 0:
        return math.nan, math.nan
    size = len(num) // nb
    r = num[: nb * size].reshape(nb, size).mean(axis=1) / den[: nb * size].reshape(nb, size).mean(axis=1)
    ratio = float(num.mean() / den.mean())
    return ratio, float(np.std(r, ddof=1) / math.sqrt(nb)) if nb > 1 else math.nan


def normal_stress_summary(thermo, window: float = STRAIN_WINDOW, n_blocks: int = 10,
                          start_strain: float | None = None) -> dict:
    """N1, N2, Π and Π by force over the steady strain window (:func:`~densesusp.analysis.rheology.steady_window`);
    and N1, N2, Π relative to σ_xz (block ratios)."""
    if not isinstance(thermo, dict):
        thermo = read_thermo(thermo)
    data = with_normal_stresses(thermo)
    if "N1" not in data:
        return {"error": "thermo table has no sigma_xx, sigma_yy, sigma_zz columns"}
    laws = sorted(c for c in data if c.startswith("particle_pressure_"))
    columns = ["N1", "N2", "particle_pressure", "sigma_xz"] + laws
    rh = Rheology(window=window, columns=columns, n_blocks=n_blocks, start_strain=start_strain).compute(data)
    sel = rh.window_mask
    out = {"strain_window": rh.strain_window, "stats": rh.stats}
    for name in ("N1", "N2", "particle_pressure"):
        mean, se = _block_ratio(data[name][sel], data["sigma_xz"][sel], n_blocks)
        out[f"{name}_over_sigma_xz"] = {"mean": mean, "sem": se}
    return out


def cycle_origin(time) -> float:
    """The start of the first cycle of sampled ``time``: one sample spacing before the first sample (samples stand
    for the interval ending at them). Cycle k of period T holds t in (t0 + kT, t0 + (k+1)T]."""
    t = np.asarray(time, dtype=float)
    t = t[np.isfinite(t)]
    spacing = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return float(t[0]) - spacing


def cycles_elapsed(time, frequency: float) -> np.ndarray:
    """(t − t0)/T, T = 2π/ω: the cycles since the oscillation's first cycle began (:func:`cycle_origin`)."""
    t = np.asarray(time, dtype=float)
    return (t - cycle_origin(t)) * frequency / (2.0 * math.pi)


def _cycle_fit(t, y, omega: float) -> np.ndarray:
    """Least-squares [mean, p1, q1, …, p_H, q_H] of ``y`` on sin nωt, cos nωt, n ≤ HARMONICS."""
    cols = [np.ones_like(t)]
    for n in range(1, HARMONICS + 1):
        cols += [np.sin(n * omega * t), np.cos(n * omega * t)]
    coef, *_ = np.linalg.lstsq(np.stack(cols, axis=1), y, rcond=None)
    return coef


def oscillatory_moduli(time, stress, strain, frequency: float, transient_cycles: int | None = None,
                       parts: dict | None = None) -> dict:
    """G′, G″ (n = 1) and G′_3, G″_3 over whole cycles after ``transient_cycles`` (default: a quarter of them,
    at least one when there are two or more); ``parts``: {name: σ_xz of one force} moduli of each part (n = 1).

    Returns {"cycles_used", "transient_cycles", "strain_amplitude", "strain_mean", "strain_phase" (γ_m, φ of
    γ = γ_m + γ0 sin(ω(t − t0) + φ), t0 = :func:`cycle_origin`), "G1_storage", "G1_loss", "G3_storage",
    "G3_loss", "I3_over_I1", "dynamic_viscosity", "mean_stress", "per_cycle": {…}, "parts": {…}}: each modulus a
    {"mean", "sem"} over the cycles used.
    """
    t = np.asarray(time, dtype=float)
    s = np.asarray(stress, dtype=float)
    g = np.asarray(strain, dtype=float)
    ok = np.isfinite(t) & np.isfinite(s) & np.isfinite(g)
    t, s, g = t[ok], s[ok], g[ok]
    if not frequency > 0:
        raise InputError(f"oscillatory_moduli: frequency = {frequency} is not allowed: a number > 0 (rad/τ)")
    period = 2.0 * math.pi / frequency
    if len(t) < 2:
        raise InputError(f"oscillatory_moduli: {len(t)} finite sample(s): at least two are needed (run longer, or "
                         "sample more often: run.sample_every)")
    spacing = float(np.median(np.diff(t)))
    # samples stand for the interval ending at them: cycle k holds t in (t0 + kT, t0 + (k+1)T]
    t0 = cycle_origin(t)
    # a cycle is whole when it ends before the next sample would have been taken: a run of `cycles` periods has its
    # step count rounded and its last sample up to sample_every − 1 steps before its end
    n_cycles = int(math.floor((t[-1] + spacing - t0) / period * (1 - 1e-12)))
    if transient_cycles is None:
        transient_cycles = max(1, n_cycles // 4) if n_cycles >= 2 else 0
    used = range(transient_cycles, n_cycles)
    if len(used) < 1:
        raise InputError(f"oscillatory_moduli: {n_cycles} whole cycle(s) of period {period:.4g} in the data, "
                         f"{transient_cycles} discarded as transient: nothing left to analyse (run more cycles)")
    tr = t - t0
    window = (tr > transient_cycles * period * (1 - 1e-12)) & (tr <= n_cycles * period * (1 + 1e-12))
    gfit = _cycle_fit(tr[window], g[window], frequency)
    amplitude = float(math.hypot(gfit[1], gfit[2]))
    phase = math.atan2(gfit[2], gfit[1])
    if not amplitude > 0:
        raise InputError(f"oscillatory_moduli: the strain does not oscillate at frequency = {frequency:g}: give "
                         "the run's shear.frequency")
    signals = {"total": s}
    for name, v in (parts or {}).items():
        signals[name] = np.asarray(v, dtype=float)[ok]
    per_cycle = {name: [] for name in signals}
    for k in used:
        sel = (tr > k * period * (1 - 1e-12)) & (tr <= (k + 1) * period * (1 + 1e-12))
        if sel.sum() < MIN_SAMPLES_PER_CYCLE:
            raise InputError(f"oscillatory_moduli: cycle {k} has {int(sel.sum())} samples, at least "
                             f"{MIN_SAMPLES_PER_CYCLE} are needed (sample more often: run.sample_every)")
        for name, v in signals.items():
            c = _cycle_fit(tr[sel], v[sel], frequency)
            moduli = [c[0]]
            for n in (1, 3) if name == "total" else (1,):
                z = complex(c[2 * n - 1], c[2 * n]) * complex(math.cos(n * phase), -math.sin(n * phase)) / amplitude
                moduli += [z.real, z.imag]
            per_cycle[name].append(moduli)

    def stat(values) -> dict:
        v = np.asarray(values, dtype=float)
        se = float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1 else math.nan
        return {"mean": float(v.mean()), "sem": se}

    tot = np.asarray(per_cycle["total"])
    i3 = np.hypot(tot[:, 3], tot[:, 4]) / np.hypot(tot[:, 1], tot[:, 2])
    out = {"frequency": float(frequency), "period": period, "cycles_total": n_cycles,
           "transient_cycles": int(transient_cycles), "cycles_used": len(used), "strain_amplitude": amplitude,
           "strain_mean": float(gfit[0]), "strain_phase": phase,
           "mean_stress": stat(tot[:, 0]), "G1_storage": stat(tot[:, 1]), "G1_loss": stat(tot[:, 2]),
           "G3_storage": stat(tot[:, 3]), "G3_loss": stat(tot[:, 4]), "I3_over_I1": stat(i3),
           "dynamic_viscosity": stat(tot[:, 2] / frequency),
           "per_cycle": {"G1_storage": tot[:, 1].tolist(), "G1_loss": tot[:, 2].tolist()}}
    out["parts"] = {name: {"G1_storage": stat(np.asarray(v)[:, 1]), "G1_loss": stat(np.asarray(v)[:, 2])}
                    for name, v in per_cycle.items() if name != "total"}
    return out


def stress_control_summary(thermo, target: float, eta0: float = 1.0, n_blocks: int = 10,
                           window: float = STRAIN_WINDOW, start_strain: float | None = None) -> dict:
    """Steady rate and stress of a stress-controlled run: ⟨γ̇⟩, ⟨σ_xz⟩ (≈ target), η = σ*/(η0⟨γ̇⟩), over the steady
    window (:func:`~densesusp.analysis.rheology.steady_window`, the rule of every other mean)."""
    if not isinstance(thermo, dict):
        thermo = read_thermo(thermo)
    if "rate" not in thermo:
        return {"error": "thermo table has no 'rate' column"}
    rate = np.asarray(thermo["rate"], dtype=float)
    strain = np.asarray(thermo["strain"], dtype=float)
    sel = steady_window(strain, start_strain, window)
    r_mean, r_se = block_average(rate[sel], n_blocks)
    s_mean, s_se = block_average(np.asarray(thermo["sigma_xz"], dtype=float)[sel], n_blocks)
    eta = target / (eta0 * r_mean) if r_mean > 0 else math.nan
    lo = float(strain[sel][0]) if sel.any() else math.nan
    return {"target_stress": target, "strain_window": [lo, float(strain[-1]) if len(strain) else math.nan],
            "rate": {"mean": r_mean, "sem": r_se}, "sigma_xz": {"mean": s_mean, "sem": s_se},
            "viscosity": {"mean": eta, "sem": eta * r_se / r_mean if r_mean > 0 else math.nan},
            "eta_r": {"mean": 1.0 + eta, "sem": eta * r_se / r_mean if r_mean > 0 else math.nan},
            "peclet": 0.75 * math.pi * eta0 * r_mean}


def rheometer_summary(run_dir, window: float = STRAIN_WINDOW) -> dict:
    """The rheometer part of a run's analysis summary: normal stresses always, and the mode's own numbers
    (oscillatory moduli, or the stress-controlled flow point) from ``config.toml``'s ``[shear]``."""
    from pathlib import Path

    from ..rundir import RunDirectory

    run_dir = Path(run_dir)
    rd = RunDirectory(run_dir)
    thermo = rd.thermo()
    start_strain = start_strain_of(run_dir)
    out = {"normal_stresses": normal_stress_summary(thermo, window, start_strain=start_strain)}
    if not rd.config_path.is_file():
        return out
    cfg = rd.config()
    sh = cfg.shear
    out["mode"] = sh.mode
    if sh.mode == "oscillatory":
        parts = {c[len("sigma_xz_"):]: thermo[c] for c in thermo if c.startswith("sigma_xz_")}
        if "brownian" in parts:  # the zero-mean Brownian virial is the noisiest part: the moduli without it
            parts["nonbrownian"] = np.asarray(thermo["sigma_xz"]) - np.asarray(parts["brownian"])
        try:
            out["oscillatory"] = oscillatory_moduli(thermo["time"], thermo["sigma_xz"], thermo["strain"],
                                                    sh.frequency, parts=parts)
        except ValueError as exc:
            out["oscillatory"] = {"error": str(exc)}
    elif sh.mode == "stress":
        out["stress_control"] = stress_control_summary(thermo, sh.stress, cfg.model.solvent_viscosity,
                                                       window=window, start_strain=start_strain)
    return out


def rheometer_row(run_dir, window: float = STRAIN_WINDOW) -> dict:
    """:func:`rheometer_summary` flattened for a sweep's summary row: ``N1_mean``, ``N1_sem``, ``N2_…``,
    ``particle_pressure_…``; under stress control ``rate_…`` and ``flow_eta_r_…`` (1 + σ*/(η0⟨γ̇⟩)); oscillating ``G1_storage_…``,
    ``G1_loss_…``, ``G3_storage_…``, ``G3_loss_…``."""
    s = rheometer_summary(run_dir, window)
    row = {}
    stats = s["normal_stresses"].get("stats", {})
    for name in ("N1", "N2", "particle_pressure"):
        if name in stats:
            row[f"{name}_mean"], row[f"{name}_sem"] = stats[name]["mean"], stats[name]["sem"]
    flat = []
    if "stress_control" in s and "rate" in s["stress_control"]:
        sc = s["stress_control"]
        flat = [("rate", sc["rate"]), ("flow_eta_r", sc["eta_r"])]
    if "oscillatory" in s and "G1_loss" in s["oscillatory"]:
        o = s["oscillatory"]
        flat = [(k, o[k]) for k in ("G1_storage", "G1_loss", "G3_storage", "G3_loss")]
    for name, v in flat:
        row[f"{name}_mean"], row[f"{name}_sem"] = v["mean"], v["sem"]
    return row
