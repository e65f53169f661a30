"""Local volume fraction, 3D and in-layer g(r) on reference configurations."""

import numpy as np
import pytest

from densesusp.analysis import RDF3D, Frame, InLayerRDF, LocalVolumeFraction
from densesusp.analysis.testing import fcc_at, ideal_gas, triangular_layers
from densesusp.box import LeesEdwardsBox


@pytest.mark.parametrize("strain", [0.0, 0.25])
def test_local_phi_uniform_lattice(strain):
    # strain 0.25 with 8 cells: shift = 2 cells, a lattice translation
    pos, lengths = fcc_at(8, 0.54)
    lp = LocalVolumeFraction().compute(Frame.from_arrays(pos, lengths, strain=strain))
    assert np.all(lp.n_local == lp.n_local[0])  # every particle sees the same environment
    # the count is the number of lattice sites within 5 d (self included): equal to the global φ up to
    # the discreteness of the lattice shells (≈ 3 % at R = 5)
    a = lengths[0] / 8
    g = np.stack(np.meshgrid(*[np.arange(-5, 6)] * 3, indexing="ij"), -1).reshape(-1, 3)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    sites = ((g[:, None] + basis[None]) * a).reshape(-1, 3)
    assert lp.n_local[0] == np.sum(np.einsum("ij,ij->i", sites, sites) < 25.0)
    assert lp.local_phi.mean() == pytest.approx(0.54, rel=0.03)
    assert lp.global_phi == pytest.approx(0.54)


def test_local_phi_counts_self_and_images():
    f = Frame.from_arrays([[1.0, 1.0, 0.2], [1.0 + 3.0 + 0.5, 1.0, 11.9]], (12.0, 12.0, 12.0), strain=0.25)
    # particle 1 sits 0.3 below particle 0's image across the z face, which is shifted by +3 in x
    lp = LocalVolumeFraction(radius=1.0).compute(f)
    assert np.array_equal(lp.n_local, [2, 2])
    f2 = Frame.from_arrays(f.positions, f.box, strain=0.0)
    assert np.array_equal(LocalVolumeFraction(radius=1.0).compute(f2).n_local, [1, 1])


def test_ideal_gas_g_is_one():
    pos, lengths = ideal_gas(40000, (34.0, 34.0, 34.0), seed=7)
    f = Frame.from_arrays(pos, lengths, strain=0.41)
    g3 = RDF3D(r_max=5.0).compute(f)
    assert np.abs(g3.gr[g3.r > 1.0].mean() - 1.0) < 0.01
    assert np.abs(g3.gr[g3.r > 1.0] - 1.0).max() < 0.1
    g2 = InLayerRDF(r_max=5.0).compute(f)
    big = g2.r > 1.0
    assert np.abs(g2.gr_all[big].mean() - 1.0) < 0.01
    assert np.abs(g2.gr_all[big] - 1.0).max() < 0.1
    assert np.nanmean(g2.gr[:, big]) == pytest.approx(1.0, abs=0.02)
    assert g2.gr.shape == (17, 100)


def test_in_layer_g_triangular_peaks():
    pos, lengths = triangular_layers(20, 20, 6)
    g = InLayerRDF(r_max=3.0, bin_width=0.05).compute(Frame.from_arrays(pos + [0.01, 0.01, 0], lengths))
    # the triangular shells at 1, √3, 2 hold 6, 6, 6 neighbours: the integral of the peak counts them
    dens = 399 / (lengths[0] * lengths[1])  # ρ_i = layer-mates of i / (Lx Ly)
    shell = 2 * np.pi * g.r * g.bin_width * dens * g.gr_all
    for r0, nn in ((1.0, 6), (np.sqrt(3), 6), (2.0, 6)):
        sel = np.abs(g.r - r0) < 0.1
        assert shell[sel].sum() == pytest.approx(nn)
    assert shell[g.r < 0.9].sum() == 0


# ---------------------------------------------------------------------------- structure factor
def _fcc_frame(strain=0.0, cells=5):
    pos, lengths = fcc_at(cells, 0.54)
    box = LeesEdwardsBox(*lengths, strain=strain)
    pos = pos.copy()
    pos[:, 0] += box.shift * pos[:, 2] / box.lz  # the lattice sheared with the cell (a3 = (shift, 0, Lz))
    return Frame.from_arrays(pos, box), lengths


