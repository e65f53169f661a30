import pytest

from densesusp.config import ConfigError, RunConfig


def test_defaults_are_the_papers():
    c = RunConfig().validate()
    assert c.system.volume_fraction == 0.54
    assert c.model.yukawa_A == 1000.0 and c.model.yukawa_kappa == 100.0
    assert c.model.lubrication_inner_gap == 1e-4
    assert c.peclet == pytest.approx(0.75 * 3.141592653589793 * 10.0)
    # Pe = 6π η0 a³ γ̇ / kT: ten times the solvent viscosity is ten times the Péclet number
    assert c.replace(model__solvent_viscosity=10.0).peclet == pytest.approx(10 * c.peclet)
    assert c.replace(model__kT=2.0).peclet == pytest.approx(0.5 * c.peclet)
    assert c.contact_stiffness == pytest.approx(1e5)
    assert c.n_steps == round(2.0 / (10.0 * 2e-5))


@pytest.mark.parametrize("section,key,value,needle", [
    ("system", "volume_fraction", 0.7, "system.volume_fraction = 0.7"),
    ("system", "volume_fraction", 0.0, "0 < volume_fraction < 0.64"),
    ("shear", "rate", -1.0, "shear.rate = -1.0"),
    ("run", "timestep", -1e-5, "run.timestep"),
    ("run", "engine", "gromacs", "one of"),
    ("system", "n_particles", 20, "twice the interaction range"),
    ("system", "n_particles", 2.5, "an integer"),
])
def test_bad_values_name_parameter_value_and_range(tmp_path, section, key, value, needle):
    p = tmp_path / "c.toml"
    v = f'"{value}"' if isinstance(value, str) else value
    p.write_text(f"[{section}]\n{key} = {v}\n")
    with pytest.raises(ConfigError, match=needle.replace("(", r"\(").replace(".", r"\.")):
        RunConfig.load(p)


def test_unknown_keys_and_sections_are_named(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[shear]\nrates = 1.0\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['rates'\] in \[shear\]"):
        RunConfig.load(p)
    p.write_text("[sheer]\nrate = 1.0\n")
    with pytest.raises(ConfigError, match="unknown section"):
        RunConfig.load(p)


def test_equilibrium_run_needs_steps():
    with pytest.raises(ConfigError, match="run.steps"):
        RunConfig().replace(shear__rate=0.0)
    assert RunConfig().replace(shear__rate=0.0, run__steps=100).n_steps == 100


def test_resolved_config_round_trips(tmp_path):
    c = RunConfig().replace(shear__rate=1.0, run__timestep=1e-4, model__friction=True)
    c.write(tmp_path / "config.toml")
    assert RunConfig.load(tmp_path / "config.toml").to_dict() == c.to_dict()


def test_sweep_lists_are_typed_and_validated(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[sweep]\nrates = [1, "x"]\n')
    with pytest.raises(ConfigError, match=r"sweep\.rates\[1\] = 'x' is not allowed: a number"):
        RunConfig.load(p)
    p.write_text("[sweep]\nrates = [1.0, 10.0]\nstrains = [1.0]\n")
    with pytest.raises(ConfigError, match="one positive value per rate"):
        RunConfig.load(p)
    p.write_text("[sweep]\nrates = [1.0, 10.0]\nfriction = [false, true]\n")
    c = RunConfig.load(p)
    assert c.sweep.rates == [1.0, 10.0] and c.sweep.timestep(1, True) == 2e-5 and c.sweep.timestep(0, False) == 1e-4
