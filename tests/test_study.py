"""The study end to end at a tiny size: a resumable sweep, its summary, the report and its page in a browser."""

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import BROWSER_FLAGS, base_config, browser_screenshot, chromium
from densesusp import simulation, sweep
from densesusp.io.thermo import read_thermo
from densesusp.report import write_report


def tiny_sweep_config():
    cfg = base_config(system__n_particles=500, system__volume_fraction=0.45, shear__strain=0.03,
                      run__sample_every=10, run__trajectory_every=50, run__checkpoint_every=60,
                      prepare__melt_time=1.5, prepare__quench_time=0.3)
    data = cfg.to_dict()
    data["sweep"].update(rates=[10.0, 15.0], timesteps=[2e-5, 2e-5], friction=[False], parallel=1)
    from densesusp.config import RunConfig

    return RunConfig.from_dict(data)


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    # two worker processes after the parent prepared the start in-process (numba threads running): the pool must
    # not fork (GNU OpenMP aborts a forked child)
    # two replicas (seeds 1, 2), each from its own prepared state
    rows = sweep.run_sweep(tiny_sweep_config().replace({"sweep.parallel": 2, "sweep.seeds": [1, 2]}), out,
                           log=lambda m: None, progress=False)
    return out, rows


def test_sweep_points_and_summary(finished_sweep):
    out, rows = finished_sweep
    assert [r["point"] for r in rows] == ["phi0.45_rate10_frictionless_seed1", "phi0.45_rate15_frictionless_seed1",
                                          "phi0.45_rate10_frictionless_seed2", "phi0.45_rate15_frictionless_seed2"]
    assert [r["seed"] for r in rows] == [1, 1, 2, 2]
    for r in rows:
        assert r["peclet"] == pytest.approx(0.75 * np.pi * r["rate"])
        assert r["strain_reached"] == pytest.approx(0.03, rel=1e-6)
        assert np.isfinite(r["eta_r_mean"]) and r["eta_r_mean"] > 1
        assert "viscosity_mean" not in r  # one name for η_r
        assert 0.0 <= r["ordered_fraction"] <= 1.0
        assert r["steady"] is False and "samples in the window" in r["steady_reason"]  # 3 samples: cannot tell
    import pandas as pd

    table = pd.read_csv(out / "summary.csv")
    assert len(table) == 4 and list(table["seed"]) == [1, 1, 2, 2]
    # the points of one seed start from the same prepared state, the seeds from different ones
    from densesusp.io.gsd import read_state

    for r in rows:
        start = json.loads((out / "points" / r["point"] / "run.json").read_text())["from"]
        assert start.endswith(f"prepared/phi0.45_seed{r['seed']}/prepared.gsd")
    assert sorted(p.name for p in (out / "prepared").iterdir()) == ["phi0.45_seed1", "phi0.45_seed2"]
    s1, s2 = (read_state(out / "prepared" / f"phi0.45_seed{k}" / "prepared.gsd") for k in (1, 2))
    assert s1.n == s2.n == 500 and np.abs(s1.positions - s2.positions).max() > 0.5


def test_ensemble_is_mean_and_standard_error_over_seeds(finished_sweep):
    import pandas as pd

    out, rows = finished_sweep
    ens = pd.read_csv(out / "ensemble.csv")
    assert list(ens["point"]) == ["phi0.45_rate10_frictionless", "phi0.45_rate15_frictionless"]
    for _, e in ens.iterrows():
        reps = [r for r in rows if r["group"] == e["point"]]
        eta = np.array([r["eta_r_mean"] for r in reps])
        eta_se = np.array([r["eta_r_sem"] for r in reps])
        order = np.array([r["ordered_fraction"] for r in reps])
        assert e["n_seeds"] == 2
        # the seeds' spread and the runs' own errors in quadrature (docs/data_model.md)
        assert e["eta_r_mean"] == pytest.approx(eta.mean())
        assert e["eta_r_sem"] == pytest.approx(np.sqrt(eta.var(ddof=1) / 2 + (eta_se**2).sum() / 4))
        for name in ("N1", "N2", "particle_pressure"):  # every column a mean over the seeds, not seed 1's
            assert e[f"{name}_mean"] == pytest.approx(np.mean([r[f"{name}_mean"] for r in reps]))
        assert e["ordered_fraction_mean"] == pytest.approx(order.mean())
        assert e["ordered_fraction_sem"] == pytest.approx(order.std(ddof=1) / 2 ** 0.5)


def test_friction_points_follow_their_frictionless_parent():
    cfg = tiny_sweep_config()
    data = cfg.to_dict()
    data["sweep"]["friction"] = [True]
    from densesusp.config import RunConfig

    points = sweep.sweep_points(RunConfig.from_dict(data))
    names = [p.name for p in points]
    assert names.index("phi0.45_rate10_frictionless") < names.index("phi0.45_rate10_friction")
    fric = [p for p in points if p.friction][0]
    assert fric.parent == "phi0.45_rate10_frictionless"
    assert fric.config.run.timestep <= 2e-5 and fric.config.model.friction


