"""What a person sees in the figures and the report's tables, checked against the data: y-ranges that follow the
running mean rather than single noisy samples, legends beside the data, plain log-axis labels, strain bins on the
data, readable names for every per-frame scalar."""

import numpy as np
import pytest

from densesusp.analysis.frame import Frame
from densesusp.analysis.testing import triangular_layers
from densesusp.plots import figures


def _noisy_run(path, n=2000, mean=18.0, noise=400.0, seed=0):
    """A run directory whose instantaneous η_r − 1 has mean ``mean`` and spikes of ± several ``noise`` (σ/γ̇ of
    single Brownian samples)."""
    from densesusp.config import RunConfig

    RunConfig().write(path / "config.toml")
    rng = np.random.default_rng(seed)
    eta = mean + noise * rng.standard_t(3, size=n)
    with open(path / "thermo.csv", "w") as fh:
        fh.write("step,strain,viscosity,rate,sigma_xz_lubrication,sigma_xz_brownian\n")
        for i in range(n):
            fh.write(f"{i},{0.005 * i},{eta[i]},10.0,{10 * mean},{10 * (eta[i] - mean)}\n")
    return eta


def test_plot_range_follows_the_running_mean_not_the_noise(tmp_path):
    from densesusp.plots.rheology import plot_viscosity_vs_strain, running_mean

    eta = _noisy_run(tmp_path)
    fig = plot_viscosity_vs_strain(tmp_path, return_figure=True)
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    smooth = running_mean(1 + eta, len(eta) // 50)
    ok = np.isfinite(smooth)
    band = np.percentile(smooth[ok], [1, 99])
    assert lo < band[0] and hi > band[1]  # the running mean is on the axis
    assert lo < 1 + eta.mean() < hi
    assert hi - lo < 0.25 * np.ptp(eta)  # and the samples' extremes (−2000 … 2000 here) do not set the range
    assert np.ptp(eta) > 2000
    assert "off the axis" in ax.get_lines()[0].get_label()  # the legend says so
    # the split by force: the noisy Brownian part does not flatten the lubrication one either
    lo2, hi2 = fig.axes[1].get_ylim()
    assert hi2 - lo2 < 0.25 * np.ptp(eta)


def test_robust_ylim_of_a_flat_and_of_an_empty_series():
    from densesusp.plots.rheology import robust_ylim

    lo, hi = robust_ylim(np.full(10, 18.0))
    assert lo < 18 < hi and hi - lo == pytest.approx(0.1 * 18)
    assert robust_ylim(np.zeros(5)) == (-1.0, 1.0)
    assert robust_ylim(np.full(3, np.nan)) == (-1.0, 1.0)


def _points_under_legend(fig):
    """The data points (line vertices, scatter offsets) drawn under any legend of ``fig``, in display pixels."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    hits = 0
    for ax in fig.axes:
        legends = [lg for a in fig.axes for lg in ([a.get_legend()] if a.get_legend() else [])] + fig.legends
        boxes = [lg.get_window_extent(renderer) for lg in legends]
        for line in ax.get_lines():
            xy = np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if not len(xy):
                continue
            px = ax.transData.transform(xy)
            inside_axes = ax.bbox.contains  # only what is drawn (inside the axes)
            for b in boxes:
                hits += sum(b.contains(x, y) and inside_axes(x, y) for x, y in px)
    return hits


def test_legends_are_beside_the_data():
    from densesusp.plots.rheometer import normal_stresses

    rng = np.random.default_rng(1)
    n = 300
    thermo = {"strain": np.linspace(0, 3, n), "time": np.linspace(0, 3, n), "sigma_xz": 10 + rng.normal(size=n)}
    for c in ("sigma_xx", "sigma_yy", "sigma_zz"):
        thermo[c] = rng.normal(size=n)
    for law in ("brownian", "lubrication", "repulsion", "kinetic"):
        thermo[f"pressure_{law}"] = rng.normal(size=n) + 3
    assert _points_under_legend(normal_stresses(thermo, None)) == 0
    ens = [{"series": s, "peclet": pe, "eta_r_mean": 30.0 / pe ** 0.2 + k, "eta_r_sem": 0.5, "n_seeds": 2,
            "ordered_fraction_mean": 0.1 * pe ** 0.5, "ordered_fraction_sem": 0.05}
           for k, s in enumerate(("frictionless", "friction")) for pe in (0.24, 2.4, 7.1, 23.6)]
    fig = figures.viscosity_vs_peclet(ens, None)
    assert _points_under_legend(fig) == 0
    frame = Frame.from_arrays(*triangular_layers(8, 8, 6))
    assert _points_under_legend(figures.inlayer_gr(frame, None)) == 0


def test_log_axes_label_plain_numbers():
    ens = [{"series": "", "peclet": pe, "eta_r_mean": eta, "eta_r_sem": 0.3, "n_seeds": 2,
            "ordered_fraction_mean": 0.0, "ordered_fraction_sem": 0.0} for pe, eta in ((23.6, 8.9), (35.3, 9.6))]
    fig = figures.viscosity_vs_peclet(ens, None)
    fig.canvas.draw()
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_yticklabels() + ax.get_xticklabels() if t.get_text()]
    assert len([t for t in ax.get_yticklabels() if t.get_text()]) >= 2
    assert not any("times" in t or "×" in t or "^" in t for t in labels), labels


def test_strain_bins_of_a_short_run_lie_on_the_data():
    strain = np.linspace(0.002, 0.03, 15)  # a run of Δγ = 0.03: one 0.2-wide bin would sit at γ = 0.1
    values = 3.0 * strain
    x, y = figures.strain_binned(strain, values)
    assert len(x) >= 10 and x.min() >= strain[0] and x.max() <= strain[-1]
    np.testing.assert_allclose(y, 3.0 * x)  # bin means of a linear series lie on it
    long = np.linspace(0, 50, 5001)
    x, _ = figures.strain_binned(long, long)
    assert len(x) == 100 and x.max() <= 50


def test_every_per_frame_scalar_has_a_readable_name():
    from densesusp.analysis.driver import analyze_frame
    from densesusp.report_labels import frame_quantity, frame_table

    pos, lengths = triangular_layers(10, 10, 8)
    rng = np.random.default_rng(0)
    frame = Frame.from_arrays(pos + rng.normal(scale=0.03, size=pos.shape), lengths, strain=0.2,
                              stress=rng.normal(0, 3000, (len(pos), 9)),
                              contacts=np.array([[0, 1], [1, 2], [5, 9]]))
    scalars, _ = analyze_frame(frame)
    for key in scalars:
        group, name, _unit = frame_quantity(key)
        assert group != "other" and "_" not in name.replace("σ_xz", "").replace("S_max", "").replace(
            "ψ6", "").replace("σ_t", ""), (key, name)
    page = frame_table(scalars)
    assert "layer spacing" in page and "local φ radius used" in page and "<td class=\"u\">d</td>" in page
    assert "n_layers" not in page and "mean_local_phi" not in page


def test_sweep_tables_read_as_quantities_and_show_each_mode_answer():
    from densesusp.report import RUN_COLUMNS, SWEEP_COLUMNS, _columns, _table

    rate = [{"point": "p1", "n_seeds": 2, "peclet": 2.36, "eta_r_mean": 8.94, "eta_r_sem": 1.9, "steady": False,
             "ordered_fraction_mean": 0.03, "ordered_fraction_sem": 0.004}]
    page = _table(rate, _columns(rate, SWEEP_COLUMNS))
    assert "<th>η_r = 1 + σ_xz/(η0 γ̇)</th>" in page and "<td>8.94 ± 1.9</td>" in page and "<td>no</td>" in page
    assert "eta_r_mean" not in page and "ordered_fraction_sem" not in page
    osc = [dict(rate[0], G1_storage_mean=29.1, G1_storage_sem=2.0, G1_loss_mean=432.0, G1_loss_sem=19.0)]
    heads = [h for h, _ in _columns(osc, SWEEP_COLUMNS)]
    assert "G′ (kT/d³)" in heads and "G″ (kT/d³)" in heads and heads[-1] == "steady"
    assert not any(h.startswith("η_r") for h in heads)  # σ/γ̇ of an oscillation is no answer
    stress = [dict(rate[0], rate_mean=1.5, rate_sem=0.02, flow_eta_r_mean=14.3, flow_eta_r_sem=0.2,
                   seed=1, strain_reached=0.3, ordered_fraction=0.1, steady_reason="")]
    assert "⟨γ̇⟩ at σ*" in [h for h, _ in _columns(stress, RUN_COLUMNS)]
