"""Density profile along the gradient direction and layer detection.

ρ(z) is the number density of particle centres in slices of width Δz along z (periodic),

    ρ(z_b) = #{i : z_b − Δz/2 ≤ z_i < z_b + Δz/2} / (Lx Ly Δz),

so a uniform suspension has ρ(z) = N/V. Layers are the peaks of ρ(z) smoothed with a periodic Gaussian
of width ``smooth`` (d), found with ``scipy.signal.find_peaks`` with a prominence threshold relative to
the mean density; the layer spacing is the median distance between consecutive peaks (periodic). The
paper finds layers ≈ 0.9 d apart under strong shear.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks


class DensityProfile:
    """ρ(z) and layer detection.

    Parameters
    ----------
    bin_width: slice width Δz (d).
    smooth: Gaussian smoothing width before peak finding (d); 0 disables.
    prominence: minimum peak prominence relative to the mean density N/V.
    """

    def __init__(self, bin_width: float = 0.05, smooth: float = 0.1, prominence: float = 0.3):
        self.bin_width = float(bin_width)
        self.smooth = float(smooth)
        self.prominence = float(prominence)

    def compute(self, frame) -> "DensityProfile":
        box = frame.box
        nbins = max(1, int(round(box.lz / self.bin_width)))
        dz = box.lz / nbins
        counts = np.bincount(np.minimum((frame.positions[:, 2] / dz).astype(np.int64), nbins - 1), minlength=nbins)
        self._z = (np.arange(nbins) + 0.5) * dz
        self._rho = counts / (box.lx * box.ly * dz)
        self._mean = frame.n / box.volume
        sigma = self.smooth / dz
        self._smoothed = gaussian_filter1d(self._rho, sigma, mode="wrap") if sigma > 0 else self._rho.copy()
        # periodic peak finding: pad by a third of the profile on both sides, keep peaks in the middle copy
        pad = nbins // 3
        ext = np.concatenate([self._smoothed[-pad:], self._smoothed, self._smoothed[:pad]]) if pad else self._smoothed
        peaks, _ = find_peaks(ext, prominence=self.prominence * self._mean)
        peaks = peaks - pad
        peaks = np.unique(peaks[(peaks >= 0) & (peaks < nbins)])
        # sub-bin refinement by a parabola through the peak and its neighbours
        ym = self._smoothed[(peaks - 1) % nbins]
        y0 = self._smoothed[peaks]
        yp = self._smoothed[(peaks + 1) % nbins]
        denom = ym - 2 * y0 + yp
        with np.errstate(invalid="ignore", divide="ignore"):
            delta = np.where(denom < 0, 0.5 * (ym - yp) / denom, 0.0)
        self._peaks = ((peaks + 0.5 + np.clip(delta, -0.5, 0.5)) * dz) % box.lz
        self._peaks.sort()
        if len(self._peaks) >= 2:
            gaps = np.diff(np.concatenate([self._peaks, [self._peaks[0] + box.lz]]))
            self._spacing = float(np.median(gaps))
        else:
            self._spacing = float("nan")
        self._lz = box.lz
        return self

    @property
    def z(self) -> np.ndarray:
        """Slice centres (d)."""
        return self._z

    @property
    def rho(self) -> np.ndarray:
        """Number density per slice (d⁻³)."""
        return self._rho

    @property
    def rho_smoothed(self) -> np.ndarray:
        return self._smoothed

    @property
    def mean_density(self) -> float:
        return self._mean

    @property
    def peaks(self) -> np.ndarray:
        """Layer positions z (sorted, in [0, Lz))."""
        return self._peaks

    @property
    def n_layers(self) -> int:
        return len(self._peaks)

    @property
    def layer_spacing(self) -> float:
        """Median distance between consecutive layers (periodic); NaN with fewer than 2 layers."""
        return self._spacing

    @property
    def contrast(self) -> float:
        """Layering strength: std(ρ_smoothed) / mean ρ (≈ 0 when uniform)."""
        return float(np.std(self._smoothed) / self._mean)
