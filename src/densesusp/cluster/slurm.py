"""The SLURM executor: each sweep point one batch job running ``densesusp run`` on its own directory.

``submit(config, out)`` writes ``OUT/sweep.toml`` and, under ``OUT/jobs/``, per point its config (NAME.toml, with
run.threads = cluster.cpus), its batch script (NAME.sh), the scheduler's output (NAME.out) and its job id
(NAME.jobid), and submits with ``sbatch``:

- one job per amorphous start to prepare (``densesusp prepare``), the frictionless points after it
  (``--dependency=afterok``), each frictional point after its frictionless parent, started from the parent's end
  state (its trajectory.gsd), exactly as the local executor does;
- ``--signal=B:USR1@LEAD``: LEAD seconds before the time limit the job script passes SIGTERM to the run, which
  stops at a checkpoint (simulation.py), and requeues its own job (``scontrol requeue``: the same job id, so the
  dependants keep waiting); the requeued job resumes from the checkpoint until the point reaches its strain
  (at most ``cluster.max_returns`` times);
- a run that fails leaves ``NAME.failed`` (its exit code; the point's run.log says why); its dependants are
  cancelled by the scheduler (``--kill-on-invalid-dep=yes``), the other points go on;
- a LAMMPS point with ``run.ranks`` > 1 asks for one task per rank and starts them with ``cluster.launcher``
  (``srun --mpi=pmi2``) in place of mpiexec;
- a last job (``--dependency=afterany`` on every other) writes summary.csv and ensemble.csv
  (``densesusp sweep OUT --collect``) as the local executor does.

Submitting again submits only what is unfinished: a point that is done, or whose job is still in the queue, is
left alone (never a point twice at once; the run directory's lock refuses a second process anyway), and the
submission itself holds the sweep directory's lock. When everything is done it writes the summary at once.
"""

from __future__ import annotations

import getpass
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from .. import schema
from ..config import RunConfig
from ..errors import DensesuspError
from ..registry import capabilities
from ..rundir import RunDirectory
from ..sweep import SweepPoint, prepared_path, start_of, sweep_points, usable_state
from ..engines.lammps import MPI_LAUNCHER_ENV  # how a LAMMPS point's ranks start in a job (srun)
from .status import finished

ACTIVE = ("PENDING", "RUNNING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "SUSPENDED", "COMPLETING",
          "CONFIGURING", "RESIZING", "SIGNALING", "STAGE_OUT", "RESV_DEL_HOLD")


class SchedulerError(DensesuspError):
    """sbatch / squeue missing or refusing: the message names the command and its answer."""


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise SchedulerError(f"--executor slurm: {name} is not on PATH: run the sweep on a SLURM login node (or "
                             "use --executor local)")
    return path