@pytest.mark.parametrize("parallel", [1, 2])
def test_a_frictional_point_starts_when_its_parent_is_done(tmp_path, parallel):
    """The frictional point of a rate runs as soon as that rate's frictionless point is done (one worker: right
    after it), continuing its strain and state."""
    data = tiny_sweep_config().to_dict()
    data["sweep"].update(friction=[False, True], friction_strain=0.01, parallel=parallel)
    from densesusp.config import RunConfig

    messages = []
    rows = sweep.run_sweep(RunConfig.from_dict(data), tmp_path, log=messages.append, progress=False)
    done = [m.split()[2] for m in messages if m.startswith("sweep: point")]
    assert sorted(done) == sorted(r["point"] for r in rows) and len(done) == 4
    for rate in ("10", "15"):
        assert done.index(f"phi0.45_rate{rate}_frictionless") < done.index(f"phi0.45_rate{rate}_friction")
    if parallel == 1:
        assert done == ["phi0.45_rate10_frictionless", "phi0.45_rate10_friction", "phi0.45_rate15_frictionless",
                        "phi0.45_rate15_friction"]
    info = json.loads((tmp_path / "points" / "phi0.45_rate10_friction" / "run.json").read_text())
    assert info["start_strain"] == pytest.approx(0.03, rel=1e-6)  # counted on from the parent's end
    fric = [r for r in rows if r["friction"]]
    assert all(0.007 <= r["strain_reached"] <= 0.0101 for r in fric)  # within one sample interval of 0.01


def test_interrupted_sweep_resumes_without_redoing_or_losing(tmp_path, monkeypatch):
    cfg = tiny_sweep_config()

    class Killed(BaseException):  # the sweep's process killed (an Exception would be one failed point)
        pass

    original = simulation.RunObserver.on_sample

    def dying(self, state, row):
        original(self, state, row)
        if "rate15" in str(self.out) and state.step == 80:  # 100 steps at rate 15; checkpoint at 60
            raise Killed

    monkeypatch.setattr(simulation.RunObserver, "on_sample", dying)
    with pytest.raises(Killed):
        sweep.run_sweep(cfg, tmp_path, log=lambda m: None, progress=False)
    monkeypatch.setattr(simulation.RunObserver, "on_sample", original)
    first = tmp_path / "points" / "phi0.45_rate10_frictionless" / "thermo.csv"
    stamp = first.stat().st_mtime_ns
    rows = sweep.run_sweep(cfg, tmp_path, log=lambda m: None, progress=False)
    assert first.stat().st_mtime_ns == stamp  # the finished point was not redone
    t = read_thermo(tmp_path / "points" / "phi0.45_rate15_frictionless" / "thermo.csv")
    np.testing.assert_array_equal(t["step"], np.arange(10, 110, 10))  # every sample once, none lost
    assert all(r["strain_reached"] == pytest.approx(0.03, rel=1e-6) for r in rows)


def _browser_check(page, shot=None):
    """Open ``page`` in headless chromium (a fresh profile, no network services): (images decoded, images); with
    ``shot`` a screenshot is kept there (the tests' artefacts)."""
    import tempfile

    with tempfile.TemporaryDirectory() as profile:
        if shot is not None:
            _, dom = browser_screenshot(page, shot, Path(profile))
        else:
            dom = subprocess.run([chromium(), *BROWSER_FLAGS, f"--user-data-dir={profile}",
                                  "--virtual-time-budget=5000", "--dump-dom", page.resolve().as_uri()],
                                 capture_output=True, text=True, timeout=120).stdout
    m = re.search(r'data-images-ok="(\d+)/(\d+)"', dom)
    assert m, "the page's load script did not run"
    assert re.search(r'data-rendered="(webgl|canvas):\d+"', dom), "the interactive view did not draw"
    return int(m.group(1)), int(m.group(2))


def test_run_report_opens_in_a_browser(finished_sweep):
    out, rows = finished_sweep
    run_dir = out / "points" / rows[0]["point"]
    page = write_report(run_dir)
    ok, total = _browser_check(page)
    assert total >= 10 and ok == total  # viscosity, ρ(z), g(r_xy), ψ6(z), layers, local φ, stress, Steinhardt, g, S
    text = page.read_text()
    lead = text.index('class="answer"')
    assert lead < text.index("<figure>") and "data-eta-r=" in text[lead:text.index("<figure>")]
    t = read_thermo(run_dir / "thermo.csv")
    eta_r = float(re.search(r'data-eta-r="([^"]+)"', text).group(1))
    window = t["strain"] >= t["strain"][-1] - t["strain"][-1] / 3 - 1e-9  # the last third of strain 0.03
    assert eta_r == pytest.approx(t["eta_r"][window].mean(), rel=1e-5)
    assert 'id="dsv-root"' in text  # the interactive view


def test_sweep_report_opens_in_a_browser(finished_sweep, artifacts):
    out, _ = finished_sweep
    page = write_report(out)
    html = page.read_text()
    assert "phi0.45_rate15_frictionless_seed2" in html  # every run
    lead = html.index('class="answer"')
    assert "phi0.45_rate15_frictionless<" in html[lead:html.index("<figure>")]  # the ensemble row leads
    ok, total = _browser_check(page, artifacts / "report_sweep.png")
    assert total >= 9 and ok == total
