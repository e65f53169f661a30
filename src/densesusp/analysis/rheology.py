"""Rheology over strain: reading the thermo table, the steady window, block averages, window statistics.

- :func:`read_thermo` (from ``densesusp.io.thermo``) reads ``thermo.csv`` into a dict of float arrays; the relative
  viscosity is ``eta_r`` = η/η0 = 1 + σ_xz/(η0 γ̇) (old tables' ``viscosity`` = η_r − 1 and ``viscosity_r`` are read
  as ``eta_r``).
- :func:`steady_window` is the one averaging-window rule (analyze, report, sweep and the console use it): the last
  Δγ = ``window`` (5, the paper's) of the strain the run itself travelled, at most the last third of it (a short
  run, e.g. a frictional continuation, averages its last third, so that the steady test can still see a transient
  that reaches into the window). The strain travelled is Σ|Δγ| from the run's start (``run.json``'s
  ``start_strain``): the accumulated strain of a steady shear, 4 γ0 per cycle of an oscillation.
- :func:`steady_state_start` finds where the transient ends by the marginal standard error rule (MSER,
  White 1997) on blocks of ``block`` samples: the truncation d minimising ``Var(x[d:]) / (n − d)`` over the
  first half of the series (the steady test's first condition, analysis/steady.py).
- :func:`block_average` gives the mean and its standard error from ``n_blocks`` contiguous block means,
  ``SE = std(block means, ddof=1) / sqrt(n_blocks)`` (correlated samples: blocks longer than the correlation).
- :class:`Rheology` applies these to any thermo column over the window.
- :func:`thermo_note` says when a run's thermo.csv is incomplete: a row cut while being written (left out by
  ``read_thermo``), or a table that ends well before the trajectory (the strain of both last entries stated).
- :func:`with_nonbrownian_viscosity` adds ``eta_r_nonbrownian`` = 1 + (σ_xz − σ_xz^B)/(η0 γ̇): the viscosity
  without the Brownian pair virial. That virial has zero mean — the Brownian force of step n is drawn independently
  of the positions r^n it is multiplied with, at rest and under shear — so both estimate the same η, but its
  variance ∝ 1/(Δt γ̇²) makes it the dominant noise at low Pe (docs/validation.md: ≈ 2× smaller errors at
  γ̇ = 0.1). ``eta_r`` (everything, as the paper and LAMMPS) stays the quantity reported; this one is given
  beside it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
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
    """``thermo`` with ``eta_r_nonbrownian`` added (when it has the Brownian split and a nonzero rate)."""
    if "eta_r_nonbrownian" in thermo or not {"eta_r", "sigma_xz", "sigma_xz_brownian"} <= set(thermo):
        return thermo
    eta, sxz, sb = (np.asarray(thermo[c], dtype=float) for c in ("eta_r", "sigma_xz", "sigma_xz_brownian"))
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(sxz != 0, (eta - 1.0) / sxz, np.nan)  # 1/(η0 γ̇), constant over a run
    finite = scale[np.isfinite(scale)]
    if not len(finite):
        return thermo
    out = dict(thermo)
    rate = np.asarray(thermo["rate"], dtype=float) if "rate" in thermo else None
    if rate is not None and np.ptp(rate) > 0:  # stress control: 1/(η0 γ̇) row by row
        with np.errstate(divide="ignore", invalid="ignore"):
            eta0 = np.nanmedian(np.where(np.isfinite(scale), 1.0 / (scale * rate), np.nan))
            out["eta_r_nonbrownian"] = eta - sb / (eta0 * rate)
        return out
    out["eta_r_nonbrownian"] = eta - sb * np.median(finite)
    return out


STRAIN_WINDOW = 5.0  # the paper's Δγ in steady state


def start_strain_of(run_dir) -> float | None:
    """``start_strain`` of a run directory's run.json (None when there is none)."""
    from ..rundir import RunDirectory

    rd = RunDirectory(run_dir)
    if not rd.runinfo_path.is_file():
        return None
    try:
        value = rd.run_info().get("start_strain")
    except (ValueError, OSError):
        return None
    return float(value) if value is not None else None


