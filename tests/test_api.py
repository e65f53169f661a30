"""The Python API: top-level names, compute(system) on every accepted input, guarded results, the layering test."""

import logging
import re

import gsd.hoomd
import numpy as np
import pytest

import densesusp as ds
from densesusp.analysis.testing import ideal_gas, triangular_layers


def _layers(strain=0.3):
    pos, lengths = triangular_layers(12, 12, 12)
    return ds.Frame.from_arrays(pos, lengths, strain=strain)


def _gsd_frame(frame):
    f = gsd.hoomd.Frame()
    f.particles.N = frame.n
    f.particles.position = frame.box.to_gsd_positions(frame.positions).astype(np.float32)
    f.configuration.box = frame.box.gsd_box()
    return f


def test_top_level_names_resolve():
    for name in ds.__all__:
        assert getattr(ds, name) is not None, name
    assert ds.RunConfig.from_toml("examples/quick.toml").system.n_particles > 0
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        ds.nonsense


def test_compute_accepts_frame_gsd_frame_and_box_points_alike():
    frame = _layers()
    gsd_frame = _gsd_frame(frame)
    pair = (frame.freud_box(), frame.freud_positions())
    pair_array_box = (frame.box.gsd_box(), frame.box.to_gsd_positions(frame.positions))
    results = [ds.LayerBondOrder().compute(s) for s in (frame, gsd_frame, pair, pair_array_box)]
    for r in results:
        np.testing.assert_allclose(r.psi6, results[0].psi6, atol=1e-5)
        assert r.ordered_fraction == 1.0
    d = [ds.DensityProfile().compute(s) for s in (frame, gsd_frame, pair)]
    assert [x.n_layers for x in d] == [12, 12, 12]
    with pytest.raises(ds.InputError, match="expected a densesusp Frame, a gsd.hoomd.Frame, a freud NeighborQuery or a "
                                            "\\(box, points\\)"):
        ds.LayerBondOrder().compute("not a frame")


def test_results_before_compute_say_what_to_call_and_repr_lists_parameters():
    order = ds.LayerBondOrder(layer_tolerance=0.4)
    with pytest.raises(ds.NotComputedError, match=r"LayerBondOrder.psi6 is not computed yet: call .*compute\(system\)"):
        order.psi6
    with pytest.raises(ds.NotComputedError, match="ordered_fraction"):
        order.ordered_fraction
    assert not hasattr(ds.SteinhardtOrder(), "q6")  # an AttributeError, as hasattr expects
    assert repr(order).startswith("LayerBondOrder(layer_tolerance=0.4, mode='nearest'")
    order.compute(_layers())
    with pytest.raises(AttributeError, match="cannot be set"):
        order.psi6 = np.zeros(3)


def test_layering_test_says_no_for_a_random_frame_and_yes_for_layers():
    pos, lengths = ideal_gas(2048, (12.6, 12.6, 12.6), seed=2)
    gas = ds.DensityProfile().compute(ds.Frame.from_arrays(pos, lengths))
    assert len(gas.candidate_peaks) >= 2  # the noise has peaks ...
    assert not gas.layered and gas.n_layers == 0 and np.isnan(gas.layer_spacing)  # ... which are not layers
    # the random contrast is the noise level: the gas sits at it (within sampling), the layers far above
    assert gas.contrast == pytest.approx(gas.noise_contrast, rel=0.25)
    layers = ds.DensityProfile().compute(_layers())
    assert layers.layered and layers.contrast > 5 * layers.noise_contrast  # perfect layers: c ≈ 1.24, 9x


def test_library_messages_go_to_logging(caplog, tmp_path):
    cfg = ds.RunConfig().replace({"system.n_particles": 256, "prepare.melt_time": 0.02, "prepare.quench_time": 0.02,
                                  "prepare.max_ordered_fraction": 1.0})
    with caplog.at_level(logging.INFO, logger="densesusp"):
        ds.prepare(cfg, tmp_path)
    assert any("prepare:" in r.getMessage() for r in caplog.records)
    assert (tmp_path / "prepared.gsd").exists()


def test_analyze_line_rounds_and_says_not_layered():
    from densesusp.analysis.cli import summary_line

    last = {"strain": 2.000000001, "ordered_fraction": 0.0123456, "mean_psi6": 0.2345678, "layered": False,
            "n_layers": 0, "layer_spacing": float("nan"), "layer_contrast": 0.0971234, "layer_noise_contrast": 0.1327}
    summary = {"frames": [0, 1], "last": last,
               "rheology": {"strain_window": [1.0, 2.0], "eta_r": {"mean": 43.91234, "sem": 0.8123}, "steady": True}}
    line = summary_line(summary)
    assert "not layered (rho(z) contrast 0.10 <= 3 x random 0.13)" in line
    assert "eta_r = 43.91 +- 0.81 over strain 1..2 (steady)" in line
    assert not re.search(r"\d\.\d{5,}", line), line  # no raw floats
    last.update(layered=True, n_layers=14, layer_spacing=0.9021108901709083, layer_contrast=1.2)
    assert "14 layers, spacing 0.902 d (contrast 1.20)" in summary_line(summary)
