"""Rheology over strain: reading the thermo table, steady-state detection, block averages, window statistics.

- :func:`read_thermo` (from ``densesusp.io.thermo``) reads ``thermo.csv`` into a dict of float arrays.
- :func:`steady_state_start` finds where the transient ends by the marginal standard error rule (MSER,
  White 1997) on blocks of ``block`` samples: the truncation d minimising ``Var(x[d:]) / (n − d)`` over the
  first half of the series.
- :func:`block_average` gives the mean and its standard error from ``n_blocks`` contiguous block means,
  ``SE = std(block means, ddof=1) / sqrt(n_blocks)`` (correlated samples: blocks longer than the correlation).
- :class:`Rheology` applies these to the viscosity (and any column) over a strain window: the last Δγ
  (default 5, the paper's) of the run, or from the detected steady state when the run is shorter.
- :func:`thermo_note` says when a run's thermo.csv is incomplete: a row cut while being written (left out by
  ``read_thermo``), or a table that ends well before the trajectory (the strain of both last entries stated).
- :func:`with_nonbrownian_viscosity` adds ``viscosity_nonbrownian`` = (σ_xz − σ_xz^B)/(η0 γ̇): the viscosity
  without the Brownian pair virial. That virial has zero mean — the Brownian force of step n is drawn independently
  of the positions r^n it is multiplied with, at rest and under shear — so both estimate the same η, but its
  variance ∝ 1/(Δt γ̇²) makes it the dominant noise at low Pe (docs/validation.md: ≈ 2× smaller errors at
  γ̇ = 0.1). ``viscosity`` (everything, as the paper and LAMMPS) stays the quantity reported; this one is given
  beside it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .base import Compute, Result, computed
from .. import schema
from ..io.thermo import cut_rows, read_thermo  # read_thermo re-exported: the analysis API reads thermo tables


def thermo_note(run_dir) -> str | None:
    """One line when ``run_dir/thermo.csv`` is incomplete (a cut last row, or it stops more than a sample interval
    before the last trajectory frame), naming the strain it reaches and the trajectory's; None when it is whole."""
    run_dir = Path(run_dir)
    path = run_dir / schema.THERMO
    try:
        cut, t = cut_rows(path), read_thermo(path)
    except (OSError, StopIteration, ValueError):
        return None
    steps, strains = t.get("step", np.zeros(0)), t.get("strain", np.zeros(0))
    if not len(steps):
        return None
    traj_step = traj_strain = None
    if (run_dir / schema.TRAJECTORY).is_file():
        import gsd.hoomd

        try:
            with gsd.hoomd.open(str(run_dir / schema.TRAJECTORY), "r") as fh:
                if len(fh):
                    last = fh[-1]
                    traj_step = int(last.configuration.step)
                    log = last.log or {}
                    traj_strain = float(np.ravel(log[schema.STRAIN])[0]) if schema.STRAIN in log else None
        except (RuntimeError, OSError, KeyError, ValueError):
            pass
    interval = float(np.median(np.diff(steps))) if len(steps) > 1 else 1.0
    behind = traj_step is not None and traj_step - steps[-1] > interval
    if not cut and not behind:
        return None
    said = f"thermo.csv ends at strain {strains[-1]:.4g} (step {int(steps[-1])}, its last complete row)"
    if cut:
        said += f"; {cut} row(s) cut while being written are left out"
    if behind:
        where = f"strain {traj_strain:.4g}, " if traj_strain is not None else ""
        said += (f"; trajectory.gsd reaches {where}step {traj_step}: the rheology covers the run only up to strain "
                 f"{strains[-1]:.4g}")
    return said + " (an interrupted write? run the run again to resume it)"


