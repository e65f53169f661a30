"""Is a series in steady state over its averaging window? A test that can say no.

Given the whole series x (thermo samples in order) and the window (its last ``n_window`` samples):

1. the transient must end before the window: the MSER truncation point of the whole series
   (:func:`~densesusp.analysis.rheology.steady_state_start`) lies at or before the window's first sample;
2. no drift inside the window: the means m1, m2 of its two halves, each with its block standard error s1, s2
   (:func:`~densesusp.analysis.rheology.block_average`, 5 blocks), agree: ``|m1 − m2| ≤ z_max sqrt(s1² + s2²)``
   (z_max = 3; a relaxation still under way shows as a difference of the halves);
3. enough samples: at least ``min_samples`` (20) in the window;
4. with a ``baseline`` b (the viscosity: b = 1, so that the quantity tested is the particle part η_r − 1 =
   σ_xz/(η0 γ̇)): the window's mean m exceeds b (a shear stress that is not positive is no steady flow of a
   suspension), and its block standard error s (:func:`block_average`, 10 blocks: the error reported beside it)
   does not exceed m − b (an error larger than the value measured means nothing was measured).

:func:`steady_test` returns the verdict with the numbers behind it (``reason`` names the first failed condition).
:func:`steady_viscosity` is the one steady η_r of a run — window (:func:`~densesusp.analysis.rheology.steady_window`),
mean, block standard error and verdict — that ``analyze``, ``report``, ``sweep`` and their console lines share.
"""

from __future__ import annotations

import math

import numpy as np

from .rheology import STRAIN_WINDOW, block_average, steady_state_start

Z_MAX = 3.0
MIN_SAMPLES = 20


def steady_test(x, n_window: int, z_max: float = Z_MAX, min_samples: int = MIN_SAMPLES,
                baseline: float | None = None) -> dict:
    """{steady, reason, transient_end, window_start, drift_z, half_means} for the last ``n_window`` samples
    (``baseline``: condition 4 of the module docstring)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n_window = int(min(n_window, len(x)))
    start = len(x) - n_window
    out = {"steady": False, "reason": "", "transient_end": 0, "window_start": start, "drift_z": math.nan,
           "half_means": [math.nan, math.nan]}
    if n_window < min_samples:
        out["reason"] = f"{n_window} samples in the window (< {min_samples})"
        return out
    out["transient_end"] = end = steady_state_start(x)
    w = x[start:]
    half = len(w) // 2
    (m1, s1), (m2, s2) = block_average(w[:half], 5), block_average(w[half:], 5)
    spread = math.hypot(s1, s2)
    z = abs(m1 - m2) / spread if spread > 0 else (0.0 if m1 == m2 else math.inf)
    out.update(drift_z=float(z), half_means=[m1, m2])
    mean, se = block_average(w)
    if baseline is not None and not mean > baseline:
        out["reason"] = f"the mean {mean:.4g} is not above {baseline:g}: the viscosity is not positive"
    elif baseline is not None and not se <= mean - baseline:
        out["reason"] = (f"the standard error {se:.2g} exceeds the value {mean - baseline:.4g} (mean − {baseline:g}): "
                         "not resolved")
    elif end > start:
        out["reason"] = f"the transient (MSER) ends at sample {end}, inside the window starting at {start}"
    elif not z <= z_max:
        out["reason"] = f"the window's halves differ by {z:.1f} standard errors (> {z_max:g}): still drifting"
    else:
        out["steady"] = True
    return out


def steady_viscosity(thermo, start_strain: float | None = None, window: float = STRAIN_WINDOW,
                     columns=None) -> dict:
    """The one steady η_r of a run (analyze, report, sweep and the console all use this): η_r = 1 + σ_xz/(η0 γ̇)
    over :func:`~densesusp.analysis.rheology.steady_window`, its block standard error, and the verdict of
    :func:`steady_test` on η_r with ``baseline = 1`` (the particle part must be positive and resolved).

    ``thermo``: a dict of columns or a path to thermo.csv (then ``start_strain`` defaults to run.json's beside it).
    Returns {eta_r: {mean, sem, std, n}, strain_window, window, steady_state_strain, stats (every column of
    ``columns``, default :class:`Rheology`'s), steady, steady_reason, drift_z}.
    """
    from pathlib import Path

    from .rheology import Rheology, read_thermo, start_strain_of

    if not isinstance(thermo, dict):
        if start_strain is None:
            start_strain = start_strain_of(Path(thermo).parent)
        thermo = read_thermo(thermo)
    kwargs = {"columns": tuple(columns)} if columns is not None else {}
    rh = Rheology(window=window, start_strain=start_strain, **kwargs).compute(thermo)
    nan = {"mean": math.nan, "sem": math.nan, "std": math.nan, "n": 0}
    eta = rh.stats.get("eta_r", nan)
    out = {"eta_r": eta, "strain_window": list(rh.strain_window), "window": rh.window_width,
           "steady_state_strain": rh.steady_state_strain, "stats": rh.stats}
    if "eta_r" in thermo:
        series = np.asarray(thermo["eta_r"], dtype=float)
        n_window = int(np.isfinite(series[rh.window_mask]).sum())
        test = steady_test(series, n_window, baseline=1.0)
    else:
        test = {"steady": False, "reason": "no eta_r column in the thermo table", "drift_z": math.nan}
    out.update(steady=bool(test["steady"]), steady_reason=test["reason"], drift_z=test["drift_z"])
    return out
