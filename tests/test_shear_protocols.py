"""The shear protocols on their own (src/densesusp/shear.py): rate control, oscillation, the stress controller
against model materials whose flow curve is known, and the rheometer's config keys."""

import math

import numpy as np
import pytest

from densesusp.config import ConfigError, RunConfig
from densesusp.shear import JAM_RATE, OscillatoryShear, RateControl, StressControl, make_protocol


def test_rate_control_is_the_engines_historical_update():
    p = RateControl(0.3)
    strain = 0.123456789
    rate, new = p.advance(1.0, 2e-5, strain)
    assert rate == 0.3 and new == strain + 0.3 * 2e-5  # the same float operation, so rate runs stay bit for bit


def test_oscillation_follows_the_sine_without_accumulating_round_off():
    g0, w, dt = 0.05, 2.0, 1e-4
    p = OscillatoryShear(g0, w)
    p.begin(3.0, 0.7)  # a run starting at t = 3 from a pre-strained state
    assert p.rate == pytest.approx(g0 * w)
    t, strain = 3.0, 0.7
    n = int(round(10 * p.period / dt))
    times, rates, strains = np.empty(n), np.empty(n), np.empty(n + 1)
    strains[0] = strain
    for k in range(n):
        rates[k], strain = p.advance(t, dt, strain)
        t += dt
        times[k], strains[k + 1] = t, strain
    # the strain increment is the rate integrated over the step: the midpoint rate to O(Δt²)
    mid = g0 * w * np.cos(w * (times - 0.5 * dt - 3.0))
    assert np.max(np.abs(np.diff(strains) / dt - mid)) < 1e-6 * g0 * w
    assert np.max(np.abs(rates - g0 * w * np.cos(w * (times - 3.0)))) < 1e-12
    # ten cycles later the strain is where the sine puts it (no drift of the mean or the amplitude)
    assert np.max(np.abs(strains[1:] - 0.7 - g0 * np.sin(w * (times - 3.0)))) < 1e-12
    assert abs(strain - 0.7) < g0 * w * dt


def _drive(controller, material, t_end, dt, t0=0.0, step0=0, begin=True):
    """Run ``controller`` against ``material(rate, t) -> σ_xz`` from step ``step0`` at ``t0``; returns arrays."""
    if begin:
        controller.begin(t0, 0.0)
    t, strain, step = t0, 0.0, step0
    times, rates, stresses = [], [], []
    while t < t_end - 0.5 * dt and not controller.jammed:
        rate, strain = controller.advance(t, dt, strain)
        t += dt
        step += 1
        sigma = material(rate, t)
        if controller.wants_stress(step):
            controller.observe(t, sigma)
        times.append(t)
        rates.append(rate)
        stresses.append(sigma)
    return np.array(times), np.array(rates), np.array(stresses)


def test_stress_control_of_a_newtonian_fluid_is_critically_damped_with_the_documented_lag():
    eta, target, tau = 7.0, 35.0, 0.05
    eps = 1e-3
    exact = target / eta
    c = StressControl(target, exact * (1 + eps), response_time=tau)
    t, rates, _ = _drive(c, lambda r, t: eta * r, 0.5, tau / 1000)
    # linear response: the error of ln σ̄ is ε (1 + 2t/τ_c) e^(-2t/τ_c); the rate's is that plus τ_f d/dt of it
    tf = tau / 4
    s = 2 * t / tau
    e = eps * (1 + s) * np.exp(-s)
    de = -eps * (2 / tau) * s * np.exp(-s)
    predicted = e + tf * de
    measured = np.log(rates / exact)
    assert np.max(np.abs(measured - predicted)) < 0.02 * eps
    assert rates[-1] == pytest.approx(exact, rel=1e-9)


