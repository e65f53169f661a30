"""The Lees–Edwards cell list against brute force."""

import numpy as np
import pytest

from densesusp.analysis.frame import Frame
from densesusp.analysis.neighbors import CellList, layer_mate_counts, slice_average
from densesusp.analysis.testing import ideal_gas


def _brute(frame, query, r=None, r_xy=None, dz_max=None):
    d = frame.positions[None, :, :] - frame.positions[query, None, :]
    frame.box.minimum_image(d)
    if r is not None:
        m = np.einsum("...i,...i->...", d, d) < r * r
    else:
        m = (np.abs(d[..., 2]) < dz_max) & (d[..., 0] ** 2 + d[..., 1] ** 2 < r_xy**2)
    m[np.arange(len(query)), query] = False
    return m


@pytest.mark.parametrize("strain", [0.0, 0.37, -0.49, 2.21])
@pytest.mark.parametrize("cell", [1.0, (2.5, 0.7, 0.45)])
def test_pairs_match_brute_force(strain, cell):
    pos, lengths = ideal_gas(1500, (11.0, 9.0, 12.5), seed=3)
    f = Frame.from_arrays(pos, lengths, strain=strain)
    cl = CellList(f.positions, f.box, cell)
    query = np.arange(0, 1500, 7)
    for kw in (dict(r=3.1), dict(r_xy=4.0, dz_max=0.45)):
        m = _brute(f, query, **kw)
        pl = cl.pairs(query=query, **kw)
        assert len(pl) == m.sum()
        assert np.array_equal(cl.counts(query=query, **kw), m.sum(axis=1))
        got = set(zip(pl.i.tolist(), pl.j.tolist()))
        want = {(int(query[a]), int(b)) for a, b in zip(*np.nonzero(m))}
        assert got == want
        d = f.positions[pl.j] - f.positions[pl.i]
        f.box.minimum_image(d)
        assert np.allclose(d, pl.d)


def test_cutoff_above_half_box_rejected():
    pos, lengths = ideal_gas(100, 6.0)
    f = Frame.from_arrays(pos, lengths)
    with pytest.raises(ValueError, match="half the box"):
        CellList(f.positions, f.box).counts(3.5)


def test_layer_counts_and_slices():
    rng = np.random.default_rng(0)
    z = rng.uniform(0, 10, 400)
    dz = z[None] - z[:, None]
    dz -= 10 * np.round(dz / 10)
    want = (np.abs(dz) < 0.45).sum(axis=1) - 1
    assert np.array_equal(layer_mate_counts(z, 10.0, 0.45), want)
    v = rng.normal(size=400)
    c = np.array([0.2, 5.0, 9.9])
    mean, count = slice_average(z, v, 10.0, c, 1.0)
    for k, zc in enumerate(c):
        d = z - zc
        d -= 10 * np.round(d / 10)
        sel = np.abs(d) <= 1.0
        assert count[k] == sel.sum() and mean[k] == pytest.approx(v[sel].mean())
