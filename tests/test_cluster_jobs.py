"""The SLURM executor's job scripts without a scheduler: the #SBATCH lines from [cluster], valid bash, and their
logic run with a stand-in densesusp and scontrol: the time-limit warning (USR1) passes SIGTERM to the run and
requeues the job; a failed run leaves its marker and exit code; --from only for a new run; too many returns fail."""

import os
import signal
import subprocess
import time

import pytest

from densesusp.cluster.slurm import point_script, prepare_script
from densesusp.config import RunConfig
from densesusp.sweep import start_of, sweep_points

FAKE_RUN = """#!/bin/bash
echo "$@" > "$FAKE_DIR/args"
trap 'echo stopped >> "$FAKE_DIR/args"; exit 143' TERM
if [ "$FAKE_MODE" = fail ]; then echo "densesusp: error: boom" >&2; exit 2; fi
sleep 30 & wait
"""
FAKE_SCONTROL = """#!/bin/bash
echo "$@" >> "$FAKE_DIR/scontrol.log"
"""


@pytest.fixture
def job(tmp_path):
    fake = tmp_path / "fake"
    fake.mkdir()
    for name, text in (("densesusp", FAKE_RUN), ("scontrol", FAKE_SCONTROL)):
        (fake / name).write_text(text)
        (fake / name).chmod(0o755)
    data = RunConfig().replace(system__n_particles=500, system__volume_fraction=0.45).to_dict()
    data["sweep"].update(rates=[10.0], friction=[False, True])
    data["cluster"] = {"partition": "p1", "account": "a1", "memory": "2G", "cpus": 3, "time_limit": "2:00:00",
                       "signal_lead": 120, "directives": ["--qos=long"], "setup": ["export SETUP_RAN=1"],
                       "command": str(fake / "densesusp"), "max_returns": 2}
    cfg = RunConfig.from_dict(data)
    out = tmp_path / "sweep"
    (out / "jobs").mkdir(parents=True)
    points = sweep_points(cfg.replace(run__threads=3), 3)
    return cfg, out, points, fake


STARTED: list = []


@pytest.fixture(autouse=True)
def _no_leftovers():
    yield
    while STARTED:
        proc = STARTED.pop()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _start(script_text, out, fake, **env):
    script = out / "jobs" / "job.sh"
    script.write_text(script_text)
    environ = dict(os.environ, FAKE_DIR=str(fake), PATH=f"{fake}:{os.environ['PATH']}", SLURM_JOB_ID="77", **env)
    proc = subprocess.Popen(["bash", str(script)], env=environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)  # its own process group: the fixture ends it
    STARTED.append(proc)
    return proc


def _wait(path, proc, timeout=20):
    deadline = time.time() + timeout
    while not path.exists():
        assert proc.poll() is None and time.time() < deadline, proc.stdout.read() if proc.stdout else ""
        time.sleep(0.05)


def test_the_job_script_asks_for_the_cluster_table(job):
    cfg, out, points, _ = job
    parent, child = points
    text = point_script(cfg, out, child, start_of(out, child))
    for line in ("#SBATCH --partition=p1", "#SBATCH --account=a1", "#SBATCH --mem=2G", "#SBATCH --cpus-per-task=3",
                 "#SBATCH --time=2:00:00", "#SBATCH --signal=B:USR1@120", "#SBATCH --requeue", "#SBATCH --qos=long",
                 "#SBATCH --kill-on-invalid-dep=yes", "export SETUP_RAN=1", "NUMBA_NUM_THREADS=3"):
        assert line in text.splitlines() or any(x.startswith(line) or line in x for x in text.splitlines()), line
    assert f"points/{parent.name}/trajectory.gsd" in text  # a frictional point starts from its parent's end
    assert subprocess.run(["bash", "-n"], input=text, text=True).returncode == 0
    prep = prepare_script(cfg, out, parent.prepared)
    assert "#SBATCH --no-requeue" in prep and "--signal" not in prep
    assert subprocess.run(["bash", "-n"], input=prep, text=True).returncode == 0


def test_the_warning_checkpoints_and_requeues(job):
    cfg, out, points, fake = job
    p = points[0]
    proc = _start(point_script(cfg, out, p, start_of(out, p)), out, fake)
    _wait(fake / "args", proc)
    args = (fake / "args").read_text().split()
    assert args[:4] == ["run", f"jobs/{p.name}.toml", "--out", f"points/{p.name}"] and "--from" in args
    proc.send_signal(signal.SIGUSR1)  # SLURM's warning before the time limit (--signal=B:USR1@...)
    assert proc.wait(timeout=20) == 0
    assert (fake / "args").read_text().strip().endswith("stopped")  # the run got its SIGTERM
    assert (fake / "scontrol.log").read_text().split() == ["requeue", "77"]
    assert not (out / "jobs" / f"{p.name}.failed").exists()
    # the requeued job resumes: the run directory has a checkpoint, so no --from
    (fake / "args").unlink()
    (out / "points" / p.name / "checkpoint.npz").write_bytes(b"")
    proc = _start(point_script(cfg, out, p, start_of(out, p)), out, fake, SLURM_RESTART_COUNT="2")
    _wait(fake / "args", proc)
    assert "--from" not in (fake / "args").read_text()
    proc.send_signal(signal.SIGUSR1)  # the third warning with max_returns = 2: failed, not requeued again
    assert proc.wait(timeout=20) == 1
    assert (out / "jobs" / f"{p.name}.failed").exists()
    assert "after 2 returns" in (out / "points" / p.name / "run.log").read_text()
    assert (fake / "scontrol.log").read_text().split() == ["requeue", "77"]


def test_a_failed_run_leaves_its_marker_and_scancel_does_not(job):
    cfg, out, points, fake = job
    p = points[0]
    proc = _start(point_script(cfg, out, p, start_of(out, p)), out, fake, FAKE_MODE="fail")
    assert proc.wait(timeout=20) == 2
    assert (out / "jobs" / f"{p.name}.failed").read_text().strip() == "2"
    assert (out / "points" / p.name / "run.log").read_text().strip().splitlines()[-1] == "densesusp: error: boom"
    (fake / "args").unlink()
    proc = _start(point_script(cfg, out, p, start_of(out, p)), out, fake)
    _wait(fake / "args", proc)
    assert not (out / "jobs" / f"{p.name}.failed").exists()  # a new attempt clears the old marker
    proc.send_signal(signal.SIGTERM)  # scancel: stopped, neither failed nor requeued
    assert proc.wait(timeout=20) == 143
    assert not (out / "jobs" / f"{p.name}.failed").exists() and not (fake / "scontrol.log").exists()
