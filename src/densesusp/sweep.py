"""Sweeps: the paper's study as a grid of resumable run directories, with replicas and any parameter axis.

    SWEEP/
      sweep.toml                              resolved config of the whole sweep
      prepared/phi0.54_seed2/prepared.gsd     one amorphous start per volume fraction, seed (and any axis that
                                              changes the start: N, the model's repulsion, [prepare] keys)
      points/phi0.54_rate10_frictionless_seed2/   a run directory per point (densesusp run)
      points/phi0.54_rate10_friction_seed2/       continues the frictionless point with friction switched on
      summary.csv, summary.json               one row per run: seed, axes, Pe, steady η_r ± s.e., ordered fraction
      ensemble.csv, ensemble.json             one row per point: mean and standard error over the seeds

The grid is volume_fractions × rates × friction × every ``sweep.axes`` key × ``sweep.seeds``. Each seed is an
independent replica: its own prepared state (system.seed = the seed) and its own Brownian noise. An axis over a
key that only friction uses (model.friction_coefficient, model.contact_stiffness) multiplies the frictional points
only; they all continue the one frictionless point of their rate. Every point's config is built and validated
before anything is prepared or run. Point names carry an axis as ``_<key><value>`` (``_friction_coefficient0.5``)
and a seed as ``_seed<s>`` (no seed suffix when ``sweep.seeds`` is empty).

Frictionless points run in parallel on the local cores (``sweep.parallel``; ``run.threads = 0`` shares the cores
among the points, a nonzero value is kept); a frictional point starts as soon as its frictionless parent is done.
A point that fails (a bad state, a blow-up, a crash of its process) is isolated: every other point still runs,
its frictional children are held (not started), and summary.csv gives it ``status`` failed (held) with the last line
of its run.log in ``error``; the others have ``status`` done. A sweep that is interrupted picks up where it
stopped: finished points are skipped, unfinished ones resume from their checkpoints, and a prepared state left
empty or unreadable by a kill is prepared again.

The η_r of a run and its steady flag are :func:`densesusp.analysis.steady.steady_viscosity` (the same number as
``densesusp analyze`` and ``report``): false when the transient reaches into the window, the window's halves
disagree, the viscosity is not positive or its error exceeds it (summary column ``steady_reason``). ensemble.csv
averages every measured column over the seeds (:func:`seed_mean`; docs/data_model.md).

Where the points run is an executor's business (src/densesusp/cluster/, docs/cluster.md): this machine
(:mod:`densesusp.cluster.local`, ``run_sweep``) or SLURM, each point one job (``densesusp sweep --executor
slurm``); ``densesusp sweep DIR --status`` says what each point is doing, ``--plan`` what the sweep will cost.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import schema
from .config import RunConfig
from .cluster.status import last_log_line, point_states
from .config_cluster import ClusterConfig
from .config_sizes import key_of
from .errors import ConfigError
from .registry import capabilities, sizes_refusal

logger = logging.getLogger("densesusp")

#: keys only the frictional model reads: an axis over them multiplies frictional points only
FRICTION_ONLY = ("model.friction_coefficient", "model.contact_stiffness")
#: an axis over these does not change the prepared start (the rest of [model], [system], [prepare] may)
NOT_IN_PREPARATION = ("shear.", "run.") + FRICTION_ONLY


@dataclass
class SweepPoint:
    name: str
    volume_fraction: float
    rate: float
    friction: bool
    config: RunConfig
    parent: str | None  # the frictionless point a frictional one continues
    seed: int = 1
    axes: dict = field(default_factory=dict)  # {"section.key": value} of this point
    prepared: str = ""  # the prepared state's directory name under SWEEP/prepared/
    group: str = ""  # the point without its seed: replicas share it (ensemble.csv)

    @property
    def peclet(self) -> float:
        return self.config.peclet


def _fmt(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x).lower() if isinstance(x, bool) else str(x)


def _axis_tag(axes: dict) -> str:
    return "".join(f"_{key.split('.', 1)[1]}{_fmt(value)}" for key, value in axes.items())


def sweep_points(config: RunConfig, threads: int = 1) -> list[SweepPoint]:
    """Every point of the grid, each config built and validated (a bad one raises naming the point)."""
    sw = config.sweep
    phis = sw.volume_fractions or [config.system.volume_fraction]
    seeds = sw.seeds or [config.system.seed]
    seed_tag = (lambda s: f"_seed{s}") if sw.seeds else (lambda s: "")
    axes = sw.grid_axes  # sweep.axes with the rheometer's stresses / frequencies
    keys = list(axes)
    combos = [dict(zip(keys, values)) for values in itertools.product(*(axes[k] for k in keys))]
    run_threads = config.run.threads or threads
    points: dict[str, SweepPoint] = {}
    for seed, phi, combo in itertools.product(seeds, phis, combos):
        general = {k: v for k, v in combo.items() if k not in FRICTION_ONLY}
        prep_axes = {k: v for k, v in combo.items() if not k.startswith(NOT_IN_PREPARATION)}
        prepared = f"phi{_fmt(phi)}{_axis_tag(prep_axes)}{seed_tag(seed)}"
        for k, rate in enumerate(sw.rates):
            strain = sw.strains[k] if sw.strains else config.shear.strain
            base = f"phi{_fmt(phi)}_rate{_fmt(rate)}"
            # a frictional point needs its frictionless parent even when the grid lists friction = [true] only
            with_friction = True in sw.friction and (not sw.friction_rates or rate in sw.friction_rates)
            for friction in [False, True] if with_friction else [False]:
                point_axes = combo if friction else general
                name = f"{base}_{'friction' if friction else 'frictionless'}{_axis_tag(point_axes)}{seed_tag(seed)}"
                if name in points:
                    continue
                over = {"system.volume_fraction": phi, "shear.rate": rate, "system.seed": seed,
                        "shear.strain": sw.friction_strain_at(k) if friction else strain,
                        "model.friction": friction, "run.timestep": sw.timestep(k, friction),
                        "run.steps": 0, "run.threads": run_threads, **point_axes}
                try:
                    cfg = config.replace(over)
                except ConfigError as exc:
                    raise ConfigError(f"sweep point {name}: {exc}") from None
                cfg = dataclasses.replace(cfg, cluster=ClusterConfig())  # where it runs is not part of a point
                parent = f"{base}_frictionless{_axis_tag(general)}{seed_tag(seed)}" if friction else None
                group = name[: len(name) - len(seed_tag(seed))] if sw.seeds else name
                points[name] = SweepPoint(name, phi, rate, friction, cfg, parent, seed, dict(point_axes), prepared,
                                          group)
    return list(points.values())


def prepared_path(out: Path, point: SweepPoint) -> Path:
    return out / schema.SWEEP_PREPARED / point.prepared / schema.PREPARED


def usable_state(path: Path) -> bool:
    """A prepared.gsd that exists and holds a readable frame (a kill during preparation can leave it empty)."""
    if not path.is_file() or path.stat().st_size == 0:
        return False
    try:
        from .io.gsd import read_state

        read_state(path)
    except Exception:  # any unreadable file is prepared again
        return False
    return True


def _run_point(point_config_toml: str, point_dir: str, start: str) -> str:
    """Worker: run (or resume) one point; returns its directory. Top-level so it pickles. A failure is also the
    last line of the point's run.log (``error: ...``), which summary.csv quotes."""
    import tempfile

    from .rundir import RunDirectory
    from .simulation import run

    log_path = Path(point_dir) / schema.RUN_LOG
    Path(point_dir).mkdir(parents=True, exist_ok=True)
    with open(log_path, "a") as log:
        try:
            with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
                fh.write(point_config_toml)
                path = fh.name
            try:
                cfg = RunConfig.load(path)
            finally:
                os.unlink(path)
            run(cfg, point_dir, start if not RunDirectory(point_dir).checkpoint_path.exists() else None,
                progress=False, prepare_log=lambda m: print(m, file=log, flush=True))
        except Exception as exc:
            print(f"error: {error_line(exc)}", file=log, flush=True)
            raise
    return point_dir


