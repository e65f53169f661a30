"""A run directory: its paths, the lock that lets one process at a time run in it, and what it stores.

Layout (docs/data_model.md; names in :mod:`densesusp.schema`): ``config.toml`` (the resolved configuration the run
uses), ``run.json`` (start and end step or strain, engine, where the start state came from), ``thermo.csv``,
``trajectory.gsd``, ``checkpoint.npz``, and while a process runs in it ``run.lock``.

The lock is an advisory ``flock`` on ``run.lock``, which holds the owner's PID: a second process is refused
(naming that PID) instead of interleaving frames into the same trajectory. The kernel drops the flock when its
owner dies (kill -9 included), so a lock file left behind by a dead process is stale and is taken over, with a
note naming the dead PID. A run that holds the directory's checkpoint and run info is *resumable*: what a rerun may
change is decided by :func:`config_differences` (in :mod:`densesusp.simulation`).

:class:`RunDirectory` is the one reader of these files too: ``config()``, ``thermo()``, ``frames()``,
``summary()``, ``run_info()``, and the paths of a sweep directory (``sweep.toml``, ``points/<point>/``,
``summary.json``, ``ensemble.json``, ``prepared/<start>/``, ``jobs/``). No other module spells a file name
(tests/test_architecture.py checks it).
"""

from __future__ import annotations

import errno
import json
import os
from contextlib import contextmanager
from pathlib import Path

from . import schema
from .atomic import temporary
from .config import RunConfig
from .errors import ConfigError, RunDirectoryError

try:
    import fcntl
except ImportError:  # Windows: no flock; the lock file is then only informative
    fcntl = None


