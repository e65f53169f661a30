"""Progress of a run: a bar on a terminal, plain status lines elsewhere, totals counted from the run's start."""

from __future__ import annotations

from conftest import base_config

from densesusp import progress, simulation
from densesusp.state import fcc_lattice_state


def _observer(tmp_path, start_step, end_step):
    cfg = base_config(system__n_particles=108, shear__rate=1.0, run__timestep=1e-4, run__steps=end_step - start_step)
    return simulation.RunObserver(tmp_path, cfg, end_step, None, True, None, None, 0.0, start_step)


def _at(step):
    st = fcc_lattice_state(108, 0.5)
    st.step = step
    return st


def test_plain_status_lines_when_not_a_terminal(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(progress, "STATUS_INTERVAL", 0.0)
    obs = _observer(tmp_path, 2000, 2100)  # a run --from a state at step 2000
    obs.begin(_at(2000))
    obs.on_sample(_at(2050), {"step": 2050, "strain": 0.205, "eta_r": 4.0})
    obs.close()
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = err.strip().splitlines()
    assert lines[0].startswith("shear: 50/100 step (50 %)") and "eta_r 4.0" in lines[0] and "remaining" in lines[0]


def test_the_bar_of_a_run_from_a_later_step_keeps_its_total(tmp_path, monkeypatch):
    monkeypatch.setattr(progress.sys.stderr, "isatty", lambda: True, raising=False)
    obs = _observer(tmp_path, 2000, 2100)
    obs.begin(_at(2000))
    obs.on_sample(_at(2050), {"step": 2050, "strain": 0.205, "eta_r": 4.0})
    bar = obs.bar.bar
    assert bar.total == 100 and bar.n == 50
    assert "eta_r=4.0" in bar.postfix  # η_r, the name of thermo.csv's column
    obs.close()