@pytest.mark.parametrize("n", [0.5, 1.0, 1.6])
def test_stress_control_finds_the_rate_of_a_power_law_fluid(n):
    K, target = 3.0, 12.0
    c = StressControl(target, 10.0, response_time=0.05)
    _, rates, stresses = _drive(c, lambda r, t: K * r**n, 2.0, 5e-4)
    assert rates[-1] == pytest.approx((target / K) ** (1 / n), rel=1e-6)
    assert stresses[-1] == pytest.approx(target, rel=1e-6)


def test_noise_does_not_bias_the_held_stress_or_the_rate():
    eta, target = 4.0, 20.0
    rng = np.random.default_rng(7)
    c = StressControl(target, 1.0, response_time=0.05)
    # a Newtonian fluid with white measurement noise of 50 % of the target (the Brownian virial)
    t, rates, stresses = _drive(c, lambda r, t: eta * r + 0.5 * target * rng.normal(), 30.0, 1e-3)
    late = t > 2.0
    blocks = np.array_split(rates[late], 20)
    means = np.array([b.mean() for b in blocks])
    se = means.std(ddof=1) / np.sqrt(len(means))
    assert abs(means.mean() - target / eta) < 3 * se + 1e-3 * target / eta
    assert abs(stresses[late].mean() - target) < 0.01 * target


def test_a_yield_stress_above_the_target_jams_the_run_with_a_message():
    c = StressControl(5.0, 1.0, response_time=0.05)
    t, rates, _ = _drive(c, lambda r, t: 8.0 + 2.0 * r, 100.0, 1e-3)
    assert c.jammed and "shear jammed" in c.jammed and "shear.stress = 5" in c.jammed
    assert rates[-1] < 1.01 * JAM_RATE and t[-1] < 5.0  # ends in finite time: no hang


def test_stress_control_resumes_bit_for_bit_from_its_state_dict():
    material = lambda r, t: 3.0 * r + math.sin(40 * t)  # noqa: E731
    a = StressControl(10.0, 1.0, response_time=0.05, every=3)
    _, ra, _ = _drive(a, material, 0.4, 1e-4)
    b = StressControl(10.0, 1.0, response_time=0.05, every=3)
    tb, rb, _ = _drive(b, material, 0.2, 1e-4)
    saved = {k: np.float64(v) for k, v in b.state_dict().items()}  # as a checkpoint stores them
    c = StressControl(10.0, 1.0, response_time=0.05, every=3)
    c.load_state_dict(saved)
    _, rc, _ = _drive(c, material, 0.4, 1e-4, t0=tb[-1], step0=len(rb), begin=False)
    assert len(rb) + len(rc) == len(ra)
    assert np.array_equal(np.concatenate([rb, rc]), ra)
    assert c.state_dict() == a.state_dict()


def test_make_protocol_reads_the_shear_section():
    cfg = RunConfig().replace({"shear.mode": "stress", "shear.stress": 50.0, "shear.rate": 2.0})
    p = make_protocol(cfg.shear)
    assert isinstance(p, StressControl) and p.stress == 50.0 and p.rate == 2.0
    cfg = RunConfig().replace({"shear.mode": "oscillatory", "shear.strain_amplitude": 0.1, "shear.frequency": 1.0,
                               "shear.cycles": 5})
    p = make_protocol(cfg.shear)
    assert isinstance(p, OscillatoryShear) and p.rate == pytest.approx(0.1)
    assert cfg.n_steps == round(5 * 2 * math.pi / (1.0 * cfg.run.timestep))
    assert cfg.contact_stiffness == pytest.approx(1e4 * 0.1)  # the paper's rule at the peak rate γ0 ω
    assert not cfg.ends_by_strain
    assert RunConfig().replace({"shear.mode": "stress", "shear.stress": 1.0}).ends_by_strain  # the rate is not known
    assert type(make_protocol(RunConfig().shear)) is RateControl


