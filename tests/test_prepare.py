"""The preparation's start and its amorphous result (protocol.py, packing.py, state.fcc_lattice_state)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from densesusp.config import ConfigError, RunConfig
from densesusp.errors import PreparationFailed
from densesusp.packing import random_nonoverlapping_state_positions
from densesusp.protocol import amorphous_check, prepare, start_state
from densesusp.state import fcc_lattice_state, fcc_site_distance


def smallest_distance(positions, lengths) -> float:
    tree = cKDTree(np.mod(positions, lengths), boxsize=lengths)
    d, _ = tree.query(np.mod(positions, lengths), k=2)
    return float(d[:, 1].min())


@pytest.mark.parametrize("n,phi", [(100, 0.54), (257, 0.54), (500, 0.58), (2048, 0.50)])
def test_random_start_has_no_overlap_and_its_volume_fraction(n, phi):
    box, pos, _ = random_nonoverlapping_state_positions(n, phi, seed=4)
    assert pos.shape == (n, 3)
    assert np.all((pos >= 0) & (pos < box.lengths))
    assert n * np.pi / 6 / box.volume == pytest.approx(phi, rel=1e-12)
    assert smallest_distance(pos, box.lengths) >= 1.0


def test_random_start_is_set_by_the_seed_alone():
    _, a, _ = random_nonoverlapping_state_positions(300, 0.54, seed=7)
    _, b, _ = random_nonoverlapping_state_positions(300, 0.54, seed=7)
    _, c, _ = random_nonoverlapping_state_positions(300, 0.54, seed=8)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_random_start_is_not_a_crystal():
    """The start itself is amorphous (fcc: solid-like fraction 1, q6 0.575)."""
    st = start_state(RunConfig().replace({"system.n_particles": 2048}))
    check = amorphous_check(st)
    assert check["solid_fraction"] < 0.01 and check["mean_q6"] < 0.40


def test_random_start_refuses_a_volume_fraction_it_cannot_reach():
    with pytest.raises(PreparationFailed, match="system.volume_fraction = 0.63"):
        random_nonoverlapping_state_positions(200, 0.63)


@pytest.mark.parametrize("phi", [0.50, 0.54])
def test_fcc_lattice_has_no_overlap_where_it_can(phi):
    """N just above 4 n³ put the cubic (n+1)³ fcc sites 0.89 d apart (N = 257, φ = 0.54): the stretched lattice of
    fcc_cells keeps every site ≥ 1 d apart; where no fcc can, fcc_site_distance says so and prepare refuses."""
    built = 0
    for n in range(100, 601):
        st = fcc_lattice_state(n, phi, 1)
        assert st.n == n
        gap = smallest_distance(st.positions, st.box.lengths)
        assert gap == pytest.approx(fcc_site_distance(n, st.box.lx), rel=1e-9)
        if gap < 1.0:
            cfg = RunConfig().replace({"system.n_particles": n, "system.volume_fraction": phi, "prepare.start": "fcc"})
            with pytest.raises(PreparationFailed, match="prepare.start"):
                start_state(cfg)
        else:
            built += 1
    assert built >= 480


def test_fcc_commensurate_lattice_is_unchanged():
    """N = 4 n³ keeps the cubic lattice (the fixtures of the other tests are built on it): nearest distance a/√2."""
    st = fcc_lattice_state(500, 0.5, 3)
    assert smallest_distance(st.positions, st.box.lengths) == pytest.approx(st.box.lx / 5 / np.sqrt(2), rel=1e-12)


def test_check_finds_the_fcc_crystal():
    """The check can fail: fcc is solid-like (fraction 1, q6 0.575) and, with prepare.start = "fcc", the start."""
    check = amorphous_check(fcc_lattice_state(500, 0.45, 1))
    assert check["solid_fraction"] == 1.0 and check["mean_q6"] == pytest.approx(0.575, abs=0.002)
    st = start_state(RunConfig().replace({"system.n_particles": 500, "system.volume_fraction": 0.45,
                                          "prepare.start": "fcc"}))
    assert np.array_equal(st.positions, fcc_lattice_state(500, 0.45, 1).positions)


def test_a_crystallised_attempt_is_followed_by_another_random_start(monkeypatch):
    """A quench that leaves a crystal (N ≈ 114 at φ = 0.54 can: docs/preparation.md) is retried from a new random
    start drawn from [seed, attempt]; after prepare.attempts it fails in one line. Here the check itself is made
    to fail the first attempt (short stages: only the control flow matters)."""
    import densesusp.protocol as protocol

    real, calls, starts = protocol.amorphous_check, [], []

    def failing_first(state):
        calls.append(1)
        if len(calls) == 1:
            starts.append(state.positions.copy())
        out = real(state)
        if len(calls) == 3:  # the first attempt's quenched check
            out["solid_fraction"] = 0.5
        return out

    monkeypatch.setattr(protocol, "amorphous_check", failing_first)
    cfg = RunConfig().replace({"system.n_particles": 150, "prepare.melt_time": 0.01, "prepare.quench_time": 0.01})
    logs = []
    state, report = prepare(cfg, None, log=logs.append, progress=False)
    assert report["amorphous"] and report["attempt"] == 2 and len(calls) == 6
    assert any("attempt 2 of 3" in m for m in logs)
    second = start_state(cfg, attempt=1)
    assert not np.allclose(second.positions, starts[0])
    assert np.array_equal(start_state(cfg).positions, starts[0])
    calls.clear()
    with pytest.raises(PreparationFailed, match="prepare.attempts") as exc:
        prepare(cfg.replace({"prepare.attempts": 1}), None, log=lambda m: None, progress=False)
    assert "\n" not in str(exc.value)


def test_prepare_start_is_validated():
    with pytest.raises(ConfigError, match="prepare.start"):
        RunConfig().replace({"prepare.start": "lattice"})
    with pytest.raises(ConfigError, match="prepare.attempts"):
        RunConfig().replace({"prepare.attempts": 0})


def test_default_preparation_is_amorphous():
    """The default N = 2048, φ = 0.54 preparation passes its check with a margin: solid-like fraction of a dense
    liquid (≈ 0.002, docs/preparation.md), well below the 0.05 limit; q6 at liquid values."""
    state, report = prepare(RunConfig(), None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    assert report["start"]["solid_fraction"] < 0.01
    assert report["quenched"]["solid_fraction"] < 0.01
    assert 0.36 < report["quenched"]["mean_q6"] < 0.44
    assert smallest_distance(state.positions, state.box.lengths) > 0.9


@pytest.mark.slow
@pytest.mark.parametrize("phi", [0.50, 0.54, 0.58])
def test_random_start_of_every_small_n_has_no_overlap(phi):
    """The start alone (the fcc one overlapped at 108 of the N in 256–500 at φ = 0.54), for every N in 100–600."""
    close = {}
    for n in range(100, 601):
        box, pos, _ = random_nonoverlapping_state_positions(n, phi, seed=1)
        if smallest_distance(pos, box.lengths) < 1.0:
            close[n] = smallest_distance(pos, box.lengths)
    assert not close, close


@pytest.mark.slow
@pytest.mark.parametrize("phi", [0.50, 0.54])
def test_preparation_of_every_small_n_is_amorphous(phi):
    """Every N from 100 to 600 prepares without an overlap blow-up and passes the amorphous check."""
    failed = {}
    for n in range(100, 601):
        cfg = RunConfig().replace({"system.n_particles": n, "system.volume_fraction": phi})
        try:
            _, report = prepare(cfg, None, log=lambda m: None, progress=False)
        except Exception as exc:  # noqa: BLE001  (collected: every failing N is reported at once)
            failed[n] = f"{type(exc).__name__}: {exc}"
    assert not failed, failed


@pytest.mark.slow
def test_preparation_at_the_paper_size_is_amorphous():
    """N = 108,000 at φ = 0.54 (the paper's size): the fcc melt left 0.049 solid-like after the melt, 0.075 after
    the quench; the random start leaves a liquid (docs/preparation.md)."""
    cfg = RunConfig().replace({"system.n_particles": 108000, "run.threads": 2})
    _, report = prepare(cfg, None, log=lambda m: None, progress=False)
    assert report["amorphous"]
    assert report["quenched"]["solid_fraction"] < 0.01
