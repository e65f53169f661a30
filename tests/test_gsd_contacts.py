"""Every frame of a frictional trajectory reads back with its own contacts, whatever its contact count.

A HOOMD-schema reader takes a chunk a frame lacks from frame 0, so a frame without contacts must still carry its
(zero-length) bond chunks: otherwise gsd raises KeyError (frame 0 had none) or hands it frame 0's contacts.
Written through the run's own observer (RunObserver -> TrajectoryWriter) with contact counts 0 -> n -> 0 -> n, read
back with gsd.hoomd, freud and ``densesusp analyze``; and a file in the earlier layout (bond chunks left out of
frames without contacts) read by densesusp as what it held, with one note.
"""

from __future__ import annotations

import json
import warnings

import freud
import gsd.fl
import gsd.hoomd
import numpy as np
import pytest

from densesusp import cli, schema
from densesusp.analysis.frame import read_frames
from densesusp.config import RunConfig
from densesusp.io.gsd import open_gsd, read_gsd_frame, read_state
from densesusp.simulation import RunObserver
from densesusp.state import fcc_lattice_state

COUNTS = (0, 5, 0, 7)
N = 108


def _contacts(state, nb: int, k: int) -> dict:
    """``nb`` nearest-neighbour pairs of the lattice, with forces that tell frame ``k`` apart."""
    i = np.arange(nb)
    d = state.box.minimum_image(state.positions[None, :, :] - state.positions[:, None, :])
    r = np.linalg.norm(d, axis=-1) + np.eye(state.n) * 1e9
    pairs = np.array([[a, int(np.argmin(r[a]))] for a in 3 * i], dtype=np.int64).reshape(nb, 2)
    return {"pairs": pairs, "normal_force": 10.0 * k + i + 1.0, "tangential_force": np.outer(i + k, [1.0, -2.0, 0.5]),
            "sliding": (i % 2).astype(float), "overlap": 1e-3 * (i + 1), "spring": np.outer(i, [0.1, 0.2, 0.3]) + k}


def _frictional_run_directory(out):
    """A run directory whose four frames hold COUNTS contacts, written by the run's observer."""
    out.mkdir()
    cfg = RunConfig.from_dict({"system": {"n_particles": N, "volume_fraction": 0.5},
                               "model": {"friction": True, "contact_stiffness": 1e4},
                               "run": {"sample_every": 10}})
    (out / schema.CONFIG).write_text(cfg.to_toml())
    st = fcc_lattice_state(N, 0.5, 1)
    st.positions += np.random.default_rng(3).normal(scale=0.02, size=st.positions.shape)
    st.box.wrap(st.positions)
    obs = RunObserver(out, cfg, end_step=400, progress=False)
    written = []
    for k, nb in enumerate(COUNTS):
        st.step, st.time = 100 * (k + 1), 0.01 * (k + 1)
        st.box.strain = 0.01 * (k + 1)
        obs.on_sample(st, {"step": st.step, "time": st.time, "strain": st.strain, "eta_r": 10.0,
                           "sigma_xz": 9.0, "pressure": 20.0, "temperature": 1.0})
        c = _contacts(st, nb, k)
        obs.on_frame(st, None, c)
        written.append((st.copy(), c))
    obs.close()
    return out, written


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return _frictional_run_directory(tmp_path_factory.mktemp("contacts") / "run")


