"""The one validation of start states and analysis inputs (densesusp.validation), and the Python API's InputErrors."""

from __future__ import annotations

import gsd.hoomd
import numpy as np
import pytest

import densesusp as ds
from densesusp.box import LeesEdwardsBox
from densesusp.errors import InputError
from densesusp.io.gsd import TrajectoryWriter
from densesusp.state import State, fcc_lattice_state
from densesusp.validation import check_state, deepest_pair


def _pair_state(a, b, lengths=(6.0, 6.0, 6.0), strain=0.0):
    box = LeesEdwardsBox(*lengths, strain)
    pos = np.array([a, b, [3.0, 3.0, 3.0]], dtype=float)
    zeros = np.zeros_like(pos)
    return State(pos, zeros.copy(), zeros.copy(), box)


def test_overlap_across_the_sheared_z_face_is_found_with_its_depth():
    """Strain 0.25 in a 6 d box: the image above the top face is shifted by +1.5 d in x. A particle at the top
    (x = 1) and one at the bottom 1.5 d back along x (x = 5.5) are 0.4 d apart through that image (overlap 0.6 d),
    1.55 d apart without the shift; the box's own minimum image agrees."""
    s = _pair_state([1.0, 2.0, 5.8], [5.5, 2.0, 0.2], strain=0.25)
    i, j, r = deepest_pair(s.positions, s.box, 1.0)
    assert (i, j) == (0, 1) and r == pytest.approx(0.4)
    assert np.linalg.norm(s.box.minimum_image(s.positions[1] - s.positions[0])) == pytest.approx(r)
    with pytest.raises(InputError, match=r"particles 0 and 1 overlap by 0.6 d \(centre distance 0.4 d\)"):
        check_state(s, "test", friction=True)


def test_no_overlap_where_only_the_unsheared_image_would_overlap():
    s = _pair_state([1.0, 2.0, 5.8], [1.0, 2.0, 0.2], strain=0.25)  # 0.4 d apart only without the shift
    assert np.linalg.norm(s.box.minimum_image(s.positions[1] - s.positions[0])) > 1.5
    assert deepest_pair(s.positions, s.box, 1.0) is None
    check_state(s, "test", friction=False)


def test_the_allowed_overlap_depends_on_friction():
    s = _pair_state([1.0, 1.0, 1.0], [1.85, 1.0, 1.0])  # overlap 0.15 d
    check_state(s.copy(), "test", friction=True)  # frictional contacts reach 9-14 %
    with pytest.raises(InputError, match="allows overlaps up to 0.1 d"):
        check_state(s.copy(), "test", friction=False)


def test_in_box_positions_are_left_bit_for_bit_and_one_image_out_is_wrapped():
    st = fcc_lattice_state(108, 0.5, 1)
    before = st.positions.copy()
    check_state(st, "test", friction=False)
    assert np.array_equal(st.positions, before)
    st.positions[5, 2] += st.box.lz  # one image above: wrapped back
    check_state(st, "test", friction=False)
    assert np.allclose(st.positions, before)


@pytest.mark.parametrize("change, word", [
    (lambda s: s.positions.__setitem__((7, 1), np.nan), "position of particle 7"),
    (lambda s: s.omegas.__setitem__((2, 0), np.inf), "angular velocity (omega) of particle 2"),
    (lambda s: setattr(s.box, "strain", np.inf), "strain"),
    (lambda s: setattr(s.box, "lx", np.nan), "box"),
    (lambda s: setattr(s, "step", -1), "step = -1"),
    (lambda s: s.positions.__setitem__(9, [0.0, 0.0, 1e9]), "particle 9"),
    (lambda s: (setattr(s, "contact_pairs", np.array([[4, 2]])), setattr(s, "contact_springs", np.zeros((1, 3)))),
     "(4, 2)"),
])
def test_bad_states_are_refused_by_name(change, word):
    st = fcc_lattice_state(108, 0.5, 1)
    change(st)
    with pytest.raises(InputError) as info:
        check_state(st, "the start state", friction=False)
    assert word in str(info.value) and str(info.value).startswith("the start state")


