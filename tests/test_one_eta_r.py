"""One steady window and one η_r: analyze (summary.json), report (report.html) and a sweep's summary.csv of the
same run give the same number, over the same window, with the same verdict."""

import csv
import json
import re

import numpy as np
import pytest

from densesusp.analysis.driver import analyze
from densesusp.analysis.frame import Frame
from densesusp.analysis.testing import triangular_layers, write_gsd
from densesusp.config import RunConfig
from densesusp.io.thermo import ThermoWriter
from densesusp.report import write_report
from densesusp.sweep import summarize_point, write_summary

START = 2.0  # a continuation (a frictional point starts from its parent's strain)


def _run(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    RunConfig().replace({"system.n_particles": 8 * 8 * 6, "shear.rate": 10.0, "shear.strain": 6.0}).write(
        run / "config.toml")
    (run / "run.json").write_text(json.dumps({"start_step": 0, "start_strain": START, "end_step": 3000}))
    pos, lengths = triangular_layers(8, 8, 6)
    write_gsd(run / "trajectory.gsd", [Frame.from_arrays(pos, lengths, strain=START + s, step=500 * k)
                                       for k, s in enumerate((2.0, 4.0, 6.0))])
    rng = np.random.default_rng(7)
    n = 600
    strain = START + 0.01 * np.arange(1, n + 1)
    eta = 20.0 + 15.0 * np.exp(-(strain - START) / 0.5) + rng.normal(0, 0.8, n)  # a transient, then steady
    w = ThermoWriter(run / "thermo.csv")
    for k in range(n):
        w.write({"step": 5 * (k + 1), "time": 1e-3 * (k + 1), "strain": strain[k], "rate": 10.0,
                 "eta_r": eta[k], "sigma_xz": 10.0 * (eta[k] - 1), "pressure": 30.0, "temperature": 1.0})
    w.close()
    return run, strain, eta


def test_report_summary_json_and_summary_csv_give_the_same_eta_r(tmp_path):
    run, strain, eta = _run(tmp_path)
    # by hand: the last min(5, 6/3) = 2 of the 6 strain units this run travelled (from 2.0: strain 6 … 8)
    sel = strain >= strain[-1] - 2.0 - 1e-9
    expected = eta[sel].mean()

    summary = analyze(run, progress=False)["rheology"]
    assert summary["eta_r"]["mean"] == pytest.approx(expected, rel=1e-12)
    assert summary["strain_window"] == pytest.approx([strain[sel][0], strain[-1]])
    assert summary["window"] == pytest.approx(2.0)

    row = summarize_point(run)
    write_summary(tmp_path, [row])
    with open(tmp_path / "summary.csv", newline="") as fh:
        table = next(csv.DictReader(fh))
    assert float(table["eta_r_mean"]) == pytest.approx(summary["eta_r"]["mean"], rel=1e-12)
    assert float(table["eta_r_sem"]) == pytest.approx(summary["eta_r"]["sem"], rel=1e-12)
    assert table["steady"] == str(summary["steady"]) == "True"
    assert "viscosity_mean" not in table  # one name for η_r

    page = write_report(run, view=False).read_text()
    shown = float(re.search(r'data-eta-r="([^"]+)"', page).group(1))
    assert shown == pytest.approx(summary["eta_r"]["mean"], rel=1e-5)


def test_a_run_whose_transient_fills_the_window_is_not_steady_anywhere(tmp_path):
    run, strain, eta = _run(tmp_path)
    # the same run stopped at strain 1.2 of its own: the transient (time scale 0.5) reaches into its last third
    lines = (run / "thermo.csv").read_text().splitlines()
    (run / "thermo.csv").write_text("\n".join(lines[:121]) + "\n")
    summary = analyze(run, progress=False)["rheology"]
    row = summarize_point(run)
    assert summary["steady"] is False and row["steady"] is False
    assert row["steady_reason"] == summary["steady_reason"] != ""
    assert row["eta_r_mean"] == pytest.approx(summary["eta_r"]["mean"], rel=1e-12)


def test_summary_json_describes_every_key_and_notes_every_clamp(tmp_path):
    """A small box (8 x 8 x 6 close-packed layers: 5.4 d high): the local-φ radius is clamped to 0.49 × 5.4 d, the
    g(r) ranges too; summary.json says so in parameters and notes, and the report's caption gives the value used."""
    from densesusp.analysis.summary_schema import SCHEMA_VERSION, undefined

    run, strain, eta = _run(tmp_path)
    summary = json.loads(json.dumps(analyze(run, progress=False), default=float))
    assert summary["schema"]["version"] == SCHEMA_VERSION and "d = m = kT" in summary["schema"]["units"]
    assert "docs/data_model.md" in summary["schema"]["docs"]
    assert undefined(summary) == []  # every key, parameter and per-frame scalar has a unit and meaning
    p = summary["parameters"]
    lz = 6 * 0.9
    assert p["local_phi_radius"] == pytest.approx(0.49 * lz) and p["local_phi_radius_requested"] == 5.0
    assert summary["last"]["local_phi_radius"] == pytest.approx(0.49 * lz)
    assert p["gr3d_r_max"] <= 0.45 * lz + 1e-9
    assert p["strain_window"] == pytest.approx(2.0) and p["strain_window_requested"] == 5.0
    notes = " | ".join(summary["notes"])
    assert f"local_phi_radius clamped from 5 d to {0.49 * lz:.4g} d" in notes
    assert "gr3d_r_max" in notes and "strain_window shortened from 5 to 2" in notes
    page = write_report(run, view=False).read_text()
    assert f"within {0.49 * lz:.3g} d" in page and "5 d spheres" not in page


def test_a_negative_viscosity_is_not_steady_in_the_summary_or_the_report(tmp_path):
    run, strain, eta = _run(tmp_path)
    lines = (run / "thermo.csv").read_text().splitlines()
    header = lines[0].split(",")
    k = header.index("eta_r")
    rng = np.random.default_rng(1)
    rows = []
    for line in lines[1:]:  # η_r = 0.7: the particles' shear stress is negative
        cells = line.split(",")
        cells[k] = repr(0.7 + rng.normal(0, 0.01))
        rows.append(",".join(cells))
    (run / "thermo.csv").write_text("\n".join([lines[0]] + rows) + "\n")
    row = summarize_point(run)
    assert row["steady"] is False and "not positive" in row["steady_reason"]
    page = write_report(run, view=False).read_text()
    assert "not positive" in page  # the verdict and its reason on the page
