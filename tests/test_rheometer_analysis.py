"""The rheometer's analyses (analysis/rheometer.py) on synthetic signals whose answer is known exactly."""

import math

import numpy as np
import pytest

from densesusp.analysis.rheometer import (normal_stress_summary, oscillatory_moduli, stress_control_summary,
                                          with_normal_stresses)

OMEGA, DT = 1.3, 0.0123  # the period 2π/ω is not a whole number of samples


def _times(cycles, omega=OMEGA, dt=DT):
    return dt * np.arange(1, math.ceil(cycles * 2 * math.pi / omega / dt) + 1)


def _check(res, g1s, g1l, g3s=0.0, g3l=0.0, tol=1e-9, scale=1.0):
    assert res["G1_storage"]["mean"] == pytest.approx(g1s, abs=tol * scale)
    assert res["G1_loss"]["mean"] == pytest.approx(g1l, abs=tol * scale)
    assert res["G3_storage"]["mean"] == pytest.approx(g3s, abs=tol * scale)
    assert res["G3_loss"]["mean"] == pytest.approx(g3l, abs=tol * scale)


def test_maxwell_model_with_its_start_up_transient():
    G, lam, g0 = 40.0, 0.5, 0.02
    t = _times(12)
    theta = OMEGA * t
    wl = OMEGA * lam
    gs, gl = G * wl**2 / (1 + wl**2), G * wl / (1 + wl**2)
    # exact solution of σ' = G γ̇ − σ/λ with γ = γ0 sin ωt and σ(0) = 0: the steady response plus a decay
    sigma = g0 * (gs * np.sin(theta) + gl * np.cos(theta)) - g0 * gl * np.exp(-t / lam)
    res = oscillatory_moduli(t, sigma, g0 * np.sin(theta), OMEGA)
    assert res["transient_cycles"] == 3 and res["cycles_used"] == 9  # a quarter of the whole cycles dropped
    _check(res, gs, gl, scale=G)
    assert res["dynamic_viscosity"]["mean"] == pytest.approx(gl / OMEGA, rel=1e-9)
    assert res["strain_amplitude"] == pytest.approx(g0, rel=1e-12)
    # keeping the transient's first cycle biases G'' (the decay projects onto cos ωt): the transient matters
    early = oscillatory_moduli(t, sigma, g0 * np.sin(theta), OMEGA, transient_cycles=0)
    assert abs(early["per_cycle"]["G1_loss"][0] - gl) > 1e-3 * G


@pytest.mark.parametrize("phase,offset", [(0.0, 0.0), (0.7, 3.2), (-2.0, -1.0)])
def test_pure_viscous_and_pure_elastic_at_any_phase_and_mean_strain(phase, offset):
    eta, G, g0 = 5.0, 12.0, 0.1
    t = _times(6)
    theta = OMEGA * t + phase
    strain = offset + g0 * np.sin(theta)
    rate = g0 * OMEGA * np.cos(theta)
    _check(oscillatory_moduli(t, eta * rate, strain, OMEGA), 0.0, eta * OMEGA, scale=eta)
    elastic = oscillatory_moduli(t, G * (strain - offset) + 7.0, strain, OMEGA)
    _check(elastic, G, 0.0, scale=G)
    assert elastic["mean_stress"]["mean"] == pytest.approx(7.0)


def test_third_harmonic_of_a_large_amplitude_response():
    g0, phase = 0.5, 0.4
    t = _times(8)
    th = OMEGA * t + phase
    sigma = g0 * (3.0 * np.sin(th) + 9.0 * np.cos(th) - 0.8 * np.sin(3 * th) + 0.5 * np.cos(3 * th))
    res = oscillatory_moduli(t, sigma, g0 * np.sin(th), OMEGA)
    _check(res, 3.0, 9.0, -0.8, 0.5, scale=10.0)
    assert res["I3_over_I1"]["mean"] == pytest.approx(math.hypot(0.8, 0.5) / math.hypot(3.0, 9.0), rel=1e-9)


def test_errors_are_the_cycle_to_cycle_scatter():
    rng = np.random.default_rng(3)
    g0, eta = 0.05, 2.0
    t = _times(40)
    th = OMEGA * t
    sigma = eta * g0 * OMEGA * np.cos(th) + 0.2 * rng.normal(size=t.size)
    res = oscillatory_moduli(t, sigma, g0 * np.sin(th), OMEGA, transient_cycles=0)
    per = np.asarray(res["per_cycle"]["G1_loss"])
    assert res["G1_loss"]["sem"] == pytest.approx(per.std(ddof=1) / math.sqrt(len(per)))
    assert abs(res["G1_loss"]["mean"] - eta * OMEGA) < 3 * res["G1_loss"]["sem"]
    assert abs(res["G1_storage"]["mean"]) < 3 * res["G1_storage"]["sem"]


