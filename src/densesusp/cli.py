"""Command-line interface: ``densesusp run | prepare | sweep | analyze | report | plot``.

Every command takes a TOML config (see ``examples/``); every key is optional and defaults to the paper's model.

One error path (:func:`main`): every expected failure — a bad value, file or flag, a busy, unwritable or full
output directory — exits nonzero with one line on stderr naming what is wrong and what to do (the
:class:`~densesusp.errors.DensesuspError` message, or the OS error with its path). Anything else is a bug: its
traceback is printed, followed by a line saying so. Inputs are checked before expensive work. Heavy modules
(numpy, numba, freud, matplotlib) are imported by the command that needs them, so ``--help`` is fast.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import warnings
from pathlib import Path

from . import __version__, schema
from .config import ConfigError, RunConfig
from .config_toml import apply_overrides
from .errors import DensesuspError, InputError, RunInterrupted, SimulationUnstable
from .registry import capabilities, engine_names

EXIT_ERROR, EXIT_UNSTABLE, EXIT_OS, EXIT_BUG = 2, 3, 4, 70

EPILOG = """\
examples:
  densesusp run examples/quick.toml --out runs/quick        # prepare an amorphous state, then shear it
  densesusp run examples/quick.toml --out runs/quick        # again: resumes from the last checkpoint
  densesusp run examples/quick.toml --out runs/r1 --from runs/quick/trajectory.gsd --set shear.rate=1.0
  densesusp prepare examples/quick.toml --out runs/prep     # lattice -> melt -> quench -> amorphous check
  densesusp plot runs/quick                                  # viscosity against strain (PNG)
  densesusp analyze runs/quick --out runs/quick/analysis     # every observable of the paper
  densesusp report runs/quick                                # the answer, figures, 3D view: report.html
  densesusp view runs/quick --frame -1                       # the interactive 3D view alone: view.html
  densesusp sweep examples/sweep.toml --out runs/sweep       # rates x phi x friction, resumable
  densesusp sweep examples/paper_study.toml --plan           # the study's core-hours, nothing run
  densesusp sweep examples/paper_study.toml --out runs/paper --executor slurm   # one job per point
  densesusp sweep runs/paper --status                        # per point: state, strain, eta_r, job
  densesusp run examples/implicit.toml --out runs/order      # implicit integrator (adaptive dt): rate 10, strain 60

integrators (run.integrator): "verlet" (default, dt = 2e-5 at rate 10 or with friction) or "implicit" (pair drag
implicit, adaptive dt up to run.implicit.dt_max; 6-9x faster at rate 10; with friction below rate 10 only with
[run.implicit] drift = "midpoint" and dt_max <= 1e-3: 4-5x). Which when: docs/implicit.md.

threads (native engine): run.threads is the most it uses (0: the cores this process may run on); with
run.adapt_threads = true (default) the run times its steps and uses fewer while fewer are faster (a busy
neighbour makes two threads several times slower than one); false: always run.threads. docs/performance.md.

units: d = m = kT = 1, eta0 = 1 (time unit tau = sqrt(m d^2/kT)); flow x, gradient z; Pe = (3/4) pi rate.
outputs: config.toml (resolved), thermo.csv (pandas.read_csv), trajectory.gsd (OVITO, freud), checkpoint.npz.
"""


def _out_path(text: str) -> Path:
    """An --out value: an empty one (``--out ""``) would silently mean the current directory."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: give a directory path (. for the current one)")
    return Path(text)


def _parse_set(items: list[str]) -> dict:
    import tomllib

    out = {}
    for item in items or []:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(f"--set {item!r}: expected SECTION.KEY=VALUE, e.g. shear.rate=1.0")
        key, value = item.split("=", 1)
        try:
            out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value
    return out


