"""Plots draw computed objects (``plot(ax)`` on the analysis classes, freud's style), choose no matplotlib backend,
and the analysis API's shared shapes: ``TrajectoryAnalysis.results`` and ``Rheology.compute``'s base signature."""

import subprocess
import sys

import numpy as np
import pytest

from densesusp.analysis.base import Compute, Results, TrajectoryAnalysis
from densesusp.analysis.density import DensityProfile
from densesusp.analysis.frame import Frame
from densesusp.analysis.pair_correlation import RDF3D, InLayerRDF
from densesusp.analysis.rheology import Rheology
from densesusp.analysis.steinhardt import SteinhardtOrder
from densesusp.analysis.structure_factor import StructureFactor
from densesusp.errors import InputError, NotComputedError
from densesusp.io.gsd import TrajectoryWriter
from densesusp.plots import figures
from densesusp.state import fcc_lattice_state


@pytest.fixture(scope="module")
def frame():
    st = fcc_lattice_state(256, 0.5, 3)
    st.positions += np.random.default_rng(3).normal(scale=0.05, size=st.positions.shape)
    st.box.wrap(st.positions)
    return Frame(st.positions, st.box)


def test_each_plot_draws_what_was_computed(frame):
    d = DensityProfile(bin_width=0.1).compute(frame)
    line = d.plot().lines[0]
    assert np.array_equal(line.get_xdata(), d.z) and np.array_equal(line.get_ydata(), d.rho)
    g = RDF3D(r_max=2.5).compute(frame)
    assert np.array_equal(g.plot().lines[0].get_ydata(), g.gr)
    rdf = InLayerRDF(r_max=2.5).compute(frame)
    lines = rdf.plot(spacing=2.0).lines
    assert np.allclose(lines[-1].get_ydata(), np.asarray(rdf.gr_all) - 2.0)  # all slices, shifted down
    sf = StructureFactor(k_min=2.0, k_max=12.0).compute(frame)
    ax = sf.plot()
    assert ax.get_yscale() == "log" and np.array_equal(ax.lines[0].get_ydata(), sf.S)
    assert ax.lines[-1].get_ydata()[0] == pytest.approx(sf.peak)  # the largest peak is marked
    st = SteinhardtOrder().compute(frame)
    assert st.plot(pair="w").get_xlabel() == "ŵ4"
    with pytest.raises(InputError, match="pair = 'x' is not allowed"):
        st.plot(pair="x")


def test_a_plot_before_compute_is_refused():
    with pytest.raises(NotComputedError, match="DensityProfile.rho is not computed yet"):
        DensityProfile().plot()


def test_figures_take_a_computed_object_as_they_take_a_frame(frame):
    g = InLayerRDF(r_max=min(5.0, 0.49 * min(frame.box.lx, frame.box.ly))).compute(frame)
    from_frame, from_result = figures.inlayer_gr(frame, None), figures.inlayer_gr(g, None)
    a, b = from_frame.axes[0].lines, from_result.axes[0].lines
    assert len(a) == len(b) and all(np.array_equal(x.get_ydata(), y.get_ydata()) for x, y in zip(a, b))
    assert "γ = " in from_frame.axes[0].get_title() and "γ = " not in from_result.axes[0].get_title()
    assert isinstance(g, Compute)


def test_importing_and_saving_figures_sets_no_backend(tmp_path):
    """The figures module picks no backend: after writing a PNG the backend the program chose (MPLBACKEND=svg here;
    the old code forced Agg) is unchanged, and the PNG was written by the figure's own Agg canvas."""
    code = ("import sys, matplotlib\n"
            "from densesusp.plots import figures\n"
            "from densesusp.analysis.frame import Frame\n"
            "from densesusp.state import fcc_lattice_state\n"
            "st = fcc_lattice_state(108, 0.5, 1)\n"
            f"figures.pair_correlation_3d(Frame(st.positions, st.box), r'{tmp_path}/g.png')\n"
            "print(dict.__getitem__(matplotlib.rcParams, 'backend'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**__import__("os").environ, "MPLBACKEND": "svg"})
    assert out.stdout.split() == ["svg"]
    assert (tmp_path / "g.png").read_bytes()[:4] == b"\x89PNG"


class Count(TrajectoryAnalysis):
    def _prepare(self):
        self.results.n = []

    def _single_frame(self, frame):
        self.results.n.append(frame.n)


def test_trajectory_analysis_results(tmp_path, frame):
    st = fcc_lattice_state(108, 0.5, 2)
    writer = TrajectoryWriter(tmp_path / "t.gsd")
    for _ in range(3):
        writer.write(st, 0.0)
    writer.close()
    ana = Count().run(tmp_path / "t.gsd", 1)
    assert isinstance(ana.results, Results) and ana.results["n"] == ana.results.n == [108, 108]
    with pytest.raises(AttributeError, match="results has no 'x'"):
        ana.results.x
    with pytest.raises(InputError, match="results.values is not allowed"):
        ana.results.values = []


def test_rheology_compute_takes_the_base_signature():
    strain = np.linspace(0.05, 30, 600)
    th = {"strain": strain, "eta_r": 2.0 + 0.01 * np.sin(strain)}
    r = Rheology(window=5.0, start_strain=0.0).compute(th)
    assert r.eta_r == pytest.approx(2.0, abs=0.02)
    with pytest.raises(InputError, match="Rheology.compute: window= is not accepted"):
        Rheology().compute(th, window=3)
