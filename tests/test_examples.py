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
    assert cfg.model.friction and cfg.run.integrator == "implicit" and cfg.run.implicit_drift
    with pytest.raises(Exception, match="run.dt_max"):
        RunConfig.load(Path(__file__).resolve().parent.parent / "examples" / "friction_low_rate.toml",
                       overrides={"run.dt_max": 5e-4})