def _load(args) -> RunConfig:
    overrides = _parse_set(args.set)
    if getattr(args, "engine", None):
        if args.engine not in engine_names():
            raise ConfigError(f"--engine {args.engine!r} is not allowed: one of {engine_names()} (more by a plug-in, "
                              "docs/architecture.md)")
        overrides["run.engine"] = args.engine
    stored = Path(args.out) / schema.CONFIG if getattr(args, "out", None) is not None else None
    if args.config is None and args.command == "run" and stored.is_file():  # a rerun: the directory's own config
        return RunConfig.load(stored, overrides)
    if args.config is None:  # the paper's defaults
        return RunConfig.from_dict(apply_overrides({}, overrides))
    return RunConfig.load(args.config, overrides)


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _announce(cfg: RunConfig) -> None:
    """The header of a run, the config's warnings, and the one-time compile note (after every check passed)."""
    sh = cfg.shear
    shear = {"stress": f"stress control at sigma_xz = {sh.stress:g} from rate {sh.rate:g}, strain {sh.strain}",
             "oscillatory": f"oscillatory gamma0 = {sh.strain_amplitude:g}, omega = {sh.frequency:g}"}.get(
        sh.mode, f"rate = {sh.rate} (Pe = {cfg.peclet:.3g}), strain {sh.strain}")
    _log(f"densesusp {__version__}: N = {cfg.system.n_particles}, phi = {cfg.system.volume_fraction:.6g}, "
         f"{shear}, dt = {cfg.run.timestep}, "
         + ("steps until the strain" if cfg.ends_by_strain else f"{cfg.n_steps} steps")
         + f", integrator {cfg.run.integrator}, engine {cfg.run.engine}")
    for line in cfg.warnings():
        _log(line)
    _compile_note(cfg)


def _compile_note(cfg: RunConfig) -> None:
    """Say so before numba compiles the native kernels (about a minute, once per installation)."""
    if capabilities(cfg.run.engine).compiles and not _kernels_cached():
        _log("compiling kernels (first run only, about a minute)")


def _kernels_cached() -> bool:
    """Whether numba's cache holds the native engine's compiled kernels: index files (``module.function-*.nbi``)
    exist and each is newer than its module's source (numba recompiles a kernel whose source changed)."""
    root = Path(__file__).parent / "engines" / "native"
    cache_dir = os.environ.get("NUMBA_CACHE_DIR")
    index = list(Path(cache_dir).rglob("*.nbi") if cache_dir else root.rglob("*.nbi"))
    sources = {p.stem: p for p in root.rglob("*.py")}
    for entry in index:
        source = sources.get(entry.name.split(".", 1)[0])
        if source is not None and entry.stat().st_mtime < source.stat().st_mtime:
            return False
    return any(entry.name.split(".", 1)[0] in sources for entry in index)


def cmd_run(args) -> int:
    from .simulation import run

    cfg = _load(args)
    state = run(cfg, args.out, args.from_state, progress=not args.quiet, prepare_log=_log, announce=_announce)
    _log(f"done: step {state.step}, strain {state.strain:.4g}; outputs in {args.out}")
    if args.plot:
        from .plots.rheology import plot_viscosity_vs_strain

        _log(f"plot: {plot_viscosity_vs_strain(args.out)}")
    return 0


def cmd_prepare(args) -> int:
    from .protocol import prepare
    from .rundir import RunDirectory
    from .simulation import interrupt_on_signals

    cfg = _load(args)
    with RunDirectory(args.out, "output directory").create().locked() as out:
        out.refuse_kind("run", "sweep", "prepare")  # never replaces a run's, a sweep's or an earlier prepared.gsd
        _compile_note(cfg)  # after the directory's checks: a refused --out prints only its error
        with interrupt_on_signals("the preparation"):
            prepare(cfg, args.out, log=_log, progress=not args.quiet)
    _log(f"prepared state: {Path(args.out) / schema.PREPARED}")
    return 0


def _sweep_directory(args) -> Path:
    """The sweep directory of --status / --collect: the positional argument or --out, holding sweep.toml."""
    given = args.out if args.out is not None else args.config
    flag = "--status" if args.status else "--collect"
    if given is None:
        raise InputError(f"sweep {flag}: give the sweep directory (densesusp sweep DIR {flag})")
    directory = _check_directory(given, f"sweep {flag}: directory")
    if not (directory / schema.SWEEP_CONFIG).is_file():
        raise InputError(f"sweep {flag}: {str(directory)!r} holds no sweep.toml: give a directory written by "
                         "densesusp sweep")
    return directory


