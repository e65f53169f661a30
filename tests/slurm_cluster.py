"""A single-node SLURM for the tests (Debian's slurm-wlm and munge): configuration written for this host in a
temporary directory (proctrack/linuxproc, task/none, no cgroups, select/cons_tres, no accounting), munged,
slurmctld and slurmd started there and stopped at the end. ``start`` returns None with the reason when no SLURM
can be started here (not installed, not root, a daemon that does not come up): the tests then skip with it."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

DAEMONS = ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "scontrol", "scancel", "sinfo")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _tool(name: str) -> str | None:
    return shutil.which(name) or next((str(p) for p in (Path("/usr/sbin") / name, Path("/sbin") / name)
                                       if p.exists()), None)


class Cluster:
    def __init__(self, root: Path):
        self.root = root
        self.env = dict(os.environ, SLURM_CONF=str(root / "slurm.conf"))
        self.pids: list[Path] = []

    def run(self, *args, check=True, timeout=30) -> str:
        res = subprocess.run([_tool(args[0]), *args[1:]], env=self.env, capture_output=True, text=True,
                             timeout=timeout)
        if check and res.returncode != 0:
            raise RuntimeError(f"{' '.join(args)}: {res.stderr.strip()}")
        return res.stdout

    def release_requeued(self, seen: set | None = None) -> set:
        """SLURM holds a requeued job for two minutes (its BeginTime); release such jobs at once (a test stays
        short; on a cluster the two minutes are nothing beside a time limit). With ``seen`` (the ids this returned
        the call before), only those, so that a status taken in between has seen the job back in the queue."""
        held = set()
        for line in self.run("squeue", "-h", "-o", "%i|%T|%r", check=False).splitlines():
            jid, state, reason = (line.split("|") + ["", "", ""])[:3]
            if state == "PENDING" and reason == "BeginTime":
                held.add(jid)
                if seen is None or jid in seen:
                    self.run("scontrol", "update", f"JobId={jid}", "StartTime=now", check=False)
        return held

    def stop(self) -> None:
        """Cancel every job, wait (10 s at most) until the queue is empty so that no job step outlives slurmd, then
        stop the daemons."""
        self.run("scancel", "-u", "root", check=False)
        deadline = time.time() + 10
        while time.time() < deadline and self.run("squeue", "-h", check=False).strip():
            time.sleep(0.5)
        for pid_file in reversed(self.pids):
            try:
                os.kill(int(pid_file.read_text().split()[0]), signal.SIGTERM)
            except (OSError, ValueError):
                pass


def start(root: Path) -> tuple[Cluster | None, str]:
    missing = [name for name in DAEMONS if _tool(name) is None]
    if missing:
        return None, f"no SLURM here ({', '.join(missing)} missing: apt-get install slurm-wlm munge)"
    if os.geteuid() != 0:
        return None, "no SLURM here: slurmd needs root"
    host = socket.gethostname().split(".")[0]
    for d in ("state", "spool", "munge"):
        (root / d).mkdir(parents=True, exist_ok=True)
    os.chmod(root, 0o755)
    key = root / "munge" / "munge.key"
    key.write_bytes(os.urandom(1024))
    os.chmod(key, 0o600)
    sock = root / "munge" / "munge.socket"
    c = Cluster(root)
    conf = f"""\
ClusterName=densesusp-test
SlurmctldHost={host}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={sock}
StateSaveLocation={root / 'state'}
SlurmdSpoolDir={root / 'spool'}
SlurmctldPidFile={root / 'slurmctld.pid'}
SlurmdPidFile={root / 'slurmd.pid'}
SlurmctldPort={_free_port()}
SlurmdPort={_free_port()}
SlurmctldLogFile={root / 'slurmctld.log'}
SlurmdLogFile={root / 'slurmd.log'}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobRequeue=1
MinJobAge=600
KillWait=5
NodeName={host} CPUs={os.cpu_count() or 1} RealMemory=1000 State=UNKNOWN
PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP
"""
    (root / "slurm.conf").write_text(conf)
    try:
        subprocess.run([_tool("munged"), f"--socket={sock}", f"--key-file={key}",
                        f"--pid-file={root / 'munge' / 'munged.pid'}", f"--log-file={root / 'munge' / 'munged.log'}",
                        f"--seed-file={root / 'munge' / 'seed'}", "--force"], check=True, capture_output=True,
                       timeout=30)
        c.pids.append(root / "munge" / "munged.pid")
        for daemon in ("slurmctld", "slurmd"):
            subprocess.run([_tool(daemon), "-f", str(root / "slurm.conf")], env=c.env, check=True,
                           capture_output=True, timeout=30)
            c.pids.append(root / f"{daemon}.pid")
        deadline = time.time() + 30
        while time.time() < deadline:
            if "idle" in c.run("sinfo", "-h", "-o", "%T", check=False):
                return c, ""
            time.sleep(0.5)
        raise RuntimeError("the node did not become idle in 30 s")
    except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
        c.stop()
        return None, f"no SLURM here: it did not start ({' '.join(str(exc).split())[:200]})"
