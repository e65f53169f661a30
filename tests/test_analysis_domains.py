"""Hexagonal and square domains in layers (analysis/domains.py) and the modes of the local φ distribution."""

import numpy as np
import pytest

from densesusp.analysis import Frame, LayerBondOrder
from densesusp.analysis.domains import LayerDomains
from densesusp.analysis.driver import analyze_frame
from densesusp.analysis.local_density import histogram_modes
from densesusp.analysis.testing import square_layers, triangular_layers


@pytest.mark.parametrize("strain", [0.0, 0.31])
def test_perfect_layers_are_one_spanning_domain_each(strain):
    pos, lengths = triangular_layers(12, 12, 12)
    dom = LayerDomains().compute(Frame.from_arrays(pos, lengths, strain=strain), layer_spacing=0.9)
    hexs, sq = dom.summary("hex"), dom.summary("square")
    assert hexs["hex_domains"] == 12 and hexs["hex_domains_spanning"] == 12
    assert np.all(dom.spans["hex"][:, :2]) and not dom.spans["hex"][:, 2].any()  # x and y, never through z
    assert hexs["largest_hex_domain"] == 144
    assert hexs["largest_hex_domain_layer_fraction"] == pytest.approx(1.0)
    assert hexs["hex_domain_fraction"] == 1.0
    assert sq["square_domains"] == 0 and sq["square_domain_fraction"] == 0.0
    pos, lengths = square_layers(10, 10, 12)
    dom = LayerDomains().compute(Frame.from_arrays(pos, lengths, strain=strain))
    assert dom.summary("square")["square_domains_spanning"] == 12
    assert dom.summary("hex")["hex_domains"] == 0


def _strip(nx, ny, lengths, along="x", strain=0.0):
    """One square-lattice strip of nx × ny particles (spacing 1 d) alone in its layer."""
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    a, b = (i, j) if along == "x" else (j, i)
    pos = np.stack([a.ravel() + 0.5, b.ravel() + 0.5, np.full(a.size, 2.0)], axis=1).astype(float)
    return Frame.from_arrays(pos, lengths, strain=strain)


@pytest.mark.parametrize("along, angle", [("x", 0.0), ("y", 90.0)])
def test_a_finite_square_chain_is_elongated_along_its_axis_and_does_not_span(along, angle):
    dom = LayerDomains().compute(_strip(16, 5, (40.0, 40.0, 10.0), along))
    assert len(dom.sizes["square"]) == 1
    # every particle but the four corners (ψ̄4 = 0.25 there: two bonds and a diagonal)
    assert dom.sizes["square"][0] == 16 * 5 - 4
    assert not dom.spans["square"].any()
    s = dom.summary("square")
    assert abs(((s["square_domain_angle"] - angle) + 90) % 180 - 90) < 1e-6
    assert s["square_domain_alignment"] == pytest.approx(1.0)
    assert 2.5 < s["square_domain_elongation"] < 4.0
    assert dom.length["square"][0] == pytest.approx(np.sqrt(12 * np.var(np.arange(16))), rel=0.05)
    assert dom.summary("hex")["hex_domains"] == 0


@pytest.mark.parametrize("strain", [0.0, 0.31])
def test_a_chain_closed_across_the_box_spans_its_own_direction_only(strain):
    dom = LayerDomains().compute(_strip(16, 5, (16.0, 40.0, 10.0), "x", strain))
    assert len(dom.sizes["square"]) == 1
    assert dom.sizes["square"][0] == 80  # no ends, no corners
    assert dom.spans["square"][0].tolist() == [True, False, False]
    s = dom.summary("square")
    assert s["square_domains_spanning"] == 1 and s["square_spanning_particle_fraction"] == 1.0
    assert s["square_domain_elongation"] is None  # a spanning domain has no length
    assert np.isnan(dom.length["square"][0])


def test_domains_reuse_the_bond_order_and_refuse_bad_parameters():
    pos, lengths = triangular_layers(12, 12, 4)
    f = Frame.from_arrays(pos, lengths)
    order = LayerBondOrder().compute(f)
    a = LayerDomains().compute(f, order=order)
    b = LayerDomains().compute(f)
    assert np.array_equal(a.labels["hex"], b.labels["hex"])
    with pytest.raises(ValueError, match="square_threshold"):
        LayerDomains(square_threshold=1.5)
    with pytest.raises(ValueError, match="kind"):
        a.summary("cubic")


def test_histogram_modes_find_the_two_peaks_of_a_bimodal_distribution():
    rng = np.random.default_rng(3)
    values = np.r_[rng.normal(0.58, 0.01, 70000), rng.normal(0.49, 0.012, 30000)]
    modes = histogram_modes(values)
    assert len(modes) == 2
    (p1, h1), (p2, h2) = modes
    assert p1 == pytest.approx(0.58, abs=0.004) and h1 == 1.0
    assert p2 == pytest.approx(0.49, abs=0.004) and 0.2 < h2 < 0.6
    one = histogram_modes(rng.normal(0.54, 0.006, 100000))
    assert len(one) == 1 and one[0][0] == pytest.approx(0.54, abs=0.003)
    assert histogram_modes([]) == []


def test_analyze_frame_reports_domains_and_modes():
    pos, lengths = triangular_layers(12, 12, 12)
    s, objs = analyze_frame(Frame.from_arrays(pos, lengths, strain=0.2), steinhardt=False, rdf3d=False)
    assert s["hex_domains"] == 12 and s["square_domains"] == 0
    assert s["largest_hex_domain_layer_fraction"] == pytest.approx(1.0, abs=0.02)
    assert len(s["local_phi_modes"]) == 1
    # every particle of the perfect lattice is in a hexagonal domain, none in a square one
    lo, hi = s["local_phi_percentiles_1_99"]
    assert s["local_phi_in_hex_domains"] == pytest.approx(s["mean_local_phi"], abs=1e-12)
    assert lo <= s["local_phi_in_hex_domains"] <= hi and s["local_phi_in_square_domains"] is None


@pytest.mark.parametrize("where, inside", [(0, 0.0), (40, 1.0)])
def test_the_top_stress_particles_are_placed_in_their_domains(where, inside):
    """The one particle above the 99th percentile is a corner of the strip (not square) or in its middle."""
    frame = _strip(16, 5, (40.0, 40.0, 10.0))
    stress = np.zeros((frame.n, 9))
    stress[:, 2] = np.arange(frame.n) * 1e-3
    stress[where, 2] = 1e4
    frame.stress = stress
    s, _ = analyze_frame(frame, steinhardt=False, rdf3d=False, gr_xy=False)
    assert s["high_stress_in_square_domains"] == inside
    assert s["high_stress_in_hex_domains"] == 0.0
    assert s["mean_phi_high_stress_quantile"] > 0