@pytest.mark.parametrize("strain", [0.0, 0.37, 7.81])
def test_structure_factor_fcc_bragg_peaks_in_a_sheared_box(strain):
    """fcc with 5 cells per side, sheared with its cell: S = N exactly where the unsheared lattice has a Bragg
    peak (n = 5 h with h all even or all odd) and 0 everywhere else, for any tilt."""
    from densesusp.analysis.structure_factor import StructureFactor

    frame, lengths = _fcc_frame(strain)
    a = lengths[0] / 5
    sf = StructureFactor(k_min=0.5 * 2 * np.pi / a, k_max=3.0 * 2 * np.pi / a).compute(frame)
    n = sf.indices
    h = n // 5
    bragg = np.all(n % 5 == 0, axis=1) & ((h % 2 == 0).all(axis=1) | (h % 2 == 1).all(axis=1))
    assert bragg.sum() >= 10
    np.testing.assert_allclose(sf.S[bragg], frame.n, rtol=1e-9)
    assert np.all(sf.S[~bragg] < 1e-6 * frame.n)
    assert sf.crystallinity == pytest.approx(1.0)
    p = sf.peaks(1)[0]
    assert p["spacing"] == pytest.approx(2 * np.pi / np.linalg.norm(sf.k[0]))


@pytest.mark.parametrize("strain", [0.0, 0.29, 3.7])
def test_structure_factor_product_form_equals_the_direct_sum(strain):
    """S(k) from the separable phases (one matrix product per n1) equals |Σ_j exp(i k·r_j)|²/N summed directly at
    every wave vector of the shell, in a sheared box, with the particles summed in one chunk or in several."""
    from densesusp.analysis.structure_factor import StructureFactor

    pos, lengths = ideal_gas(700, (7.0, 6.0, 8.0), seed=11)
    frame = Frame.from_arrays(pos, LeesEdwardsBox(*lengths, strain=strain))
    whole = StructureFactor(k_min=3.0, k_max=6.0).compute(frame)
    chunked = StructureFactor(k_min=3.0, k_max=6.0, chunk=97).compute(frame)
    n, k = whole.wave_vectors(frame.box)
    assert len(whole.S) == len(n) > 100
    direct = np.abs(np.exp(1j * frame.positions @ k.T).sum(axis=0)) ** 2 / frame.n
    by_index = dict(zip(map(tuple, whole.indices), whole.S))
    np.testing.assert_allclose([by_index[tuple(i)] for i in n], direct, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(chunked.S, whole.S, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(whole.k, 2 * np.pi * np.stack(
        [whole.indices[:, 0] / frame.box.lx, whole.indices[:, 1] / frame.box.ly,
         (whole.indices[:, 2] - whole.indices[:, 0] * frame.box.shift / frame.box.lx) / frame.box.lz], axis=1))


def test_structure_factor_ideal_gas_is_about_one():
    from densesusp.analysis.structure_factor import StructureFactor

    pos, lengths = ideal_gas(2000, 12.0, seed=3)
    sf = StructureFactor().compute(Frame.from_arrays(pos, lengths, strain=0.3))
    assert sf.S.mean() == pytest.approx(1.0, abs=0.1)
    assert sf.crystallinity < 0.01


def test_structure_factor_finds_layers_tilted_about_the_flow_axis():
    """Particles on the lattice planes of n = (0, 1, 7) (normal tilted by 8° from z about the flow axis), at random
    in each plane: ρ(z) is flat, S(0, 1, 7) = N; the same planes normal to z, n = (0, 0, 7): ρ(z) is layered."""
    from densesusp.analysis import DensityProfile
    from densesusp.analysis.structure_factor import StructureFactor

    rng = np.random.default_rng(4)
    L = 12.0
    m = rng.integers(0, 7, 2000)
    x, y = rng.uniform(0, L, (2, 2000))
    tilted = np.stack([x, y, (m - y / L) * L / 7], axis=1)
    flat = np.stack([x, y, m * L / 7 + 0.3], axis=1)
    results = {}
    for name, pos in (("tilted", tilted), ("flat", flat)):
        frame = Frame.from_arrays(pos, L)
        sf = StructureFactor(k_min=3.0, k_max=4.0).compute(frame)
        results[name] = (sf.peaks(1)[0], DensityProfile().compute(frame).contrast)
    (pt, ct), (pf, cf) = results["tilted"], results["flat"]
    assert pt["n"] == (0, 1, 7) and pt["S"] == pytest.approx(2000, rel=1e-9)
    assert pf["n"] == (0, 0, 7) and pf["S"] == pytest.approx(2000, rel=1e-9)
    assert np.degrees(np.arccos(abs(pt["normal"][2]))) == pytest.approx(np.degrees(np.arctan(1 / 7)), abs=1e-6)
    assert cf > 5 * ct  # ρ(z) sees the flat layers only
