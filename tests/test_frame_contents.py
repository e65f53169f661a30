"""run.frame_contents: what a trajectory frame holds (docs/data_model.md), and the analysis of lean frames.

The choice is validated with one line naming key, value and what is allowed; the writer stores only the chosen
groups (checked chunk by chunk); a lean frame keeps the exact positions, strain and clock; analyze, the report and
the view of lean frames skip the stress (and contact) observables with a note instead of failing. The kill -9
resume of a run with lean frames is in tests/test_run_directory.py; frame bytes and checkpoint times at N = 108,000
in bench/outputs_at_scale.py (docs/performance.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from densesusp import cli, schema
from densesusp.config import ConfigError, RunConfig
from densesusp.engines.observables import particle_stress
from densesusp.io.gsd import TrajectoryWriter, open_gsd, read_state
from densesusp.io.thermo import ThermoWriter
from densesusp.model import FORCE_LAW_NAMES
from densesusp.state import State, fcc_lattice_state


def _state(n=256, seed=4) -> tuple[State, dict, dict]:
    rng = np.random.default_rng(seed)
    st = fcc_lattice_state(n, 0.5, seed)
    st.positions += rng.normal(scale=0.03, size=st.positions.shape)
    st.velocities = rng.normal(size=st.positions.shape)
    st.omegas = rng.normal(size=st.positions.shape)
    st.box.strain = 0.731
    st.box.wrap(st.positions, st.velocities, 1.0)
    st.step, st.time = 7310, 0.731
    particle = particle_stress(st, rng.normal(size=(n, len(FORCE_LAW_NAMES), 3, 3)), 1.0, 1.0)
    pairs = np.array([[0, 1], [2, 5], [3, 9]])
    contacts = {"pairs": pairs, "normal_force": rng.random(3), "tangential_force": rng.normal(size=(3, 3)),
                "sliding": np.array([0.0, 1.0, 0.0]), "overlap": rng.random(3) * 0.01,
                "spring": rng.normal(size=(3, 3))}
    return st, particle, contacts


@pytest.mark.parametrize("value, said", [("lean", "'lean'"), (["positions", "forces"], "'forces'"), ([], "[]"),
                                         (3, "3")])
def test_a_bad_choice_is_one_line_naming_key_value_and_allowed(value, said):
    with pytest.raises(ConfigError) as err:
        RunConfig.from_dict({"run": {"frame_contents": value}})
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"run.frame_contents = {value!r}")
    assert said in msg and "'full'" in msg and "'positions'" in msg and "'contacts'" in msg


def test_choices_name_groups_and_survive_the_stored_config(tmp_path):
    assert RunConfig().run.frame_groups == schema.FRAME_GROUPS
    assert RunConfig.from_dict({"run": {"frame_contents": "positions"}}).run.frame_groups == ("positions",)
    cfg = RunConfig.from_dict({"run": {"frame_contents": ["stress"]}})
    assert cfg.run.frame_groups == ("positions", "stress")  # the positions always
    (tmp_path / "c.toml").write_text(cfg.to_toml())
    assert RunConfig.load(tmp_path / "c.toml") == cfg


GROUP_KEYS = {
    "velocities": [schema.VELOCITY, schema.OMEGA],
    "stress": [schema.STRESS, schema.STRESS_XZ_PREFIX + "lubrication", schema.STRESS_XZ_PREFIX + "kinetic"],
    "contacts": [schema.BOND_PREFIX + "normal_force", schema.SPRING],
}


@pytest.mark.parametrize("groups", [schema.FRAME_GROUPS, ("positions",), ("positions", "stress"),
                                    ("positions", "velocities", "contacts")])
def test_the_writer_stores_only_the_chosen_groups(tmp_path, groups):
    st, particle, contacts = _state()
    w = TrajectoryWriter(tmp_path / "t.gsd", groups=groups)
    w.write(st, 1.0, particle, contacts)
    w.close()
    with open_gsd(tmp_path / "t.gsd") as f:
        fr = f[0]
        for group, keys in GROUP_KEYS.items():
            for key in keys:
                assert (key in fr.log) == (group in groups), (group, key)
        assert (fr.bonds.N == 3) == ("contacts" in groups)
        np.testing.assert_array_equal(fr.log[schema.POSITION], st.positions)
    back = read_state(tmp_path / "t.gsd")
    np.testing.assert_array_equal(back.positions, st.positions)
    assert (back.strain, back.step, back.time) == (st.strain, st.step, st.time)
    if "velocities" in groups:
        np.testing.assert_array_equal(back.velocities, st.velocities)
    else:
        assert not back.velocities.any()  # a lean frame restarts from rest (the checkpoint stays exact)


def _lean_run_directory(path, groups=("positions",), friction=False):
    """A run directory with two lean frames and a short thermo table (no simulation)."""
    path.mkdir()
    cfg = RunConfig.from_dict({"system": {"n_particles": 256, "volume_fraction": 0.5},
                               "model": {"friction": friction, "contact_stiffness": 1e4 if friction else 0.0},
                               "run": {"frame_contents": list(groups)}})
    (path / schema.CONFIG).write_text(cfg.to_toml())
    st, particle, contacts = _state()
    w = TrajectoryWriter(path / schema.TRAJECTORY, groups=cfg.run.frame_groups)
    for k in range(2):
        st.step += 100
        st.box.strain += 0.01
        w.write(st, 1.0, particle, contacts)
    w.close()
    t = ThermoWriter(path / schema.THERMO)  # the samples up to the last frame (step 7510, strain 0.751)
    for k in range(1, 21):
        t.write({"step": 7310 + 10 * k, "time": 0.731 + 1e-3 * k, "strain": 0.731 + 1e-3 * k, "dt": 1e-4,
                 "eta_r": 10.0 + 0.1 * k, "sigma_xz": 9.0, "pressure": 20.0, "temperature": 1.0})
    t.close()
    return path


def test_analyze_report_and_view_of_lean_frames_skip_stress_with_a_note(tmp_path, capsys):
    import json

    run = _lean_run_directory(tmp_path / "run")
    assert cli.main(["analyze", str(run), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "note: the frames hold no per-particle stress" in err and "Traceback" not in err
    summary = json.loads((run / "analysis" / "summary.json").read_text())
    stress_notes = [n for n in summary["notes"] if "per-particle stress" in n]
    assert len(stress_notes) == 1 and "high_stress_fraction" not in summary["last"]
    assert cli.main(["report", str(run)]) == 0
    page = (run / "report.html").read_text()
    assert "note: the frames hold no per-particle stress" in page
    assert "no σ_xz colouring" in page and '"name": "sigma_xz"' not in page


def test_a_frictional_run_without_contacts_in_its_frames_says_so(tmp_path):
    from densesusp.analysis.frame import missing_notes, read_frames, run_has_friction

    run = _lean_run_directory(tmp_path / "run", groups=("stress",), friction=True)
    frame = next(read_frames(run / schema.TRAJECTORY, -1))
    assert frame.stress is not None and frame.contacts is None and run_has_friction(run)
    notes = missing_notes(frame, True)
    assert len(notes) == 1 and "contact network" in notes[0]
    full = _lean_run_directory(tmp_path / "full", groups=schema.FRAME_GROUPS, friction=True)
    assert missing_notes(next(read_frames(full / schema.TRAJECTORY, -1)), True) == []