def with_filename(exc: OSError, path: Path) -> OSError:
    """The OS error of a write (a full disk reports none) with the path it was writing, for a one-line message."""
    if exc.filename is not None:
        return exc
    return type(exc)(exc.errno, exc.strerror or str(exc), str(path))


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class RunDirectory:
    """Paths of one run directory, its lock, and its stored configuration and run info."""

    def __init__(self, path: str | Path, what: str = "run directory"):
        if str(path) == "":
            raise RunDirectoryError(f"{what} '' is not allowed: give a directory path for --out (use . for the "
                                    "current directory)")
        try:
            self.path = Path(path).resolve()  # absolute: an engine may change directory while it runs
        except (RuntimeError, OSError) as exc:  # a symlink loop (RuntimeError before Python 3.13, ELOOP after)
            raise RunDirectoryError(f"{what} {str(path)!r} cannot be resolved ({exc}): a symbolic link loop? give "
                                    "another --out") from None
        self.what = what
        self._lock_fd: int | None = None
        self.recovered_pid: int | None = None  # the dead owner of a stale lock taken over by :meth:`acquire`

    # ------------------------------------------------------------------ paths
    def file(self, name: str) -> Path:
        return self.path / name

    @property
    def config_path(self) -> Path:
        return self.file(schema.CONFIG)

    @property
    def runinfo_path(self) -> Path:
        return self.file(schema.RUNINFO)

    @property
    def checkpoint_path(self) -> Path:
        return self.file(schema.CHECKPOINT)

    @property
    def thermo_path(self) -> Path:
        return self.file(schema.THERMO)

    @property
    def trajectory_path(self) -> Path:
        return self.file(schema.TRAJECTORY)

    @property
    def lock_path(self) -> Path:
        return self.file(schema.LOCK)

    @property
    def prepared_path(self) -> Path:
        return self.file(schema.PREPARED)

    @property
    def prepare_report_path(self) -> Path:
        return self.file(schema.PREPARE_REPORT)

    @property
    def log_path(self) -> Path:
        return self.file(schema.RUN_LOG)

    @property
    def analysis_path(self) -> Path:
        """Where ``densesusp analyze`` writes by default (its summary.json, tables and arrays)."""
        return self.file(schema.ANALYSIS)

    @property
    def analysis_summary_path(self) -> Path:
        return self.analysis_path / schema.SUMMARY

    # a sweep directory: its configuration, one run directory per point, its summary and ensemble tables
    @property
    def sweep_config_path(self) -> Path:
        return self.file(schema.SWEEP_CONFIG)

    @property
    def points_path(self) -> Path:
        return self.file(schema.SWEEP_POINTS)

    @property
    def jobs_path(self) -> Path:
        return self.file(schema.SWEEP_JOBS)

    @property
    def summary_path(self) -> Path:
        return self.file(schema.SUMMARY)

    @property
    def summary_csv_path(self) -> Path:
        return self.file(schema.SUMMARY_CSV)

    @property
    def ensemble_path(self) -> Path:
        return self.file(schema.ENSEMBLE)

    @property
    def report_path(self) -> Path:
        return self.file(schema.REPORT)

    def point(self, name: str) -> "RunDirectory":
        """The run directory of one point of a sweep directory."""
        return RunDirectory(self.points_path / name, f"sweep point {name!r}")

    def preparation(self, name: str) -> "RunDirectory":
        """The directory of one amorphous start of a sweep directory (its prepared.gsd, prepare.log)."""
        return RunDirectory(self.file(schema.SWEEP_PREPARED) / name, f"sweep preparation {name!r}")

    def failed_mark(self, name: str) -> Path:
        """jobs/<name>.failed of a SLURM sweep: the mark a failed job leaves."""
        return self.jobs_path / f"{name}{schema.FAILED_SUFFIX}"

    def is_sweep(self) -> bool:
        """A finished or started sweep: sweep.toml or summary.json, and points/."""
        return (self.sweep_config_path.exists() or self.summary_path.exists()) and self.points_path.is_dir()

    def create(self) -> "RunDirectory":
        """Make the directory (and its parents); an existing file in the way is a RunDirectoryError."""
        for parent in (self.path, *self.path.parents):
            if parent.exists():
                if not parent.is_dir():
                    where = "is" if parent == self.path else f"is under {str(parent)!r}, which is"
                    raise RunDirectoryError(f"{self.what} {str(self.path)!r} {where} a file, not a directory: give "
                                            "a directory path for --out")
                break
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunDirectoryError(f"{self.what} {str(self.path)!r} cannot be created: {exc.strerror or exc}; give "
                                    "a writable --out") from exc
        return self

    # ------------------------------------------------------------------ what the directory holds
    def kind(self) -> str | None:
        """What the directory already holds: ``"sweep"`` (sweep.toml or points/), ``"run"`` (run.json,
        checkpoint.npz or thermo.csv), ``"prepare"`` (prepared.gsd alone, unless prepare.json says it failed the
        amorphous check: that one may be prepared again), or None (new or empty)."""
        p = self.path
        if (p / schema.SWEEP_CONFIG).exists() or (p / schema.SWEEP_POINTS).is_dir():
            return "sweep"
        if any((p / name).exists() for name in (schema.RUNINFO, schema.CHECKPOINT, schema.THERMO)):
            return "run"
        if (p / schema.PREPARED).exists():
            try:  # a preparation that failed its amorphous check may be redone in place
                if json.loads((p / schema.PREPARE_REPORT).read_text()).get("amorphous") is False:
                    return None
            except (OSError, ValueError, AttributeError):
                pass
            return "prepare"
        return None

    def refuse_kind(self, *refused: str) -> "RunDirectory":
        """A RunDirectoryError when the directory holds one of ``refused`` (a sweep, a run, a prepared state)."""
        held = self.kind()
        if held in refused:
            holds = {"sweep": f"a sweep ({schema.SWEEP_CONFIG}, {schema.SWEEP_POINTS}/)",
                     "run": f"a run ({schema.RUNINFO}, {schema.CHECKPOINT}, {schema.THERMO})",
                     "prepare": f"a prepared state ({schema.PREPARED}; run from it with --from "
                                f"{str(self.path / schema.PREPARED)!r})"}[held]
            raise RunDirectoryError(f"{self.what} {str(self.path)!r} already holds {holds}: it is not replaced; "
                                    "give another --out")
        return self

    def check_no_links(self) -> None:
        """Refuse a run file that is a symbolic link: writing it would write the file it names."""
        for name in schema.RUN_FILES:
            path = self.file(name)
            if path.is_symlink():
                raise RunDirectoryError(f"{self.what} {str(self.path)!r}: {name} is a symbolic link (to "
                                        f"{os.readlink(path)!r}); densesusp does not write through links: remove it "
                                        "or give another --out")

    # ------------------------------------------------------------------ stored run
    def has_run(self) -> bool:
        """Whether the directory holds a resumable run (a checkpoint and its run info)."""
        return self.checkpoint_path.exists() and self.runinfo_path.exists()

    def stored_config(self) -> RunConfig | None:
        if not self.config_path.exists():
            return None
        try:
            return RunConfig.load(self.config_path)
        except ConfigError as exc:
            raise RunDirectoryError(f"{self.what} {str(self.path)!r}: its {schema.CONFIG} cannot be used ({exc}); "
                                    "give another --out") from exc

    # ------------------------------------------------------------------ readers (the one place that parses the files)
    def config(self) -> RunConfig:
        """The run's resolved configuration (config.toml); a ConfigError when it does not load."""
        return RunConfig.load(self.config_path)

    def sweep_config(self) -> RunConfig:
        """A sweep directory's configuration (sweep.toml)."""
        return RunConfig.load(self.sweep_config_path)

    def thermo(self) -> dict:
        """thermo.csv as {column: array} (:func:`densesusp.io.thermo.read_thermo`: complete rows only)."""
        from .io.thermo import read_thermo

        return read_thermo(self.thermo_path)

    def frames(self, start: int = 0, stop: int | None = None, stride: int = 1, *, validate: bool = True):
        """The trajectory's frames (:func:`densesusp.analysis.frame.read_frames`: negative indices count from the
        end; an InputError when there is no trajectory)."""
        from .analysis.frame import read_frames

        return read_frames(self.trajectory_path, start, stop, stride, validate=validate)

    def summary(self):
        """summary.json: a sweep's rows (a list), or for a run directory its analysis summary (analysis/summary.json,
        a dict); None when the directory holds neither."""
        for path in (self.summary_path, self.analysis_summary_path):
            if path.is_file():
                return json.loads(path.read_text())
        return None

    def ensemble(self) -> list[dict] | None:
        """ensemble.json of a sweep directory (None without one)."""
        return json.loads(self.ensemble_path.read_text()) if self.ensemble_path.exists() else None

    def run_info(self) -> dict:
        """run.json (start/end step or strain, engine, start state) as written, unchecked."""
        return json.loads(self.runinfo_path.read_text())

    def runinfo(self) -> dict:
        """run.json of a resumable run, checked: a RunDirectoryError naming the directory when it is damaged."""
        try:
            info = json.loads(self.runinfo_path.read_text())
            int(info["start_step"])
            return info
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise RunDirectoryError(f"{self.what} {str(self.path)!r}: {schema.RUNINFO} is damaged ({exc}); "
                                    "give another --out") from exc

    def write_runinfo(self, info: dict) -> None:
        self._replace(self.runinfo_path, json.dumps(info, indent=2))

    def write_config(self, config: RunConfig) -> None:
        self._replace(self.config_path, config.to_toml())

    def _replace(self, path: Path, text: str) -> None:
        """Write ``path`` atomically (temporary file, rename)."""
        tmp = temporary(path)
        try:
            with open(tmp, "x") as fh:
                fh.write(text)
            tmp.replace(path)
        except OSError as exc:  # a full disk: no half-written .tmp left behind
            tmp.unlink(missing_ok=True)
            raise with_filename(exc, path) from None

    # ------------------------------------------------------------------ lock
    def acquire(self) -> "RunDirectory":
        """Take the directory's lock or raise RunDirectoryError naming the process that holds it."""
        if fcntl is None:
            return self
        while True:
            try:  # O_NOFOLLOW: a run.lock that is a symbolic link is refused, its target never written
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
            except OSError as exc:
                if exc.errno != errno.ELOOP:
                    raise with_filename(exc, self.lock_path) from None
                raise RunDirectoryError(f"{self.what} {str(self.path)!r}: {schema.LOCK} is a symbolic link (to "
                                        f"{os.readlink(self.lock_path)!r}); densesusp does not write through links: "
                                        "remove it or give another --out") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise
                owner = self._read_pid()
                who = f"process {owner}" if owner else "another process"
                raise RunDirectoryError(f"{self.what} {str(self.path)!r} is busy: {who} is running in it (lock "
                                        f"{schema.LOCK}); wait for it to finish, or give another --out") from None
            try:  # the file may have been unlinked by its previous owner between our open and flock: retry
                same = os.fstat(fd).st_ino == os.stat(self.lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        previous = self._read_pid()
        if previous and previous != os.getpid() and not _pid_alive(previous):
            self.recovered_pid = previous
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError:
            os.close(fd)
            raise
        self._lock_fd = fd
        try:
            self.check_no_links()
        except RunDirectoryError:
            self.release()
            raise
        return self

    def release(self) -> None:
        if self._lock_fd is None:
            return
        try:
            self.lock_path.unlink()
        except FileNotFoundError:
            pass
        finally:
            os.close(self._lock_fd)  # drops the flock
            self._lock_fd = None

    @contextmanager
    def locked(self):
        self.acquire()
        try:
            yield self
        finally:
            self.release()

    def _read_pid(self) -> int | None:
        try:
            text = self.lock_path.read_text().strip()
            return int(text) if text else None
        except (OSError, ValueError):
            return None