def test_gsd_reads_every_frame_with_its_own_contacts(run_dir):
    out, written = run_dir
    with gsd.hoomd.open(out / schema.TRAJECTORY) as traj:
        assert len(traj) == len(COUNTS)
        for frame, (st, c) in zip(traj, written):
            nb = len(c["pairs"])
            assert frame.bonds.N == nb and frame.bonds.types == ["contact"]
            np.testing.assert_array_equal(frame.bonds.group, c["pairs"])
            for key in ("normal_force", "sliding", "overlap"):
                np.testing.assert_array_equal(frame.log[schema.BOND_PREFIX + key], c[key])
            for key in ("tangential_force", "spring"):
                np.testing.assert_array_equal(frame.log[schema.BOND_PREFIX + key].reshape(nb, 3), c[key])
            assert frame.configuration.step == st.step and frame.particles.types == ["A"]
    with gsd.fl.open(str(out / schema.TRAJECTORY), "r") as raw:  # no frame inherits contacts: each has its own
        names = [n for n in raw.find_matching_chunk_names("") if "bonds/" in n]
        assert len(names) == 9
        assert all(raw.chunk_exists(frame=k, name=n) for k in range(len(COUNTS)) for n in names)


def test_freud_measures_each_frame_s_contact_pairs(run_dir):
    """freud's box and neighbour query on the gsd frame: the contact pairs are each particle's nearest neighbour."""
    out, written = run_dir
    with gsd.hoomd.open(out / schema.TRAJECTORY) as traj:
        for frame, (st, c) in zip(traj, written):
            box = freud.box.Box.from_box(frame.configuration.box)
            assert box.volume == pytest.approx(st.box.volume, rel=1e-6)
            pos = frame.particles.position
            pairs = frame.bonds.group.astype(np.int64)
            d = box.compute_distances(pos[pairs[:, 0]], pos[pairs[:, 1]])
            expect = np.linalg.norm(st.box.minimum_image(st.positions[c["pairs"][:, 1]]
                                                         - st.positions[c["pairs"][:, 0]]), axis=1)
            np.testing.assert_allclose(d, expect, rtol=1e-5)
            nlist = freud.locality.AABBQuery.from_system(frame).query(
                pos[pairs[:, 0]], {"num_neighbors": 1, "exclude_ii": False, "r_min": 1e-3}).toNeighborList()
            np.testing.assert_array_equal(nlist.point_indices[np.argsort(nlist.query_point_indices)], pairs[:, 1])


def test_densesusp_reads_and_analyzes_every_frame(run_dir, tmp_path):
    out, written = run_dir
    frames = list(read_frames(out / schema.TRAJECTORY))
    for frame, (st, c) in zip(frames, written):
        np.testing.assert_array_equal(frame.contacts, c["pairs"])
        np.testing.assert_array_equal(frame.normal_force, c["normal_force"])
        np.testing.assert_array_equal(frame.sliding, c["sliding"].astype(bool))
    for k, (st, c) in enumerate(written):
        back = read_state(out / schema.TRAJECTORY, k)
        np.testing.assert_array_equal(back.contact_pairs, c["pairs"])
        np.testing.assert_array_equal(back.contact_springs, c["spring"])
    assert cli.main(["analyze", str(out), "--out", str(tmp_path / "a"), "--no-progress"]) == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert [row["n_contacts"] for row in summary["per_frame"]] == list(COUNTS)
    assert [row["mean_coordination"] for row in summary["per_frame"]] == [2 * nb / N for nb in COUNTS]
    assert not any("contacts" in note for note in summary["notes"])


def _old_layout(path, counts):
    """A trajectory as densesusp wrote it before: bond chunks only in frames with contacts (gsd.hoomd.append)."""
    st = fcc_lattice_state(N, 0.5, 1)
    written = []
    with gsd.hoomd.open(path, "w") as traj:
        for k, nb in enumerate(counts):
            st.step = 100 * k
            f = gsd.hoomd.Frame()
            f.configuration.step, f.configuration.box = st.step, st.box.gsd_box()
            f.particles.N, f.particles.types = N, ["A"]
            f.particles.position = st.box.to_gsd_positions(st.positions).astype(np.float32)
            c = _contacts(st, nb, k)
            log = {schema.STRAIN: np.array([0.0]), schema.POSITION: st.positions}
            if nb:
                f.bonds.N, f.bonds.types = nb, ["contact"]
                f.bonds.typeid = np.zeros(nb, dtype=np.uint32)
                f.bonds.group = c["pairs"].astype(np.uint32)
                log.update({schema.BOND_PREFIX + key: np.asarray(c[key], dtype=np.float64)
                            for key in ("normal_force", "tangential_force", "sliding", "overlap", "spring")})
            f.log = log
            traj.append(f)
            written.append(c)
    return written


