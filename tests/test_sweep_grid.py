"""The sweep grid without running it: seeds, axes, validation before preparation, refused options, re-preparation of
an empty start, run.threads kept; and the steady test saying no."""

import numpy as np
import pytest

from densesusp import sweep
from densesusp.analysis.steady import steady_test
from densesusp.config import RunConfig
from densesusp.errors import ConfigError


def _cfg(**sweep_over):
    data = RunConfig().replace({"system.n_particles": 500, "system.volume_fraction": 0.45,
                                "shear.strain": 0.03}).to_dict()
    data["sweep"].update(rates=[10.0], timesteps=[2e-5], parallel=1)
    data["sweep"].update(sweep_over)
    return RunConfig.from_dict(data)


def test_axes_and_seeds_span_the_grid():
    cfg = _cfg(rates=[1.0, 10.0], timesteps=[], friction=[False, True], seeds=[3, 4],
               axes={"model.friction_coefficient": [0.5, 1.0], "system.n_particles": [500, 864]})
    points = sweep.sweep_points(cfg)
    # frictionless: 2 seeds x 2 N x 2 rates; frictional: x 2 friction coefficients
    assert sum(not p.friction for p in points) == 8 and sum(p.friction for p in points) == 16
    for p in points:
        assert p.config.system.seed == p.seed and p.config.system.n_particles == p.axes["system.n_particles"]
        assert p.name.endswith(f"_seed{p.seed}") and f"n_particles{p.config.system.n_particles}" in p.name
        if p.friction:
            assert p.config.model.friction_coefficient == p.axes["model.friction_coefficient"]
            parent = next(q for q in points if q.name == p.parent)
            assert parent.seed == p.seed and parent.config.system.n_particles == p.config.system.n_particles
            assert points.index(parent) < points.index(p)
    # preparation depends on seed and N only (not on the friction coefficient)
    assert sorted({p.prepared for p in points}) == ["phi0.45_n_particles500_seed3", "phi0.45_n_particles500_seed4",
                                                     "phi0.45_n_particles864_seed3", "phi0.45_n_particles864_seed4"]
    assert len({p.group for p in points}) == len(points) // 2  # replicas share a group


def test_a_config_with_axes_round_trips_through_toml(tmp_path):
    """Each point's config travels to its worker as TOML (and sweep.toml is written): the dotted axis keys must
    come back as they went."""
    cfg = _cfg(seeds=[1, 2], axes={"model.friction_coefficient": [0.5, 1.0], "system.n_particles": [500, 864]})
    cfg.write(tmp_path / "sweep.toml")
    assert RunConfig.load(tmp_path / "sweep.toml").to_dict() == cfg.to_dict()
    for p in sweep.sweep_points(cfg):
        (tmp_path / "p.toml").write_text(p.config.to_toml())
        assert RunConfig.load(tmp_path / "p.toml").to_dict() == p.config.to_dict()


def test_every_point_is_validated_before_anything_is_prepared(tmp_path, monkeypatch):
    from densesusp import protocol

    monkeypatch.setattr(protocol, "prepare", lambda *a, **k: pytest.fail("prepared before validating"))
    cfg = _cfg(axes={"system.n_particles": [500, 5]})
    with pytest.raises(ConfigError, match=r"sweep point phi0.45_rate10_frictionless_n_particles5: system.n_particles"):
        sweep.run_sweep(cfg, tmp_path / "s", progress=False)
    assert not (tmp_path / "s").exists()
    with pytest.raises(ConfigError, match=r"--parallel / sweep.parallel = -1 is not allowed"):
        sweep.run_sweep(_cfg(), tmp_path / "s", parallel=-1, progress=False)
    assert not (tmp_path / "s").exists()
    with pytest.raises(ConfigError, match=r"sweep.axes\['shear.rate'\].*use sweep.rates"):
        _cfg(axes={"shear.rate": [1.0]})


def test_an_empty_prepared_state_is_prepared_again(tmp_path, monkeypatch):
    from densesusp import protocol

    calls = []

    class Stop(Exception):
        pass

    def fake_prepare(config, out_dir, **kwargs):
        calls.append(out_dir)
        raise Stop

    monkeypatch.setattr(protocol, "prepare", fake_prepare)
    empty = tmp_path / "prepared" / "phi0.45" / "prepared.gsd"
    empty.parent.mkdir(parents=True)
    empty.write_bytes(b"")  # what a kill during preparation leaves
    with pytest.raises(Stop):
        sweep.run_sweep(_cfg(), tmp_path, progress=False)
    assert calls == [empty.parent] and not empty.exists()


def test_run_threads_is_kept_unless_zero():
    assert all(p.config.run.threads == 3 for p in sweep.sweep_points(_cfg().replace({"run.threads": 3}), threads=1))
    assert all(p.config.run.threads == 2 for p in sweep.sweep_points(_cfg(), threads=2))  # 0: the cores shared


def test_steady_test_says_no_to_a_transient_longer_than_the_window_and_yes_to_noise():
    rng = np.random.default_rng(1)
    n = 600
    noise = rng.normal(0, 1, n)
    flat = 40 + noise
    assert steady_test(flat, n // 3)["steady"]
    # a relaxation with a time scale of the whole run: the window (last third) still drifts
    slow = 40 + 20 * np.exp(-np.arange(n) / 400) + noise
    verdict = steady_test(slow, n // 3)
    assert not verdict["steady"] and "drifting" in verdict["reason"]
    # the old flag (MSER start before the window) said yes to this run
    from densesusp.analysis.rheology import steady_state_start

    assert steady_state_start(slow) <= n - n // 3
    assert not steady_test(flat, 10)["steady"]  # too few samples to tell
