"""The analysis helpers of the scripts in examples/ that docs/validation.md's tables come from."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_eta_at_order_interpolates_at_the_first_crossing():
    vo = load("viscosity_vs_order")
    # strain, f6, η: f6 rises 0.1 → 0.3 → 0.5, dips, rises again; η falls
    rows = np.array([[0, 0.1, 40.0], [5, 0.3, 30.0], [10, 0.5, 20.0], [15, 0.2, 35.0], [20, 0.6, 10.0]])
    assert vo.eta_at_order(rows, 0.2) == pytest.approx(35.0)   # halfway between the first two frames
    assert vo.eta_at_order(rows, 0.4) == pytest.approx(25.0)
    # 0.55 is first reached at the last frame: between (0.2, 35) and (0.6, 10), 7/8 of the way
    assert vo.eta_at_order(rows, 0.55) == pytest.approx(35.0 - 0.875 * 25.0)
    assert np.isnan(vo.eta_at_order(rows, 0.7))                # never reached
    assert np.isnan(vo.eta_at_order(rows, 0.05))               # already above at the first frame: no crossing


def test_window_mean_weights_samples_by_the_time_they_stand_for():
    vo = load("viscosity_vs_order")
    time = np.array([0.0, 1.0, 2.0, 2.1, 2.2])   # the last samples are dense (a small adaptive Δt)
    strain = time.copy()
    value = np.array([1.0, 1.0, 1.0, 100.0, 100.0])
    # np.gradient weights: 1, 1, 0.55, 0.1, 0.1 → (1 + 1 + 0.55 + 10 + 10) / 2.75
    assert vo.window_mean(strain, time, value, 0.0, 3.0) == pytest.approx(22.55 / 2.75)
    assert np.isnan(vo.window_mean(strain, time, value, 5.0, 6.0))


def test_viscosity_vs_order_names_a_run_directory_without_its_files(tmp_path, capsys):
    vo = load("viscosity_vs_order")
    (tmp_path / "config.toml").write_text("")
    with pytest.raises(SystemExit) as stop:
        vo.main([str(tmp_path)])
    assert stop.value.code == 2
    assert f"run directory {str(tmp_path)!r} has no thermo.csv" in capsys.readouterr().err


@pytest.mark.parametrize("args, says", [(["--every", "0"], "--every must be a whole number >= 1"),
                                        (["--half-width", "-1"], "--half-width must be > 0"),
                                        (["--at", "0.3", "1.5"], "--at takes ordered fractions in (0, 1]")])
def test_viscosity_vs_order_refuses_a_bad_option_in_one_line(tmp_path, capsys, args, says):
    vo = load("viscosity_vs_order")
    with pytest.raises(SystemExit) as stop:
        vo.main([str(tmp_path), *args])
    assert stop.value.code == 2
    assert says in capsys.readouterr().err


def test_viscosity_vs_order_names_a_config_that_is_not_toml(tmp_path, capsys):
    vo = load("viscosity_vs_order")
    for name in ("thermo.csv", "trajectory.gsd"):
        (tmp_path / name).write_text("")
    (tmp_path / "config.toml").write_text("[system\n")
    with pytest.raises(SystemExit) as stop:
        vo.main([str(tmp_path)])
    assert stop.value.code == 2
    assert "is not valid TOML" in capsys.readouterr().err


def _fake_point(path: Path, strain_target: float, n: int = 3000):
    """A run directory with a thermo.csv whose η_r is 51 up to strain 25 and 11 after, to strain 30."""
    from densesusp.config import RunConfig

    path.mkdir(parents=True)
    RunConfig().replace({"shear.rate": 1.0, "shear.strain": strain_target}).write(path / "config.toml")
    strain = np.linspace(0.0, 30.0, n)
    eta = np.where(strain < 25.0, 51.0, 11.0) + 0.01 * np.sin(np.arange(n))
    rows = ["step,time,strain,eta_r,temperature,pressure"]
    rows += [f"{10 * k},{s},{s},{e},1.0,30.0" for k, (s, e) in enumerate(zip(strain, eta))]
    (path / "thermo.csv").write_text("\n".join(rows) + "\n")


def test_seven_rates_averages_the_steady_window_and_says_what_still_runs(tmp_path):
    sr = load("seven_rates")
    _fake_point(tmp_path / "done", 30.0)
    _fake_point(tmp_path / "running", 60.0)
    done, running = sr.point_row(tmp_path / "done"), sr.point_row(tmp_path / "running")
    assert done["eta"] == pytest.approx(10.0, abs=0.01)  # the last 5 strain units only: η_r − 1 = 10
    assert done["window"][0] == pytest.approx(25.0, abs=0.02) and done["window"][1] == pytest.approx(30.0)
    assert done["done"] and not running["done"] and running["target"] == 60.0
    assert done["peclet"] == pytest.approx(0.75 * np.pi)
    assert np.isnan(done["ordered"])  # no trajectory: no frames to measure