def error_line(exc: BaseException) -> str:
    """One line for a point's failure: the message of an expected error, else the exception's type and text."""
    from .errors import DensesuspError

    text = " ".join(str(exc).split())
    return text if isinstance(exc, DensesuspError) and text else f"{type(exc).__name__}: {text}"


def failed_row(point: SweepPoint, status: str, error: str) -> dict:
    """The summary row of a point that did not finish: its identity, ``status`` (failed / held) and why."""
    row = {"point": point.name, "group": point.group, "seed": point.seed, "volume_fraction": point.volume_fraction,
           "rate": point.rate, "peclet": point.peclet, "friction": point.friction, "parent": point.parent,
           "status": status, "error": error}
    row.update(point.axes)
    return row


def run_sweep(config: RunConfig, out_dir: str | Path, parallel: int | None = None, log=logger.info,
              progress: bool = False) -> list[dict]:
    """Run every point of ``config.sweep`` under ``out_dir`` (resumable); returns the summary rows (one per run)
    and writes summary.csv/json and ensemble.csv/json (per point over the seeds).

    Silent by default: messages go to ``log`` (the ``densesusp`` logger, which prints nothing unless the caller
    configures logging); ``progress=True`` shows the points done and the preparation stages on stderr (a bar on a
    terminal, plain lines elsewhere: :class:`densesusp.progress.Progress`)."""
    from .protocol import prepare

    parallel = parallel if parallel is not None else config.sweep.parallel
    if not isinstance(parallel, int) or isinstance(parallel, bool) or parallel < 0:
        raise ConfigError(f"--parallel / sweep.parallel = {parallel!r} is not allowed: an integer >= 0 "
                          "(0: one point per core)")
    engine = capabilities(config.run.engine)
    if engine.ranks:
        parallel = parallel or 1  # MPI ranks inside each point
    workers = parallel or (os.cpu_count() or 1)
    threads = max(1, (os.cpu_count() or 1) // workers) if engine.threads else 1
    points = sweep_points(config, threads)  # every point validated before anything is written or prepared
    for p in points:  # spheres of several sizes: refused up front (where the engine cannot run them), not per point
        if p.config.system.polydisperse:
            refusal = sizes_refusal(p.config.run.engine, p.config.run.integrator, key_of(p.config.system),
                                    friction=p.config.model.friction,
                                    distribution=p.config.system.polydispersity > 0,
                                    brownian=p.config.model.brownian)
            if refusal:
                raise ConfigError(f"sweep point {p.name}: {refusal}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config.write(out / schema.SWEEP_CONFIG)
    preparations = {}
    for p in points:
        if not p.friction:
            preparations.setdefault(p.prepared, p)
    for name, p in preparations.items():
        path = prepared_path(out, p)
        if not usable_state(path):
            log(f"sweep: preparing the amorphous start {name} (phi = {p.volume_fraction}, seed {p.seed})")
            path.unlink(missing_ok=True)
            prepare(p.config, path.parent, log=log, progress=progress)
    from .progress import Progress

    bar = Progress(len(points), 0, progress, "sweep", "point")
    n_done = 0

    def job(p: SweepPoint):
        return p.config.to_toml(), str(out / schema.SWEEP_POINTS / p.name), str(start_of(out, p))

    def finished(name: str, outcome) -> None:
        nonlocal n_done
        n_done += 1
        bar.update(n_done)
        log(f"sweep: point {name} {outcome.status}" + (f": {outcome.error}" if outcome.error else ""))

    # a frictional point starts as soon as its frictionless parent is done (not after all of them); a failed
    # point holds up its own children only
    from .cluster.local import run_tasks

    describe = (lambda name, exc: last_log_line(out / schema.SWEEP_POINTS / name) or error_line(exc))
    outcomes = run_tasks([(p.name, p.parent, job(p)) for p in points], _run_point, workers, describe, finished)
    bar.close()
    rows = summary_rows(out, points, outcomes)
    write_summary(out, rows)
    write_ensemble(out, ensemble([r for r in rows if r.get("status") == "done"]))
    return rows


def start_of(out: Path, point: SweepPoint) -> Path:
    """Where a point starts: its frictionless parent's end state (trajectory.gsd), else its prepared state."""
    if point.parent:
        return out / schema.SWEEP_POINTS / point.parent / schema.TRAJECTORY
    return prepared_path(out, point)


def summary_rows(out: Path, points: list[SweepPoint], outcomes: dict | None = None) -> list[dict]:
    """summary.csv's rows: a finished point's :func:`summarize_point`, the others' :func:`failed_row` (their
    state from ``outcomes`` {name: Outcome} or, without, from their files: cluster/status.py)."""
    if outcomes is None:
        states = point_states(out, points, None, {})
        outcomes = {r["point"]: (r["state"], r["error"]) for r in states}
    else:
        outcomes = {name: (o.status, o.error) for name, o in outcomes.items()}
    rows = []
    for p in points:
        status, error = outcomes[p.name]
        if status == "stopped":
            error = error or "not at its strain and not running: run the sweep's command again to finish it"
        rows.append(summarize_point(out / schema.SWEEP_POINTS / p.name, p) if status == "done" else failed_row(p, status, error))
    return rows


def collect(config: RunConfig, out_dir: str | Path) -> list[dict]:
    """summary.csv/json and ensemble.csv/json of a sweep directory from its points' files (the SLURM executor's
    last job, ``densesusp sweep DIR --collect``)."""
    out = Path(out_dir)
    threads = config.cluster.cpus
    rows = summary_rows(out, sweep_points(config.replace({"run.threads": threads}), threads))
    write_summary(out, rows)
    write_ensemble(out, ensemble([r for r in rows if r.get("status") == "done"]))
    return rows


def summarize_point(point_dir: Path, point: SweepPoint | None = None, window: float | None = None) -> dict:
    """One run: seed, axes, Pe, the steady η_r of :func:`~densesusp.analysis.steady.steady_viscosity` (mean, block
    standard error, std of the samples, the non-Brownian estimate and the verdict; its window the one rule of
    :func:`~densesusp.analysis.rheology.steady_window`), the rheometer's columns and the ordered fraction of the
    last frame."""
    from .analysis.bond_order import LayerBondOrder
    from .analysis.rheology import STRAIN_WINDOW, with_nonbrownian_viscosity
    from .analysis.steady import steady_viscosity
    from .rundir import RunDirectory

    rd = RunDirectory(point_dir)
    cfg = rd.config()
    info = rd.run_info()
    t = with_nonbrownian_viscosity(rd.thermo())
    strain = t["strain"]
    start_strain = float(info.get("start_strain", 0.0))
    window = window if window is not None else STRAIN_WINDOW
    sv = steady_viscosity(t, start_strain, window)
    stats = sv["stats"]
    nan = {"mean": float("nan"), "sem": float("nan"), "std": float("nan")}
    ordered = float("nan")
    frames = list(rd.frames(-1, None))
    if frames:
        ordered = LayerBondOrder().compute(frames[-1]).ordered_fraction
    row = {
        "point": point_dir.name, "group": point.group if point else point_dir.name,
        "seed": cfg.system.seed, "volume_fraction": cfg.system.volume_fraction, "rate": cfg.shear.rate,
        "peclet": cfg.peclet, "friction": cfg.model.friction, "parent": point.parent if point else None,
        "status": "done", "error": "",
    }
    row.update(point.axes if point else {})
    eta = stats.get("eta_r", nan)
    row.update({
        "timestep": cfg.run.timestep, "target_strain": cfg.shear.strain,
        "strain_reached": float(strain[-1] - start_strain) if len(strain) else 0.0, "window": sv["window"],
        "eta_r_mean": eta["mean"], "eta_r_sem": eta["sem"], "eta_r_std": eta["std"],
        "ordered_fraction": ordered, "steady": sv["steady"], "steady_reason": sv["steady_reason"],
        "drift_z": sv["drift_z"], "temperature": stats.get("temperature", nan)["mean"],
        "pressure": stats.get("pressure", nan)["mean"],
    })
    if "eta_r_nonbrownian" in stats:  # the same mean without the zero-mean Brownian virial: smaller errors
        row["eta_r_nonbrownian_mean"] = stats["eta_r_nonbrownian"]["mean"]
        row["eta_r_nonbrownian_sem"] = stats["eta_r_nonbrownian"]["sem"]
    from .analysis.rheometer import rheometer_row  # N1, N2, Π; the stress-controlled rate; G', G''

    row.update(rheometer_row(point_dir, window))
    if "max_overlap" in t:
        from .analysis.rheology import steady_window

        sel = steady_window(strain, start_strain, window)
        row["max_overlap"] = float(np.nanmax(t["max_overlap"][sel])) if sel.any() else float("nan")
        row["mean_overlap"] = float(np.nanmean(t["mean_overlap"][sel])) if sel.any() else float("nan")
    return row


#: summary columns that are the point's parameters (the same for every seed; copied into ensemble.csv)
PARAMETERS = ("volume_fraction", "rate", "peclet", "friction", "timestep", "target_strain")
#: summary columns that name a run, not a measurement
NAMES = ("point", "group", "seed", "parent", "steady", "steady_reason")


def _finite(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) and math.isfinite(x)


def seed_mean(values, errors=None) -> tuple[float, float]:
    """Mean over the seeds and its standard error (docs/data_model.md, "ensemble.csv"):

        x̄ = Σ x_i / n,    SE² = s²/n + Σ σ_i² / n²

    s the sample standard deviation of the seeds' x_i (ddof = 1; its term is 0 for one seed), σ_i each run's own
    (block) standard error (a NaN or missing σ_i counts 0; no σ at all and one seed: NaN). Seeds whose value is not
    finite are left out."""
    errors = list(errors) if errors is not None else [math.nan] * len(values)
    pairs = [(float(x), float(e) if _finite(e) else math.nan) for x, e in zip(values, errors) if _finite(x)]
    n = len(pairs)
    if n == 0:
        return math.nan, math.nan
    x = np.array([p[0] for p in pairs])
    sig = np.array([p[1] for p in pairs])
    spread = float(x.var(ddof=1)) / n if n > 1 else 0.0
    own = float(np.nansum(sig**2)) / n**2 if np.isfinite(sig).any() else math.nan
    if n == 1 and not math.isfinite(own):
        return float(x[0]), math.nan
    return float(x.mean()), math.sqrt(spread + (own if math.isfinite(own) else 0.0))


def _strip_seed(name, seed) -> str | None:
    tag = f"_seed{seed}"
    return None if name is None else name[: -len(tag)] if name.endswith(tag) else name


def ensemble(rows: list[dict]) -> list[dict]:
    """Per point (rows sharing ``group``): every measured column of summary.csv as ``<name>_mean`` and
    ``<name>_sem`` over the seeds (:func:`seed_mean`: a column ``X_mean`` with its run error ``X_sem`` keeps both
    in the error; a column without a run error, e.g. ``ordered_fraction``, has only the seeds' spread); the point's
    parameters; ``n_seeds``, ``seeds``; ``steady`` only when every seed's run is steady (``steady_reason`` names
    the seeds that are not)."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["group"], []).append(r)
    out = []
    for name, rs in groups.items():
        first = rs[0]
        keys = list(first)
        for r in rs[1:]:
            keys += [k for k in r if k not in keys]
        e = {"point": name}
        e.update({k: first.get(k) for k in keys if k in PARAMETERS or "." in k})  # parameters and axis keys
        e["parent"] = _strip_seed(first.get("parent"), first.get("seed"))
        e["series"] = ("friction" if first["friction"] else "frictionless") + "".join(
            f", {k.split('.', 1)[1]} = {_fmt(first[k])}" for k in first if "." in k)
        if len({r["volume_fraction"] for r in rows}) > 1:
            e["series"] += f", φ = {first['volume_fraction']:g}"
        e["n_seeds"] = len(rs)
        e["seeds"] = " ".join(str(r["seed"]) for r in rs)
        e["steady"] = all(bool(r["steady"]) for r in rs)
        e["steady_reason"] = "; ".join(f"seed {r['seed']}: {r.get('steady_reason', '')}" for r in rs
                                       if not r["steady"])
        for k in keys:
            if k in PARAMETERS or k in NAMES or "." in k or k.endswith("_sem"):
                continue
            values = [r.get(k) for r in rs]
            if any(isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
                   for v in values if v is not None):
                continue  # text or a flag, not a measurement
            base = k[: -len("_mean")] if k.endswith("_mean") else k
            errors = [r.get(f"{base}_sem") for r in rs] if k.endswith("_mean") else None
            e[f"{base}_mean"], e[f"{base}_sem"] = seed_mean(values, errors)
        out.append(e)
    return out


def _write_rows(out: Path, csv_name: str, json_name: str, rows: list[dict]) -> None:
    import csv

    if not rows:
        return
    keys = list(rows[0].keys())
    for r in rows[1:]:
        keys += [k for k in r if k not in keys]
    with open(out / csv_name, "w", newline="") as fh:
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        w.writerows(rows)
    (out / json_name).write_text(json.dumps(rows, indent=2, default=float))


def write_summary(out: Path, rows: list[dict]) -> None:
    """summary.csv and summary.json: one row per run."""
    _write_rows(out, schema.SUMMARY_CSV, schema.SUMMARY, rows)


def write_ensemble(out: Path, rows: list[dict]) -> None:
    """ensemble.csv and ensemble.json: one row per point, mean ± standard error over the seeds."""
    _write_rows(out, schema.ENSEMBLE_CSV, schema.ENSEMBLE, rows)
