"""ψ6/ψ4 in layers, layering, and Steinhardt order on reference structures."""

import numpy as np
import pytest

from densesusp.analysis import DensityProfile, Frame, LayerBondOrder, SteinhardtOrder
from densesusp.analysis.steinhardt import RANDOM_MEAN_QL2, REFERENCE
from densesusp.analysis.testing import fcc, ideal_gas, square_layers, triangular_layers


def _tri(strain=0.0, n_layers=12):
    pos, lengths = triangular_layers(12, 12, n_layers)
    return Frame.from_arrays(pos, lengths, strain=strain)


def _sq(strain=0.0):
    pos, lengths = square_layers(10, 10, 12)
    return Frame.from_arrays(pos, lengths, strain=strain)


@pytest.mark.parametrize("strain", [0.0, 0.31])
def test_psi6_triangular_psi4_square_cutoff(strain):
    tri = LayerBondOrder(mode="cutoff").compute(_tri(strain))
    assert np.allclose(tri.psi6, 1.0) and np.allclose(tri.psi4, 0.0, atol=1e-12)
    assert np.all(tri.n_bonds6 == 6)
    sq = LayerBondOrder(mode="cutoff").compute(_sq(strain))
    assert np.allclose(sq.psi4, 1.0) and np.allclose(sq.psi6, 0.0, atol=1e-12)
    assert np.all(sq.n_bonds4 == 4)
    assert tri.ordered_fraction == 1.0 and sq.ordered_fraction == 0.0


def test_psi_nearest_mode():
    tri = LayerBondOrder().compute(_tri())
    assert np.allclose(tri.psi6, 1.0)
    # nearest-4 of a triangular layer: ψ4 between 1/16 and 1/4 depending on ties (MODEL.md)
    assert np.all((tri.psi4 > 1 / 16 - 1e-9) & (tri.psi4 < 0.25 + 1e-9))
    sq = LayerBondOrder().compute(_sq())
    assert np.allclose(sq.psi4, 1.0)
    assert np.allclose(tri.psi6_coarse, 1.0) and np.allclose(sq.psi4_coarse, 1.0)
    assert np.all(tri.shell_count == 6) and np.all(sq.shell_count == 4)


def test_psi_random_directions():
    # ideal gas: in-layer neighbour directions are uniform → ⟨ψ_k⟩ = 1/N_n
    pos, lengths = ideal_gas(30000, (40.0, 40.0, 19.0), seed=4)
    b = LayerBondOrder().compute(Frame.from_arrays(pos, lengths, strain=0.2))
    assert b.mean_psi6 == pytest.approx(1 / 6, rel=0.03)
    assert b.mean_psi4 == pytest.approx(1 / 4, rel=0.03)


def test_stacked_layers_density_and_order():
    f = _tri(0.23)
    d = DensityProfile().compute(f)
    assert d.n_layers == 12
    assert d.layer_spacing == pytest.approx(0.9, abs=0.01)
    assert np.allclose(np.diff(d.peaks), 0.9, atol=0.06)
    b = LayerBondOrder().compute(f)
    assert b.ordered_fraction == 1.0
    assert np.allclose(b.psi6_z, 1.0)
    # a uniform gas has no layers and a flat profile
    pos, lengths = ideal_gas(20000, (20.0, 20.0, 20.0), seed=5)
    g = DensityProfile().compute(Frame.from_arrays(pos, lengths))
    assert g.n_layers == 0 and g.contrast < 0.1
    assert g.rho.mean() == pytest.approx(20000 / 8000)


def _lattice_frame(pos, lengths, strain):
    return Frame.from_arrays(pos, lengths, strain=strain)


@pytest.mark.parametrize("strain", [0.0, 1.0, -2.0])
def test_steinhardt_fcc(strain):
    # strain γ and γ − Lx/Lz are the same box (cubic: integer strains give shift 0)
    pos, lengths = fcc((5, 5, 5), 1.0)
    s = SteinhardtOrder().compute(_lattice_frame(pos, lengths, strain))
    ref = REFERENCE["fcc"]
    assert np.allclose(s.q4, ref["q4"], atol=1e-4)
    assert np.allclose(s.q6, ref["q6"], atol=1e-4)
    assert np.allclose(s.w4hat, ref["w4hat"], atol=1e-4)
    assert np.allclose(s.w6hat, ref["w6hat"], atol=1e-5)


def test_steinhardt_fcc_sheared_by_lattice_vector():
    # strain 0.2 with Lz = 5 a: shift = 1 a, a lattice translation → the crystal is unchanged
    pos, lengths = fcc((5, 5, 5), 1.0)
    f = _lattice_frame(pos, lengths, 0.2)
    s = SteinhardtOrder().compute(f)
    assert np.allclose(s.q6, REFERENCE["fcc"]["q6"], atol=1e-4)
    # and a shift of half a cell breaks it at the boundary only
    g = SteinhardtOrder().compute(_lattice_frame(pos, lengths, 0.1))
    assert not np.allclose(g.q6, REFERENCE["fcc"]["q6"], atol=1e-3)


def test_steinhardt_hcp():
    pos, lengths = triangular_layers(6, 6, 8, a=1.0, spacing=np.sqrt(2 / 3), stacking="AB")
    s = SteinhardtOrder().compute(Frame.from_arrays(pos, lengths))
    ref = REFERENCE["hcp"]
    assert np.allclose(s.q4, ref["q4"], atol=1e-4) and np.allclose(s.q6, ref["q6"], atol=1e-4)
    assert np.allclose(s.w4hat, ref["w4hat"], atol=1e-4) and np.allclose(s.w6hat, ref["w6hat"], atol=1e-5)


def test_steinhardt_ideal_gas():
    pos, lengths = ideal_gas(20000, 25.0, seed=6)
    s = SteinhardtOrder().compute(Frame.from_arrays(pos, lengths, strain=0.37))
    assert np.mean(s.q6**2) == pytest.approx(RANDOM_MEAN_QL2, rel=0.03)
    assert np.mean(s.q4**2) == pytest.approx(RANDOM_MEAN_QL2, rel=0.03)
