"""The analysis of spheres of several sizes against configurations computable by hand: local φ of the real volumes,
partial g_αβ(r), the size-aware contact network; monodisperse results unchanged; the order analyses still run."""

import numpy as np
import pytest

from densesusp import protocol
from densesusp.analysis import ContactNetwork, LocalVolumeFraction, PartialRDF, SteinhardtOrder
from densesusp.analysis.frame import Frame, read_frames
from densesusp.box import LeesEdwardsBox
from densesusp.config import RunConfig
from densesusp.io.gsd import TrajectoryWriter

A, B = 0.5, 0.6  # radii of the CsCl lattice below
SPACING, CELLS = 1.3, 8  # simple cubic edge (d) and cells per axis


def cscl_frame(spacing=SPACING, cells=CELLS, strain=0.0):
    """The CsCl structure: A (a = 0.5) on a simple cubic lattice of edge 1.3, B (a = 0.6) at the cube centres.
    A's neighbours: 8 B at 1.3 √3/2 = 1.1258 (contact 1.1: ratio 1.023), 6 A at 1.3 (contact 1.0: ratio 1.3); B's
    neighbours: 8 A at 1.1258, 6 B at 1.3 (contact 1.2: ratio 1.083). Next shells beyond 1.8."""
    g = np.stack(np.meshgrid(*[np.arange(cells)] * 3, indexing="ij"), -1).reshape(-1, 3) * spacing
    pos = np.concatenate([g + 0.01, g + 0.01 + 0.5 * spacing])
    n = len(g)
    radii = np.r_[np.full(n, A), np.full(n, B)]
    box = LeesEdwardsBox(*[cells * spacing] * 3, strain)
    return Frame.from_arrays(pos, box, radii=radii)


def test_local_phi_of_the_lattice_is_the_hand_count():
    f = cscl_frame()
    R = 1.5  # holds the particle, its 8 unlike and 6 like neighbours, nothing more (next shell 1.84)
    lp = LocalVolumeFraction(radius=R).compute(f)
    va, vb, vl = 4 / 3 * np.pi * A**3, 4 / 3 * np.pi * B**3, 4 / 3 * np.pi * R**3
    n = f.n // 2
    assert np.all(lp.n_local == 15)
    np.testing.assert_allclose(lp.local_phi[:n], (7 * va + 8 * vb) / vl, rtol=1e-13)
    np.testing.assert_allclose(lp.local_phi[n:], (7 * vb + 8 * va) / vl, rtol=1e-13)
    assert lp.global_phi == pytest.approx((va + vb) / SPACING**3, rel=1e-13)
    # a number count with the d = 1 sphere volume would give 15 π/6 / V_l = 0.556 for both: the sizes matter
    assert lp.local_phi.min() > 15 * np.pi / 6 / vl + 0.15
    assert lp.local_phi[0] > lp.local_phi[n] + 0.02  # an A has the 8 larger B around it


def test_local_phi_of_equal_spheres_is_the_monodisperse_formula():
    f = cscl_frame()
    mono = Frame.from_arrays(f.positions, f.box)
    nearly = Frame.from_arrays(f.positions, f.box, radii=np.full(f.n, 0.5 * (1 + 1e-12)))  # the sized path
    a = LocalVolumeFraction(radius=2.0).compute(mono)
    b = LocalVolumeFraction(radius=2.0).compute(nearly)
    assert a.local_phi.dtype == b.local_phi.dtype
    np.testing.assert_allclose(b.local_phi, a.local_phi, rtol=1e-11)
    assert Frame.from_arrays(f.positions, f.box, radii=np.full(f.n, 0.5)).radii is None  # exactly monodisperse


def test_partial_rdf_of_the_lattice_counts_its_shells():
    f = cscl_frame()
    p = PartialRDF(r_max=2.0, bin_width=0.04).compute(f)
    assert p.species == ["A", "B"] and list(p.counts) == [512, 512]
    edges = np.arange(len(p.r) + 1) * 0.04
    shell = 4 / 3 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    rho = 512 / f.box.volume

    def neighbours(a, b, r_cut):  # mean number of b within r_cut of an a, from g_ab
        k = p.r < r_cut
        return float(np.sum(p.pair(a, b)[k] * shell[k]) * (rho if a != b else (511 / f.box.volume)))

    assert neighbours("A", "B", 1.2) == pytest.approx(8.0, rel=1e-12)
    assert neighbours("B", "A", 1.2) == pytest.approx(8.0, rel=1e-12)
    assert neighbours("A", "A", 1.2) == 0.0 and neighbours("B", "B", 1.2) == 0.0
    assert neighbours("A", "A", 1.4) == pytest.approx(6.0, rel=1e-12)
    assert neighbours("B", "B", 1.4) == pytest.approx(6.0, rel=1e-12)
    np.testing.assert_array_equal(p.pair("A", "B"), p.pair("B", "A"))
    peak = int(np.argmax(p.pair("A", "B")))
    assert edges[peak] <= SPACING * np.sqrt(3) / 2 < edges[peak + 1]