def test_api_run_refuses_a_nan_state(tmp_path):
    st = fcc_lattice_state(108, 0.5, 1)
    st.positions[3, 0] = np.nan
    cfg = ds.RunConfig().replace({"system.n_particles": 108, "system.volume_fraction": 0.5, "shear.rate": 1.0,
                                  "shear.strain": 0.02, "run.timestep": 1e-4, "run.threads": 1})
    with pytest.raises(InputError, match="particle 3"):
        ds.run(cfg, tmp_path / "r", from_state=st)
    assert not (tmp_path / "r" / "run.lock").exists()


# ---------------------------------------------------------------------- the analysis API
BOX = [6.0, 6.0, 6.0]


@pytest.mark.parametrize("points, box, word", [
    (np.full((10, 3), np.nan), BOX, "point 0"),
    (np.r_[np.ones((7, 3)), [[np.inf, 1.0, 1.0]], np.ones((2, 3))], BOX, "point 7"),
    (np.zeros((0, 3)), BOX, "no particles"),
    (np.ones((3, 3)), [np.nan, 6.0, 6.0], "box"),
    (np.ones((3, 3)), [0.0, 6.0, 6.0], "box"),
    (np.ones((3, 3)), [6.0, 6.0, 6.0, 0.1, 0.0, 0.0], "xy"),
])
def test_api_bad_points_and_boxes_raise_input_error(points, box, word):
    with pytest.raises(InputError, match=word.replace("(", r"\(")):
        ds.as_frame((box, points))
    with pytest.raises(InputError):
        ds.LayerBondOrder().compute((box, points))


def test_empty_gsd_frame_and_frame_out_of_range(tmp_path):
    frame = gsd.hoomd.Frame()
    frame.configuration.box = BOX + [0.0, 0.0, 0.0]
    frame.particles.N = 0
    with pytest.raises(InputError, match="no particles"):
        ds.as_frame(frame)
    path = tmp_path / "t.gsd"
    w = TrajectoryWriter(path)
    for _ in range(3):
        w.write(fcc_lattice_state(108, 0.5, 1), 0.0)
    w.close()
    with pytest.raises(InputError, match="frame 99 does not exist"):
        next(ds.read_frames(path, 99))
    assert len(list(ds.read_frames(path, -3))) == 3


def test_deepest_pair_matches_brute_force_minimum_image():
    rng = np.random.default_rng(4)
    box = LeesEdwardsBox(4.0, 4.5, 5.0, 0.37)
    pos = rng.uniform(0, 1, (60, 3)) * box.lengths
    d = pos[None, :, :] - pos[:, None, :]
    r = np.linalg.norm(box.minimum_image(d.reshape(-1, 3)).reshape(60, 60, 3), axis=2)
    r[np.arange(60), np.arange(60)] = np.inf
    i, j = np.unravel_index(np.argmin(r), r.shape)
    got = deepest_pair(pos, box, 1.0)
    assert got[:2] == tuple(sorted((int(i), int(j)))) and got[2] == pytest.approx(r[i, j])
    assert deepest_pair(pos, box, float(r.min()) * 0.999) is None


def test_a_run_over_1e8_steps_warns_with_its_estimated_time():
    cfg = ds.RunConfig().replace({"system.n_particles": 2048, "shear.rate": 1.0, "shear.strain": 4000.0,
                                  "run.timestep": 2e-5})  # 2e8 steps
    warned = [w for w in cfg.warnings() if "steps" in w]
    assert len(warned) == 1 and "2e+08 steps" in warned[0], warned
    hours = 2e8 * 2048 * 1e-6 / 3600
    assert f"about {hours:.3g} core-hours" in warned[0]
    assert not [w for w in ds.RunConfig().warnings() if "steps" in w]  # the default: 1e4 steps