def queue() -> dict[str, tuple[str, str]] | None:
    """{job id: (state, reason)} of this user's jobs; None when squeue is missing or does not answer."""
    if shutil.which("squeue") is None:
        return None
    try:
        res = subprocess.run(["squeue", "-h", "-u", getpass.getuser(), "-o", "%i|%T|%r"], capture_output=True,
                             text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if res.returncode != 0:
        return None
    out = {}
    for line in res.stdout.splitlines():
        parts = line.strip().split("|")
        if len(parts) == 3:
            out[parts[0]] = (parts[1], parts[2])
    return out


def job_ids(out: Path) -> dict[str, str]:
    """{point or preparation name: its last job id} from OUT/jobs/*.jobid."""
    jobs = Path(out) / schema.SWEEP_JOBS
    return {p.stem: p.read_text().strip() for p in jobs.glob("*.jobid")} if jobs.is_dir() else {}


def _command(config: RunConfig) -> str:
    return config.cluster.command or f"{shlex.quote(sys.executable)} -m densesusp.cli"


def _header(config: RunConfig, name: str, out: Path, requeue: bool, ranks: int = 1) -> list[str]:
    """The #SBATCH lines and set-up of a job; ``ranks`` > 1: a LAMMPS point, one task per MPI rank (launched by
    cluster.launcher), else one task on cluster.cpus cores."""
    c = config.cluster
    tasks = [f"#SBATCH --ntasks={ranks}", "#SBATCH --cpus-per-task=1"] if ranks > 1 else \
        ["#SBATCH --ntasks=1", f"#SBATCH --cpus-per-task={c.cpus}"]
    lines = ["#!/bin/bash", f"#SBATCH --job-name=ds-{name}", f"#SBATCH --output={out / schema.SWEEP_JOBS / name}.out",
             "#SBATCH --open-mode=append", f"#SBATCH --time={c.time_limit}", *tasks,
             "#SBATCH --kill-on-invalid-dep=yes"]
    if c.memory:
        lines.append(f"#SBATCH --mem={c.memory}")
    if c.partition:
        lines.append(f"#SBATCH --partition={c.partition}")
    if c.account:
        lines.append(f"#SBATCH --account={c.account}")
    if requeue:
        lines += [f"#SBATCH --signal=B:USR1@{c.signal_lead}", "#SBATCH --requeue"]
    else:
        lines.append("#SBATCH --no-requeue")
    lines += [f"#SBATCH {d}" for d in c.directives]
    lines.append(f"# densesusp sweep {out}: {name} (written by densesusp sweep --executor slurm; rerun that command "
                 "to resubmit what is unfinished)")
    lines += list(c.setup)
    threads = 1 if ranks > 1 else c.cpus
    lines.append(f"export OMP_NUM_THREADS={threads} NUMBA_NUM_THREADS={threads}")
    if ranks > 1:
        lines.append(f"export {MPI_LAUNCHER_ENV}={shlex.quote(c.launcher)}")
    lines.append(f"cd {shlex.quote(str(out))}")
    return lines


# the run in the background so that the traps fire at once; USR1 (the time-limit warning) and TERM (scancel)
# both ask it to checkpoint and stop; after the warning the job requeues itself and comes back
RUN_BODY = """\
rm -f {failed}
warned=0
trap 'warned=1; kill -TERM $pid 2>/dev/null' USR1
trap 'kill -TERM $pid 2>/dev/null' TERM
mkdir -p {log_dir}
{run} >> {log} 2>&1 &
pid=$!
# a trapped signal interrupts wait (status > 128): wait while the run lives, then once more for its own status
wait $pid
while kill -0 $pid 2>/dev/null; do wait $pid; done
wait $pid; rc=$?
echo "densesusp job $SLURM_JOB_ID (return ${{SLURM_RESTART_COUNT:-0}}): exit $rc, warned $warned"
if [ $rc -eq 0 ]; then exit 0; fi
if [ $warned -eq 1 ] && {{ [ $rc -eq 143 ] || [ $rc -eq 130 ]; }}; then
  if [ "${{SLURM_RESTART_COUNT:-0}}" -ge {max_returns} ]; then
    echo "error: not at its strain after {max_returns} returns (cluster.max_returns): raise cluster.time_limit" \
      >> {log}
    echo 1 > {failed}; exit 1
  fi
  scontrol requeue $SLURM_JOB_ID
  exit 0
fi
if [ $rc -ne 143 ] && [ $rc -ne 130 ]; then echo $rc > {failed}; fi
exit $rc
"""


def point_script(config: RunConfig, out: Path, p: SweepPoint, start: Path) -> str:
    d, jobs = f"{schema.SWEEP_POINTS}/{p.name}", schema.SWEEP_JOBS
    # --from only for a new run: a run with a checkpoint resumes from it (as the local executor does)
    run = (f"{_command(config)} run {jobs}/{p.name}.toml --out {d} $(test -e {d}/{schema.CHECKPOINT} || echo "
           f"--from {shlex.quote(str(start))}) --quiet")
    body = RUN_BODY.format(failed=f"{jobs}/{p.name}{schema.FAILED_SUFFIX}", log_dir=d, run=run,
                           log=f"{d}/{schema.RUN_LOG}",
                           max_returns=config.cluster.max_returns)
    ranks = p.config.run.ranks if capabilities(p.config.run.engine).ranks else 1
    return "\n".join(_header(config, p.name, out, requeue=True, ranks=ranks)) + "\n" + body


def prepare_script(config: RunConfig, out: Path, name: str) -> str:
    d, failed = f"{schema.SWEEP_PREPARED}/{name}", f"{schema.SWEEP_JOBS}/prepare_{name}{schema.FAILED_SUFFIX}"
    body = (f"rm -f {failed}\nmkdir -p {d}\n"
            f"{_command(config)} prepare {schema.SWEEP_JOBS}/prepare_{name}.toml --out {d} --quiet >> "
            f"{d}/{schema.PREPARE_LOG} 2>&1\n"
            f"rc=$?\nif [ $rc -ne 0 ]; then echo $rc > {failed}; fi\nexit $rc\n")
    return "\n".join(_header(config, f"prepare_{name}", out, requeue=False)) + "\n" + body


def collect_script(config: RunConfig, out: Path) -> str:
    return "\n".join(_header(config, "collect", out, requeue=False)) + (
        f"\n{_command(config)} sweep {shlex.quote(str(out))} --collect --quiet\n")


def _sbatch(script: Path, after: list[str], kind: str = "afterok") -> str:
    args = [_tool("sbatch"), "--parsable"]
    if after:
        args.append(f"--dependency={kind}:" + ":".join(after))
    res = subprocess.run(args + [str(script)], capture_output=True, text=True, timeout=120)
    if res.returncode != 0:
        raise SchedulerError(f"sbatch {script}: {' '.join(res.stderr.split()) or f'exit {res.returncode}'}")
    return res.stdout.strip().split(";")[0]


def submit(config: RunConfig, out_dir: str | Path, log=print) -> dict[str, str]:
    """Submit every unfinished point of ``config.sweep`` (see the module docstring); returns {name: job id} of
    the jobs now in the queue for the sweep (submitted now or still queued from before)."""
    _tool("sbatch")
    cpus = config.cluster.cpus
    points = sweep_points(config.replace({"run.threads": cpus}), cpus)  # every point validated first
    out = RunDirectory(out_dir, "sweep directory").create().path
    with RunDirectory(out, "sweep directory").locked():
        return _submit_locked(config, out, points, log)


def _submit_locked(config: RunConfig, out: Path, points: list[SweepPoint], log) -> dict[str, str]:
    jobs_dir = out / schema.SWEEP_JOBS
    jobs_dir.mkdir(exist_ok=True)
    config.write(out / schema.SWEEP_CONFIG)
    known, q = job_ids(out), queue()
    if q is None:
        raise SchedulerError("--executor slurm: squeue does not answer: is this a SLURM login node?")
    active = {name: jid for name, jid in known.items() if jid in q and q[jid][0] in ACTIVE}
    live: dict[str, str] = {}

    def submit_job(name: str, text: str, after: list[str], toml: RunConfig | None) -> str:
        if toml is not None:
            toml.write(jobs_dir / f"{name}.toml")
        script = jobs_dir / f"{name}.sh"
        script.write_text(text)
        jid = _sbatch(script, after)
        (jobs_dir / f"{name}.jobid").write_text(jid + "\n")
        return jid

    prep_job: dict[str, str] = {}
    for p in points:
        if p.friction or p.prepared in prep_job or usable_state(prepared_path(out, p)):
            continue
        key = f"prepare_{p.prepared}"
        jid = active.get(key) or submit_job(key, prepare_script(config, out, p.prepared), [], p.config)
        prep_job[p.prepared] = live[key] = jid
        log(f"sweep: preparing {p.prepared}: job {jid}" + (" (already queued)" if key in active else ""))
    for p in points:
        if finished(out / schema.SWEEP_POINTS / p.name):
            continue
        if p.name in active:
            live[p.name] = active[p.name]
            log(f"sweep: {p.name}: job {active[p.name]} already queued or running")
            continue
        after = [live[p.parent]] if p.parent and p.parent in live else \
            [prep_job[p.prepared]] if not p.friction and p.prepared in prep_job else []
        jid = submit_job(p.name, point_script(config, out, p, start_of(out, p)), after, p.config)
        live[p.name] = jid
        log(f"sweep: {p.name}: job {jid}" + (f" after {after[0]}" if after else ""))
    if not live:
        from ..sweep import collect

        collect(config, out)
        log(f"sweep: every point is finished; summary: {out / schema.SUMMARY_CSV}")
        return live
    ids = list(live.values())
    if "collect" in active:
        subprocess.run([_tool("scancel"), active["collect"]], capture_output=True, timeout=60)
    live["collect"] = _sbatch(_write(jobs_dir / "collect.sh", collect_script(config, out)), ids, "afterany")
    (jobs_dir / "collect.jobid").write_text(live["collect"] + "\n")
    log(f"sweep: {len(ids)} job(s) in the queue; summary.csv by job {live['collect']}; "
        f"see densesusp sweep {out} --status")
    return live


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path
