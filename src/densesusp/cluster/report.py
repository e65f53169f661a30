"""``densesusp sweep DIR --status``: the table (or JSON) of :mod:`.status` for a sweep directory, asking SLURM for
its jobs when the sweep has any."""

from __future__ import annotations

import json
from pathlib import Path

from .. import schema
from ..config import RunConfig
from ..rundir import RunDirectory


def status_rows(config: RunConfig, out: Path) -> list[dict]:
    from ..sweep import sweep_points
    from .slurm import job_ids, queue
    from .status import point_states

    cpus = config.cluster.cpus
    points = sweep_points(config.replace({"run.threads": cpus}), cpus)
    jobs = job_ids(out)
    recorded = {}
    try:
        recorded = {r["point"]: (r.get("status", "done"), r.get("error", ""))
                    for r in RunDirectory(out).summary()}
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return point_states(out, points, queue() if jobs else None, jobs, recorded)


def preparation_rows(config: RunConfig, out: Path) -> list[dict]:
    """One dict per amorphous start of the sweep: name, state (done, running, queued, failed, stopped), job id."""
    from ..sweep import prepared_path, sweep_points, usable_state
    from .slurm import job_ids, queue

    jobs = job_ids(out)
    q = (queue() if jobs else None) or {}
    rows, seen = [], set()
    for p in sweep_points(config.replace({"run.threads": config.cluster.cpus}), config.cluster.cpus):
        if p.friction or p.prepared in seen:
            continue
        seen.add(p.prepared)
        jid = jobs.get(f"prepare_{p.prepared}", "")
        if usable_state(prepared_path(out, p)):
            state = "done"
        elif jid in q:
            state = "running" if q[jid][0] == "RUNNING" else "queued"
        elif (out / schema.SWEEP_JOBS / f"prepare_{p.prepared}{schema.FAILED_SUFFIX}").exists():
            state = "failed"
        else:
            state = "stopped"
        rows.append({"preparation": p.prepared, "state": state, "job_id": jid})
    return rows


def print_status(config: RunConfig, out: Path, as_json: bool = False) -> int:
    from .status import format_status, totals

    rows = status_rows(config, out)
    preps = preparation_rows(config, out)
    if as_json:  # NaN (no sample yet) as null: strict JSON
        clean = [{k: (None if isinstance(v, float) and v != v else v) for k, v in r.items()} for r in rows]
        print(json.dumps({"sweep": str(out), "preparations": preps, "points": clean, "totals": totals(rows)},
                         indent=2))
    else:
        print(format_status(out, rows))
        print("preparations: " + "; ".join(f"{r['preparation']} {r['state']}" + (f" (job {r['job_id']})" if
                                            r["job_id"] else "") for r in preps))
    return 0
