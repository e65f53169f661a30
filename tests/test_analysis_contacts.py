"""Contact clusters and percolation across periodic and Lees–Edwards images."""

import numpy as np
import pytest

from densesusp.analysis import ContactNetwork, Frame


L = 10.0


def _chain_z(strain, follow_shift):
    """A chain of 10 touching particles along z; with follow_shift it leans to meet its sheared image."""
    from densesusp.box import LeesEdwardsBox

    box = LeesEdwardsBox(L, L, L, strain=strain)
    z = 0.5 + np.arange(10.0)
    x = 2.0 + (box.shift * z / L if follow_shift else 0.0)
    return Frame.from_arrays(np.stack([x + 0 * z, np.full(10, 3.0), z], axis=1), box)


@pytest.mark.parametrize("strain", [0.0, 1.0, 3.0])
def test_vertical_chain_percolates_without_shift(strain):
    c = ContactNetwork(contact_distance=1.1).compute(_chain_z(strain, False))
    assert c.n_contacts == 10 and c.largest_cluster_size == 10
    assert c.largest_percolates and list(c.percolation_directions) == [False, False, True]
    assert c.dimension() == 1


@pytest.mark.parametrize("strain", [0.3, -0.2, 1.3])
def test_chain_through_sheared_face(strain):
    # a straight vertical chain misses its own image (shifted by γ Lz): no percolation
    straight = ContactNetwork(contact_distance=1.1).compute(_chain_z(strain, False))
    assert straight.n_contacts == 9 and straight.largest_cluster_size == 10
    assert not straight.percolating
    # the leaning chain closes on its sheared image through the z face: it percolates
    lean = ContactNetwork(contact_distance=1.1).compute(_chain_z(strain, True))
    assert lean.n_contacts == 10 and lean.largest_percolates
    assert lean.percolation_directions[2]


def test_explicit_contacts_and_rings():
    # a closed ring inside the box is a cycle with zero winding: not percolating
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.stack([5 + 1.9 * np.cos(ang), 5 + 1.9 * np.sin(ang), np.full(12, 5.0)], axis=1)
    chain_x = np.stack([np.arange(10.0) + 0.5, np.full(10, 8.5), np.full(10, 1.0)], axis=1)
    pos = np.concatenate([ring, chain_x])
    f = Frame.from_arrays(pos, (L, L, L), strain=0.37)
    pairs = [(k, (k + 1) % 12) for k in range(12)] + [(12 + k, 12 + (k + 1) % 10) for k in range(10)]
    c = ContactNetwork().compute(f, contacts=np.array(pairs))
    assert c.n_clusters == 2
    assert list(c.cluster_sizes) == [12, 10]
    assert list(c.cluster_percolates) == [False, True]
    assert list(c.cluster_directions[1]) == [True, False, False]
    assert c.largest_cluster == 0 and not c.largest_percolates and c.percolating
    # remove one bond of the x chain: it no longer spans
    c2 = ContactNetwork().compute(f, contacts=np.array(pairs[:-1]))
    assert not c2.percolating and c2.dimension(1) == 0


def test_network_spanning_all_directions():
    from densesusp.analysis.testing import simple_cubic

    pos, lengths = simple_cubic((6, 6, 6), 1.0)
    c = ContactNetwork(contact_distance=1.01).compute(Frame.from_arrays(pos, lengths, strain=0.5))
    # with the half-box shift the x bonds across the z face still line up with a lattice site
    assert c.largest_cluster_size == 216 and c.dimension() == 3
    assert c.mean_coordination == pytest.approx(6.0)
