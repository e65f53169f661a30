"""Stress localisation: distribution of per-particle σ^i_xz and the local φ of high-stress particles.

σ^i_xz is the per-particle virial summand (units stress × volume, as LAMMPS ``stress/atom``; index order
r_x F_z, ``stress[:, 2]``; σ^i_zx is ``stress[:, 6]``), Σ_i σ^i / V = σ, Brownian part included at the
run's Δt (MODEL.md). High-stress particles are selected

- by threshold: σ^i_xz > σ_t (paper: 15,000 kT, ≈ top 1 % frictionless, ≈ 35 % with friction), and
- by quantile: σ^i_xz above the ``quantile`` of the frame's distribution (σ_t depends on Δt through the
  Brownian part, so the quantile is the portable selection).

Their φ_l histograms are compared with all particles'. :class:`TimeAveragedStress` gives the time-averaged
variant (mean σ^i_xz over frames), to pass as ``sigma_xz`` to :meth:`StressLocalisation.compute`.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import Compute, Result, as_frame, computed
from .local_density import PHI_BINS


class StressLocalisation(Compute):
    """Per-particle σ_xz distribution and high-stress selection.

    Parameters
    ----------
    threshold: σ_t (stress × volume units), default 15000.
    quantile: quantile selection (default 0.99, top 1 %).
    stress_bins: number of bins (or edges) of the σ_xz histogram.
    phi_bins: edges of the φ_l histograms.
    """

    def __init__(self, threshold: float = 15000.0, quantile: float = 0.99, stress_bins=200, phi_bins=None):
        if not 0.0 < quantile < 1.0:
            raise InputError(f"StressLocalisation: quantile = {quantile} is not allowed: a number in (0, 1)")
        self.threshold = float(threshold)
        self.quantile = float(quantile)
        self.stress_bins = stress_bins
        self.phi_bins = PHI_BINS if phi_bins is None else np.asarray(phi_bins, dtype=float)

    sigma_xz = Result("σ^i_xz per particle (stress × volume).")
    high_stress = Result("Mask σ^i_xz > threshold.")
    quantile_threshold = Result("σ_xz value of the ``quantile``.")
    high_stress_quantile = Result("Mask σ^i_xz > quantile_threshold.")
    stress_histogram = Result("(pdf, edges) of σ^i_xz.")
    local_phi = Result("φ_l per particle as given to compute (or None).")

    def compute(self, system=None, local_phi=None, sigma_xz=None) -> "StressLocalisation":
        """From the per-particle stress of ``system`` (Frame, gsd.hoomd.Frame) or an explicit ``sigma_xz`` array,
        with optional φ_l per particle."""
        frame = None if system is None else as_frame(system)
        return self._guarded(self._compute, frame, local_phi, sigma_xz)

    def _compute(self, frame, local_phi, sigma_xz) -> None:
        if sigma_xz is None:
            if frame is None or frame.stress is None:
                raise InputError("StressLocalisation: the frame has no per-particle stress (and no sigma_xz given): "
                                 "give sigma_xz=, or a frame written with run.frame_contents including stress")
            sigma_xz = frame.stress[:, 2]
        s = np.asarray(sigma_xz, dtype=np.float64)
        self.sigma_xz = s
        self.high_stress = s > self.threshold
        self.quantile_threshold = q = float(np.quantile(s, self.quantile))
        self.high_stress_quantile = s > q
        self.stress_histogram = np.histogram(s, bins=self.stress_bins, density=True)
        self.local_phi = None if local_phi is None else np.asarray(local_phi, dtype=np.float64)

    @computed
    def high_fraction(self) -> float:
        return float(np.mean(self.high_stress))

    @computed
    def threshold_as_quantile(self) -> float:
        """Fraction of particles at or below σ_t (the quantile σ_t corresponds to)."""
        return float(1.0 - self.high_fraction)

    def _phi_hist(self, mask):
        if self.local_phi is None:
            raise InputError("StressLocalisation: the φ histograms need local_phi: call compute(..., local_phi=...)")
        v = self.local_phi if mask is None else self.local_phi[mask]
        h, _ = np.histogram(v, bins=self.phi_bins, density=len(v) > 0)
        return h

    @computed
    def phi_histogram_all(self) -> np.ndarray:
        return self._phi_hist(None)

    @computed
    def phi_histogram_high(self) -> np.ndarray:
        return self._phi_hist(self.high_stress)

    @computed
    def phi_histogram_high_quantile(self) -> np.ndarray:
        return self._phi_hist(self.high_stress_quantile)

    def _mean_phi(self, mask) -> float:
        phi = self.local_phi
        return float(np.mean(phi[mask])) if phi is not None and mask.any() else float("nan")

    @computed
    def mean_phi_high(self) -> float:
        return self._mean_phi(self.high_stress)

    @computed
    def mean_phi_high_quantile(self) -> float:
        """Mean φ_l of the particles above the quantile (the portable selection)."""
        return self._mean_phi(self.high_stress_quantile)


class TimeAveragedStress:
    """Running mean of σ^i_xz over frames (same particles in every frame)."""

    def __init__(self):
        self._sum = None
        self._n = 0

    def accumulate(self, system) -> "TimeAveragedStress":
        frame = as_frame(system)
        if frame.stress is None:
            return self
        s = frame.stress[:, 2]
        self._sum = s.copy() if self._sum is None else self._sum + s
        self._n += 1
        return self

    @property
    def n_frames(self) -> int:
        return self._n

    @property
    def sigma_xz(self) -> np.ndarray | None:
        return None if self._sum is None else self._sum / self._n
