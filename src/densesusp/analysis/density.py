"""Density profile along the gradient direction and layer detection.

ρ(z) is the number density of particle centres in slices of width Δz along z (periodic),

    ρ(z_b) = #{i : z_b − Δz/2 ≤ z_i < z_b + Δz/2} / (Lx Ly Δz),

so a uniform suspension has ρ(z) = N/V. Candidate layers are the peaks of ρ(z) smoothed with a periodic Gaussian
of width ``smooth`` (d), found with ``scipy.signal.find_peaks`` with a prominence threshold relative to the mean
density. The layer spacing is the median distance between consecutive peaks (periodic). The paper finds layers
≈ 0.9 d apart under strong shear.

Whether the frame is layered at all is a test that can say no: the contrast c = std(ρ_smoothed)/⟨ρ⟩ is compared
with the contrast of the same N centres placed at random (Poisson counts in the slices, the same smoothing),

    c_noise = sqrt( Σ_k g_k² / μ ),    μ = N / n_slices,   g the smoothing kernel (Σ_k g_k = 1),

and the frame is layered iff c > ``significance`` · c_noise (default 3). A dense liquid fluctuates less than Poisson
at long wavelengths and at most ≈ S(k) ≈ 3 times more near its first peak, while layers 0.9 d apart give c ≈ 1;
random peaks of the noise are not layers. ``n_layers`` and ``peaks`` report layers only when the test says yes
(``candidate_peaks`` keeps the peaks of the profile in any case).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from .base import Compute, Result, computed


class DensityProfile(Compute):
    """ρ(z) and layer detection.

    Parameters
    ----------
    bin_width: slice width Δz (d).
    smooth: Gaussian smoothing width before peak finding (d); 0 disables.
    prominence: minimum peak prominence relative to the mean density N/V.
    significance: the contrast must exceed this many times the random-placement contrast to call the frame layered.
    """

    z = Result("Slice centres (d).")
    rho = Result("Number density per slice (d⁻³).")
    rho_smoothed = Result("ρ(z) after the periodic Gaussian smoothing.")
    mean_density = Result("N/V.")
    candidate_peaks = Result("Peaks of the smoothed ρ(z), sorted in [0, Lz), whether or not the frame is layered.")
    noise_contrast = Result("Contrast of N centres at random with the same slices and smoothing (c_noise).")

    def __init__(self, bin_width: float = 0.05, smooth: float = 0.1, prominence: float = 0.3,
                 significance: float = 3.0):
        self.bin_width = float(bin_width)
        self.smooth = float(smooth)
        self.prominence = float(prominence)
        self.significance = float(significance)

    def _compute(self, frame) -> None:
        box = frame.box
        nbins = max(1, int(round(box.lz / self.bin_width)))
        dz = box.lz / nbins
        counts = np.bincount(np.minimum((frame.positions[:, 2] / dz).astype(np.int64), nbins - 1), minlength=nbins)
        self.z = (np.arange(nbins) + 0.5) * dz
        self.rho = counts / (box.lx * box.ly * dz)
        self.mean_density = frame.n / box.volume
        sigma = self.smooth / dz
        smoothed = gaussian_filter1d(self.rho, sigma, mode="wrap") if sigma > 0 else self.rho.copy()
        self.rho_smoothed = smoothed
        delta = np.zeros(nbins)
        delta[0] = 1.0
        kernel = gaussian_filter1d(delta, sigma, mode="wrap") if sigma > 0 else delta
        self.noise_contrast = float(np.sqrt(np.sum(kernel**2) / (frame.n / nbins)))
        # periodic peak finding: pad by a third of the profile on both sides, keep peaks in the middle copy
        pad = nbins // 3
        ext = np.concatenate([smoothed[-pad:], smoothed, smoothed[:pad]]) if pad else smoothed
        peaks, _ = find_peaks(ext, prominence=self.prominence * self.mean_density)
        peaks = peaks - pad
        peaks = np.unique(peaks[(peaks >= 0) & (peaks < nbins)])
        # sub-bin refinement by a parabola through the peak and its neighbours
        ym = smoothed[(peaks - 1) % nbins]
        y0 = smoothed[peaks]
        yp = smoothed[(peaks + 1) % nbins]
        denom = ym - 2 * y0 + yp
        with np.errstate(invalid="ignore", divide="ignore"):
            shift = np.where(denom < 0, 0.5 * (ym - yp) / denom, 0.0)
        self.candidate_peaks = np.sort(((peaks + 0.5 + np.clip(shift, -0.5, 0.5)) * dz) % box.lz)
        self._lz = box.lz

    def plot(self, ax=None, offset: float = 0.0, label: str | None = None, **style):
        """Draw ρ(z) (shifted up by ``offset``) on ``ax`` (new axes when None); returns the axes (freud's style)."""
        rho = self.rho
        ax = self._axes(ax)
        ax.plot(self.z, rho + offset, label=label, **{"lw": 1.2, **style})
        ax.set_xlabel("z / d (gradient)")
        ax.set_ylabel("ρ(z) (d⁻³)")
        return ax

    @computed
    def contrast(self) -> float:
        """Layering strength: std(ρ_smoothed) / mean ρ (≈ c_noise when uniform)."""
        return float(np.std(self.rho_smoothed) / self.mean_density)

    @computed
    def layered(self) -> bool:
        """The test of the module docstring: contrast > significance × noise_contrast, with two peaks at least."""
        return bool(self.contrast > self.significance * self.noise_contrast and len(self.candidate_peaks) >= 2)

    @computed
    def peaks(self) -> np.ndarray:
        """Layer positions z (sorted, in [0, Lz)); empty when the frame is not layered."""
        return self.candidate_peaks if self.layered else np.zeros(0)

    @computed
    def n_layers(self) -> int:
        """Number of layers; 0 when the frame is not layered."""
        return len(self.peaks)

    @computed
    def layer_spacing(self) -> float:
        """Median distance between consecutive layers (periodic); NaN when not layered."""
        p = self.peaks
        if len(p) < 2:
            return float("nan")
        return float(np.median(np.diff(np.concatenate([p, [p[0] + self._lz]]))))
