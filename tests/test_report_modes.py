"""The report of each shear mode leads with that mode's answer, and the headline is summary.json's value: small real
runs (N = 256) under rate control, stress control and oscillation, analysed with ``densesusp analyze`` and reported;
each page opened in headless chromium, its screenshot kept in the tests' artefacts (tests/artifacts/ or
$DENSESUSP_ARTIFACTS) for a person to look at."""

import json
import math
import re

import numpy as np
import pytest

from conftest import base_config, browser_screenshot, chromium
from densesusp import simulation
from densesusp.analysis.driver import analyze
from densesusp.io.thermo import read_thermo
from densesusp.protocol import prepare
from densesusp.report import write_report

N, PHI = 256, 0.45
MODES = {
    "rate": dict(shear__rate=10.0, shear__strain=0.2, run__timestep=5e-5),
    "stress": dict(shear__mode="stress", shear__stress=20.0, shear__rate=3.0, shear__strain=0.3,
                   run__timestep=5e-5),
    "oscillatory": dict(shear__mode="oscillatory", shear__strain_amplitude=0.1, shear__frequency=60.0,
                        shear__cycles=4, run__timestep=1e-4),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    cfg = base_config(system__n_particles=N, system__volume_fraction=PHI, prepare__melt_time=1.0,
                      prepare__quench_time=0.3)
    start, report = prepare(cfg, None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    root = tmp_path_factory.mktemp("modes")
    out = {}
    for mode, over in MODES.items():
        run_cfg = cfg.replace(run__sample_every=10, run__trajectory_every=500, run__checkpoint_every=100000,
                              run__progress=False, **over)
        simulation.run(run_cfg, root / mode, start, progress=False, prepare_log=lambda m: None)
        analyze(root / mode, progress=False)
        out[mode] = root / mode
    return out


@pytest.fixture(scope="module")
def pages(runs):
    return {mode: write_report(run) for mode, run in runs.items()}


def _answer(page):
    text = page.read_text()
    lead = text[text.index('class="answer"'):text.index("<figure>")]
    data = json.loads(re.search(r'<script type="application/json" id="ds-answer">(.*?)</script>', lead).group(1))
    return lead, data


def _summary(run):
    return json.loads((run / "analysis" / "summary.json").read_text())


def test_rate_report_leads_with_the_steady_viscosity_of_the_summary(runs, pages):
    page = pages["rate"]
    lead, data = _answer(page)
    assert data["mode"] == "rate"
    eta_r = _summary(runs["rate"])["rheology"]["eta_r"]["mean"]  # analysis.steady.steady_viscosity
    assert data["headline"]["eta_r"] == pytest.approx(eta_r, rel=1e-12)
    assert f'data-eta-r="{eta_r:.6g}"' in lead and "γ̇</span> 10" in lead


def test_stress_report_leads_with_the_mean_rate_and_its_viscosity(runs, pages):
    page = pages["stress"]
    lead, data = _answer(page)
    sc = _summary(runs["stress"])["rheometer"]["stress_control"]
    head = data["headline"]
    assert data["mode"] == "stress"
    assert head["rate"] == pytest.approx(sc["rate"]["mean"], rel=1e-12)
    assert head["viscosity"] == pytest.approx(sc["viscosity"]["mean"], rel=1e-12)
    assert head["eta_r"] == pytest.approx(1 + sc["viscosity"]["mean"], rel=1e-12)
    assert sc["viscosity"]["mean"] == pytest.approx(20.0 / sc["rate"]["mean"], rel=1e-12)  # σ*/(η0⟨γ̇⟩)
    # not the row-by-row σ/γ̇ (biased by the rate's fluctuations), which differs here
    t = read_thermo(runs["stress"] / "thermo.csv")
    row_by_row = np.mean(t["eta_r"][t["strain"] >= sc["strain_window"][0]])
    assert abs(row_by_row - head["eta_r"]) > 1e-3 * head["eta_r"]
    assert f'data-rate="{sc["rate"]["mean"]:.6g}"' in lead and "σ* = 20" in lead
    assert "controlled_rate" in page.read_text()  # the rate against strain


def test_oscillatory_report_leads_with_the_moduli(runs, pages):
    page = pages["oscillatory"]
    lead, data = _answer(page)
    o = _summary(runs["oscillatory"])["rheometer"]["oscillatory"]
    head = data["headline"]
    assert data["mode"] == "oscillatory"
    for key in ("G1_storage", "G1_loss", "dynamic_viscosity", "G3_storage", "G3_loss", "I3_over_I1"):
        assert head[key] == pytest.approx(o[key]["mean"], rel=1e-12)
    assert head["dynamic_viscosity"] == pytest.approx(o["G1_loss"]["mean"] / 60.0, rel=1e-12)
    assert head["G1_loss_sem"] == pytest.approx(o["G1_loss"]["sem"], rel=1e-12)
    assert head["strain_amplitude"] == pytest.approx(0.1, rel=1e-6) and head["frequency"] == 60.0
    assert f'data-g1-loss="{o["G1_loss"]["mean"]:.6g}"' in lead and "G′ =" in lead
    # no steady-shear viscosity (σ/γ̇ with γ̇ through zero) and no constant rate on the page's answer
    assert "η<sub>r</sub>" not in lead and "data-eta-r" not in lead and "γ̇</span> 10" not in lead
    text = page.read_text()
    assert 'alt="oscillation_series"' in text and 'alt="lissajous"' in text
    assert 'alt="viscosity_vs_strain"' not in text


def test_oscillation_is_drawn_against_cycles_with_the_fitted_moduli(runs):
    from densesusp.analysis.rheometer import rheometer_summary
    from densesusp.plots.rheometer import lissajous, oscillation_series

    t = read_thermo(runs["oscillatory"] / "thermo.csv")
    o = rheometer_summary(runs["oscillatory"])["oscillatory"]
    fig = oscillation_series(t, 60.0, None, o)
    strain_line = fig.axes[0].get_lines()[0]
    x = strain_line.get_xdata()
    assert np.all(np.diff(x) > 0) and x[-1] == pytest.approx(4.0, abs=0.05)  # cycles, not the strain
    assert np.array_equal(strain_line.get_ydata(), t["strain"])
    fit = fig.axes[1].get_lines()[1]  # σ_m + G′(γ − γ_m) + (G″/ω)γ̇ over the analysed cycles
    used = (x > o["transient_cycles"]) & (x <= o["cycles_total"])
    expect = (o["mean_stress"]["mean"] + o["G1_storage"]["mean"] * (t["strain"][used] - o["strain_mean"])
              + o["G1_loss"]["mean"] / 60.0 * t["rate"][used])
    np.testing.assert_allclose(fit.get_ydata(), expect, rtol=1e-12)
    per = fig.axes[2].get_lines()
    np.testing.assert_allclose(per[0].get_ydata(), o["per_cycle"]["G1_storage"])
    # the fit's residual is smaller than the signal: the moduli describe the run
    resid = np.std(t["sigma_xz"][used] - expect)
    assert resid < np.std(t["sigma_xz"][used])
    # the frames' clock: cycles from thermo.csv's step and time, increasing although the strain goes back and forth
    from densesusp.analysis.frame import read_frames
    from densesusp.plots import figures
    from densesusp.report import frame_cycles

    frames = list(read_frames(runs["oscillatory"] / "trajectory.gsd"))
    cyc = frame_cycles(runs["oscillatory"], frames, 60.0)
    steps, times = t["step"], t["time"]
    dt = (times[-1] - times[0]) / (steps[-1] - steps[0])
    np.testing.assert_allclose(cyc, [(f.step - steps[0]) * dt * 60.0 / (2 * np.pi) + x[0] for f in frames], atol=1e-9)
    assert np.all(np.diff(cyc) > 0) and not np.all(np.diff([f.strain for f in frames]) > 0)
    mesh = figures.psi6_vs_strain(frames, None, clock=cyc, clock_label="cycles (t − t0)/T").axes[0].collections[0]
    y_edges = mesh.get_coordinates()[:, 0, 1]
    assert all(y_edges[k] < c < y_edges[k + 1] for k, c in enumerate(cyc))
    # Lissajous ticks: few enough that their labels do not touch
    fig = lissajous(t, 60.0, None, moduli=o)
    fig.canvas.draw()
    for ax in fig.axes[:2]:
        boxes = [lab.get_window_extent() for lab in ax.get_xticklabels() if lab.get_text()]
        assert len(boxes) >= 3
        assert all(a.x1 + 2 < b.x0 for a, b in zip(boxes, boxes[1:])), "tick labels overlap"


def test_controlled_rate_figure_shows_the_summary_mean(runs):
    from densesusp.analysis.rheometer import rheometer_summary
    from densesusp.plots.rheometer import controlled_rate

    t = read_thermo(runs["stress"] / "thermo.csv")
    sc = rheometer_summary(runs["stress"])["stress_control"]
    fig = controlled_rate(t, sc, None)
    ax = fig.axes[0]
    assert np.array_equal(ax.get_lines()[0].get_ydata(), t["rate"])
    mean = [c for c in ax.collections if c.get_label().startswith("⟨γ̇⟩")][0]
    (x0, y0), (x1, y1) = mean.get_segments()[0]
    assert y0 == y1 == pytest.approx(sc["rate"]["mean"]) and x0 == pytest.approx(sc["strain_window"][0])
    lo, hi = ax.get_ylim()
    assert lo < sc["rate"]["mean"] < hi


@pytest.mark.parametrize("mode", list(MODES))
def test_report_of_each_mode_in_a_browser(pages, mode, artifacts, tmp_path):
    page = pages[mode]
    shot, dom = browser_screenshot(page, artifacts / f"report_{mode}.png", tmp_path)
    m = re.search(r'data-images-ok="(\d+)/(\d+)"', dom)
    assert m and m.group(1) == m.group(2) and int(m.group(2)) >= 10
    assert re.search(r'data-rendered="(webgl|canvas):\d+"', dom), "the interactive view did not draw"
    from matplotlib.image import imread

    img = imread(shot)[..., :3]
    top = img[: img.shape[0] // 8]
    assert np.any(np.abs(top - 1) > 0.1, axis=-1).mean() > 0.02  # the answer block is drawn, not blank


def test_no_nan_or_infinity_in_the_answer_json(pages):
    for mode in MODES:
        _, data = _answer(pages[mode])
        assert all(v is None or math.isfinite(v) for v in data["headline"].values() if not isinstance(v, str))
