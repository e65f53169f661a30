"""What each point of a sweep directory is doing: ``densesusp sweep DIR --status`` (plain text or ``--json``).

A point's state comes from its files and, for a sweep submitted to SLURM, from the scheduler's queue:

    done     its checkpoint is at the run's end (run.json: end step or strain)
    failed   its job ended with an error (jobs/NAME.failed; the last lines of its run.log say why)
    held     its parent failed or was held (or its preparation failed): it cannot start until that is rerun
    waiting  its job is queued behind a dependency (its parent, or the preparation of its start)
    queued   its job is queued (or requeued after a checkpoint near its time limit)
    running  its job runs (or, local executor, a process holds its run.lock)
    stopped  unfinished with no job in the queue (cancelled, killed, or not yet submitted): rerun the sweep

with the strain reached of its target (from thermo.csv's last row), the last η_r = 1 + η and the job id. The
scheduler is asked once per call (``squeue``); without one, job states are unknown and only the files count.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import schema
from ..engines.base import strain_reached
from ..io.thermo import with_eta_r
from ..rundir import RunDirectory

STATES = ("done", "running", "queued", "waiting", "stopped", "held", "failed")


def last_row(thermo: Path) -> dict:
    """thermo.csv's header and last complete row as floats ({} without a row); reads only the file's tail."""
    try:
        with open(thermo, "rb") as fh:
            header = fh.readline().decode().strip().split(",")
            size = fh.seek(0, os.SEEK_END)
            fh.seek(max(0, size - 65536))
            lines = [x for x in fh.read().decode(errors="replace").splitlines() if x.strip()]
    except OSError:
        return {}
    for line in reversed(lines):
        cells = line.split(",")
        if len(cells) == len(header) and cells != header:
            try:
                return {k: float(v) for k, v in zip(header, cells)}
            except ValueError:
                continue
    return {}


def finished(point_dir: Path) -> bool:
    """Whether the run directory's checkpoint is at its run's end (a run that only needs no more steps)."""
    try:
        rd = RunDirectory(point_dir)
        info = rd.run_info()
        with np.load(rd.checkpoint_path) as data:
            step, strain = int(data["step"]), float(data["strain"])
    except Exception:  # missing or damaged: not finished
        return False
    if info.get("end_step") is not None:
        return step >= int(info["end_step"])
    return info.get("end_strain") is not None and strain_reached(strain, float(info["end_strain"]))


def progress(point_dir: Path, target: float) -> dict:
    """Strain reached (from the run's start) and the last η_r of a run directory."""
    rd = RunDirectory(point_dir)
    row = last_row(rd.thermo_path)
    try:
        start = float(rd.run_info().get("start_strain", 0.0))
    except (OSError, ValueError):
        start = 0.0
    reached = row["strain"] - start if "strain" in row else 0.0
    return {"strain_reached": reached, "target_strain": target,
            "eta_r": float(with_eta_r(row).get("eta_r", float("nan")))}  # an older table's names read too


def last_log_line(point_dir: Path, name: str = schema.RUN_LOG) -> str:
    """The last non-empty line of a point's run.log ("" without one)."""
    try:
        lines = [line.strip() for line in (Path(point_dir) / name).read_text(errors="replace").splitlines()]
    except OSError:
        return ""
    return next((line for line in reversed(lines) if line), "")


def _lock_alive(point_dir: Path) -> bool:
    try:
        pid = int(RunDirectory(point_dir).lock_path.read_text().strip())
        os.kill(pid, 0)
    except (OSError, ValueError):
        return False
    return True


def point_states(out: Path, points, queue: dict[str, tuple[str, str]] | None, jobs: dict[str, str],
                 recorded: dict[str, tuple[str, str]] | None = None) -> list[dict]:
    """One dict per point (name, state, strain reached, target, η_r, job id, error); ``queue``: squeue's
    {job id: (state, reason)}, None when no scheduler answered; ``jobs``: {point or preparation name: job id};
    ``recorded``: {name: (status, error)} of the sweep's summary (a local sweep's failures)."""
    rows, state_of = [], {}
    recorded = recorded or {}
    for p in points:
        d = out / schema.SWEEP_POINTS / p.name
        row = {"point": p.name, **progress(d, p.config.shear.strain), "job_id": jobs.get(p.name, ""), "error": ""}
        job = (queue or {}).get(row["job_id"])
        failed = out / schema.SWEEP_JOBS / f"{p.name}{schema.FAILED_SUFFIX}"
        if finished(d):
            state = "done"
        elif job is not None:
            kind, reason = job
            if kind in ("RUNNING", "COMPLETING", "CONFIGURING", "SIGNALING", "STAGE_OUT"):
                state = "running"
            elif kind == "PENDING" and "Dependency" in reason and "NeverSatisfied" not in reason:
                state = "waiting"
            else:
                state = "queued"
        elif failed.exists():
            state = "failed"
            row["error"] = last_log_line(d) or failed.read_text().strip()
        elif recorded.get(p.name, ("",))[0] == "failed" and not jobs.get(p.name):
            state, row["error"] = "failed", recorded[p.name][1]
        elif p.parent and state_of.get(p.parent) in ("failed", "held"):
            state, row["error"] = "held", f"its parent {p.parent} {state_of[p.parent]}"
        elif not p.parent and (out / schema.SWEEP_JOBS / f"prepare_{p.prepared}{schema.FAILED_SUFFIX}").exists():
            state = "held"
            log = last_log_line(out / schema.SWEEP_PREPARED / p.prepared, schema.PREPARE_LOG)
            row["error"] = f"its preparation failed: {log}"
        elif queue is None and _lock_alive(d):
            state = "running"
        else:
            state = "stopped"
        state_of[p.name] = row["state"] = state
        rows.append(row)
    return rows


def totals(rows: list[dict]) -> dict:
    out = {s: sum(r["state"] == s for r in rows) for s in STATES}
    out["points"] = len(rows)
    out["strain_reached"] = float(sum(min(r["strain_reached"], r["target_strain"]) for r in rows))
    out["strain_target"] = float(sum(r["target_strain"] for r in rows))
    return out


def format_status(out: Path, rows: list[dict]) -> str:
    """The plain-text table of ``--status``."""
    lines = [f"sweep {out}", f"{'point':40s} {'state':8s} {'strain':>17s} {'eta_r':>9s} {'job':>9s}"]
    for r in rows:
        strain = f"{r['strain_reached']:.4g} of {r['target_strain']:.4g}"
        eta = f"{r['eta_r']:.4g}" if np.isfinite(r["eta_r"]) else "-"
        line = f"{r['point']:40s} {r['state']:8s} {strain:>17s} {eta:>9s} {r['job_id'] or '-':>9s}"
        lines.append(line + (f"  {r['error']}" if r["error"] else ""))
    t = totals(rows)
    counts = ", ".join(f"{t[s]} {s}" for s in STATES if t[s])
    lines.append(f"total: {t['points']} points: {counts}; strain {t['strain_reached']:.4g} of "
                 f"{t['strain_target']:.4g}")
    return "\n".join(lines)
