"""Static structure factor on the reciprocal lattice of the sheared box: Bragg peaks of shear-induced crystals.

    S(k) = |Σ_j exp(i k·r_j)|² / N

at the wave vectors compatible with the Lees–Edwards periodicity. The box's lattice vectors are a1 = (Lx, 0, 0),
a2 = (0, Ly, 0), a3 = (s, 0, Lz) with s the x-shift of the image across z (``box.shift``), so

    k(n1, n2, n3) = 2π ( n1/Lx,  n2/Ly,  (n3 − n1 s/Lx) / Lz ),

for integer n, and k·a_i = 2π n_i. The phase separates over the three indices,

    k·r = 2π ( n1 u + n2 v + n3 w ),   u = (x − s z/Lz)/Lx,  v = y/Ly,  w = z/Lz,

so for each n1 the sums over particles of all (n2, n3) are one complex matrix product
Σ_j e^{2πi n1 u_j} e^{2πi n2 v_j} e^{2πi n3 w_j} = (A^T B)_{n2 n3} with A_j,n2 = e^{2πi (n1 u_j + n2 v_j)} and
B_j,n3 = e^{2πi n3 w_j}: a BLAS product instead of N × M complex exponentials (N = 16,000: 3.4 s instead of 157),
over the whole index box and kept where |k| is in the shell. A liquid has S ≈ 1 (S → S(k) of the liquid), a
crystal whose planes fit the box has S ≈ N·exp(−k²⟨u²⟩) at its reciprocal vectors. Unlike ρ(z) and the z-slab ψ6,
which see only layers normal to the gradient, the peaks find a crystal in any orientation the box admits: e.g.
sliding hexagonal layers tilted about the flow axis (docs/validation.md, the study at γ̇ = 1). S(−k) = S(k), so
only one of each pair is listed.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .base import Compute, Result, computed


class StructureFactor(Compute):
    """S(k) on the box's reciprocal lattice for k_min ≤ |k| ≤ k_max.

    Parameters
    ----------
    k_min, k_max: the shell of |k| searched (default 5.5 … 9: the first peak of a dense suspension, 2π/0.9 ≈ 7).
    chunk: particles summed at once (memory ≈ 16 bytes × chunk × the index ranges of n2 and n3).
    """

    indices = Result("(M, 3) integer reciprocal-lattice indices, sorted by S descending.")
    k = Result("(M, 3) wave vectors, in the order of ``indices``.")
    S = Result("S(k) at those wave vectors.")
    n_points = Result("N of the frame.")

    def __init__(self, k_min: float = 5.5, k_max: float = 9.0, chunk: int = 20000):
        if not 0 < k_min < k_max:
            raise InputError(f"StructureFactor: k_min = {k_min}, k_max = {k_max} is not allowed: 0 < k_min < k_max")
        self.k_min, self.k_max, self.chunk = float(k_min), float(k_max), int(chunk)

    def _index_ranges(self, box) -> list[int]:
        lx, ly, lz, s = box.lx, box.ly, box.lz, box.shift
        m = [int(np.ceil(self.k_max * length / (2 * np.pi))) + 1 for length in (lx, ly, lz)]
        m[2] += int(np.ceil(m[0] * abs(s) / lx))  # the tilt moves k_z by n1 s/(Lx Lz)
        return m

    def _in_shell(self, box, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The k of integer indices n and which of them are in the shell, one of each ±k pair."""
        lx, ly, lz, s = box.lx, box.ly, box.lz, box.shift
        k = 2 * np.pi * np.stack([n[:, 0] / lx, n[:, 1] / ly, (n[:, 2] - n[:, 0] * s / lx) / lz], axis=1)
        kk = np.linalg.norm(k, axis=1)
        # one of ±k: the first nonzero component of n positive
        first = np.where(n[:, 0] != 0, n[:, 0], np.where(n[:, 1] != 0, n[:, 1], n[:, 2]))
        return k, (kk >= self.k_min) & (kk <= self.k_max) & (first > 0)

    def wave_vectors(self, box) -> tuple[np.ndarray, np.ndarray]:
        """(n (M, 3) integers, k (M, 3)) in the shell, one of each ±k pair."""
        axes = [np.arange(-mi, mi + 1) for mi in self._index_ranges(box)]
        n = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        k, sel = self._in_shell(box, n)
        return n[sel], k[sel]

    def _compute(self, frame) -> None:
        pos = np.asarray(frame.positions, dtype=np.float64)
        box = frame.box
        m1, m2, m3 = self._index_ranges(box)
        n2 = np.arange(-m2, m2 + 1)
        n3 = np.arange(-m3, m3 + 1)
        u = (pos[:, 0] - box.shift * pos[:, 2] / box.lz) / box.lx
        v, w = pos[:, 1] / box.ly, pos[:, 2] / box.lz
        # rho[n1, n2, n3] = Σ_j e^{2πi (n1 u_j + n2 v_j + n3 w_j)}, n1 ≥ 0 (n1 < 0: the −k of n1 > 0)
        rho = np.zeros((m1 + 1, len(n2), len(n3)), dtype=np.complex128)
        for c in range(0, len(pos), self.chunk):
            ev = np.exp(2j * np.pi * v[c:c + self.chunk, None] * n2)
            b = np.exp(2j * np.pi * w[c:c + self.chunk, None] * n3)
            eu = np.exp(2j * np.pi * u[c:c + self.chunk])
            pu = np.ones_like(eu)  # e^{2πi n1 u}, advanced by one factor eu per n1
            for n1 in range(m1 + 1):
                rho[n1] += (ev * pu[:, None]).T @ b
                pu *= eu
        n = np.stack(np.meshgrid(np.arange(m1 + 1), n2, n3, indexing="ij"), axis=-1).reshape(-1, 3)
        k, sel = self._in_shell(box, n)
        n, k = n[sel], k[sel]
        s = np.abs(rho.reshape(-1)[sel]) ** 2 / len(pos)
        order = np.argsort(s, kind="stable")[::-1]
        self.indices, self.k, self.S = n[order], k[order], s[order]
        self.n_points = len(pos)

    @computed
    def peak(self) -> float:
        """The largest S in the shell."""
        return float(self.S[0]) if len(self.S) else float("nan")

    @computed
    def crystallinity(self) -> float:
        """Largest S divided by N: ≈ 0 for a liquid (S ~ 1), → 1 for a perfect crystal that fits the box."""
        return self.peak / self.n_points

    def plot(self, ax=None, bins: int = 40):
        """Draw S at every wave vector against |k|, the means of ``bins`` shells between k_min and k_max and the
        largest peak, on a log axis (``ax``, or new axes when None); returns the axes."""
        S = self.S
        ax = self._axes(ax)
        kk = np.linalg.norm(self.k, axis=1)
        ax.plot(kk, S, ".", ms=2, color="0.6", label="each k of the box")
        edges = np.linspace(self.k_min, self.k_max, bins + 1)
        idx = np.digitize(kk, edges) - 1
        ok = (idx >= 0) & (idx < bins)
        cnt = np.bincount(idx[ok], minlength=bins)
        mean = np.bincount(idx[ok], weights=S[ok], minlength=bins) / np.maximum(cnt, 1)
        ax.plot(0.5 * (edges[1:] + edges[:-1])[cnt > 0], mean[cnt > 0], color="C0", lw=1.5, label="shell mean")
        top = self.peaks(1)[0] if len(S) else None
        if top:  # marked on the peak, named in the legend (a text beside it would cover other points)
            ax.plot([top["k"]], [top["S"]], "v", color="C3", ms=7,
                    label=f"largest: n = {top['n']}, S = {top['S']:.3g}")
        ax.set_yscale("log")
        ax.set_xlabel("|k| d")
        ax.set_ylabel("S(k)")
        return ax

    def peaks(self, count: int = 6) -> list[dict]:
        """The ``count`` largest: index n, |k|, the unit normal of the planes and S."""
        out = []
        for n, k, s in zip(self.indices[:count], self.k[:count], self.S[:count]):
            kk = float(np.linalg.norm(k))
            out.append({"n": tuple(int(v) for v in n), "k": kk, "spacing": 2 * np.pi / kk,
                        "normal": tuple(float(v) for v in k / kk), "S": float(s)})
        return out
