"""Every configuration in examples/ loads and validates (the documented ways to run must not rot)."""

from pathlib import Path

import pytest

from densesusp.config import RunConfig

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.toml"))


def test_there_are_examples():
    assert len(EXAMPLES) >= 5


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_configuration_validates(path):
    cfg = RunConfig.load(path)
    assert cfg.system.n_particles > 0


def test_low_rate_friction_example_is_the_accepted_implicit_combination():
    cfg = RunConfig.load(Path(__file__).resolve().parent.parent / "examples" / "friction_low_rate.toml")
    assert cfg.model.friction and cfg.run.integrator == "implicit" and cfg.run.implicit.drift == "midpoint"
    with pytest.raises(Exception, match="run.implicit.dt_max"):
        RunConfig.load(Path(__file__).resolve().parent.parent / "examples" / "friction_low_rate.toml",
                       overrides={"run.implicit.dt_max": 2e-3})


def test_preparation_ignores_the_run_integrator_and_friction(monkeypatch):
    """A run with the implicit integrator (or friction) and no --from prepares its start with the frictionless
    model under velocity Verlet: the implicit step blew up in the kT = 300 melt (a bug of examples/implicit.toml)."""
    from densesusp import protocol
    from densesusp.engines.native import NativeEngine

    seen = []
    real_init = NativeEngine.__init__

    def spy(self, config, *args, **kwargs):
        seen.append((config.run.integrator, config.model.friction))
        real_init(self, config, *args, **kwargs)

    monkeypatch.setattr(NativeEngine, "__init__", spy)
    cfg = RunConfig().replace({"system.n_particles": 256, "run.integrator": "implicit", "model.friction": True,
                               "shear.rate": 10.0, "prepare.melt_time": 0.02, "prepare.quench_time": 0.02,
                               "prepare.max_ordered_fraction": 1.0})  # too short to melt: only the engines matter
    protocol.prepare(cfg, None, log=lambda m: None, progress=False)
    assert seen and all(s == ("verlet", False) for s in seen), seen
