"""Sweeps through a real SLURM on this machine (tests/slurm_cluster.py): each point one batch job, a frictional
point after its parent, a time limit that forces a checkpoint-and-return, --status before, during and after, a
point cancelled with scancel picked up by the rerun with nothing redone, the result byte-identical to the local
executor's; and a point that fails (a bad run injected) reported while its sibling finishes. Skipped with one line
where no SLURM can be started."""

import json
import subprocess
import sys
import threading
import time

import gsd.hoomd
import numpy as np
import pytest

import slurm_cluster
from densesusp import cli

POINTS = ["phi0.45_rate10_frictionless", "phi0.45_rate10_friction", "phi0.45_rate15_frictionless",
          "phi0.45_rate15_friction"]
LONG, CANCELLED = POINTS[0], POINTS[3]
# SLURM checks time limits every 30 s: warned 59 s before its 1-minute limit, a job hears it 1-31 s after it
# starts; the long point needs well over 31 s on an idle core (160,000 steps at N = 256, >= 0.4 ms a step; strain 8
# took 25-40 s, too close), so it comes back at least once
LONG_STRAIN = 32.0
STUDY = """\
[system]
n_particles = 256
volume_fraction = 0.45

[shear]
strain = 0.03

[prepare]
melt_time = 1.5
quench_time = 0.3

[run]
sample_every = 10
trajectory_every = 100
checkpoint_every = 50

[sweep]
rates = [10.0, 15.0]
strains = [{long}, 0.03]
timesteps = [2e-5, 2e-5]
friction = [false, true]
friction_strain = 0.01
parallel = 1

[cluster]
time_limit = "1"    # a minute: the long point is told to checkpoint {lead} s before it and comes back
signal_lead = {lead}
cpus = 1
"""


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    cluster, why = slurm_cluster.start(tmp_path_factory.mktemp("slurm"))
    if cluster is None:
        pytest.skip(why)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SLURM_CONF", cluster.env["SLURM_CONF"])
        yield cluster
    cluster.stop()