def cmd_sweep(args) -> int:
    from .rundir import RunDirectory
    from .sweep import run_sweep

    if args.status or args.collect:
        directory = _sweep_directory(args)
        cfg = RunDirectory(directory).sweep_config()
        if args.collect:
            from .sweep import collect

            collect(cfg, directory)
            print(f"summary: {directory / schema.SUMMARY_CSV}", file=sys.stderr)
            return 0
        from .cluster.report import print_status

        return print_status(cfg, directory, args.json)
    cfg = _load(args)
    if args.plan:
        from .cluster.plan import print_plan

        if args.slots is not None and args.slots < 1:
            raise InputError(f"sweep --plan --slots {args.slots} is not allowed: points at once, an integer >= 1")
        return print_plan(cfg, args.json, args.slots)
    if args.out is None:
        raise InputError("sweep: --out DIR is required (the sweep directory), unless --plan or --status")
    RunDirectory(args.out, "sweep directory").create().refuse_kind("run", "prepare")
    if args.executor == "slurm":
        from .cluster.slurm import submit

        submit(cfg, args.out, log=lambda m: print(m, file=sys.stderr))
        return 0
    rows = run_sweep(cfg, args.out, args.parallel, log=lambda m: print(m, file=sys.stderr), progress=not args.quiet)
    # eta_r as in summary.csv, ± its block standard error; eta_r_nb leaves out the zero-mean Brownian virial
    print(f"{'point':36s} {'Pe':>7s} {'eta_r':>9s} {'+-se':>7s} {'eta_r_nb':>9s} {'+-se':>7s} {'ordered':>8s} "
          f"{'strain':>7s} steady")
    for r in rows:
        if r.get("status", "done") != "done":
            print(f"{r['point']:36s} {r['peclet']:7.3g} {r['status'].upper()}: {r['error']}")
            continue
        nb, nb_se = r.get("eta_r_nonbrownian_mean", float("nan")), r.get("eta_r_nonbrownian_sem", float("nan"))
        print(f"{r['point']:36s} {r['peclet']:7.3g} {r['eta_r_mean']:9.3f} {r['eta_r_sem']:7.2f} {nb:9.3f} "
              f"{nb_se:7.2f} {r['ordered_fraction']:8.3f} {r['strain_reached']:7.3g} {r['steady']}")
    print(f"summary: {Path(args.out) / schema.SUMMARY_CSV}", file=sys.stderr)
    return _sweep_failures(rows)


def _sweep_failures(rows: list[dict]) -> int:
    """0, or one line naming the failed points (the others ran) and EXIT_ERROR."""
    failed = [r for r in rows if r.get("status") == "failed"]
    if not failed:
        return 0
    held = sum(r.get("status") == "held" for r in rows)
    print(f"densesusp: error: sweep: {len(failed)} of {len(rows)} point(s) failed"
          + (f" ({held} held: their parent failed)" if held else "") + ": "
          + "; ".join(f"{r['point']}: {r['error']}" for r in failed)
          + "; see each point's run.log, fix the cause and run the same command again (finished points are kept)",
          file=sys.stderr)
    return EXIT_ERROR


def _check_directory(path: Path, what: str) -> Path:
    if not path.exists():
        raise InputError(f"{what} {str(path)!r} does not exist")
    if not path.is_dir():
        raise InputError(f"{what} {str(path)!r} is a file, not a directory")
    return path


def _check_run_directory(path: Path, what: str = "run directory") -> Path:
    """A run directory whose thermo.csv has at least one row and whose config.toml loads."""
    from .rundir import RunDirectory

    _check_directory(path, what)
    rd = RunDirectory(path, what)
    if not rd.thermo_path.is_file():
        raise InputError(f"{what} {str(path)!r} holds no thermo.csv: give a directory written by densesusp run")
    try:
        rows = len(next(iter(rd.thermo().values()), []))  # complete rows (a cut last one left out)
    except (StopIteration, ValueError):
        rows = 0
    if rows < 1:
        raise InputError(f"{what} {str(path)!r}: thermo.csv has no samples yet (a run shorter than "
                         "run.sample_every, or stopped before its first sample); run it longer first")
    if not rd.config_path.is_file():
        raise InputError(f"{what} {str(path)!r} holds no config.toml: give a directory written by densesusp run")
    rd.config()
    from .analysis.rheology import thermo_note

    note = thermo_note(path)
    if note:
        _log(f"note: {path}: {note}")
    return path


def cmd_report(args) -> int:
    from .report import write_report
    from .rundir import RunDirectory

    directory = _check_directory(args.directory, "report: directory")
    if not RunDirectory(directory).is_sweep():  # a sweep: write_report says what it lacks
        _check_run_directory(directory, "report: run directory")
    print(write_report(directory))
    return 0