def with_nonbrownian_viscosity(thermo: dict) -> dict:
    """``thermo`` with ``viscosity_nonbrownian`` added (when it has the Brownian split and a nonzero rate)."""
    if "viscosity_nonbrownian" in thermo or not {"viscosity", "sigma_xz", "sigma_xz_brownian"} <= set(thermo):
        return thermo
    eta, sxz, sb = (np.asarray(thermo[c], dtype=float) for c in ("viscosity", "sigma_xz", "sigma_xz_brownian"))
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(sxz != 0, eta / sxz, np.nan)  # 1/(η0 γ̇), constant over a run
    finite = scale[np.isfinite(scale)]
    if not len(finite):
        return thermo
    out = dict(thermo)
    rate = np.asarray(thermo["rate"], dtype=float) if "rate" in thermo else None
    if rate is not None and np.ptp(rate) > 0:  # stress control: 1/(η0 γ̇) row by row
        with np.errstate(divide="ignore", invalid="ignore"):
            eta0 = np.nanmedian(np.where(np.isfinite(scale), 1.0 / (scale * rate), np.nan))
            out["viscosity_nonbrownian"] = eta - sb / (eta0 * rate)
        return out
    out["viscosity_nonbrownian"] = eta - sb * np.median(finite)
    return out


def steady_state_start(x, block: int = 5) -> int:
    """Index where the steady state starts (MSER-``block``); 0 for short series."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    nb = len(x) // block
    if nb < 4:
        return 0
    means = x[: nb * block].reshape(nb, block).mean(axis=1)
    best, best_d = np.inf, 0
    for d in range(nb // 2 + 1):
        tail = means[d:]
        stat = tail.var() / len(tail)
        if stat < best:
            best, best_d = stat, d
    return best_d * block


def block_average(x, n_blocks: int = 10) -> tuple[float, float]:
    """Mean and standard error from ``n_blocks`` contiguous blocks (fewer for short series)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan")
    nb = max(1, min(n_blocks, len(x)))
    size = len(x) // nb
    means = x[: nb * size].reshape(nb, size).mean(axis=1)
    se = float(np.std(means, ddof=1) / np.sqrt(nb)) if nb > 1 else float("nan")
    return float(x.mean()), se


class Rheology(Compute):
    """Steady-state statistics of thermo columns over a strain window.

    Parameters
    ----------
    window: strain window Δγ at the end of the run (default 5).
    columns: columns to summarise (those present are used).
    n_blocks: blocks for the standard error.
    """

    def __init__(self, window: float = 5.0, columns=("viscosity", "viscosity_nonbrownian", "viscosity_r", "sigma_xz",
                                                     "pressure", "temperature", "temperature_rot"),
                 n_blocks: int = 10):
        self.window = float(window)
        self.columns = tuple(columns)
        self.n_blocks = int(n_blocks)

    steady_state_strain = Result("Strain at which the steady state starts (MSER on the viscosity).")
    strain_window = Result("(start, end) strain of the averaging window.")
    stats = Result("{column: {mean, std, sem, n}} over the window.")

    def compute(self, thermo) -> "Rheology":
        """From a dict of arrays (``read_thermo``) or a path to thermo.csv (a thermo table, not a frame)."""
        return self._guarded(self._compute, thermo)

    def _compute(self, thermo) -> None:
        if not isinstance(thermo, dict):
            thermo = read_thermo(thermo)
        thermo = with_nonbrownian_viscosity(thermo)
        if "strain" not in thermo:
            raise ValueError("Rheology: thermo table has no 'strain' column")
        strain = np.asarray(thermo["strain"], dtype=float)
        key = "viscosity" if "viscosity" in thermo else next((c for c in self.columns if c in thermo), None)
        steady_index = steady_state_start(thermo[key]) if key else 0
        self.steady_state_strain = steady = float(strain[steady_index]) if len(strain) else float("nan")
        end = strain[-1] if len(strain) else 0.0
        lo = max(end - self.window, steady if end - steady < self.window else -np.inf)
        sel = strain >= lo
        self.strain_window = (float(lo), float(end))
        stats = {}
        for c in self.columns:
            if c not in thermo:
                continue
            v = np.asarray(thermo[c], dtype=float)[sel]
            mean, se = block_average(v, self.n_blocks)
            stats[c] = {"mean": mean, "std": float(np.nanstd(v)) if len(v) else float("nan"), "sem": se,
                        "n": int(np.isfinite(v).sum())}
        self.stats = stats

    @computed
    def viscosity(self) -> float:
        return self.stats.get("viscosity", {}).get("mean", float("nan"))

    @computed
    def viscosity_std(self) -> float:
        return self.stats.get("viscosity", {}).get("std", float("nan"))