@pytest.mark.parametrize("counts", [(0, 5, 0, 7), (5, 0, 7, 0)])
def test_a_file_in_the_earlier_layout_reads_each_frame_as_it_was(tmp_path, counts, capsys):
    path = tmp_path / "old.gsd"
    written = _old_layout(path, counts)
    gap = counts.index(0, 1) if counts[0] else 2  # a frame without contacts after one with them
    with gsd.hoomd.open(path) as plain:  # what gsd alone makes of it: the defect this layout had
        if counts[0]:
            assert len(plain[gap].log[schema.BOND_PREFIX + "normal_force"]) == counts[0] != plain[gap].bonds.N
        else:
            with pytest.raises(KeyError):
                plain[gap]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with open_gsd(path) as traj:
            for k, c in enumerate(written):
                frame = read_gsd_frame(traj, k, path)
                nb = len(c["pairs"])
                assert frame.bonds.N == nb
                np.testing.assert_array_equal(frame.bonds.group.reshape(nb, 2), c["pairs"])
                np.testing.assert_array_equal(frame.log[schema.BOND_PREFIX + "normal_force"], c["normal_force"])
                assert frame.log[schema.SPRING].reshape(-1, 3).shape == (nb, 3)
        for frame, c in zip(read_frames(path, validate=False), written):
            np.testing.assert_array_equal(frame.contacts, c["pairs"])
    notes = [str(w.message) for w in caught]
    assert len(notes) == 2 and "earlier densesusp" in notes[0] and "\n" not in notes[0]  # one per opening
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        capsys.readouterr()
        assert cli.main(["analyze", str(path), "--out", str(tmp_path / "a"), "--no-progress"]) == 0
    said = [line for line in capsys.readouterr().err.splitlines() if "earlier densesusp" in line]
    assert said and all(line.startswith("densesusp: note: ") for line in said), said  # one plain line each
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert [row["n_contacts"] for row in summary["per_frame"]] == list(counts)


def _write(path, frames, resume_step=None):
    from densesusp.io.gsd import TrajectoryWriter

    w = TrajectoryWriter(path, resume_step)
    for st, c in frames:
        w.write(st, 1.0, None, c)
    w.close()


@pytest.mark.parametrize("n_frames, keep", [(1, 0), (12, 11), (40, 30)])
def test_rewind_leaves_the_bytes_of_a_writer_that_stopped_there(tmp_path, n_frames, keep):
    """gsd's index block (128 entries) grows as frames are added; a rewound file is the one a writer that
    stopped after frame ``keep`` left, and appending to it gives the uninterrupted file, byte for byte."""
    from densesusp.io.gsd import rewind

    st = fcc_lattice_state(N, 0.5, 1)
    frames = []
    for k in range(n_frames):
        st.step, st.box.strain = 100 * (k + 1), 0.01 * k
        frames.append((st.copy(), _contacts(st, (0, 4, 0, 9)[k % 4], k)))
    _write(tmp_path / "full.gsd", frames)
    _write(tmp_path / "prefix.gsd", frames[:keep])
    whole = (tmp_path / "full.gsd").read_bytes()
    with open(tmp_path / "killed.gsd", "wb") as fh:  # a writer killed while writing the next frame's data
        fh.write(whole + b"\x07" * 5000)
    assert rewind(tmp_path / "killed.gsd", 100 * keep + 50) == keep
    assert (tmp_path / "killed.gsd").read_bytes() == (tmp_path / "prefix.gsd").read_bytes()
    _write(tmp_path / "killed.gsd", frames[keep:], resume_step=100 * keep)
    assert (tmp_path / "killed.gsd").read_bytes() == whole