def test_partial_rdf_of_two_random_species_tends_to_one():
    rng = np.random.default_rng(4)
    n, length = 6000, 18.0
    box = LeesEdwardsBox(length, length, length, 0.8)  # sheared box: the pair search is exact at any strain
    species = (rng.random(n) < 0.3).astype(np.int64)
    f = Frame.from_arrays(rng.random((n, 3)) * length, box, radii=np.where(species, 0.7, 0.5))
    p = PartialRDF(r_max=6.0, bin_width=0.25).compute(f)
    assert p.species == ["A", "B"] and p.counts[1] == species.sum()
    for a in "AB":
        for b in "AB":
            g = p.pair(a, b)[p.r > 1.0]
            # Poisson noise per bin: 1 / sqrt(expected pairs in the bin); the mean over bins well within 2 %
            assert abs(g.mean() - 1.0) < 0.02, (a, b, g.mean())
            assert np.std(g - 1.0) < 0.1
    # the partials weighted by their pair counts give the one-species g(r) exactly
    one = PartialRDF(r_max=6.0, bin_width=0.25).compute(f, species=np.zeros(n, dtype=np.int64))
    c = p.counts.astype(float)
    weights = c[:, None] * (c[None, :] - np.eye(2)) / (n * (n - 1.0))
    np.testing.assert_allclose(np.einsum("ab,abr->r", weights, p.gr), one.gr[0, 0], rtol=1e-12)


def test_contacts_are_size_aware():
    f = cscl_frame()
    net = ContactNetwork(contact_distance=1.05).compute(f)
    # only the unlike pairs are within 1.05 (a_i + a_j): 8 each, one network spanning every way
    assert np.all(net.coordination == 8) and net.n_contacts == 8 * 512
    r = f.box.minimum_image(f.positions[net.pairs[:, 1]] - f.positions[net.pairs[:, 0]])
    assert np.all(f.species[1][net.pairs[:, 0]] != f.species[1][net.pairs[:, 1]])
    assert np.allclose(np.linalg.norm(r, axis=1), SPACING * np.sqrt(3) / 2)
    assert net.percolating and net.dimension() == 3
    # without the sizes (every sphere d = 1) no pair is within 1.05 d
    assert ContactNetwork(contact_distance=1.05).compute(Frame.from_arrays(f.positions, f.box)).n_contacts == 0


def test_a_bidisperse_trajectory_reads_back_and_its_order_analyses_run(tmp_path):
    c = RunConfig().replace({"system.radii": [0.5, 0.7], "system.n_particles": 600, "system.volume_fraction": 0.5,
                             "prepare.melt_time": 0.0, "prepare.quench_time": 0.0})
    st = protocol.start_state(c)
    w = TrajectoryWriter(tmp_path / "t.gsd")
    w.write(st, 0.0)
    w.close()
    (f,) = list(read_frames(tmp_path / "t.gsd"))
    assert np.array_equal(f.radii, st.radii) and f.species[0] == ["A", "B"]
    assert np.array_equal(f.species[1], (st.radii == 0.7).astype(int))
    assert f.volume_fraction == pytest.approx(0.5, rel=1e-6)
    lp = LocalVolumeFraction(radius=3.0).compute(f)
    assert lp.local_phi.mean() == pytest.approx(0.5, rel=0.05)
    # the overlap-free start: no pair closer than its contact distance
    assert ContactNetwork(contact_distance=1.0).compute(f).n_contacts == 0
    assert ContactNetwork(contact_distance=1.05).compute(f).n_contacts > 0
    q = SteinhardtOrder().compute(f)  # ψ/q-type order: runs (it ignores sizes)
    assert np.all(np.isfinite(np.asarray(q.ql if hasattr(q, "ql") else q.q6)))


def test_analyze_writes_the_partials_whose_first_pairs_are_at_contact(tmp_path):
    import csv

    from densesusp.analysis.driver import analyze

    c = RunConfig().replace({"system.radii": [0.5, 0.7], "system.n_particles": 800, "system.volume_fraction": 0.55,
                             "prepare.melt_time": 0.0, "prepare.quench_time": 0.0})
    st = protocol.start_state(c)
    w = TrajectoryWriter(tmp_path / "t.gsd")
    w.write(st, 0.0)
    w.close()
    summary = analyze(tmp_path / "t.gsd", tmp_path / "an")
    assert summary["last"]["species"] == ["A", "B"]
    assert summary["last"]["species_counts"] == [int((st.radii == 0.5).sum()), int((st.radii == 0.7).sum())]
    with open(tmp_path / "an" / "gr_partial.csv") as fh:
        rows = list(csv.DictReader(fh))
    r = np.array([float(row["r"]) for row in rows])
    for key, contact in (("g_AA", 1.0), ("g_AB", 1.2), ("g_BB", 1.4)):
        g = np.array([float(row[key]) for row in rows])
        lower = r[np.flatnonzero(g > 0)[0]] - 0.025  # the first occupied bin [lower, lower + 0.05)
        # the overlap-free start pushed the pairs apart to just beyond a_i + a_j: the first pairs sit at contact
        assert lower - 1e-9 <= contact < lower + 0.05, (key, lower)
        assert g.max() > 3.0  # the contact peak of a dense packing
    with np.load(tmp_path / "an" / "particles.npz") as arrays:
        assert np.array_equal(arrays["radius"], st.radii)
