"""Plug-ins from outside the package: a toy engine and a toy integrator, each one module and one registration,
run through ``densesusp run`` (docs/architecture.md, "Adding an engine / an integrator"), and checked against the
physics they integrate.

* the engine ``free_draining`` (an entry point of group ``densesusp.plugins`` in a ``.dist-info`` written into
  tmp_path, run in a fresh ``python -m densesusp.cli`` process): non-interacting overdamped spheres in the shear flow,
  dx = u∞ dt + √(2 D dt) ξ with D = kT/ζ_t; its mean-square displacement across the flow must be 2 D t;
* the integrator ``euler`` for the native engine (``DENSESUSP_PLUGINS``): symplectic Euler over the
  ForceComputation; dilute spheres without Brownian forces or lubrication lose their kinetic energy to the drag,
  T(t) = T(0) exp(−2 ζ_t t / m).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from densesusp import cli, registry
from densesusp.errors import ConfigError
from densesusp.io.gsd import TrajectoryWriter
from densesusp.io.thermo import read_thermo
from densesusp.model import drag_coefficients
from densesusp.state import State, fcc_lattice_state

FREE_DRAINING = '''
"""A toy engine: non-interacting overdamped spheres in simple shear, dx = γ̇ z x̂ dt + √(2 kT dt / ζ_t) ξ."""
import numpy as np

from densesusp.engines.observables import measure
from densesusp.model import N_FORCE_LAWS, drag_coefficients
from densesusp.registry import EngineCapabilities, register_engine


class FreeDraining:
    name = "free_draining"

    def __init__(self, config, **kwargs):
        self.config = config

    def run(self, state, n_steps, observer, end_strain=None):
        cfg = self.config
        dt, rate, kT, eta0 = cfg.run.timestep, cfg.shear.rate, cfg.model.kT, cfg.model.solvent_viscosity
        zeta, _ = drag_coefficients(eta0)
        rng = np.random.default_rng([state.seed, state.step])
        no_virial = np.zeros((N_FORCE_LAWS, 3, 3))
        for _ in range(n_steps):
            flow = np.zeros_like(state.positions)
            flow[:, 0] = rate * state.positions[:, 2]
            state.positions += flow * dt + np.sqrt(2.0 * kT * dt / zeta) * rng.normal(size=state.positions.shape)
            state.box.strain += rate * dt
            state.step += 1
            state.time += dt
            state.velocities = flow
            state.box.wrap(state.positions, state.velocities, rate)
            if state.step % observer.sample_every == 0:
                observer.on_sample(state, measure(state, no_virial, eta0, rate))
        observer.on_frame(state)
        observer.on_checkpoint(state, {})
        return state


register_engine("free_draining", FreeDraining, EngineCapabilities(integrators=("euler_maruyama",), shear_modes=("rate",),
                                                                  friction=False))
'''

EULER = '''
"""A toy integrator for the native engine: symplectic Euler, v += Δt F/m then x += Δt v (the shared drift with
twice its half kick), forces at the new x."""
from densesusp.engines.native.integrators import drift
from densesusp.registry import register_integrator


class Euler:
    name = "euler"
    steps_taken = 0

    def __init__(self, forces, shear, run, dt, timestep_key="run.timestep"):
        self.forces, self.shear, self.dt, self.timestep = forces, shear, dt, dt

    def start(self, state, saved, forces):
        self.last = forces  # F^n

    def step(self, state, want_virial=False, want_particle=False):
        f, last, dt = self.forces, self.last, self.dt
        rate = drift(state, f, self.shear, 2.0 * last.force, 2.0 * last.torque, dt, lambda: "lower run.timestep")
        self.last = f.compute(state, state.step, rate=rate, dt=dt, virial=want_virial, particle=want_particle)
        Euler.steps_taken += 1
        return self.last

    def next_timestep(self):
        return self.dt

    def saved(self):
        return {}

    def thermo(self):
        return {}


register_integrator("euler", Euler, engine="native")
'''


def _start_gsd(path, n, phi, seed, velocities=False) -> State:
    st = fcc_lattice_state(n, phi, seed)
    st.positions += np.random.default_rng(seed).normal(scale=0.02, size=st.positions.shape)
    st.box.wrap(st.positions)
    if velocities:
        st.velocities = np.random.default_rng(seed + 1).normal(size=(n, 3))
        st.omegas = np.zeros((n, 3))
    w = TrajectoryWriter(path)
    w.write(st, 0.0)
    w.close()
    return st


@pytest.fixture
def forget_plugins():
    """Leave the registries as they were (the test registers toys)."""
    engines, integrators, loaded = dict(registry.ENGINES), dict(registry.INTEGRATORS), list(registry._loaded)
    scanned = list(registry._scanned)
    yield
    registry._scanned[:] = scanned
    registry.ENGINES.clear()
    registry.ENGINES.update(engines)
    registry.INTEGRATORS.clear()
    registry.INTEGRATORS.update(integrators)
    registry._loaded[:] = loaded


def test_an_engine_from_an_entry_point_runs_through_densesusp_run(tmp_path):
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    (plugins / "toy_free_draining.py").write_text(FREE_DRAINING)
    info = plugins / "toy_free_draining-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-free-draining\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[densesusp.plugins]\nfree = toy_free_draining\n")
    n, phi, steps, dt = 1000, 0.1, 200, 1e-3
    start = _start_gsd(tmp_path / "start.gsd", n, phi, 5)
    (tmp_path / "run.toml").write_text(textwrap.dedent(f"""\
        [system]
        n_particles = {n}
        volume_fraction = {phi}
        [shear]
        rate = 1.0
        [run]
        engine = "free_draining"
        integrator = "euler_maruyama"
        timestep = {dt}
        steps = {steps}
        sample_every = 50
        """))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(plugins)] + [p for p in sys.path if p]),
               NUMBA_NUM_THREADS="1")
    env.pop(registry.PLUGINS_ENV, None)
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "densesusp.cli", "run", str(tmp_path / "run.toml"), "--out",
                           str(out), "--from", str(tmp_path / "start.gsd"), "--quiet"], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    thermo = read_thermo(out / "thermo.csv")
    assert list(thermo["step"]) == [50, 100, 150, 200]
    end = State.load(out / "checkpoint.npz")
    assert end.step == steps and end.strain == pytest.approx(steps * dt)
    d = end.positions - start.positions
    box = end.box
    dy = d[:, 1] - box.ly * np.round(d[:, 1] / box.ly)
    dz = d[:, 2] - box.lz * np.round(d[:, 2] / box.lz)
    msd = 0.5 * (np.mean(dy**2) + np.mean(dz**2))
    diffusion = 1.0 / drag_coefficients(1.0)[0]  # kT / ζ_t
    # 2N Gaussian components: relative standard error sqrt(2 / 2N) = 3 %
    assert msd == pytest.approx(2.0 * diffusion * steps * dt, rel=0.12)


def test_an_engine_is_refused_what_it_cannot_run(tmp_path, monkeypatch, forget_plugins):
    """Validation asks the registry: the toy declares no friction and only rate control."""
    (tmp_path / "toy_free_draining.py").write_text(FREE_DRAINING)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(registry.PLUGINS_ENV, "toy_free_draining")
    from densesusp.config import RunConfig

    toy = {"engine": "free_draining", "integrator": "euler_maruyama"}
    assert RunConfig.from_dict({"run": toy}).run.engine == "free_draining"
    with pytest.raises(ConfigError, match=r"model.friction = true is not allowed with run.engine = 'free_draining'"):
        RunConfig.from_dict({"run": toy, "model": {"friction": True}})
    with pytest.raises(ConfigError, match=r"shear.mode = 'stress' is not allowed with run.engine = 'free_draining'"):
        RunConfig.from_dict({"run": toy, "shear": {"mode": "stress", "stress": 5.0}})
    with pytest.raises(ConfigError, match=r"run.integrator = 'euler_maruyama' is not allowed with run.engine = "
                                          r"'native'"):
        RunConfig.from_dict({"run": {"integrator": "euler_maruyama"}})
    with pytest.raises(ConfigError, match=r"run.integrator = 'implicit' is not allowed with run.engine = "
                                          r"'free_draining'.*native"):
        RunConfig.from_dict({"run": {"engine": "free_draining", "integrator": "implicit"}})


def test_a_plugin_that_does_not_import_is_one_line(monkeypatch, forget_plugins):
    monkeypatch.setenv(registry.PLUGINS_ENV, "no_such_densesusp_plugin")
    with pytest.raises(ConfigError, match="DENSESUSP_PLUGINS.*'no_such_densesusp_plugin' cannot be imported"):
        registry.engine_names()


def test_an_integrator_from_densesusp_plugins_runs_through_densesusp_run(tmp_path, monkeypatch, forget_plugins,
                                                                         capsys):
    (tmp_path / "toy_euler.py").write_text(EULER)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(registry.PLUGINS_ENV, "toy_euler")
    n, phi, steps, dt = 256, 0.05, 400, 1e-4
    start = _start_gsd(tmp_path / "start.gsd", n, phi, 3, velocities=True)
    (tmp_path / "run.toml").write_text(textwrap.dedent(f"""\
        [system]
        n_particles = {n}
        volume_fraction = {phi}
        [model]
        lubrication = false
        brownian = false
        [shear]
        rate = 0.0
        [run]
        integrator = "euler"
        timestep = {dt}
        steps = {steps}
        sample_every = 100
        threads = 1
        progress = false
        """))
    argv = ["run", str(tmp_path / "run.toml"), "--out", str(tmp_path / "run"), "--from", str(tmp_path / "start.gsd"),
            "--quiet"]
    assert cli.main(argv) == 0, capsys.readouterr().err
    assert sys.modules["toy_euler"].Euler.steps_taken == steps
    thermo = read_thermo(tmp_path / "run" / "thermo.csv")
    t0 = float((start.velocities**2).sum() / (3 * n - 3))  # the thermo's temperature at rest: Σ m v² / (3N − 3)
    zeta = drag_coefficients(1.0)[0]
    expected = t0 * np.exp(-2.0 * zeta * thermo["time"])  # isolated spheres (m = 1) under the drag alone
    assert np.allclose(thermo["temperature"], expected, rtol=0.03), (thermo["temperature"], expected)
    assert math.isclose(thermo["time"][-1], steps * dt)


def test_integrators_belong_to_their_engine(forget_plugins):
    """An engine runs its own integrators and those registered for it; a name may exist for two engines."""
    assert registry.integrators_for("native")[:2] == ("verlet", "implicit")
    assert registry.integrators_for("lammps") == ("verlet",)  # its own (fix nve/sphere): no native class
    assert registry.integrator_entry("lammps", "verlet") is None
    registry.register_engine("toy", "toy:Toy", registry.EngineCapabilities())
    registry.register_integrator("verlet", "toy:Verlet", engine="toy")
    assert registry.integrator_entry("toy", "verlet").target == "toy:Verlet"
    assert registry.integrator_entry("native", "verlet").target.endswith("integrators:VelocityVerlet")
    with pytest.raises(ConfigError, match=r"run.integrator = 'implicit' is not allowed with run.engine = 'lammps': "
                                          r"one of \('verlet',\) \(it runs in run.engine = 'native'\)"):
        registry.integrator_entry("lammps", "implicit")
