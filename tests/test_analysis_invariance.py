"""Lees–Edwards invariance: the same physical configuration must give the same results.

- strain γ and γ − Lx/Lz (the flipped tilt) describe the same box;
- moving particles across the sheared z face (z → z + Lz, x → x + γ Lz) and rewrapping changes nothing;
- a rigid translation of the whole configuration (any Δx, Δy, Δz) is a symmetry of the Lees–Edwards lattice:
  pairs that were inside the box now straddle the sheared face, and every per-particle result must survive.
"""

import numpy as np
import pytest

from densesusp.analysis import (ContactNetwork, Frame, InLayerRDF, LayerBondOrder, LocalVolumeFraction, RDF3D,
                                SteinhardtOrder)
from densesusp.analysis.testing import fcc_at
from densesusp.box import LeesEdwardsBox


def _dense(strain=0.37, seed=11):
    rng = np.random.default_rng(seed)
    pos, lengths = fcc_at(7, 0.54)
    pos = pos + rng.normal(scale=0.15, size=pos.shape)
    box = LeesEdwardsBox(lengths[0], lengths[1], lengths[2] * 1.1, strain)  # non-cubic
    return Frame.from_arrays(pos, box)


def _results(f):
    b = LayerBondOrder().compute(f)
    bc = LayerBondOrder(mode="cutoff").compute(f)
    st = SteinhardtOrder().compute(f)
    c = ContactNetwork(contact_distance=1.05).compute(f)
    return dict(psi6=b.psi6, psi4=b.psi4, psi6c=bc.psi6, psi4cg=b.psi4_coarse, q6=st.q6, q4=st.q4, w6=st.w6hat,
                nloc=LocalVolumeFraction(4.0).compute(f).n_local, gxy=InLayerRDF(r_max=4.0).compute(f).gr_all,
                g3=RDF3D(r_max=4.0).compute(f).gr, labels_size=c.cluster_sizes[c.labels],
                perc=c.cluster_percolates[c.labels], coord=c.coordination)


def _compare(a, b):
    for k in a:
        tol = 2e-4 if k in ("q6", "q4", "w6", "g3") else 1e-9  # freud works in float32
        assert np.allclose(a[k], b[k], atol=tol, rtol=0), k


def test_flip_strain_by_box_ratio():
    f = _dense(0.37)
    g = Frame.from_arrays(f.positions, f.box, strain=0.37 - f.box.lx / f.box.lz)
    h = Frame.from_arrays(f.positions, f.box, strain=0.37 + 3 * f.box.lx / f.box.lz)
    assert g.box.shift == pytest.approx(f.box.shift)
    ra = _results(f)
    _compare(ra, _results(g))
    _compare(ra, _results(h))


def test_move_across_sheared_face():
    f = _dense(0.37)
    pos = f.positions.copy()
    sel = np.arange(f.n) % 3 == 0
    pos[sel, 2] += f.box.lz
    pos[sel, 0] += f.box.shift
    pos[~sel, 2] -= 2 * f.box.lz
    pos[~sel, 0] -= 2 * f.box.shift
    g = Frame.from_arrays(pos, f.box)
    d = g.positions - f.positions
    f.box.minimum_image(d)
    assert np.abs(d).max() < 1e-9
    _compare(_results(f), _results(g))


@pytest.mark.parametrize("strain", [0.37, -0.21])
def test_rigid_translation_is_a_symmetry(strain):
    f = _dense(strain)
    g = Frame.from_arrays(f.positions + [1.3, -2.2, 0.41 * f.box.lz], f.box)
    # a fair test: many particles changed image across the z face
    crossed = g.positions[:, 2] < f.positions[:, 2]
    assert crossed.sum() > 0.3 * f.n
    _compare(_results(f), _results(g))


def test_translation_breaks_if_shift_ignored():
    # guard: the same translation with the shift not applied (a plain periodic wrap) changes the results
    f = _dense(0.37)
    pos = f.positions + [0.0, 0.0, 0.41 * f.box.lz]
    pos[:, 2] %= f.box.lz  # wrap z without the Lees–Edwards x shift
    g = Frame(pos, f.box)
    a = LayerBondOrder().compute(f).psi6
    b = LayerBondOrder().compute(g).psi6
    assert not np.allclose(a, b, atol=1e-6)