def test_step_count_bound_and_kT():
    with pytest.raises(ds.ConfigError, match="shear.rate = 1e-12"):
        ds.RunConfig().replace({"shear.rate": 1e-12})
    with pytest.raises(ds.ConfigError, match="model.kT"):
        ds.RunConfig().replace({"model.kT": 0.0})
    assert ds.RunConfig().replace({"model.brownian": False}).model.kT == 1.0


def test_half_written_thermo_is_read_to_its_last_complete_row_with_a_note(tmp_path, capsys):
    """A thermo.csv cut inside its 9th row (strain 0.009) of a run whose trajectory reaches strain 0.02: read up
    to row 8 (strain 0.008, no row of cut numbers), and analyze (stderr and summary.json) and plot say so."""
    import json

    from conftest import TINY_RUN_TOML

    from densesusp import cli
    from densesusp.analysis.rheology import thermo_note
    from densesusp.io.thermo import cut_rows, read_thermo

    (tmp_path / "c.toml").write_text(TINY_RUN_TOML + "trajectory_every = 50\ncheckpoint_every = 50\n")
    run = tmp_path / "r"
    assert cli.main(["run", str(tmp_path / "c.toml"), "--out", str(run), "--quiet"]) == 0
    whole = read_thermo(run / "thermo.csv")
    assert thermo_note(run) is None  # a whole table: nothing to say
    lines = (run / "thermo.csv").read_bytes().split(b"\n")
    (run / "thermo.csv").write_bytes(b"\n".join(lines[:9]) + b"\n" + lines[9][: len(lines[9]) // 2])
    t = read_thermo(run / "thermo.csv")
    assert cut_rows(run / "thermo.csv") == 1 and len(t["step"]) == 8
    assert np.array_equal(t["eta_r"], whole["eta_r"][:8]) and t["strain"][-1] == pytest.approx(0.008)
    capsys.readouterr()
    assert cli.main(["plot", str(run)]) == 0
    err = capsys.readouterr().err
    assert "thermo.csv ends at strain 0.008" in err and "trajectory.gsd reaches strain 0.02" in err, err
    assert cli.main(["analyze", str(run)]) == 0
    err = capsys.readouterr().err
    assert "note: thermo.csv ends at strain 0.008" in err and "1 row(s) cut" in err, err
    summary = json.loads((run / "analysis" / "summary.json").read_text())
    assert "trajectory.gsd reaches strain 0.02" in summary["thermo_incomplete"]
    assert summary["rheology"]["strain_window"][1] == pytest.approx(0.008)


def test_round_off_outside_the_box_is_left_bit_for_bit():
    """An engine's wrap can leave x = -1e-17 or a hair below L: a resumed checkpoint must be used as it is."""
    st = fcc_lattice_state(108, 0.5, 1)
    st.positions[0, 0] = -1e-17
    st.positions[1, 2] = np.nextafter(st.box.lz, 0.0)
    st.box.strain = 0.1
    before = st.positions.copy()
    st.positions[2] += [st.box.shift, 0.0, st.box.lz]  # its Lees-Edwards image one box up: wrapped back
    check_state(st, "test")  # (the strain makes the lattice overlap across the z face: no overlap test here)
    assert st.positions[0, 0] == -1e-17 and st.positions[1, 2] == before[1, 2]
    assert np.allclose(st.positions[2], before[2])


def test_a_failed_preparation_may_be_redone_in_place_a_good_one_is_kept(tmp_path):
    import json

    from densesusp.errors import RunDirectoryError
    from densesusp.rundir import RunDirectory

    d = tmp_path / "p"
    d.mkdir()
    (d / "prepared.gsd").write_bytes(b"x")
    (d / "prepare.json").write_text(json.dumps({"amorphous": False}))
    assert RunDirectory(d).kind() is None
    RunDirectory(d).refuse_kind("prepare")
    (d / "prepare.json").write_text(json.dumps({"amorphous": True}))
    with pytest.raises(RunDirectoryError, match="holds a prepared state"):
        RunDirectory(d).refuse_kind("prepare")