def cmd_plot(args) -> int:
    from .plots.rheology import plot_viscosity_vs_strain

    print(plot_viscosity_vs_strain(_check_run_directory(args.run_dir, "plot: run directory")))
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (argparse prints the usage block before it)."""

    def error(self, message: str):
        self.exit(EXIT_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def cmd_lammps_deck(args) -> int:
    from .lammps_deck import write_deck

    cfg = _load(args)
    if args.engine is None and cfg.run.engine != "lammps":
        cfg = cfg.replace({"run.engine": "lammps"})
    deck = write_deck(cfg, args.out, args.from_state, log=_log)
    _log(f"deck: {deck} (cd {deck.parent} && mpiexec -n RANKS lmp -in {deck.name}; then densesusp import-lammps "
         f"{args.out})")
    return 0


def cmd_import_lammps(args) -> int:
    from .lammps_deck import import_lammps

    import_lammps(args.run_dir, log=(lambda m: None) if args.quiet else _log)
    return 0


def cmd_view(args) -> int:
    from .plots.view import write_view

    try:
        print(write_view(args.run_dir, args.out, args.frame))
    except InputError as exc:  # the readers' messages name the file; say which command read it
        raise exc if str(exc).startswith("view") else InputError(f"view: {exc}") from None
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="densesusp", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Dense Brownian suspensions of spheres under simple shear: simulate the model of Goyal, "
                    "Del Gado, Jones & Martys (lubrication + Brownian + Yukawa, optional friction) and analyse "
                    "layering, in-layer order, local density and stress.")
    parser.add_argument("--version", action="version", version=f"densesusp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    def quiet(p):
        p.add_argument("--quiet", action="store_true",
                       help="no progress output (a bar on a terminal, plain lines in a log file otherwise)")

    def common(p, config_required=True):
        p.add_argument("config", nargs=None if config_required else "?", type=Path,
                       help="TOML run configuration (sections [system] [model] [shear] [prepare] [run])")
        p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                       help="override one config value, e.g. --set shear.rate=1.0 (repeatable)")
        quiet(p)

    p = sub.add_parser("run", help="prepare (unless --from) and shear; resumes an existing run directory",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    common(p, config_required=False)
    p.add_argument("--out", required=True, type=_out_path, help="run directory (created; resumed if it has a checkpoint)")
    p.add_argument("--from", dest="from_state", type=Path,
                   help="start from this state: trajectory.gsd (last frame), checkpoint.npz or a run directory")
    p.add_argument("--engine", help="override run.engine: native, lammps or a plug-in's (docs/architecture.md)")
    p.add_argument("--plot", action="store_true", help="write viscosity_vs_strain.png at the end")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("prepare", help="random start (or fcc) -> melt -> quench -> amorphous check; writes prepared.gsd")
    common(p, config_required=False)
    p.add_argument("--out", required=True, type=_out_path)
    p.set_defaults(func=cmd_prepare)

    p = sub.add_parser("sweep", help="a grid of shear rates x volume fractions x friction from one prepared state",
                       description="Run every point of the [sweep] section (rates, volume_fractions, friction, "
                                   "strains, timesteps) as a resumable run directory under OUT/points/, then write "
                                   "OUT/summary.csv. Run it again to pick up an interrupted sweep. A failed point is "
                                   "marked in summary.csv and the others run. --executor slurm: each point one SLURM "
                                   "job; --plan: its cost first; --status: what each point is doing "
                                   "(docs/cluster.md).")
    common(p, config_required=False)
    p.add_argument("--out", type=_out_path, help="sweep directory (required unless --plan or --status)")
    p.add_argument("--parallel", type=int, help="points at once (default sweep.parallel; 0: one per core)")
    p.add_argument("--executor", choices=["local", "slurm"], default="local",
                   help="local: the points on this machine (default); slurm: each point one batch job, "
                        "checkpointed and requeued near its time limit ([cluster] table; docs/cluster.md)")
    p.add_argument("--plan", action="store_true", help="no simulation: per point N, integrator, dt, steps and the "
                   "projected core-hours and wall hours at cluster.cpus, and the total")
    p.add_argument("--status", action="store_true", help="densesusp sweep DIR --status: per point its state "
                   "(waiting, queued, running, done, failed, held, stopped), strain, last eta_r, job id")
    p.add_argument("--slots", type=int, help="--plan: points at once for the sweep's wall time (default: all)")
    p.add_argument("--json", action="store_true", help="--status / --plan as JSON")
    p.add_argument("--collect", action="store_true", help=argparse.SUPPRESS)  # the SLURM executor's last job
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("report", help="the paper's figures and a self-contained report.html for a run or sweep")
    p.add_argument("directory", type=Path, help="a run directory or a sweep directory")
    quiet(p)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("plot", help="viscosity against strain of a run directory (PNG)")
    p.add_argument("run_dir", type=Path)
    quiet(p)
    p.set_defaults(func=cmd_plot)

    # ---- densesusp view (interactive 3D view of one frame)
    p = sub.add_parser("view", help="an interactive 3D view of one frame (self-contained HTML)",
                       description="Write RUN/view.html: the particles of one frame in the browser (rotate, zoom), "
                                   "coloured by psi6, psi4, local phi, sigma_xz or contacts, with a threshold and "
                                   "the contact network. No network access needed.")
    p.add_argument("run_dir", type=Path, help="a run directory (trajectory.gsd) or a .gsd file")
    p.add_argument("--frame", type=int, default=-1, help="frame index (default -1: the last)")
    p.add_argument("--out", type=Path, help="output file (default RUN/view.html)")
    quiet(p)
    p.set_defaults(func=cmd_view)

    # ---- a LAMMPS run outside densesusp (docs/lammps_engine.md, "Beyond one machine")
    p = sub.add_parser("lammps-deck", help="write the LAMMPS deck of a run (RUN/lammps/run.lmp) without running it",
                       description="Prepare (unless --from) and write RUN/config.toml and RUN/lammps/{run.lmp, "
                                   "start.data, start.npz}: run the deck anywhere (cd RUN/lammps && mpiexec -n 64 "
                                   "lmp -in run.lmp), then densesusp import-lammps RUN.")
    common(p, config_required=False)
    p.add_argument("--out", required=True, type=_out_path, help="run directory (created)")
    p.add_argument("--from", dest="from_state", type=Path,
                   help="start from this state: trajectory.gsd (last frame), checkpoint.npz or a run directory")
    p.add_argument("--engine", choices=["lammps"], help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_lammps_deck)

    p = sub.add_parser("import-lammps", help="turn the LAMMPS output of RUN/lammps into thermo.csv, trajectory.gsd",
                       description="Read RUN/lammps/thermo.lammps, frame.*.dump and ckpt.*.dump (written by the "
                                   "deck of densesusp lammps-deck) and write RUN/thermo.csv, trajectory.gsd and "
                                   "checkpoint.npz in model units, for densesusp analyze/report.")
    p.add_argument("run_dir", type=Path)
    quiet(p)
    p.set_defaults(func=cmd_import_lammps)

    from .analysis import cli as analysis_cli  # argparse only: the analysis package imports lazily

    analysis_cli.add_parser(sub)
    return parser


def one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one plain line on stderr: densesusp's own as "densesusp: <text>", another package's with its
    category and file (Python's default format spans two lines and shows the source line)."""
    text = " ".join(str(message).split())
    own = filename == "densesusp" or f"{os.sep}densesusp{os.sep}" in str(filename)
    print(f"densesusp: {text}" if own else f"densesusp: warning from {Path(filename).name}: {text} "
          f"({category.__name__})", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    """Run one command; expected failures give one line on stderr and a nonzero exit (see the module docstring)."""
    args = build_parser().parse_args(argv)
    shown, warnings.showwarning = warnings.showwarning, one_line_warning
    try:
        return _dispatch(args)
    finally:
        warnings.showwarning = shown


def _dispatch(args) -> int:
    try:
        return args.func(args)
    except RunInterrupted as exc:
        print(f"densesusp: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except SimulationUnstable as exc:
        print(f"densesusp: {exc}", file=sys.stderr)
        return EXIT_UNSTABLE
    except DensesuspError as exc:
        print(f"densesusp: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("densesusp: interrupted; run the same command again to resume from the last checkpoint",
              file=sys.stderr)
        return 130
    except OSError as exc:  # disk full, read-only or missing output: the environment, not a bug
        print(f"densesusp: error: {os_error_message(exc)}", file=sys.stderr)
        return EXIT_OS
    except MemoryError:
        print("densesusp: error: out of memory: use fewer particles (system.n_particles) or a larger machine",
              file=sys.stderr)
        return EXIT_OS
    except Exception:
        import traceback

        traceback.print_exc()
        print("densesusp: this is a bug in densesusp (an unexpected error, not a bad input): please report it with "
              "the command and the traceback above", file=sys.stderr)
        return EXIT_BUG


def os_error_message(exc: OSError) -> str:
    """One line for an OS error: the path, the reason and what to do."""
    path = exc.filename if exc.filename is not None else "an output file"
    code = errno.errorcode.get(exc.errno, "") if exc.errno else ""
    reason = exc.strerror or str(exc)
    advice = {errno.ENOSPC: "free disk space or give an --out on another disk",
              errno.EDQUOT: "free quota or give an --out on another disk",
              errno.EROFS: "give a writable --out", errno.EACCES: "give a writable --out (or fix the permissions)",
              errno.EPERM: "give a writable --out (or fix the permissions)"}.get(exc.errno, "check the path")
    return f"{path}: {reason}{f' ({code})' if code else ''}; {advice}"


if __name__ == "__main__":
    sys.exit(main())