def status(out, capsys) -> dict:
    capsys.readouterr()
    assert cli.main(["sweep", str(out), "--status", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def states(st) -> dict:
    return {p["point"]: p["state"] for p in st["points"]}


class QueueWatch(threading.Thread):
    """squeue every 0.2 s in the background: each job's scheduler states in order (a requeued job can be back in
    the queue for less than one --status poll: this sees it)."""

    def __init__(self, cluster):
        super().__init__(daemon=True)
        self.cluster, self.states, self.stop = cluster, {}, threading.Event()

    def run(self):
        while not self.stop.is_set():
            for line in self.cluster.run("squeue", "-h", "-o", "%i|%T", check=False).splitlines():
                jid, _, state = line.partition("|")
                seq = self.states.setdefault(jid, [])
                if not seq or seq[-1] != state:
                    seq.append(state)
            time.sleep(0.2)


def wait_for(cluster, out, capsys, done, timeout=240, seen=None):
    """Poll --status (releasing requeued jobs) until ``done(status)``; every status seen goes to ``seen``."""
    deadline = time.time() + timeout
    held: set = set()
    while time.time() < deadline:
        st = status(out, capsys)
        if seen is not None:
            seen.append(st)
        if done(st):
            return st
        held = cluster.release_requeued(held)  # a requeued job is released only after a status has seen it
        time.sleep(1.0)
    raise AssertionError(f"the sweep did not get there in {timeout} s: {states(st)}\n"
                         + cluster.run("squeue", check=False))


def test_a_sweep_through_slurm_equals_the_local_sweep(slurm, tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(STUDY.format(long=LONG_STRAIN, lead=59))
    local = subprocess.Popen([sys.executable, "-m", "densesusp.cli", "sweep", str(study), "--out",
                              str(tmp_path / "local"), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    out = tmp_path / "slurm"
    assert cli.main(["sweep", str(study), "--out", str(out), "--executor", "slurm"]) == 0
    before = status(out, capsys)
    assert set(states(before).values()) <= {"waiting", "queued"} and before["totals"]["done"] == 0
    assert [(r["preparation"], r["state"] in ("queued", "running")) for r in before["preparations"]] == [
        ("phi0.45", True)]
    jobs = {p["point"]: p["job_id"] for p in before["points"]}
    assert all(jobs.values()) and len(set(jobs.values())) == 4
    slurm.run("scancel", jobs[CANCELLED])  # waiting for its parent: cancelled before it ran
    seen: list = []
    watch = QueueWatch(slurm)
    watch.start()
    try:
        wait_for(slurm, out, capsys, lambda st: (out / "summary.csv").exists(), seen=seen)
    finally:
        watch.stop.set()
        watch.join(timeout=10)
    after = status(out, capsys)
    assert states(after) == {**{p: "done" for p in POINTS[:3]}, CANCELLED: "stopped"}
    # what --status makes of each scheduler state of an unfinished point's job
    from densesusp.cluster.status import point_states
    from densesusp.config import RunConfig
    from densesusp.sweep import sweep_points

    unfinished = [p for p in sweep_points(RunConfig.load(study), 1) if p.name == CANCELLED]
    for sched_state, reason, want in [("PENDING", "BeginTime", "queued"), ("REQUEUED", "", "queued"),
                                      ("PENDING", "Dependency", "waiting"), ("RUNNING", "None", "running"),
                                      ("COMPLETING", "None", "running")]:
        row = point_states(out, unfinished, {"99": (sched_state, reason)}, {CANCELLED: "99"})[0]
        assert row["state"] == want and row["job_id"] == "99", (sched_state, reason, row)
    # during: the long point running part way, and back in the queue (same job) after its checkpoint
    long_rows = [next(p for p in st["points"] if p["point"] == LONG) for st in seen]
    assert any(r["state"] == "running" and 0 < r["strain_reached"] < LONG_STRAIN for r in long_rows)
    # back in the queue under the same job id after its checkpoint: seen by the scheduler's own states, and by
    # --status whenever a poll fell in that window (SLURM may restart a requeued job at once on a free node)
    sched = watch.states.get(jobs[LONG], [])
    ran = [k for k, x in enumerate(sched) if x == "RUNNING"]
    assert len(ran) >= 2 and any(x != "RUNNING" for x in sched[ran[0]:ran[-1]]), sched
    assert not any(r["state"] in ("stopped", "failed", "held") for r in long_rows)
    assert {r["job_id"] for r in long_rows} == {jobs[LONG]}
    log = (out / "jobs" / f"{LONG}.out").read_text()
    assert "warned 1" in log and "(return 1)" in log  # a checkpoint-and-return
    assert "stopped by SIGTERM" in (out / "points" / LONG / "run.log").read_text()
    # the rerun submits the cancelled point only; the finished ones are not touched
    stamps = {p: (out / "points" / p / "thermo.csv").stat().st_mtime_ns for p in POINTS[:3]}
    capsys.readouterr()
    assert cli.main(["sweep", str(study), "--out", str(out), "--executor", "slurm"]) == 0
    submitted = [line for line in capsys.readouterr().err.splitlines() if line.startswith("sweep: phi")]
    assert len(submitted) == 1 and submitted[0].startswith(f"sweep: {CANCELLED}: job ")
    final = wait_for(slurm, out, capsys, lambda st: st["totals"]["done"] == 4 and (out / "summary.csv").exists()
                     and "stopped" not in (out / "summary.csv").read_text())
    assert final["totals"]["strain_reached"] == pytest.approx(final["totals"]["strain_target"], rel=0.05)
    assert all(p["eta_r"] is not None and np.isfinite(p["eta_r"]) for p in final["points"])
    assert {p: (out / "points" / p / "thermo.csv").stat().st_mtime_ns for p in POINTS[:3]} == stamps
    assert local.wait(timeout=240) == 0, local.stderr.read().decode()
    # the same numbers as the local executor, byte for byte; every frame equal
    ref = tmp_path / "local"
    assert (out / "summary.csv").read_bytes() == (ref / "summary.csv").read_bytes()
    for p in POINTS:
        assert (out / "points" / p / "thermo.csv").read_bytes() == (ref / "points" / p / "thermo.csv").read_bytes()
        with gsd.hoomd.open(out / "points" / p / "trajectory.gsd") as a, \
                gsd.hoomd.open(ref / "points" / p / "trajectory.gsd") as b:
            assert len(a) == len(b) > 0
            for fa, fb in zip(a, b):
                assert fa.configuration.step == fb.configuration.step
                np.testing.assert_array_equal(fa.particles.position, fb.particles.position)
                np.testing.assert_array_equal(fa.log["particles/densesusp/position"],
                                              fb.log["particles/densesusp/position"])
    capsys.readouterr()
    assert cli.main(["sweep", str(out), "--status"]) == 0
    text = capsys.readouterr().out
    assert "total: 4 points: 4 done" in text and f"{LONG} " in text and jobs[LONG] in text
    assert text.strip().splitlines()[-1].startswith("preparations: phi0.45 done (job ")


def test_a_failed_point_is_reported_and_its_sibling_finishes(slurm, tmp_path, capsys):
    from test_sweep_failures import _inject_other_run

    study = tmp_path / "study.toml"
    study.write_text(STUDY.format(long=0.03, lead=30))
    out = tmp_path / "slurm"
    bad = POINTS[2]
    _inject_other_run(out / "points" / bad)
    assert cli.main(["sweep", str(study), "--out", str(out), "--executor", "slurm"]) == 0
    st = wait_for(slurm, out, capsys, lambda st: (out / "summary.csv").exists())
    assert states(st) == {POINTS[0]: "done", POINTS[1]: "done", bad: "failed", POINTS[3]: "held"}
    row = next(p for p in st["points"] if p["point"] == bad)
    assert row["error"].startswith("densesusp: error: run directory") and "another configuration" in row["error"]
    import pandas as pd

    table = pd.read_csv(out / "summary.csv", keep_default_na=False)
    assert dict(zip(table["point"], table["status"])) == states(st)
    assert dict(zip(table["point"], table["error"]))[bad] == row["error"]


LAMMPS_STUDY = """\
[system]
n_particles = 256
volume_fraction = 0.45

[shear]
strain = 0.01

[prepare]
melt_time = 1.5
quench_time = 0.3

[run]
engine = "lammps"
ranks = 2
sample_every = 10
trajectory_every = 25
checkpoint_every = 25

[sweep]
rates = [10.0]
timesteps = [2e-5]
parallel = 1

[cluster]
time_limit = "10"
"""


def test_a_lammps_point_runs_its_ranks_through_srun(slurm, tmp_path, capsys):
    from densesusp.engines.lammps_loader import available

    if not available():
        pytest.skip("LAMMPS (pip install 'densesusp[lammps]') is not available")
    study = tmp_path / "study.toml"
    study.write_text(LAMMPS_STUDY)
    local = subprocess.Popen([sys.executable, "-m", "densesusp.cli", "sweep", str(study), "--out",
                              str(tmp_path / "local"), "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    out = tmp_path / "slurm"
    assert cli.main(["sweep", str(study), "--out", str(out), "--executor", "slurm"]) == 0
    name = "phi0.45_rate10_frictionless"
    script = (out / "jobs" / f"{name}.sh").read_text()
    assert "#SBATCH --ntasks=2" in script and "DENSESUSP_MPI_LAUNCHER='srun --mpi=pmi2'" in script
    st = wait_for(slurm, out, capsys, lambda st: (out / "summary.csv").exists(), timeout=180)
    assert states(st) == {name: "done"}
    assert local.wait(timeout=180) == 0, local.stderr.read().decode()
    thermo = (out / "points" / name / "thermo.csv").read_bytes()
    assert thermo == (tmp_path / "local" / "points" / name / "thermo.csv").read_bytes() and thermo.count(b"\n") == 6
    assert "on 2 procs" in (out / "points" / name / "lammps" / "log.lammps").read_text()
    jid = (out / "jobs" / f"{name}.jobid").read_text().strip()
    assert f"launch task StepId={jid}.0" in (slurm.root / "slurmd.log").read_text()  # a job step: srun
