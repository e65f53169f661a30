"""The rheometer in the native engine: oscillatory and stress-controlled runs, their resume, jamming, and the
stress controller recovering the rate of a rate-controlled run (docs/rheometer.md)."""

import math

import numpy as np
import pytest

from conftest import base_config, run_until_killed
from densesusp import simulation
from densesusp.io.thermo import read_thermo
from densesusp.protocol import prepare

N, PHI = 256, 0.45


@pytest.fixture(scope="module")
def prepared():
    cfg = base_config(system__n_particles=N, system__volume_fraction=PHI, prepare__melt_time=1.0,
                      prepare__quench_time=0.5)
    state, report = prepare(cfg, None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    return state


def config(**over):
    kw = dict(system__n_particles=N, system__volume_fraction=PHI, run__timestep=1e-4, run__sample_every=10,
              run__trajectory_every=100, run__checkpoint_every=150, run__progress=False)
    kw.update(over)
    return base_config(**kw)


def _run(cfg, out, start):
    return simulation.run(cfg, out, start, progress=False, prepare_log=lambda m: None)


def _same_run(tmp_path, monkeypatch, cfg, start, kill_step):
    """A run killed after a checkpoint and resumed equals the uninterrupted one, bit for bit; its thermo table."""
    full = _run(cfg, tmp_path / "full", start)
    run_until_killed(monkeypatch, cfg, tmp_path / "part", start, kill_step)
    resumed = _run(cfg, tmp_path / "part", None)
    assert resumed.step == full.step
    for name in ("positions", "velocities", "omegas"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(full, name))
    a, b = read_thermo(tmp_path / "full" / "thermo.csv"), read_thermo(tmp_path / "part" / "thermo.csv")
    for col in ("step", "strain", "rate", "sigma_xz"):
        np.testing.assert_array_equal(a[col], b[col])
    return a


def test_oscillatory_run_follows_the_sine_and_resumes_bit_for_bit(tmp_path, prepared, monkeypatch):
    g0, w = 0.05, 30.0
    cfg = config(shear__mode="oscillatory", shear__strain_amplitude=g0, shear__frequency=w, shear__cycles=1)
    assert cfg.n_steps == round(2 * math.pi / w / 1e-4)  # 2094
    t = _same_run(tmp_path, monkeypatch, cfg, prepared, 330)
    # the box strain is the sine itself, the rate its derivative at the step's end
    np.testing.assert_allclose(t["strain"], g0 * np.sin(w * t["time"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(t["rate"], g0 * w * np.cos(w * t["time"]), rtol=0, atol=1e-12)
    # the affine flow follows: the peculiar velocities stay thermal while the imposed rate swings by ±γ0ω = ±1.5
    assert np.all(t["temperature"] < 3.0)


def test_stress_controlled_run_resumes_bit_for_bit(tmp_path, prepared, monkeypatch):
    cfg = config(shear__mode="stress", shear__stress=20.0, shear__rate=1.0, run__steps=400)
    t = _same_run(tmp_path, monkeypatch, cfg, prepared, 330)
    assert np.ptp(t["rate"]) > 0  # the controller acted


def _recovers_rate(tmp_path, cfg, start, transient):
    """Rate-controlled run at cfg's rate → its σ_xz; the stress-controlled run at that σ from twice the rate →
    its mean rate; returns (imposed rate, recovered rate, combined standard error)."""
    from densesusp.analysis.rheology import block_average

    _run(cfg, tmp_path / "rate", start)
    a = read_thermo(tmp_path / "rate" / "thermo.csv")
    sigma, sigma_se = block_average(a["sigma_xz"][a["strain"] > transient])
    _run(cfg.replace({"shear.mode": "stress", "shear.stress": sigma, "shear.rate": 2 * cfg.shear.rate}),
         tmp_path / "s", start)
    b = read_thermo(tmp_path / "s" / "thermo.csv")
    assert b["strain"][-1] == pytest.approx(cfg.shear.strain, abs=1e-3)  # the stress-controlled run ends by strain
    rate, rate_se = block_average(b["rate"][b["strain"] > transient])
    # the target's own error propagates into the expected rate: γ̇ = σ/η
    return cfg.shear.rate, rate, math.hypot(rate_se, cfg.shear.rate * sigma_se / sigma)


def test_stress_control_recovers_the_rate_of_a_non_brownian_suspension(tmp_path):
    """φ = 0.3, non-Brownian (model.brownian = false: lubrication, drag and the Yukawa barrier): the stress of a γ̇ = 1 run, held by the
    controller from γ̇ = 2, gives back γ̇ = 1 (≈ 0.5 % errors).

    The start is the fcc-melted state this test was validated on. From the random start (the preparation's default
    since issue 12) the same protocol gives 1.10 ± 0.02 at strain 1 and 1.057 ± 0.025 at strain 3: windows inside
    the first strain units, where the rate-controlled stress itself is 8–16 % off its steady value with a
    start-dependent sign; over strain 2–6 three random starts give 0.998, 0.984, 0.997 (± 0.01–0.02), so the two
    ensembles agree in the steady state (docs/rheometer.md, docs/validation.md)."""
    cfg = base_config(system__n_particles=128, system__volume_fraction=0.3, prepare__melt_time=0.5,
                      prepare__quench_time=0.2, prepare__start="fcc")
    start, report = prepare(cfg, None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    cfg = config(system__n_particles=128, system__volume_fraction=0.3, model__brownian=False, shear__rate=1.0,
                 shear__strain=1.0, run__checkpoint_every=10**6, run__trajectory_every=10**6)
    imposed, rate, se = _recovers_rate(tmp_path, cfg, start, transient=0.3)
    assert abs(rate - imposed) < 3 * se and abs(rate - imposed) < 0.03 * imposed


@pytest.mark.slow
def test_stress_control_recovers_the_rate_of_a_brownian_suspension(tmp_path, prepared):
    """φ = 0.45 with Brownian forces (Pe = 2.4), N = 256, strain 8: the controller holds the stress of a γ̇ = 1
    run and gives back its rate within errors (≈ 3-4 % each at this N)."""
    cfg = config(shear__rate=1.0, shear__strain=8.0, run__checkpoint_every=10**6, run__trajectory_every=10**6)
    imposed, rate, se = _recovers_rate(tmp_path, cfg, prepared, transient=1.0)
    assert abs(rate - imposed) < 3 * se and abs(rate - imposed) < 0.15 * imposed


def test_a_jammed_run_ends_with_a_message_and_stays_ended(tmp_path, prepared, monkeypatch):
    """The engine's side of jam detection: when the controlled rate falls below the jam rate the run ends there
    (checkpoint, one-line message), long before its strain; resuming it stops at once instead of hanging."""
    from densesusp import shear

    monkeypatch.setattr(shear, "JAM_RATE", 0.5)  # a jam threshold this run reaches in a few hundred steps
    cfg = config(shear__mode="stress", shear__stress=0.5, shear__rate=1.0, shear__strain=5.0)
    messages = []
    state = simulation.run(cfg, tmp_path / "j", prepared, progress=False, prepare_log=messages.append)
    assert state.strain < 0.2 and any("shear jammed" in m and "shear.stress = 0.5" in m for m in messages)
    t = read_thermo(tmp_path / "j" / "thermo.csv")
    assert t["rate"][-1] < 0.55
    messages.clear()
    again = simulation.run(cfg, tmp_path / "j", None, progress=False, prepare_log=messages.append)
    assert again.step == state.step and any("shear jammed" in m for m in messages)


@pytest.mark.parametrize("mode", ["stress", "oscillatory"])
def test_the_implicit_integrator_with_friction_follows_the_protocols_and_resumes(tmp_path, prepared, monkeypatch,
                                                                                 mode):
    over = dict(run__integrator="implicit", run__implicit__drift="midpoint", run__timestep=2e-4,
                run__implicit__dt_max=1e-3, model__friction=True, model__contact_stiffness=1e4, run__steps=400)
    if mode == "stress":
        over.update(shear__mode="stress", shear__stress=15.0, shear__rate=1.0)
    else:
        over.update(shear__mode="oscillatory", shear__strain_amplitude=0.05, shear__frequency=20.0,
                    run__implicit__adaptive=False)
    t = _same_run(tmp_path, monkeypatch, config(**over), prepared, 330)
    if mode == "oscillatory":
        np.testing.assert_allclose(t["strain"], 0.05 * np.sin(20.0 * t["time"]), rtol=0, atol=1e-12)
    else:
        assert np.ptp(t["rate"]) > 0
