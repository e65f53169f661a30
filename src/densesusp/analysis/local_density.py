"""Local volume fraction around each particle.

    φ_l^i = N_l^i V_p / V_l,    V_p = π/6 (d = 1),    V_l = (4/3) π R³  (R = 5 d, the paper's choice)

N_l^i the number of particle centres within |d_ij| < R of particle i under the Lees–Edwards minimum image,
the particle itself included (the paper: "the number of particles within 5 particle diameters"). For a uniform
suspension ⟨φ_l⟩ → φ = N V_p / V.

Spheres of several sizes (a frame with ``radii``): the real volumes of the spheres whose centres lie within R,

    φ_l^i = Σ_{j: |d_ij| < R, j = i included} (4/3)π a_j³ / V_l,

so ⟨φ_l⟩ → φ = Σ_j (4/3)π a_j³ / V again (a sphere counts whole where its centre is inside, as above); a frame
without sizes gives the numbers above bit for bit.

Modes of the distribution (:func:`histogram_modes`): the peaks of the φ_l histogram (bin 0.005) smoothed with a
Gaussian of width ``smooth`` (0.01), found with ``scipy.signal.find_peaks`` and kept when their prominence is at
least ``min_prominence`` (0.1) of the highest peak. The paper's ordered state is bimodal, peaks ≈ 0.58 (hexagonal
domains) and ≈ 0.49 (defects); at φ = 0.54 a liquid of 10^5 particles has one peak of std ≈ 0.006 at R = 5 d.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

from ..errors import InputError
from .base import Compute, Result
from .neighbors import sphere_counts, sphere_pairs

PHI_BINS = np.linspace(0.3, 0.8, 101)  # the φ_l histogram edges everywhere (bin 0.005)
PHI_BINS.flags.writeable = False  # shared by every instance
RADIUS = 5.0  # the paper's R (d)


def local_phi_radius(box, radius: float = RADIUS) -> float:
    """The radius analyze, report and the figures use: ``radius``, or 0.49 × the smallest box length when that is
    smaller (the sphere must fit in the periodic box; summary.json notes the clamp)."""
    return float(min(radius, 0.49 * min(box.lx, box.ly, box.lz)))


class LocalVolumeFraction(Compute):
    """φ_l per particle (see module docstring).

    Parameters
    ----------
    radius: R (d), default 5; must be below half the box length.
    bins: φ histogram edges used by :meth:`histogram`.
    """

    n_local = Result("N_l (self included).")
    local_phi = Result("φ_l per particle (N).")
    global_phi = Result("φ = N V_p / V of the frame (Σ_i (4/3)π a_i³ / V with sizes).")

    def __init__(self, radius: float = 5.0, bins=None):
        self.radius = float(radius)
        self.bins = PHI_BINS if bins is None else np.asarray(bins, dtype=float)

    def _compute(self, frame) -> None:
        half = 0.5 * min(frame.box.lx, frame.box.ly, frame.box.lz)
        if self.radius > half:
            raise InputError(f"LocalVolumeFraction: radius = {self.radius:g} d is more than half the shortest box "
                             f"length ({frame.box.lx:.4g} × {frame.box.ly:.4g} × {frame.box.lz:.4g} d): pass "
                             f"radius <= {half:.4g}")
        counts = sphere_counts(frame, self.radius) + 1  # self included
        self.n_local = counts
        if frame.radii is None:
            self.local_phi = counts * (np.pi / 6.0) / (4.0 / 3.0 * np.pi * self.radius**3)
        else:
            self.local_phi = self._sized(frame) / (4.0 / 3.0 * np.pi * self.radius**3)
        self.global_phi = frame.volume_fraction

    def _sized(self, frame, chunk: int = 20000) -> np.ndarray:
        """Σ_j (4/3)π a_j³ over the centres within R of each particle, itself included (queries in chunks)."""
        volume = (4.0 / 3.0) * np.pi * frame.radii**3
        total = volume.copy()
        for start in range(0, frame.n, chunk):
            query = np.arange(start, min(frame.n, start + chunk), dtype=np.int64)
            pl = sphere_pairs(frame, self.radius, query=query)
            total[query] += np.bincount(pl.i - start, weights=volume[pl.j], minlength=len(query))
        return total

    def histogram(self, mask=None, density: bool = True):
        """(counts or pdf, edges) of φ_l over all particles or ``mask``."""
        values = self.local_phi if mask is None else self.local_phi[mask]
        return np.histogram(values, bins=self.bins, density=density and len(values) > 0)


def histogram_modes(values, bins=None, smooth: float = 0.01, min_prominence: float = 0.1) -> list[tuple[float, float]]:
    """Modes of a distribution: [(position, height relative to the highest), ...], highest first (see the module
    docstring); an empty list for no values."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return []
    edges = PHI_BINS if bins is None else np.asarray(bins, dtype=float)
    counts, edges = np.histogram(values, bins=edges)
    width = edges[1] - edges[0]
    smoothed = gaussian_filter1d(counts.astype(np.float64), smooth / width, mode="constant") if smooth else counts
    top = smoothed.max()
    if top <= 0:
        return []
    # pad with zeros so a peak at the edge of the range is still a peak
    peaks, _ = find_peaks(np.r_[0.0, smoothed, 0.0], prominence=min_prominence * top)
    peaks = peaks - 1
    centres = 0.5 * (edges[:-1] + edges[1:])
    order = np.argsort(-smoothed[peaks])
    return [(float(centres[p]), float(smoothed[p] / top)) for p in peaks[order]]