def travelled_strain(strain, start_strain: float | None = None) -> np.ndarray:
    """Σ|Δγ| at each sample since ``start_strain`` (None: one sample spacing before the first sample)."""
    g = np.asarray(strain, dtype=float)
    if len(g) == 0:
        return np.zeros(0)
    steps = np.abs(np.diff(g))
    if start_strain is None:
        first = float(steps[0]) if len(steps) else 0.0
    else:
        first = abs(float(g[0]) - float(start_strain))
    return first + np.concatenate([[0.0], np.cumsum(steps)])


def window_width(strain, start_strain: float | None = None, window: float = STRAIN_WINDOW) -> float:
    """The strain width of the averaging window: min(``window``, a third of the strain travelled)."""
    travelled = travelled_strain(strain, start_strain)
    return min(float(window), float(travelled[-1]) / 3.0) if len(travelled) else 0.0


def steady_window(strain, start_strain: float | None = None, window: float = STRAIN_WINDOW) -> np.ndarray:
    """The samples of the averaging window (a boolean mask; see the module docstring): the last
    :func:`window_width` of the strain travelled since ``start_strain``."""
    travelled = travelled_strain(strain, start_strain)
    if len(travelled) == 0:
        return np.zeros(0, dtype=bool)
    total = float(travelled[-1])
    return travelled >= total - window_width(strain, start_strain, window) - 1e-12 * max(total, 1.0)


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
    """Steady-state statistics of thermo columns over the window of :func:`steady_window`.

    Parameters
    ----------
    window: strain window Δγ at the end of the run (default 5; at most a third of the run's strain).
    columns: columns to summarise (those present are used).
    n_blocks: blocks for the standard error.
    start_strain: the strain the run started from (default: ``run.json`` beside a thermo.csv path, else one
        sample spacing before the first sample).
    """

    def __init__(self, window: float = STRAIN_WINDOW, columns=("eta_r", "eta_r_nonbrownian", "sigma_xz", "pressure",
                                                               "temperature", "temperature_rot"),
                 n_blocks: int = 10, start_strain: float | None = None):
        self.window = float(window)
        self.columns = tuple(columns)
        self.n_blocks = int(n_blocks)
        self.start_strain = start_strain

    steady_state_strain = Result("Strain at which the transient ends (MSER on eta_r): the steady test's first "
                                 "condition.")
    strain_window = Result("(start, end) strain of the averaging window (its first and last sample).")
    window_mask = Result("Boolean mask of the window's samples.")
    window_width = Result("The window's strain width Δγ used: min(window, a third of the run's strain).")
    stats = Result("{column: {mean, std, sem, n}} over the window.")

    def compute(self, system, **kwargs) -> "Rheology":
        """The base signature, ``system`` a thermo table instead of a frame: a dict of arrays (``read_thermo``)
        or a path to thermo.csv; a keyword ``_compute`` does not take is refused as by the base."""
        self._check_keywords(kwargs)
        return self._guarded(self._compute, system, **kwargs)

    def _compute(self, thermo) -> None:
        start_strain = self.start_strain
        if not isinstance(thermo, dict):
            if start_strain is None:
                start_strain = start_strain_of(Path(thermo).parent)
            thermo = read_thermo(thermo)
        thermo = with_nonbrownian_viscosity(thermo)
        if "strain" not in thermo:
            raise InputError("Rheology: the thermo table has no 'strain' column: give a thermo.csv written by densesusp")
        strain = np.asarray(thermo["strain"], dtype=float)
        key = "eta_r" if "eta_r" in thermo else next((c for c in self.columns if c in thermo), None)
        steady_index = steady_state_start(thermo[key]) if key else 0
        self.steady_state_strain = float(strain[steady_index]) if len(strain) else float("nan")
        sel = steady_window(strain, start_strain, self.window)
        self.window_mask = sel
        self.window_width = window_width(strain, start_strain, self.window)
        self.strain_window = (float(strain[sel][0]), float(strain[-1])) if sel.any() else (math.nan, math.nan)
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
    def eta_r(self) -> float:
        """Mean relative viscosity over the window."""
        return self.stats.get("eta_r", {}).get("mean", float("nan"))

    @computed
    def eta_r_sem(self) -> float:
        """Its block standard error."""
        return self.stats.get("eta_r", {}).get("sem", float("nan"))

    @computed
    def eta_r_std(self) -> float:
        """The standard deviation of the samples in the window."""
        return self.stats.get("eta_r", {}).get("std", float("nan"))
