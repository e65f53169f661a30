"""The run directory under stress: one run at a time, kill -9, SIGTERM and extension byte for byte, rerun rules.

Tiny runs (N = 108 from an fcc state, a few thousand steps of ~1 ms) in subprocesses started with
``python -m densesusp.cli``, compared with an uninterrupted reference run of the same command: thermo.csv,
checkpoint.npz and trajectory.gsd byte for byte, at a random moment and, with a hook in the subprocess, at chosen
steps with 1, 11 and 30 frames.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import TINY_RUN_TOML

from densesusp import cli, schema
from densesusp.errors import RunDirectoryError
from densesusp.io.gsd import TrajectoryWriter, open_gsd
from densesusp.io.thermo import read_thermo
from densesusp.rundir import RunDirectory
from densesusp.state import State, fcc_lattice_state

CONFIG = TINY_RUN_TOML + "steps = 3000\ntrajectory_every = 100\ncheckpoint_every = 200\n"
OUTPUTS = (schema.THERMO, schema.TRAJECTORY, schema.CHECKPOINT, schema.CONFIG, schema.RUNINFO)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("rundir")
    (d / "run.toml").write_text(CONFIG)
    write_jittered_start(d / "start.gsd", 0.5)
    return d


def write_jittered_start(path, phi):
    """A one-frame GSD of 108 spheres on a jittered fcc lattice at volume fraction ``phi``."""
    st = fcc_lattice_state(108, phi, 1)
    st.positions += np.random.default_rng(2).normal(scale=0.02, size=st.positions.shape)
    st.box.wrap(st.positions)
    w = TrajectoryWriter(path)
    w.write(st, 0.0)
    w.close()


def _argv(inputs, out, *extra):
    return ["run", str(inputs / "run.toml"), "--out", str(out), "--from", str(inputs / "start.gsd"), "--quiet",
            *extra]


@pytest.fixture(scope="module")
def reference(inputs):
    out = inputs / "reference"
    assert cli.main(_argv(inputs, out)) == 0
    return out


def _start(inputs, out, *extra):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p), NUMBA_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-m", "densesusp.cli", *_argv(inputs, out, *extra)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(predicate, proc, timeout=120.0):
    t = time.monotonic()
    while not predicate():
        assert proc.poll() is None, f"the run ended before the test could interrupt it: {proc.communicate()}"
        assert time.monotonic() - t < timeout
        time.sleep(0.01)


def _checkpoint_step(out: Path) -> int:
    return State.load(out / schema.CHECKPOINT).step


def _same_bytes(a: Path, b: Path):
    for name in OUTPUTS:
        if name == schema.RUNINFO:  # holds the --from path, the same for both
            assert json.loads((a / name).read_text()) == json.loads((b / name).read_text())
        else:
            assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_kill_9_then_resume_is_byte_identical(inputs, reference):
    out = inputs / "killed"
    proc = _start(inputs, out)
    _wait_for(lambda: (out / schema.CHECKPOINT).exists() and _checkpoint_step(out) >= 400, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert _checkpoint_step(out) < 3000 and (out / schema.LOCK).exists()  # killed mid-run, its lock left behind
    assert cli.main(_argv(inputs, out)) == 0  # the stale lock is taken over
    _same_bytes(out, reference)
    assert b"\r" not in (out / schema.THERMO).read_bytes()
    assert not (out / schema.LOCK).exists()


LEAN = ("--set", "run.frame_contents=positions")


@pytest.fixture(scope="module")
def lean_reference(inputs):
    out = inputs / "lean_reference"
    assert cli.main(_argv(inputs, out, *LEAN)) == 0
    return out


def test_kill_9_then_resume_is_byte_identical_with_lean_frames(inputs, reference, lean_reference):
    out = inputs / "killed_lean"
    proc = _start(inputs, out, *LEAN)
    _wait_for(lambda: (out / schema.CHECKPOINT).exists() and _checkpoint_step(out) >= 400, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL and _checkpoint_step(out) < 3000
    assert cli.main(_argv(inputs, out, *LEAN)) == 0
    _same_bytes(out, lean_reference)
    # the same run, the same states and thermo; frames without velocities and stress, the checkpoint still exact
    assert (lean_reference / schema.THERMO).read_bytes() == (reference / schema.THERMO).read_bytes()
    assert (lean_reference / schema.CHECKPOINT).read_bytes() == (reference / schema.CHECKPOINT).read_bytes()
    with open_gsd(lean_reference / schema.TRAJECTORY) as lean, open_gsd(reference / schema.TRAJECTORY) as full:
        assert len(lean) == len(full) == 30
        a, b = lean[-1], full[-1]
        np.testing.assert_array_equal(a.log[schema.POSITION], b.log[schema.POSITION])
        assert schema.STRESS in b.log and schema.VELOCITY in b.log
        assert schema.STRESS not in a.log and schema.VELOCITY not in a.log and schema.OMEGA not in a.log
    assert (lean_reference / schema.TRAJECTORY).stat().st_size < 0.4 * (reference / schema.TRAJECTORY).stat().st_size


def test_sigterm_writes_a_checkpoint_and_the_rerun_finishes(inputs, reference):
    out = inputs / "terminated"
    proc = _start(inputs, out)
    _wait_for(lambda: (out / schema.CHECKPOINT).exists() and _checkpoint_step(out) >= 200, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    last = err.strip().splitlines()[-1]
    assert "SIGTERM" in last and "run the same command again to resume" in last and "Traceback" not in err
    stopped = _checkpoint_step(out)
    rows = read_thermo(out / schema.THERMO)["step"]
    assert stopped % 200 == 0 and stopped == rows[-1]  # it ran on to the next scheduled checkpoint
    assert 200 < stopped < 3000
    assert cli.main(_argv(inputs, out)) == 0
    # a state the uninterrupted run passed through, its neighbour list rebuilt as there: the same bytes
    _same_bytes(out, reference)


def test_two_runs_on_one_directory_the_second_is_refused_the_first_intact(inputs, reference, capsys):
    out = inputs / "shared"
    proc = _start(inputs, out)
    _wait_for(lambda: (out / schema.LOCK).exists() and (out / schema.THERMO).exists(), proc)
    rc = cli.main(_argv(inputs, out))
    err = capsys.readouterr().err
    assert rc == cli.EXIT_ERROR and "busy" in err and str(proc.pid) in err, err
    assert proc.wait(timeout=120) == 0, proc.communicate()
    _same_bytes(out, reference)


def test_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / schema.LOCK).write_text(f"{dead.pid}\n")
    rd = RunDirectory(tmp_path).acquire()
    assert rd.recovered_pid == dead.pid
    assert (tmp_path / schema.LOCK).read_text().strip() == str(os.getpid())
    with pytest.raises(RunDirectoryError, match=f"busy: process {os.getpid()}"):
        RunDirectory(tmp_path).acquire()
    rd.release()
    assert not (tmp_path / schema.LOCK).exists()


def test_a_finished_run_is_extended_by_raising_its_strain_or_steps(inputs, reference, capsys):
    out = inputs / "extended"
    assert cli.main(_argv(inputs, out, "--set", "run.steps=1000")) == 0
    assert cli.main(_argv(inputs, out, "--set", "run.steps=1000")) == 0
    assert "already complete" in capsys.readouterr().err
    assert cli.main(_argv(inputs, out)) == 0  # run.steps 1000 -> 3000
    err = capsys.readouterr().err
    assert "the run's end moves from step 1000 to step 3000" in err
    steps = read_thermo(out / schema.THERMO)["step"]
    assert np.array_equal(steps, np.arange(10, 3001, 10))
    assert json.loads((out / schema.RUNINFO).read_text())["end_step"] == 3000
    assert "steps = 3000" in (out / schema.CONFIG).read_text()
    # the shorter run ended on the checkpoint and frame grids (every 200 and 100 steps), where the longer run
    # rebuilds its neighbour list too: the extended run is the longer run, byte for byte
    _same_bytes(out, reference)


def test_a_rerun_without_a_config_uses_the_directory_s_own(inputs, reference, capsys):
    assert cli.main(["run", "--out", str(reference), "--quiet"]) == 0
    assert "already complete" in capsys.readouterr().err


def test_from_a_state_with_other_n_and_phi_adopts_them_and_says_so(inputs, tmp_path, capsys):
    st = fcc_lattice_state(256, 0.45, 3)
    w = TrajectoryWriter(tmp_path / "s.gsd")
    w.write(st, 0.0)
    w.close()
    out = tmp_path / "adopt"
    argv = ["run", str(inputs / "run.toml"), "--out", str(out), "--from", str(tmp_path / "s.gsd"), "--quiet",
            "--set", "run.steps=20"]
    assert cli.main(argv) == 0
    err = capsys.readouterr().err
    assert "system.n_particles = 256 (config: 108)" in err and "system.volume_fraction = 0.45" in err
    from densesusp.config import RunConfig

    stored = RunConfig.load(out / schema.CONFIG)
    assert stored.system.n_particles == 256 and stored.system.volume_fraction == pytest.approx(0.45, rel=1e-6)
    assert cli.main(argv) == 0  # the same command again: complete, not refused for the adopted values


# ---------------------------------------------------------------- byte for byte at 1, 11 and 30 frames
# 1000 steps, a checkpoint every 50; trajectory_every 1000, 95 and 34 give 1, 11 and 30 frames (the last one at the
# end). gsd's index block (128 entries, ~12 a frame) first grows at ~11 frames and again before 30, and its name
# list with the first frame; the 11-frame run has friction from a denser start at rate 10, so frames without
# contacts and then with them (0 ... 0, 3, 23, 59).
BYTES_TOML = TINY_RUN_TOML + "steps = 1000\ncheckpoint_every = 50\n"
FRAMES = {1: ("start.gsd", "--set", "run.trajectory_every=1000"),
          11: ("dense.gsd", "--set", "run.trajectory_every=95", "--set", "model.friction=true",
               "--set", "model.contact_stiffness=10000", "--set", "run.timestep=2e-5", "--set", "shear.rate=10"),
          30: ("start.gsd", "--set", "run.trajectory_every=34")}
# where the interruption comes: (method of RunObserver, step) — kill -9 right after a frame written past the last
# checkpoint (it must be dropped), SIGTERM between two checkpoints (the run goes on to the next one)
KILL_AT = {1: ("on_frame", 1000), 11: ("on_frame", 950), 30: ("on_frame", 884)}
HOOK = """
import os, sys
from densesusp import cli, simulation
method, at, sig = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
original = getattr(simulation.RunObserver, method)
def hooked(self, state, *args, **kwargs):
    original(self, state, *args, **kwargs)
    if state.step == at:
        os.kill(os.getpid(), sig)
