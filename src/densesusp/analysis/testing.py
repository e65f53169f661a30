"""Reference configurations for tests and benchmarks (lattices, layers, ideal gas) and a GSD writer.

All return internal positions in ``[0, L)`` and box lengths ``(Lx, Ly, Lz)``.
"""

from __future__ import annotations

import numpy as np

from ..box import LeesEdwardsBox
from ..errors import InputError


def _cells(basis, cells, a):
    g = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"), axis=-1).reshape(-1, 3)
    pos = ((g[:, None, :] + np.asarray(basis, dtype=float)[None]) * a).reshape(-1, 3)
    return pos, tuple(float(c * a) for c in cells)


def fcc(cells=(4, 4, 4), a: float = 1.0):
    """fcc lattice, cubic cell a (nearest neighbours a/√2)."""
    return _cells([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]], cells, a)


def simple_cubic(cells=(4, 4, 4), a: float = 1.0):
    return _cells([[0, 0, 0]], cells, a)


def fcc_at(n_cells: int, phi: float):
    """fcc with n_cells³ cubic cells at volume fraction phi (4 n³ particles, d = 1)."""
    a = (4 * np.pi / 6 / phi) ** (1 / 3)
    return fcc((n_cells,) * 3, a)


def triangular_layers(nx: int, ny: int, n_layers: int, a: float = 1.0, spacing: float = 0.9,
                      stacking: str = "ABC", z0: float = 0.25):
    """Close-packed (triangular, spacing a) xy layers stacked along z; ny must be even; ABC, AB or AA stacking."""
    if ny % 2:
        raise InputError(f"ny = {ny} is not allowed: an even number (a periodic triangular layer)")
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    x0 = (i + 0.5 * (j % 2)) * a
    y0 = j * a * np.sqrt(3) / 2
    shifts = {"ABC": 3, "AB": 2, "AA": 1}[stacking]
    pts = []
    for k in range(n_layers):
        s = k % shifts
        pts.append(np.stack([x0.ravel() + s * a / 2, y0.ravel() + s * a * np.sqrt(3) / 6,
                             np.full(x0.size, z0 + k * spacing)], axis=1))
    pos = np.concatenate(pts)
    return pos, (nx * a, ny * a * np.sqrt(3) / 2, n_layers * spacing)


def square_layers(nx: int, ny: int, n_layers: int, a: float = 1.0, spacing: float = 0.9, z0: float = 0.25):
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    pts = [np.stack([i.ravel() * a + (k % 2) * a / 2, j.ravel() * a + (k % 2) * a / 2,
                     np.full(i.size, z0 + k * spacing)], axis=1) for k in range(n_layers)]
    return np.concatenate(pts), (nx * a, ny * a, n_layers * spacing)


def ideal_gas(n: int, lengths, seed: int = 0):
    rng = np.random.default_rng(seed)
    lengths = np.broadcast_to(np.asarray(lengths, dtype=float), (3,))
    return rng.uniform(0, 1, (n, 3)) * lengths, tuple(lengths)


def dense_sheared_frame(n_cells: int = 30, phi: float = 0.54, strain: float = 0.37, seed: int = 0,
                        jitter: float = 0.1, n_contacts: int | None = None):
    """A dense jittered-fcc configuration (4 n³ particles) with a per-particle stress and contacts, for the bench."""
    from .frame import Frame
    from .neighbors import sphere_pairs

    rng = np.random.default_rng(seed)
    pos, lengths = fcc_at(n_cells, phi)
    pos = pos + rng.normal(scale=jitter, size=pos.shape)
    box = LeesEdwardsBox(*lengths, strain=strain)
    box.wrap(pos)
    n = len(pos)
    stress = rng.normal(scale=3000.0, size=(n, 9))
    stress[:, 2] += rng.lognormal(mean=7.0, sigma=1.0, size=n)
    parts = {"lubrication": 0.6 * stress[:, 2], "brownian": 0.4 * stress[:, 2]}
    frame = Frame(pos, box, step=1000, stress=stress, stress_xz_parts=parts)
    pl = sphere_pairs(frame, 1.0)
    keep = pl.i < pl.j
    contacts = np.stack([pl.i[keep], pl.j[keep]], axis=1)
    if n_contacts is not None and len(contacts) > n_contacts:
        contacts = contacts[rng.choice(len(contacts), n_contacts, replace=False)]
    frame.contacts = contacts
    frame.normal_force = rng.uniform(0, 10, len(contacts))
    return frame


def write_gsd(path, frames, float64_log: bool = True) -> None:
    """Write frames in the densesusp GSD schema (docs/data_model.md)."""
    import gsd.hoomd

    with gsd.hoomd.open(str(path), "w") as traj:
        for fr in frames:
            g = gsd.hoomd.Frame()
            g.configuration.step = int(fr.step)
            g.configuration.box = fr.box.gsd_box()
            g.particles.N = fr.n
            g.particles.position = fr.box.to_gsd_positions(fr.positions).astype(np.float32)
            g.particles.diameter = np.ones(fr.n, dtype=np.float32)
            g.log["densesusp/strain"] = np.array([fr.strain])
            if float64_log:
                g.log["particles/densesusp/position"] = fr.positions
            if fr.stress is not None:
                g.log["particles/densesusp/stress"] = fr.stress
                for k, v in fr.stress_xz_parts.items():
                    g.log[f"particles/densesusp/stress_xz_{k}"] = v
            if fr.contacts is not None and len(fr.contacts):
                g.bonds.N = len(fr.contacts)
                g.bonds.types = ["contact"]
                g.bonds.typeid = np.zeros(len(fr.contacts), dtype=np.uint32)
                g.bonds.group = fr.contacts.astype(np.uint32)
                if fr.normal_force is not None:
                    g.log["bonds/densesusp/normal_force"] = np.asarray(fr.normal_force, dtype=float)
            traj.append(g)
