"""The run-level driver and CLI on a small trajectory."""

import json

import numpy as np
import pytest

from densesusp.analysis.cli import main_analyze
from densesusp.analysis.driver import analyze
from densesusp.analysis.frame import Frame
from densesusp.analysis.testing import triangular_layers, write_gsd


def _run(tmp_path):
    rng = np.random.default_rng(0)
    pos, lengths = triangular_layers(16, 16, 14)
    frames = []
    for k, strain in enumerate([0.5, 1.0, 1.5]):
        p = pos + rng.normal(scale=0.02 * k, size=pos.shape)
        st = rng.normal(0, 3000, (len(p), 9))
        f = Frame.from_arrays(p, lengths, strain=strain, step=100 * k, stress=st,
                              stress_xz_parts={"brownian": st[:, 2]})
        f.contacts = np.array([[0, 1], [1, 2]])
        frames.append(f)
    run = tmp_path / "run"
    run.mkdir()
    write_gsd(run / "trajectory.gsd", frames)
    with open(run / "thermo.csv", "w") as fh:
        fh.write("step,strain,viscosity\n")
        for i in range(200):
            fh.write(f"{i},{i * 0.01},{10 + np.sin(i)}\n")
    return run


def test_analyze_writes_outputs(tmp_path):
    run = _run(tmp_path)
    s = analyze(run, tmp_path / "out", progress=False)
    out = tmp_path / "out"
    for name in ("summary.json", "particles.npz", "rho_z.csv", "psi6_z.csv", "gr_xy.csv", "gr3d.csv"):
        assert (out / name).is_file(), name
    js = json.loads((out / "summary.json").read_text())
    assert len(js["per_frame"]) == 3
    first = js["per_frame"][0]
    assert first["strain"] == 0.5 and first["ordered_fraction"] == 1.0
    assert first["n_layers"] == 14 and abs(first["layer_spacing"] - 0.9) < 0.01
    for key in ("mean_psi6", "mean_psi4", "mean_q6", "mean_local_phi", "high_stress_fraction", "percolating"):
        assert key in first
    # an old thermo.csv (``viscosity`` = η_r − 1) is read as eta_r; the window is the last third of strain 1.99
    rh = js["rheology"]
    eta = 10 + np.sin(np.arange(200))
    strain = 0.01 * np.arange(200)
    sel = strain >= strain[-1] - (strain[-1] + 0.01) / 3 - 1e-9
    assert rh["eta_r"]["mean"] == pytest.approx(1 + eta[sel].mean(), rel=1e-12)
    assert "eta_r" in rh["stats"] and "viscosity" not in rh["stats"]
    npz = np.load(out / "particles.npz")
    for key in ("psi6", "psi4", "q4", "q6", "w4hat", "w6hat", "local_phi", "sigma_xz", "sigma_xz_brownian"):
        assert npz[key].shape == (16 * 16 * 14,), key
    assert s["last"]["strain"] == 1.5
    rho = np.loadtxt(out / "rho_z.csv", delimiter=",", skiprows=1)
    assert rho.shape[1] == 3


def test_cli(tmp_path, capsys):
    run = _run(tmp_path)
    assert main_analyze([str(run / "trajectory.gsd"), "--out", str(tmp_path / "o2"), "--start", "1",
                         "--stride", "2", "--no-progress", "--layer-tolerance", "0.4"]) == 0
    js = json.loads((tmp_path / "o2" / "summary.json").read_text())
    assert js["frames"] == [1] and js["parameters"]["layer_tolerance"] == 0.4
    assert "analysed 1 frame" in capsys.readouterr().out