@pytest.mark.parametrize("over,needle", [
    ({"shear__mode": "creep"}, "shear.mode = 'creep' is not allowed: one of"),
    ({"shear__mode": "stress"}, "shear.stress = 0.0 is not allowed: > 0"),
    ({"shear__mode": "stress", "shear__stress": 5.0, "shear__rate": 0.0}, "shear.rate = 0.0 is not allowed"),
    ({"shear__mode": "oscillatory", "shear__frequency": 1.0, "shear__cycles": 2},
     "shear.strain_amplitude = 0.0 is not allowed"),
    ({"shear__mode": "oscillatory", "shear__strain_amplitude": 0.1, "shear__frequency": 1.0},
     "shear.cycles = 0 is not allowed"),
    ({"shear__mode": "oscillatory", "shear__strain_amplitude": 0.1, "shear__frequency": 1.0, "shear__cycles": 2,
      "run__steps": 10}, "shear.cycles = 2 is not allowed together with run.steps"),
    ({"shear__mode": "stress", "shear__stress": 5.0, "run__engine": "lammps"},
     "shear.mode = 'stress' is not allowed with run.engine = 'lammps'"),
    ({"shear__mode": "stress", "shear__stress": 5.0, "model__friction": True}, "model.contact_stiffness = 0"),
    ({"shear__mode": "oscillatory", "shear__strain_amplitude": 0.1, "shear__frequency": 1.0, "shear__cycles": 2,
      "run__integrator": "implicit", "run__timestep": 1e-4}, "run.implicit.adaptive = true is not allowed"),
    ({"shear__control_every": 0}, "shear.control_every = 0"),
    ({"shear__response_time": 0.0}, "shear.response_time = 0.0"),
])
def test_rheometer_keys_are_validated_in_one_line(over, needle):
    with pytest.raises(ConfigError) as err:
        RunConfig().replace(**over)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_a_given_rate_overrides_the_mode():
    """The preparation builds its engine with rate = 0: it must stay at rest under any [shear] mode (an
    oscillating melt left a strained box whose strain the preparation then reset, overlapping spheres)."""
    cfg = RunConfig().replace({"shear.mode": "oscillatory", "shear.strain_amplitude": 0.1, "shear.frequency": 1.0,
                               "shear.cycles": 5})
    p = make_protocol(cfg.shear, rate=0.0)
    assert type(p) is RateControl and p.advance(0.0, 1e-3, 0.0) == (0.0, 0.0)


def test_sweeps_over_stresses_and_frequencies():
    from densesusp.sweep import sweep_points

    cfg = RunConfig().replace({"system.n_particles": 256, "shear.mode": "stress", "shear.stress": 10.0,
                               "sweep.rates": [1.0], "sweep.stresses": [5.0, 20.0]})
    points = sweep_points(cfg)
    assert [(p.config.shear.mode, p.config.shear.stress) for p in points] == [("stress", 5.0), ("stress", 20.0)]
    assert all(p.config.ends_by_strain for p in points)  # a stress-controlled point runs to its strain
    cfg = RunConfig().replace({"system.n_particles": 256, "shear.mode": "oscillatory", "shear.strain_amplitude": 0.1,
                               "shear.frequency": 1.0, "shear.cycles": 3, "sweep.rates": [1.0],
                               "sweep.frequencies": [1.0, 10.0]})
    points = sweep_points(cfg)
    assert [p.config.shear.frequency for p in points] == [1.0, 10.0]
    assert [p.config.n_steps for p in points] == [round(3 * 2 * math.pi / w / p.config.run.timestep)
                                                  for w, p in zip((1.0, 10.0), points)]  # three whole cycles each
    with pytest.raises(ConfigError, match=r"sweep.stresses = \[5.0\] is not allowed with shear.mode = 'rate'"):
        RunConfig().replace({"sweep.stresses": [5.0]})
    with pytest.raises(ConfigError, match="not an axis: use sweep.frequencies"):
        RunConfig().replace({"sweep.axes": {"shear.frequency": [1.0]}})