setattr(simulation.RunObserver, method, hooked)
sys.exit(cli.main(sys.argv[4:]))
"""


@pytest.fixture(scope="module")
def bytes_inputs(inputs):
    (inputs / "bytes.toml").write_text(BYTES_TOML)
    write_jittered_start(inputs / "dense.gsd", 0.55)
    return inputs


def _bytes_argv(inputs, out, n_frames, *extra):
    start, *settings = FRAMES[n_frames]
    return ["run", str(inputs / "bytes.toml"), "--out", str(out), "--from", str(inputs / start), "--quiet",
            *settings, *extra]


@pytest.fixture(scope="module")
def bytes_reference(bytes_inputs):
    refs = {}

    def get(n_frames):
        if n_frames not in refs:
            out = bytes_inputs / f"bytes_reference_{n_frames}"
            assert cli.main(_bytes_argv(bytes_inputs, out, n_frames)) == 0
            with open_gsd(out / schema.TRAJECTORY) as traj:
                assert len(traj) == n_frames
                if n_frames == 11:  # frames without contacts, and with them (and after the kill's checkpoint)
                    counts = [int(f.bonds.N) for f in traj]
                    assert counts[0] == 0 and counts[8] > 0, counts
            refs[n_frames] = out
        return refs[n_frames]

    return get


def _interrupted(inputs, out, n_frames, method, at, sig):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p), NUMBA_NUM_THREADS="1")
    argv = [sys.executable, "-c", HOOK, method, str(at), str(int(sig)), *_bytes_argv(inputs, out, n_frames)]
    return subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("n_frames", sorted(FRAMES))
def test_kill_9_after_a_frame_past_the_checkpoint_resumes_byte_identical(bytes_inputs, bytes_reference, n_frames):
    out = bytes_inputs / f"bytes_killed_{n_frames}"
    method, at = KILL_AT[n_frames]
    proc = _interrupted(bytes_inputs, out, n_frames, method, at, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert _checkpoint_step(out) == at // 50 * 50 - 50 * (at % 50 == 0)  # the frame came after the last one
    with open_gsd(out / schema.TRAJECTORY) as traj:
        assert traj[-1].configuration.step == at > _checkpoint_step(out)
    assert cli.main(_bytes_argv(bytes_inputs, out, n_frames)) == 0
    _same_bytes(out, bytes_reference(n_frames))


@pytest.mark.parametrize("n_frames", sorted(FRAMES))
def test_sigterm_stops_at_the_next_checkpoint_and_resumes_byte_identical(bytes_inputs, bytes_reference, n_frames):
    out = bytes_inputs / f"bytes_terminated_{n_frames}"
    proc = _interrupted(bytes_inputs, out, n_frames, "on_sample", 730, signal.SIGTERM)
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert "SIGTERM: the run stops at its next checkpoint (every 50 steps)" in proc.stderr
    assert "stopped by SIGTERM at step 750" in lines[-1] and "Traceback" not in proc.stderr
    assert _checkpoint_step(out) == 750 and read_thermo(out / schema.THERMO)["step"][-1] == 750
    assert cli.main(_bytes_argv(bytes_inputs, out, n_frames)) == 0
    _same_bytes(out, bytes_reference(n_frames))


@pytest.mark.parametrize("n_frames", sorted(FRAMES))
def test_an_extended_run_is_byte_identical_to_the_longer_run(bytes_inputs, bytes_reference, n_frames, capsys):
    """500 steps, then extended to 1000: the end frame of the shorter run (step 500, off the frame grid) goes."""
    out = bytes_inputs / f"bytes_extended_{n_frames}"
    assert cli.main(_bytes_argv(bytes_inputs, out, n_frames, "--set", "run.steps=500")) == 0
    with open_gsd(out / schema.TRAJECTORY) as traj:
        assert traj[-1].configuration.step == 500
    assert cli.main(_bytes_argv(bytes_inputs, out, n_frames)) == 0
    assert "the run's end moves from step 500 to step 1000" in capsys.readouterr().err
    _same_bytes(out, bytes_reference(n_frames))


def test_a_run_extended_by_its_strain_is_byte_identical_to_the_longer_run(bytes_inputs, capsys):
    """shear.strain 0.05 (500 steps at rate 1, dt 1e-4), then 0.1 (1000 steps), against a run of 0.1 (30 frames)."""
    by_strain = ("--set", "run.steps=0", "--set", "shear.strain=0.1")
    ref, out = bytes_inputs / "bytes_strain_reference", bytes_inputs / "bytes_strain_extended"
    assert cli.main(_bytes_argv(bytes_inputs, ref, 30, *by_strain)) == 0
    assert cli.main(_bytes_argv(bytes_inputs, out, 30, *by_strain, "--set", "shear.strain=0.05")) == 0
    assert cli.main(_bytes_argv(bytes_inputs, out, 30, *by_strain)) == 0
    assert "shear.strain 0.05 -> 0.1" in capsys.readouterr().err
    _same_bytes(out, ref)


def test_sigterm_in_the_last_checkpoint_interval_lets_the_run_finish(bytes_inputs, bytes_reference):
    out = bytes_inputs / "bytes_terminated_late"
    proc = _interrupted(bytes_inputs, out, 1, "on_sample", 980, signal.SIGTERM)
    assert proc.returncode == 0, proc.stderr
    assert "SIGTERM: the run reached its end at step 1000 first; it is complete" in proc.stderr
    _same_bytes(out, bytes_reference(1))


def test_the_run_directory_reads_itself(reference, tmp_path):
    """RunDirectory's readers give what the files hold: the stored config, thermo.csv's rows, the frames up to the
    run's end step, run.json, and summary.json once an analysis (or a sweep) wrote one."""
    rd = RunDirectory(reference)
    cfg = rd.config()
    assert cfg.run.steps == 3000 and cfg.to_toml() == rd.config_path.read_text()
    thermo = rd.thermo()
    assert all(np.array_equal(v, read_thermo(reference / schema.THERMO)[k]) for k, v in thermo.items())
    info = rd.run_info()
    assert info["end_step"] == thermo["step"][-1] == next(rd.frames(-1)).step
    assert [f.step for f in rd.frames()] == list(range(100, 3001, 100))  # run.trajectory_every = 100
    assert [f.step for f in rd.frames(0, None, 10)] == [100, 1100, 2100]
    assert rd.summary() is None
    sweep = RunDirectory(tmp_path)
    sweep.points_path.mkdir()
    (tmp_path / schema.SUMMARY).write_text(json.dumps([{"point": "a"}]))
    assert sweep.is_sweep() and sweep.summary() == [{"point": "a"}]
    assert sweep.point("a").path == tmp_path.resolve() / schema.SWEEP_POINTS / "a"
