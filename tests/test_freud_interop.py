"""freud in, freud out: a freud NeighborQuery as the system, freud's ``neighbors=`` where freud's own compute takes it,
one-line refusals, no silent clamp of r_max, and the local volume fraction against an exact count (docs/analysis.md,
"freud")."""

import numpy as np
import pytest

freud = pytest.importorskip("freud")

from densesusp.analysis.bond_order import LayerBondOrder  # noqa: E402
from densesusp.analysis.contacts import ContactNetwork  # noqa: E402
from densesusp.analysis.density import DensityProfile  # noqa: E402
from densesusp.analysis.frame import Frame  # noqa: E402
from densesusp.analysis.local_density import LocalVolumeFraction  # noqa: E402
from densesusp.analysis.pair_correlation import RDF3D  # noqa: E402
from densesusp.analysis.steinhardt import REFERENCE, SteinhardtOrder  # noqa: E402
from densesusp.analysis.testing import fcc, ideal_gas, simple_cubic  # noqa: E402
from densesusp.box import LeesEdwardsBox  # noqa: E402
from densesusp.errors import InputError  # noqa: E402


@pytest.fixture(scope="module")
def frame():
    rng = np.random.default_rng(4)
    pos, lengths = fcc((5, 5, 5), a=1.6)  # 500 spheres, box 8 d
    pos = pos + rng.normal(scale=0.05, size=pos.shape)
    return Frame.from_arrays(pos, LeesEdwardsBox(*lengths, strain=0.23))


def test_a_freud_neighbor_query_is_a_system(frame):
    aq = freud.locality.AABBQuery(frame.freud_box(), frame.freud_positions())
    for cls in (SteinhardtOrder, LayerBondOrder, lambda: LocalVolumeFraction(3.0), DensityProfile):
        a, b = cls().compute(frame), cls().compute(aq)
        for name in ("q6", "psi6", "n_local", "rho"):
            if hasattr(type(a), name):
                np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-5, err_msg=type(a).__name__)
    lc = freud.locality.LinkCell(frame.freud_box(), frame.freud_positions(), cell_width=2.0)
    np.testing.assert_allclose(RDF3D(r_max=3.0).compute(lc).gr, RDF3D(r_max=3.0).compute(frame).gr, atol=1e-9)


def test_neighbors_as_freud_takes_them(frame):
    aq = frame.aabb_query()
    nl = aq.query(frame.freud_positions(), dict(num_neighbors=12, exclude_ii=True)).toNeighborList()
    default = SteinhardtOrder().compute(frame)
    for nb in (nl, {"num_neighbors": 12}, np.stack([nl.query_point_indices, nl.point_indices], axis=1)):
        np.testing.assert_allclose(SteinhardtOrder().compute(frame, neighbors=nb).q6, default.q6, atol=1e-6)
    # a perfect fcc crystal with its 12 nearest bonds given as pairs: the reference q6, ŵ6
    pos, lengths = fcc((4, 4, 4))
    f = Frame.from_arrays(pos, lengths)
    q = f.aabb_query().query(f.freud_positions(), dict(num_neighbors=12, exclude_ii=True)).toNeighborList()
    st = SteinhardtOrder().compute(f, neighbors=np.stack([q.query_point_indices, q.point_indices], axis=1))
    np.testing.assert_allclose(st.q6, REFERENCE["fcc"]["q6"], atol=1e-4)
    # RDF3D with freud's query arguments equals the default; with a shorter query the bins beyond it are empty
    g = RDF3D(r_max=3.0).compute(frame)
    np.testing.assert_allclose(RDF3D(r_max=3.0).compute(frame, neighbors={"r_max": 3.0}).gr, g.gr, atol=1e-12)
    short = RDF3D(r_max=3.0).compute(frame, neighbors={"r_max": 1.5})
    assert np.all(short.gr[short.r > 1.55] == 0) and np.allclose(short.gr[short.r < 1.45], g.gr[g.r < 1.45])
    # ψ6 over given bonds: the layer shell pairs reproduce mode="cutoff" exactly
    cut = LayerBondOrder(mode="cutoff").compute(frame)
    pairs = np.stack([cut.shell_pairs.i, cut.shell_pairs.j], axis=1)
    np.testing.assert_array_equal(LayerBondOrder().compute(frame, neighbors=pairs).psi6, cut.psi6)
    # contacts from a freud query: the pairs closer than the distance
    c = ContactNetwork(contact_distance=1.3).compute(frame)
    c2 = ContactNetwork(contact_distance=None).compute(aq, neighbors={"r_max": 1.3})
    assert c2.n_contacts == c.n_contacts
    np.testing.assert_array_equal(np.sort(c2.cluster_sizes), np.sort(c.cluster_sizes))


