"""Stress localisation and rheology statistics."""

import numpy as np
import pytest

from densesusp.analysis import Frame, Rheology, StressLocalisation, TimeAveragedStress, block_average, read_thermo
from densesusp.analysis.rheology import steady_state_start
from densesusp.analysis.testing import ideal_gas


def test_high_stress_selection():
    rng = np.random.default_rng(1)
    n = 20000
    pos, lengths = ideal_gas(n, 30.0)
    stress = np.zeros((n, 9))
    stress[:, 2] = rng.normal(0, 3000, n)
    hot = rng.choice(n, 200, replace=False)
    stress[hot, 2] = 20000.0 + rng.uniform(0, 1000, 200)
    stress[:, 6] = -1e9  # σ_zx must not be used
    f = Frame.from_arrays(pos, lengths, stress=stress)
    phi = np.full(n, 0.58)
    phi[hot] = 0.49
    s = StressLocalisation(threshold=15000.0, quantile=0.99).compute(f, local_phi=phi)
    assert set(np.flatnonzero(s.high_stress)) == set(hot)
    assert s.high_fraction == pytest.approx(0.01)
    assert np.sum(s.high_stress_quantile) == pytest.approx(200, abs=2)
    assert s.mean_phi_high == pytest.approx(0.49)
    edges = s.phi_bins
    centre = 0.5 * (edges[1:] + edges[:-1])
    assert centre[np.argmax(s.phi_histogram_high)] == pytest.approx(0.49, abs=0.005)
    assert centre[np.argmax(s.phi_histogram_all)] == pytest.approx(0.58, abs=0.005)
    pdf, e = s.stress_histogram
    assert np.sum(pdf * np.diff(e)) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="no per-particle stress"):
        StressLocalisation().compute(Frame.from_arrays(pos, lengths))


def test_time_averaged_stress():
    pos, lengths = ideal_gas(10, 5.0)
    t = TimeAveragedStress()
    for k in range(4):
        st = np.zeros((10, 9))
        st[:, 2] = k
        t.accumulate(Frame.from_arrays(pos, lengths, stress=st))
    assert t.n_frames == 4 and np.allclose(t.sigma_xz, 1.5)


def test_block_average_standard_error():
    rng = np.random.default_rng(2)
    x = rng.normal(3.0, 2.0, 100000)
    mean, se = block_average(x, 20)
    assert mean == pytest.approx(3.0, abs=0.03)
    assert se == pytest.approx(2.0 / np.sqrt(len(x)), rel=0.4)


def test_steady_state_and_window(tmp_path):
    rng = np.random.default_rng(3)
    strain = np.linspace(0, 40, 4001)
    eta = 10 + 30 * np.exp(-strain / 2.0) + rng.normal(0, 0.5, strain.size)
    k = steady_state_start(eta)
    assert 4 < strain[k] < 15  # after the transient (30 e^{-γ/2} < 0.5 σ beyond γ ≈ 8)
    path = tmp_path / "thermo.csv"
    with open(path, "w") as fh:
        fh.write("step,strain,eta_r,pressure\n")
        for i, (g, e) in enumerate(zip(strain, eta)):
            fh.write(f"{i},{g},{e},{2 * e}\n")
    th = read_thermo(path)
    assert set(th) == {"step", "strain", "eta_r", "pressure"}
    r = Rheology(window=5.0, start_strain=0.0).compute(th)
    assert r.strain_window == pytest.approx((35.0, 40.0), abs=0.01)
    assert r.window_width == 5.0
    assert r.eta_r == pytest.approx(10.0, abs=0.1)
    assert r.eta_r_std == pytest.approx(0.5, rel=0.1)
    assert r.stats["pressure"]["mean"] == pytest.approx(20.0, abs=0.2)
    # a run shorter than three windows averages its last third (the steady test then judges the transient)
    short = {k: v[:1001] for k, v in th.items()}  # strain 0 … 10
    rs = Rheology(window=5.0, start_strain=0.0).compute(short)
    assert rs.strain_window == pytest.approx((20 / 3, 10.0), abs=0.011) and rs.window_width == pytest.approx(10 / 3)
    # a frictional continuation counts its strain from its start (run.json), not from zero
    cont = {"strain": 30.0 + strain[:301], "eta_r": eta[:301]}  # strain 30 … 33
    rc = Rheology(window=5.0, start_strain=30.0).compute(cont)
    assert rc.strain_window == pytest.approx((32.0, 33.0), abs=0.011)


def test_old_thermo_tables_read_their_viscosity_as_eta_r(tmp_path):
    """Tables written before ``eta_r``: ``viscosity`` (= η_r − 1) and ``viscosity_r`` (= η_r) read as eta_r."""
    old = tmp_path / "old.csv"
    old.write_text("step,strain,viscosity,viscosity_r\n1,0.1,9.0,10.0\n2,0.2,11.0,12.0\n")
    t = read_thermo(old)
    assert list(t["eta_r"]) == [10.0, 12.0] and "viscosity" not in t and "viscosity_r" not in t
    older = tmp_path / "older.csv"
    older.write_text("step,strain,viscosity\n1,0.1,9.0\n")
    assert list(read_thermo(older)["eta_r"]) == [10.0]
