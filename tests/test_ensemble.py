"""ensemble.csv (sweep.ensemble) against hand-computed means and errors over seeds, and the steady test's refusals."""

import math

import numpy as np
import pytest

from densesusp.analysis.steady import steady_test
from densesusp.sweep import ensemble, seed_mean


def _row(seed, eta, eta_se, n2, n2_se, order, steady=True, reason=""):
    return {"point": f"phi0.54_rate10_frictionless_seed{seed}", "group": "phi0.54_rate10_frictionless",
            "seed": seed, "volume_fraction": 0.54, "rate": 10.0, "peclet": 23.56, "friction": False, "parent": None,
            "timestep": 2e-5, "strain_reached": 10.0, "target_strain": 10.0, "window": 3.3,
            "eta_r_mean": eta, "eta_r_sem": eta_se, "N2_mean": n2, "N2_sem": n2_se, "ordered_fraction": order,
            "steady": steady, "steady_reason": reason}


def test_every_column_is_the_mean_over_three_seeds_with_spread_and_run_errors_combined():
    rows = [_row(1, 10.0, 1.0, -104.1, 3.0, 0.1), _row(2, 12.0, 2.0, -20.6, 4.0, 0.2),
            _row(3, 14.0, 2.0, -50.0, 12.0, 0.6, steady=False, reason="drifting")]
    (e,) = ensemble(rows)
    assert e["point"] == "phi0.54_rate10_frictionless" and e["n_seeds"] == 3 and e["seeds"] == "1 2 3"
    # η_r: mean 12; spread s² = 4, s²/3 = 4/3; the runs' own errors (1 + 4 + 4)/9 = 1: SE = sqrt(7/3)
    assert e["eta_r_mean"] == pytest.approx(12.0)
    assert e["eta_r_sem"] == pytest.approx(math.sqrt(4 / 3 + 1), rel=1e-12)
    # N2 is the mean of the three seeds, not seed 1's: (−104.1 − 20.6 − 50)/3
    assert e["N2_mean"] == pytest.approx(-58.233333333, rel=1e-9)
    s2 = ((-104.1 + 58.2333333333) ** 2 + (-20.6 + 58.2333333333) ** 2 + (-50 + 58.2333333333) ** 2) / 2
    assert e["N2_sem"] == pytest.approx(math.sqrt(s2 / 3 + (9 + 16 + 144) / 9), rel=1e-9)
    # no run error for the ordered fraction: the spread alone, 0.07/3
    assert e["ordered_fraction_mean"] == pytest.approx(0.3)
    assert e["ordered_fraction_sem"] == pytest.approx(math.sqrt(0.07 / 3), rel=1e-9)
    assert e["strain_reached_mean"] == pytest.approx(10.0) and e["strain_reached_sem"] == pytest.approx(0.0)
    # parameters copied, steady only when every seed is, naming the seed that is not
    assert e["rate"] == 10.0 and e["volume_fraction"] == 0.54 and e["friction"] is False
    assert e["steady"] is False and e["steady_reason"] == "seed 3: drifting"
    assert ensemble(rows[:2])[0]["steady"] is True


def test_two_seeds_that_happen_to_agree_keep_their_runs_errors():
    """The issue's case: 22.08 ± 0.14 from two seeds whose runs are ± 6.5 and ± 5.4."""
    mean, se = seed_mean([22.0, 22.2], [6.5, 5.4])
    assert mean == pytest.approx(22.1)
    assert se == pytest.approx(math.sqrt(0.02 / 2 + (6.5**2 + 5.4**2) / 4), rel=1e-12)
    assert se > 4.2


def test_one_seed_is_its_own_run_error_and_nan_values_are_left_out():
    assert seed_mean([3.0], [0.5]) == (3.0, 0.5)
    m, se = seed_mean([3.0], None)
    assert m == 3.0 and math.isnan(se)
    m, se = seed_mean([3.0, float("nan"), 5.0], [0.0, 1.0, 0.0])
    assert m == 4.0 and se == pytest.approx(1.0)  # spread 2/2 = 1, run errors 0


def test_a_seed_column_missing_in_one_row_is_averaged_over_the_others():
    rows = [_row(1, 10.0, 1.0, -1.0, 0.1, 0.1), _row(2, 12.0, 1.0, -1.0, 0.1, 0.1)]
    rows[1].pop("N2_mean")
    rows[1].pop("N2_sem")
    (e,) = ensemble(rows)
    assert e["N2_mean"] == -1.0 and e["N2_sem"] == pytest.approx(0.1)


def _series(mean, noise, n=600, seed=3):
    return mean + np.random.default_rng(seed).normal(0.0, noise, n)


def test_steady_test_refuses_an_error_larger_than_the_value():
    """η_r = 2.1 ± 11 was called steady: flat noise, no drift, but the particle part 1.1 is not resolved."""
    window = 200
    x = _series(2.1, 11.0 * math.sqrt(window))  # block standard error about 11 over the window
    x[-window:] += 2.1 - x[-window:].mean()  # the window's mean exactly 2.1
    assert steady_test(x, window)["steady"]  # no baseline: the old verdict, noise without drift
    verdict = steady_test(x, window, baseline=1.0)
    assert not verdict["steady"] and "exceeds the value" in verdict["reason"]
    assert steady_test(_series(21.0, 1.0), window, baseline=1.0)["steady"]  # a resolved one still passes


def test_steady_test_refuses_a_viscosity_that_is_not_positive():
    for mean in (0.6, -3.0):  # η_r below 1: negative shear stress of the particles
        verdict = steady_test(_series(mean, 0.05), 200, baseline=1.0)
        assert not verdict["steady"] and "not positive" in verdict["reason"]
