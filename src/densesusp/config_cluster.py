"""The ``[cluster]`` table: how each point of a sweep runs as a scheduler job (``densesusp sweep --executor slurm``,
src/densesusp/cluster/slurm.py, docs/cluster.md).

    [cluster]
    partition = "compute"        # sbatch --partition ("": the cluster's default)
    account = "proj123"          # sbatch --account ("": none)
    time_limit = "24:00:00"      # per job: [D-]HH:MM:SS, MM:SS or minutes; a point longer than this checkpoints
                                 # and comes back (requeued) until it reaches its strain
    cpus = 32                    # per point: sbatch --cpus-per-task and the point's run.threads
    memory = "16G"               # per point: sbatch --mem ("": the cluster's default)
    signal_lead = 300            # seconds before the time limit the job is told to checkpoint and stop
    max_returns = 50             # requeues a point may take before it counts as failed
    directives = ["--qos=long"]  # more sbatch options, one per line
    setup = ["module load python/3.11", "source ~/venvs/densesusp/bin/activate"]  # shell lines before the run
    command = ""                 # how a job calls densesusp ("": this interpreter, python -m densesusp.cli)
    launcher = "srun --mpi=pmi2" # the MPI launcher of a LAMMPS point with run.ranks > 1 (one task per rank)

Nothing here changes a point's physics: a point's run directory is the same under every executor.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from .errors import ConfigError

_TIME = re.compile(r"^(?:(\d+)-)?(\d+)(?::(\d+))?(?::(\d+))?$")
_MEMORY = re.compile(r"^\d+[KMGT]?$")


def time_limit_seconds(text: str) -> int | None:
    """Seconds of a SLURM time limit ("MM", "MM:SS", "HH:MM:SS", "D-HH", "D-HH:MM", "D-HH:MM:SS"); None if
    malformed."""
    m = _TIME.match(text.strip()) if isinstance(text, str) else None
    if not m:
        return None
    days, a, b, c = m.groups()
    nums = [int(x) for x in (a, b, c) if x is not None]
    if days is not None:  # D-HH[:MM[:SS]]
        h, mnt, s = (nums + [0, 0])[:3]
        return ((int(days) * 24 + h) * 60 + mnt) * 60 + s
    if len(nums) == 1:
        return nums[0] * 60  # minutes
    if len(nums) == 2:
        return nums[0] * 60 + nums[1]  # MM:SS
    return (nums[0] * 60 + nums[1]) * 60 + nums[2]


def _check(name: str, value, ok: bool, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"cluster.{name} = {value!r} is not allowed: {allowed}")


@dataclass(frozen=True)
class ClusterConfig:
    partition: str = ""
    account: str = ""
    time_limit: str = "24:00:00"
    cpus: int = 1
    memory: str = ""
    signal_lead: int = 300
    max_returns: int = 50
    directives: list[str] = field(default_factory=list)
    setup: list[str] = field(default_factory=list)
    command: str = ""
    launcher: str = "srun --mpi=pmi2"

    @property
    def time_limit_s(self) -> int:
        return time_limit_seconds(self.time_limit) or 0

    def validate(self) -> None:
        safe = re.compile(r"^[A-Za-z0-9_.,:+-]*$")
        for name in ("partition", "account"):
            v = getattr(self, name)
            _check(name, v, bool(safe.match(v)), "a scheduler name (letters, digits, _ . , : + -) or \"\"")
        seconds = time_limit_seconds(self.time_limit)
        _check("time_limit", self.time_limit, seconds is not None and seconds >= 60,
               "a SLURM time of at least a minute: minutes, MM:SS, HH:MM:SS or D-HH:MM:SS (e.g. \"24:00:00\")")
        _check("cpus", self.cpus, isinstance(self.cpus, int) and 1 <= self.cpus <= 4096,
               "an integer in [1, 4096] (cores per point: sbatch --cpus-per-task, the point's run.threads)")
        _check("memory", self.memory, self.memory == "" or bool(_MEMORY.match(self.memory)),
               "\"\" or a SLURM size such as \"4000\" (MB), \"16G\"")
        _check("signal_lead", self.signal_lead, isinstance(self.signal_lead, int)
               and 10 <= self.signal_lead < (seconds or 0), f"an integer number of seconds >= 10 and below "
               f"cluster.time_limit ({seconds} s): the warning before the limit, for the checkpoint")
        _check("max_returns", self.max_returns, isinstance(self.max_returns, int) and self.max_returns >= 0,
               "an integer >= 0 (times a point may be requeued)")
        for k, line in enumerate(self.directives):
            _check(f"directives[{k}]", line, line.startswith("--") and "\n" not in line,
                   "an sbatch option starting with -- (one per entry, e.g. \"--qos=long\")")
        for k, line in enumerate(self.setup):
            _check(f"setup[{k}]", line, "\n" not in line, "one shell line per entry")
        _check("launcher", self.launcher, "\n" not in self.launcher and bool(self.launcher.split()),
               "an MPI launcher of the scheduler, e.g. \"srun --mpi=pmi2\" (LAMMPS points with run.ranks > 1)")
        _check("command", self.command, "\n" not in self.command,
               "one shell command that runs densesusp (\"\": this interpreter's python -m densesusp.cli)")