def test_force_parts_get_their_own_moduli():
    g0 = 0.1
    t = _times(5)
    th = OMEGA * t
    a, b = 4.0 * g0 * np.sin(th), 6.0 * g0 * np.cos(th)
    res = oscillatory_moduli(t, a + b, g0 * np.sin(th), OMEGA, parts={"repulsion": a, "lubrication": b})
    assert res["parts"]["repulsion"]["G1_storage"]["mean"] == pytest.approx(4.0)
    assert res["parts"]["lubrication"]["G1_loss"]["mean"] == pytest.approx(6.0)
    assert res["parts"]["lubrication"]["G1_storage"]["mean"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("short, cycles", [(0.0, 6), (0.3, 6), (0.9, 6), (1.5, 5)])
def test_a_last_cycle_short_by_less_than_a_sample_counts(short, cycles):
    """Six periods sampled with the last sample ``short`` sample intervals before their end (a rounded step count,
    a last step between two samples): a cycle that ends before the next sample would have been taken is whole and
    is used; one missing more than a sample interval is not."""
    period = 2 * math.pi / OMEGA
    m = 2400
    dt = 6 * period / (m + short)
    t = dt * np.arange(1, m + 1)
    g0, G = 0.1, 3.0
    res = oscillatory_moduli(t, G * g0 * np.sin(OMEGA * t), g0 * np.sin(OMEGA * t), OMEGA)
    assert res["cycles_total"] == cycles
    _check(res, G, 0.0, tol=1e-9, scale=G)


def test_too_few_samples_or_cycles_are_named():
    t = np.arange(1, 200) * 0.5  # 9.7 samples a cycle
    with pytest.raises(ValueError, match="samples, at least"):
        oscillatory_moduli(t, np.sin(OMEGA * t), np.sin(OMEGA * t), OMEGA)
    t = _times(0.9)
    with pytest.raises(ValueError, match="whole cycle"):
        oscillatory_moduli(t, np.sin(OMEGA * t), np.sin(OMEGA * t), OMEGA)


def _tensor_table(n=400, seed=1):
    rng = np.random.default_rng(seed)
    laws = ("lubrication", "brownian", "repulsion", "stresslet", "kinetic")
    parts = {law: rng.normal(size=(n, 3, 3)) + np.diag([1.0, 2.0, 3.0]) for law in laws}
    total = sum(parts.values())
    thermo = {"step": np.arange(n, dtype=float), "strain": np.linspace(0, 10, n),
              "sigma_xx": total[:, 0, 0], "sigma_yy": total[:, 1, 1], "sigma_zz": total[:, 2, 2],
              "sigma_xz": total[:, 0, 2] + 5.0, "pressure": -np.trace(total, axis1=1, axis2=2) / 3}
    for law, p in parts.items():
        thermo[f"pressure_{law}"] = -np.trace(p, axis1=1, axis2=2) / 3
    return thermo, total


def test_normal_stresses_and_pressure_are_their_definitions():
    thermo, total = _tensor_table()
    out = with_normal_stresses(thermo)
    assert np.array_equal(out["N1"], total[:, 0, 0] - total[:, 2, 2])  # σ_11 − σ_22: flow minus gradient
    assert np.array_equal(out["N2"], total[:, 2, 2] - total[:, 1, 1])  # σ_22 − σ_33: gradient minus vorticity
    assert np.allclose(out["particle_pressure"], -np.trace(total, axis1=1, axis2=2) / 3, rtol=0, atol=1e-12)
    assert np.allclose(out["particle_pressure"], thermo["pressure"], rtol=0, atol=1e-12)
    split = sum(out[c] for c in out if c.startswith("particle_pressure_"))
    assert np.allclose(split, out["particle_pressure"], rtol=0, atol=1e-12)


def test_normal_stress_summary_block_averages_over_the_window():
    n = 1000
    strain = np.linspace(0, 20, n)
    thermo = {"strain": strain, "sigma_xx": np.full(n, 1.0), "sigma_yy": np.full(n, 4.0),
              "sigma_zz": np.full(n, 2.0), "sigma_xz": np.full(n, 10.0), "eta_r": np.full(n, 2.0)}
    thermo["sigma_xx"][strain < 3] = 50.0  # a transient outside the last Δγ = 5
    s = normal_stress_summary(thermo, window=5.0)
    assert s["stats"]["N1"]["mean"] == pytest.approx(-1.0)
    assert s["stats"]["N2"]["mean"] == pytest.approx(-2.0)
    assert s["stats"]["particle_pressure"]["mean"] == pytest.approx(-7.0 / 3)
    assert s["N2_over_sigma_xz"]["mean"] == pytest.approx(-0.2)
    assert s["strain_window"][0] == pytest.approx(15.0, abs=0.05)


def test_stress_control_summary_uses_the_mean_rate():
    rng = np.random.default_rng(0)
    n = 4000
    rate = 2.0 * np.exp(0.3 * rng.normal(size=n))  # a fluctuating controlled rate
    thermo = {"rate": rate, "sigma_xz": 30.0 + rng.normal(size=n), "strain": np.cumsum(rate) * 1e-3}
    s = stress_control_summary(thermo, target=30.0)
    assert s["viscosity"]["mean"] == pytest.approx(30.0 / s["rate"]["mean"])
    assert s["rate"]["mean"] == pytest.approx(rate.mean(), rel=0.02)
    assert s["sigma_xz"]["mean"] == pytest.approx(30.0, abs=0.1)
    # the row-wise σ/γ̇ would be biased high by ⟨1/γ̇⟩ > 1/⟨γ̇⟩ (Jensen)
    assert np.mean(30.0 / rate) > 1.03 * s["viscosity"]["mean"]


def test_rheometer_figures_of_an_oscillatory_run(tmp_path):
    from densesusp.config import RunConfig
    from densesusp.io.thermo import ThermoWriter
    from densesusp.plots.rheometer import rheometer_figures

    cfg = RunConfig().replace({"shear.mode": "oscillatory", "shear.strain_amplitude": 0.1, "shear.frequency": OMEGA,
                               "shear.cycles": 4})
    cfg.write(tmp_path / "config.toml")
    thermo, _ = _tensor_table(n=len(_times(4)))
    t = _times(4)
    writer = ThermoWriter(tmp_path / "thermo.csv")
    for k in range(len(t)):
        row = {c: v[k] for c, v in thermo.items()}
        row.update(step=k + 1, time=t[k], strain=0.1 * math.sin(OMEGA * t[k]),
                   rate=0.1 * OMEGA * math.cos(OMEGA * t[k]))
        writer.write(row)
    writer.close()
    figs = rheometer_figures(tmp_path, tmp_path)
    assert set(figs) == {"normal_stresses", "lissajous", "oscillation_series"}
    assert all(p.stat().st_size > 10000 for p in figs.values())


def test_nonbrownian_viscosity_follows_a_varying_rate():
    from densesusp.analysis.rheology import with_nonbrownian_viscosity

    rng = np.random.default_rng(2)
    rate = np.exp(rng.normal(size=50))
    sxz, sb = 10 + rng.normal(size=50), rng.normal(size=50)
    out = with_nonbrownian_viscosity({"rate": rate, "sigma_xz": sxz, "sigma_xz_brownian": sb,
                                      "eta_r": 1.0 + sxz / (2.0 * rate)})  # η0 = 2
    assert np.allclose(out["eta_r_nonbrownian"], 1.0 + (sxz - sb) / (2.0 * rate), rtol=1e-12)


def test_rheometer_row_flattens_the_summary_for_sweeps(tmp_path):
    from densesusp.analysis.rheometer import rheometer_row
    from densesusp.config import RunConfig
    from densesusp.io.thermo import ThermoWriter

    thermo, total = _tensor_table(n=600)
    rng = np.random.default_rng(5)
    rate = 2.0 + 0.1 * rng.normal(size=600)
    for mode, over in (("stress", {"shear__mode": "stress", "shear__stress": 5.0}),
                       ("oscillatory", {"shear__mode": "oscillatory", "shear__strain_amplitude": 0.1,
                                        "shear__frequency": OMEGA, "shear__cycles": 4})):
        d = tmp_path / mode
        d.mkdir()
        RunConfig().replace(**over).write(d / "config.toml")
        t = _times(4, dt=4 * 2 * math.pi / OMEGA / 600)[:600]
        w = ThermoWriter(d / "thermo.csv")
        for k in range(600):
            row = {c: v[k] for c, v in thermo.items()}
            strain = 0.1 * math.sin(OMEGA * t[k]) if mode == "oscillatory" else thermo["strain"][k]
            row.update(step=k + 1, time=t[k], strain=strain, rate=rate[k])
            w.write(row)
        w.close()
        row = rheometer_row(d, window=5.0)
        assert {"N1_mean", "N1_sem", "N2_mean", "particle_pressure_mean"} <= set(row)
        if mode == "stress":
            # the one window rule: the last third of strain 0 … 10 (no run.json: one spacing before the first sample)
            g = thermo["strain"]
            late = g + (g[1] - g[0]) >= (g[-1] + g[1] - g[0]) * 2 / 3 - 1e-12
            assert row["N2_mean"] == pytest.approx(np.mean(total[late, 2, 2] - total[late, 1, 1]), abs=1e-9)
            assert row["flow_eta_r_mean"] == pytest.approx(1.0 + 5.0 / row["rate_mean"])
        else:
            assert "G1_loss_mean" in row and "G1_storage_sem" in row