@pytest.mark.parametrize("call, match", [
    (lambda f: DensityProfile().compute(f, neighbors={"r_max": 2}), r"^DensityProfile\.compute: neighbors= is not "
                                                                    r"accepted \(it takes only system\)$"),
    (lambda f: LocalVolumeFraction().compute(f, neighbors={"r_max": 2}), r"^LocalVolumeFraction\.compute: neighbors="),
    (lambda f: SteinhardtOrder().compute(f, neighbors="twelve"), r"neighbors must be a freud NeighborList.*got str$"),
    (lambda f: SteinhardtOrder().compute(f, neighbors=np.array([[0, 10 ** 6]])), r"outside 0 … 499"),
    (lambda f: RDF3D(r_max=3).compute(f, neighbors={"r_maximum": 2}), r"not a valid freud query"),
    (lambda f: SteinhardtOrder().compute(object()), r"^system: expected a densesusp Frame"),
    (lambda f: SteinhardtOrder().compute((freud.box.Box(8, 8, 8, 0.2, 0, 0), np.zeros((2, 3)))), r"xy = 0\.2"),
    (lambda f: SteinhardtOrder().compute((freud.box.Box.square(8), np.zeros((2, 3)))), r"2D box"),
    (lambda f: ContactNetwork().compute(f, contacts=[[0, 1]], neighbors={"r_max": 1}), r"not both"),
    (lambda f: LocalVolumeFraction(radius=5.0).compute(f), r"radius = 5 d is more than half .* radius <= 4$"),
])
def test_refusals_are_one_line(frame, call, match):
    with pytest.raises(InputError, match=match) as err:
        call(frame)
    assert "\n" not in str(err.value) and "_compute" not in str(err.value)


def test_rdf3d_refuses_an_r_max_the_box_cannot_hold_or_clamps_it_with_a_note():
    pos, lengths = ideal_gas(300, (9.0, 9.0, 9.0), seed=1)
    f = Frame.from_arrays(pos, LeesEdwardsBox(*lengths, strain=0.3))
    limit = RDF3D.largest_r_max(f.box)
    assert limit == pytest.approx(0.4999 * 9.0 / np.sqrt(1 + 0.3**2))
    with pytest.raises(InputError, match=r"r_max = 5 is more than this box allows, 4\.30"):
        RDF3D(r_max=5.0).compute(f)
    g = RDF3D(r_max=5.0, clamp=True).compute(f)
    assert g.r_max_used == pytest.approx(4.3) and g.r_max_used <= limit
    np.testing.assert_allclose(np.diff(g.r), 0.05, rtol=1e-5)  # the bin width asked for (freud: float32), not 4.3/100
    assert "lowered to 4.3 d" in g.note and f"{limit:.4g}" in g.note
    ok = RDF3D(r_max=4.0).compute(f)
    assert ok.note == "" and ok.r_max_used == pytest.approx(4.0) and len(ok.r) == 80


def test_local_volume_fraction_counts_exactly_on_a_lattice_and_against_freud():
    # simple cubic, a = 1, R = 2: |v| < 2 strictly → the 27 points of |v|² ≤ 3 (the 6 at exactly 2 are out)
    pos, lengths = simple_cubic((8, 8, 8))
    lp = LocalVolumeFraction(radius=2.0).compute(Frame.from_arrays(pos, lengths))
    assert np.all(lp.n_local == 27)
    lp = LocalVolumeFraction(radius=2.0 + 1e-9).compute(Frame.from_arrays(pos, lengths))
    assert np.all(lp.n_local == 33)
    # a frame where no pair lies within 1e-4 of R: freud's LocalDensity (float32) counts the same neighbours
    pos, lengths = ideal_gas(3000, (16.0, 16.0, 16.0), seed=3)
    f = Frame.from_arrays(pos, LeesEdwardsBox(*lengths, strain=0.4))
    R = 3.0
    nl = f.aabb_query().query(f.freud_positions(), dict(r_max=R + 1e-3, exclude_ii=True)).toNeighborList()
    d = f.box.minimum_image(f.positions[nl.point_indices] - f.positions[nl.query_point_indices])
    r = np.linalg.norm(d, axis=1)
    exact = np.bincount(nl.query_point_indices[r < R], minlength=f.n) + 1  # float64 distances, self included
    ours = LocalVolumeFraction(radius=R).compute(f).n_local
    np.testing.assert_array_equal(ours, exact)
    if not np.any(np.abs(r - R) < 1e-4):
        ld = freud.density.LocalDensity(R, 0.0)
        ld.compute(f.aabb_query())
        np.testing.assert_array_equal(np.asarray(ld.num_neighbors).round().astype(int) + 1, ours)
