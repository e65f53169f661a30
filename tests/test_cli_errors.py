"""Every bad input to the CLI: a nonzero exit, one line on stderr naming what is wrong, and no traceback.

The table runs ``densesusp.cli.main`` in-process (fast: no case reaches a simulation step). Inputs are built once
per module: a small valid state and config, and broken files of every kind (not GSD, empty, truncated, no frames,
one particle, corrupt or foreign checkpoint, not UTF-8, a directory where a file belongs, a file where a
directory belongs, a full disk on an output file).
"""

from __future__ import annotations

import json
import os
import shutil

import gsd.hoomd
import numpy as np
import pytest
from conftest import TINY_RUN_TOML

from densesusp import cli
from densesusp.config import RunConfig
from densesusp.io.gsd import TrajectoryWriter
from densesusp.rundir import RunDirectory
from densesusp.state import fcc_lattice_state

TINY = TINY_RUN_TOML + "trajectory_every = 50\ncheckpoint_every = 50\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    f = {"d": d}

    def path(name, key=None):
        key = key or name.split(".")[0]
        assert key not in f
        f[key] = d / name
        return d / name

    path("cfg.toml").write_text(TINY)
    state = fcc_lattice_state(108, 0.5, 1)
    w = TrajectoryWriter(path("state.gsd"))
    w.write(state, 0.0)
    w.write(state, 0.0)
    w.close()
    w = TrajectoryWriter(path("one.gsd"))
    w.write(fcc_lattice_state(1, 0.5, 1), 0.0)
    w.close()
    with gsd.hoomd.open(path("noframes.gsd"), "w"):
        pass
    path("text.gsd").write_text("not a gsd file\n" * 20)
    path("zero.gsd").write_bytes(b"")
    data = f["state"].read_bytes()
    path("truncated.gsd").write_bytes(data[: len(data) // 2])
    path("corrupt.npz").write_bytes(b"PK\x03\x04 garbage" * 10)
    np.savez(path("foreign.npz"), a=np.arange(3))
    path("state.txt", "state_txt").write_text("positions\n")
    path("latin1.toml").write_bytes("[system]\n# caf\xe9\nseed = 1\n".encode("latin-1"))
    path("broken.toml").write_text("[system\nseed = 1\n")
    path("unknown_section.toml").write_text("[systems]\nseed = 1\n")
    path("unknown_key.toml").write_text("[system]\nparticles = 10\n")
    path("sweep_bad.toml").write_text(TINY + "[sweep]\nrates = [1.0]\nstrains = [1.0, 2.0]\n")
    path("a_file").write_text("x")
    (d / "emptydir").mkdir()
    f["emptydir"] = d / "emptydir"
    (d / "cfgdir").mkdir()
    f["cfgdir"] = d / "cfgdir"
    # a run directory holding a finished run (fabricated: no simulation)
    run = d / "finished"
    run.mkdir()
    cfg = RunConfig.load(f["cfg"])
    cfg.write(run / "config.toml")
    done = state.copy()
    done.step, done.box.strain = cfg.n_steps, 0.02
    done.save(run / "checkpoint.npz")
    (run / "run.json").write_text(json.dumps({"start_step": 0, "end_step": cfg.n_steps, "end_strain": None,
                                              "engine": "native", "start_strain": 0.0, "from": "prepared"}))
    (run / "thermo.csv").write_text("step,time,strain,viscosity\n")
    f["finished"] = run
    # a run directory whose thermo.csv has no config.toml beside it
    noconf = d / "noconfig"
    noconf.mkdir()
    (noconf / "thermo.csv").write_text("step,time,strain,viscosity\n10,0.001,0.001,1.0\n")
    f["noconfig"] = noconf
    # an output whose config write lands on a full disk (the test injects ENOSPC: enospc_on)
    full = d / "full"
    full.mkdir()
    f["full"] = full
    # start states no engine may be entered with (densesusp.validation): GSD frames and checkpoints
    def bad_gsd(name, change, start=state):
        good = d / f"_{name}.good.gsd"  # the writer's own frame, read back as a gsd.hoomd.Frame to be spoiled
        w = TrajectoryWriter(good)
        w.write(start, 0.0)
        w.close()
        with gsd.hoomd.open(good, "r") as fh:
            frame = fh[0]
        good.unlink()
        change(frame)
        with gsd.hoomd.open(path(name), "w") as fh:
            fh.append(frame)

    def set_log(frame, key, index, value):
        frame.log[key] = np.array(frame.log[key], copy=True)
        frame.log[key][index] = value

    def set_box(frame, index, value):
        box = list(frame.configuration.box)
        box[index] = value
        frame.configuration.box = box

    def bad_checkpoint(name, change, key=None):
        s = state.copy()
        change(s)
        s.save(path(name, key))

    def two_types(frame):
        frame.particles.types, frame.particles.typeid = ["A", "B"], np.arange(frame.particles.N) % 2

    bad_gsd("nan.gsd", lambda fr: (set_log(fr, "particles/densesusp/position", (7, 1), np.nan),
                                   fr.particles.position.__setitem__((7, 1), np.nan)))
    bad_gsd("nan_hoomd.gsd", lambda fr: (setattr(fr, "log", {}), fr.particles.position.__setitem__((7, 1), np.nan)))
    bad_gsd("diameter2.gsd", lambda fr: setattr(fr.particles, "diameter", np.full(fr.particles.N, 2.0, np.float32)))
    bad_gsd("types2.gsd", two_types)
    bad_gsd("twod.gsd", lambda fr: setattr(fr.configuration, "dimensions", 2))
    bad_gsd("xy.gsd", lambda fr: set_box(fr, 3, 0.1))
    bad_gsd("zerovolume.gsd", lambda fr: set_box(fr, 2, 0.0))
    bad_gsd("far.gsd", lambda fr: (set_log(fr, "particles/densesusp/position", 3, [1e4, 0.0, 0.0]),
                                   fr.particles.position.__setitem__(3, [1e4, 0.0, 0.0])))
    overlapping = state.copy()
    overlapping.positions[1] = overlapping.positions[0] + [0.5, 0.0, 0.0]
    bad_gsd("overlap.gsd", lambda fr: None, overlapping)
    bad_checkpoint("nan_position.npz", lambda s: s.positions.__setitem__((7, 0), np.nan))
    bad_checkpoint("nan_strain.npz", lambda s: setattr(s.box, "strain", np.nan))
    bad_checkpoint("zero_box.npz", lambda s: setattr(s.box, "lz", 0.0))
    bad_checkpoint("step_minus5.npz", lambda s: setattr(s, "step", -5))
    bad_checkpoint("inf_velocity.npz", lambda s: s.velocities.__setitem__((4, 2), np.inf))
    bad_checkpoint("overlap.npz", lambda s: s.positions.__setitem__(1, s.positions[0] + [0.5, 0.0, 0.0]),
                   "overlap_npz")
    bad_checkpoint("contact5000.npz", lambda s: (setattr(s, "contact_pairs", np.array([[3, 5000]])),
                                                 setattr(s, "contact_springs", np.zeros((1, 3)))))
    # output paths that would redirect a write, and directories of another kind
    (d / "victim.txt").write_text("precious\n")
    f["victim"] = d / "victim.txt"
    for name in ("lock_link", "thermo_link", "checkpoint_link"):
        (d / name).mkdir()
        f[name] = d / name
    os.symlink(d / "victim.txt", d / "lock_link" / "run.lock")
    os.symlink(d / "victim.txt", d / "thermo_link" / "thermo.csv")
    os.symlink(d / "victim.txt", d / "checkpoint_link" / "checkpoint.npz")
    os.symlink("loop_b", d / "loop_a")
    os.symlink("loop_a", d / "loop_b")
    f["loop"] = d / "loop_a"
    sweep_dir = d / "a_sweep"
    (sweep_dir / "points").mkdir(parents=True)
    (sweep_dir / "sweep.toml").write_text(TINY)
    f["a_sweep"] = sweep_dir
    prep = d / "a_prepared"
    prep.mkdir()
    shutil.copy(f["state"], prep / "prepared.gsd")
    f["a_prepared"] = prep
    # a run directory another process (here: this one, through another descriptor) is running in
    busy = d / "busy"
    busy.mkdir()
    f["busy"] = busy
    holder = RunDirectory(busy).acquire()
    yield {k: str(v) for k, v in f.items()}
    holder.release()
    shutil.rmtree(d, ignore_errors=True)


# (command line, a word the message must contain); "{name}" is a path from the fixture, "{d}" its directory
RUN = [
    ("run {d}/missing.toml --out {d}/o", "does not exist"),
    ("run {cfgdir} --out {d}/o", "directory"),
    ("run {latin1} --out {d}/o", "UTF-8"),
    ("run {broken} --out {d}/o", "TOML"),
    ("run {unknown_section} --out {d}/o", "unknown section"),
    ("run {unknown_key} --out {d}/o", "unknown key"),
    ("run {cfg} --out {d}/o --set shear", "SECTION.KEY=VALUE"),
    ("run {cfg} --out {d}/o --set shear.speed=1", "unknown key"),
    ("run {cfg} --out {d}/o --set run.implicit.speed=1", "unknown key(s) ['speed'] in [run.implicit]"),
    ("run {cfg} --out {d}/o --set shear.rate.x=1", "override 'shear.rate.x' is not allowed: shear.rate is a value"),
    ("run {cfg} --out {d}/o --set system.n_particles=1e20", "system.n_particles"),
    ("run {cfg} --out {d}/o --set system.n_particles=100000000000000000000", "system.n_particles"),
    ("run {cfg} --out {d}/o --set system.n_particles=1", "system.n_particles"),
    ("run {cfg} --out {d}/o --set system.n_particles=8", "box"),
    ("run {cfg} --out {d}/o --set system.volume_fraction=0.7", "volume_fraction"),
    ("run {cfg} --out {d}/o --set system.seed=-1", "system.seed"),
    ("run {cfg} --out {d}/o --set shear.rate=-1", "shear.rate"),
    ("run {cfg} --out {d}/o --set shear.rate=fast", "shear.rate"),
    ("run {cfg} --out {d}/o --set shear.strain=0", "shear.strain"),
    ("run {cfg} --out {d}/o --set run.sample_every=1000", "run.sample_every"),
    ("run {cfg} --out {d}/o --set run.ranks=4", "run.ranks"),
    ("run {cfg} --out {d}/o --set run.timestep=0", "run.timestep"),
    ("run {cfg} --out {d}/o --set run.steps=-5", "run.steps"),
    ("run {cfg} --out {d}/o --set run.engine=gromacs", "run.engine"),
    ("run {cfg} --out {d}/o --set run.integrator=implicit --set run.engine=lammps", "implicit"),
    ("run {cfg} --out {d}/o --set model.yukawa_cutoff=2.0", "model.yukawa_cutoff"),
    ("run {cfg} --out {d}/o --set model.friction=yes", "model.friction"),
    ("run {cfg} --out {d}/o --set run.spatial_sort=sometimes", "run.spatial_sort"),
    ("run {cfg} --out {d}/o --set run.spatial_sort=1", "run.spatial_sort"),
    ("run {cfg} --out {d}/o --engine gromacs", "--engine"),
    ("run {cfg} --out {d}/o --bogus", "unrecognized"),
    ("run {cfg}", "--out"),
    ("run {cfg} --out {d}/o --from {d}/missing.gsd", "does not exist"),
    ("run {cfg} --out {d}/o --from {text}", "not a readable GSD"),
    ("run {cfg} --out {d}/o --from {zero}", "not a readable GSD"),
    ("run {cfg} --out {d}/o --from {truncated}", "GSD"),
    ("run {cfg} --out {d}/o --from {noframes}", "no frames"),
    ("run {cfg} --out {d}/o --from {corrupt}", "checkpoint"),
    ("run {cfg} --out {d}/o --from {foreign}", "checkpoint"),
    ("run {cfg} --out {d}/o --from {emptydir}", "neither"),
    ("run {cfg} --out {d}/o --from {state_txt}", "expected a .gsd"),
    ("run {cfg} --out {d}/o --from {one}", "particle"),
    ("run {cfg} --out {a_file}", "a file"),
    ("run {cfg} --out {a_file}/sub", "a file"),
    ("run {cfg} --out /sys/densesusp-test --from {state}", "cannot be created"),
    ("run {cfg} --out {finished} --set shear.rate=2.0", "shear.rate = 1.0 there, 2.0 given"),
    ("run {cfg} --out {finished} --set model.friction=true --set run.timestep=2e-5", "model.friction"),
    ("run {cfg} --out {finished} --from {state}", "started from"),
    ("run {cfg} --out {finished} --set shear.strain=0.01", "before the run's checkpoint"),
    ("run {cfg} --out {busy} --from {state}", "busy"),
    # values without physical sense, refused with their range (and the right key)
    ("run {cfg} --out {d}/o --set model.kT=0", "model.kT = 0.0 is not allowed: > 0"),
    ("run {cfg} --out {d}/o --set run.timestep=1e-300", "1e-09 <= timestep"),
    ("run {cfg} --out {d}/o --set shear.rate=1e-300", "more than the 1e+12 a run may have"),
    ("run {cfg} --out {d}/o --set shear.strain=1e300", "strain <= 1e+06"),
    ("run {cfg} --out {d}/o --set run.integrator=implicit --set run.implicit.dt_max=1e-9",
     "run.implicit.dt_max = 1e-09 is not allowed"),
    ("run {cfg} --out {d}/o --set system.volume_fraction=1e-9", "system.volume_fraction = 1e-09 is not allowed"),
    # start states: refused before any engine is entered (the NaN ones crashed the kernels: also in a subprocess)
    ("run {cfg} --out {d}/o --from {diameter2}", "diameter"),
    ("run {cfg} --out {d}/o --from {types2}", "types"),
    ("run {cfg} --out {d}/o --from {twod}", "dimensions = 2"),
    ("run {cfg} --out {d}/o --from {xy}", "xy"),
    ("run {cfg} --out {d}/o --from {zerovolume}", "box"),
    ("run {cfg} --out {d}/o --from {far}", "particle 3"),
    ("run {cfg} --out {d}/o --from {overlap}", "particles 0 and 1 overlap by 0.5 d"),
    ("run {cfg} --out {d}/o --from {zero_box}", "box"),
    ("run {cfg} --out {d}/o --from {step_minus5}", "step = -5"),
    ("run {cfg} --out {d}/o --from {contact5000}", "(3, 5000)"),
    ("run {cfg} --out {d}/o --from {inf_velocity}", "velocity of particle 4"),
    ("run {cfg} --out {d}/o --from {overlap_npz}", "overlap"),
    # outputs that cannot be redirected, and directories of another kind
    ("run {cfg} --out {lock_link} --from {state}", "run.lock is a symbolic link"),
    ("run {cfg} --out {thermo_link} --from {state}", "thermo.csv is a symbolic link"),
    ("run {cfg} --out {checkpoint_link} --from {state}", "checkpoint.npz is a symbolic link"),
    ("run {cfg} --out {loop}/x --from {state}", "symbolic link loop"),
    ("run {cfg} --out {a_sweep} --from {state}", "holds a sweep"),
    ("run {cfg} --out {a_prepared}", "holds a prepared state"),
    ("lammps-deck {cfg} --out {a_sweep} --from {state}", "holds a sweep"),
    ("lammps-deck {cfg} --out {thermo_link} --from {state}", "thermo.csv is a symbolic link"),
]
PREPARE = [
    ("prepare {d}/missing.toml --out {d}/p", "does not exist"),
    ("prepare {cfgdir} --out {d}/p", "directory"),
    ("prepare {latin1} --out {d}/p", "UTF-8"),
    ("prepare {cfg} --out {d}/p --set system.volume_fraction=0", "volume_fraction"),
    ("prepare {cfg} --out {d}/p --set prepare.timestep=1.0", "prepare.timestep"),
    ("prepare {cfg} --out {d}/p --set prepare.max_ordered_fraction=0", "max_ordered_fraction"),
    ("prepare {cfg} --out {d}/p --set prepare.melt_kT=-3", "prepare.melt_kT"),
    ("prepare {cfg} --out {d}/p --set prepare.start=lattice", "prepare.start"),
    ("prepare {cfg} --out {d}/p --set prepare.attempts=0", "prepare.attempts"),
    ("prepare {cfg} --out {a_file}", "a file"),
    ("prepare {cfg} --out {a_file}/sub", "a file"),
    ("prepare {cfg} --out {busy}", "busy"),
    ("prepare {cfg}", "--out"),
    ("prepare {cfg} --out {finished}", "holds a run"),
    ("prepare {cfg} --out {a_sweep}", "holds a sweep"),
    ("prepare {cfg} --out {a_prepared}", "holds a prepared state"),
    ("prepare {cfg} --out {lock_link}", "run.lock is a symbolic link"),
]
SWEEP = [
    ("sweep {d}/missing.toml --out {d}/s", "does not exist"),
    ("sweep {sweep_bad} --out {d}/s", "sweep.strains"),
    ("sweep {cfg} --out {d}/s --set sweep.rates=[]", "sweep.rates"),
    ("sweep {cfg} --out {d}/s --set sweep.rates=[-1.0]", "sweep.rates"),
    ("sweep {cfg} --out {d}/s --set sweep.volume_fractions=[0.7]", "sweep.volume_fractions"),
    ("sweep {cfg} --out {d}/s --set sweep.parallel=-1", "sweep.parallel"),
    ("sweep {cfg} --out {d}/s --set sweep.friction=[]", "sweep.friction"),
    ("sweep {cfg} --out {d}/s --parallel two", "--parallel"),
    ("sweep {cfg} --out {a_file}", "a file"),
    ("sweep {cfg} --out {finished}", "holds a run"),
    ("sweep {cfg} --out {a_prepared}", "holds a prepared state"),
]
ANALYZE = [
    ("analyze {d}/missing", "does not exist"),
    ("analyze {emptydir}", "no trajectory.gsd"),
    ("analyze {noframes}", "no frames"),
    ("analyze {text}", "not a readable GSD"),
    ("analyze {zero}", "not a readable GSD"),
    ("analyze {truncated}", "GSD"),
    ("analyze {one}", "particle"),
    ("analyze {state} --stride 0", "--stride"),
    ("analyze {state} --stride -2", "--stride"),
    ("analyze {state} --start 100", "selects no frame"),
    ("analyze {state} --stress-quantile 2", "--stress-quantile"),
    ("analyze {state} --layer-tolerance 0", "--layer-tolerance"),
    ("analyze {state} --strain-window -1", "--strain-window"),
    ("analyze {state} --stride x", "--stride"),
    ("analyze {nan}", "particle 7"),
    ("analyze {nan_hoomd}", "particle 7"),
    ("analyze {xy}", "xy"),
    ("analyze {zerovolume}", "box"),
    ("analyze {far}", "particle 3"),
]
REPORT = [
    ("report {d}/missing", "does not exist"),
    ("report {emptydir}", "thermo.csv"),
    ("report {a_file}", "a file"),
    ("report {finished}", "no samples"),
    ("report {noconfig}", "config.toml"),
]
PLOT = [
    ("plot {d}/missing", "does not exist"),
    ("plot {emptydir}", "thermo.csv"),
    ("plot {a_file}", "a file"),
    ("plot {finished}", "no samples"),
    ("plot {noconfig}", "config.toml"),
    ("frobnicate", "invalid choice"),
]
VIEW = [
    ("view {emptydir}", "view: no trajectory"),
    ("view {nan}", "view: trajectory"),
    ("view {state} --frame 7", "view --frame 7"),
]
CASES = RUN + PREPARE + SWEEP + ANALYZE + REPORT + PLOT + VIEW


def _main(argv, capsys):
    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    captured = capsys.readouterr()
    return rc, captured.err


def test_the_table_is_large_and_covers_every_command():
    assert len(CASES) >= 60
    assert {c.split()[0] for c, _ in CASES} >= {"run", "prepare", "sweep", "analyze", "report", "plot"}


def _tree(root, skip):
    """Every entry under ``root`` but ``skip`` (the --out): its kind and bytes (a link: its target)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        here = os.path.realpath(dirpath)
        if skip and here == skip:
            dirnames[:] = []
            continue
        for name in dirnames + filenames:
            p = os.path.join(dirpath, name)
            if skip and os.path.realpath(p) == skip and not os.path.islink(p):
                continue
            if os.path.islink(p):
                out[p] = ("link", os.readlink(p))
            elif os.path.isfile(p):
                out[p] = ("file", open(p, "rb").read())
            else:
                out[p] = ("dir", None)
    return out


@pytest.mark.parametrize("command, word", CASES, ids=[c for c, _ in CASES])
def test_bad_input_gives_one_line(command, word, files, capsys):
    argv = command.format(**files).split()
    out = argv[argv.index("--out") + 1] if "--out" in argv[:-1] else None
    skip = os.path.realpath(out) if out and "loop" not in out else None
    before = _tree(files["d"], skip)
    rc, err = _main(argv, capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc not in (0, None), err
    assert "Traceback" not in err and "this is a bug" not in err, err
    assert len(lines) == 1, err
    assert lines[0].startswith("densesusp"), err
    assert word.lower() in lines[0].lower(), err
    after = _tree(files["d"], skip)
    changed = sorted(set(before) ^ set(after) | {k for k in before if k in after and before[k] != after[k]})
    assert not changed, f"outside the run directory: {changed}"
    assert open(files["victim"]).read() == "precious\n"


def test_empty_out_is_refused(files, capsys):
    """``--out ""`` would run in the current directory."""
    for command in ("run", "prepare", "sweep"):
        rc, err = _main([command, files["cfg"], "--out", ""], capsys)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and "--out" in err and "Traceback" not in err, err


@pytest.mark.parametrize("source", ["nan", "nan_hoomd", "nan_position", "nan_strain", "resume"])
def test_nan_start_states_exit_2_in_a_subprocess(source, files, tmp_path):
    """These segfaulted the native kernels (exit 139, no message, run.lock left): now one line, exit 2, no lock."""
    import subprocess
    import sys

    out = tmp_path / "run"
    argv = [sys.executable, "-m", "densesusp.cli", "run", files["cfg"], "--out", str(out), "--quiet"]
    if source == "resume":  # a run directory whose checkpoint holds a NaN position
        shutil.copytree(files["finished"], out)
        info = json.loads((out / "run.json").read_text())
        (out / "run.json").write_text(json.dumps(dict(info, end_step=info["end_step"] * 2)))
        shutil.copy(files["nan_position"], out / "checkpoint.npz")
    else:
        argv += ["--from", files[source]]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), NUMBA_NUM_THREADS="1")
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and "not finite" in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    assert not (out / "run.lock").exists()


def enospc_on(monkeypatch, module, name):
    """Writes to files called ``name`` opened by ``module`` fail as on a full disk (ENOSPC), after the file was
    created, as a real full disk does."""
    import builtins
    import errno

    real = builtins.open

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()
            return False

        def __getattr__(self, key):
            return getattr(self.fh, key)

    def fake(file, mode="r", *args, **kwargs):
        fh = real(file, mode, *args, **kwargs)
        return Full(fh) if str(file).endswith(name) and mode[0] in "wxa" else fh

    monkeypatch.setattr(module, "open", fake, raising=False)


def test_full_disk_is_one_line_naming_the_file(files, capsys, monkeypatch):
    import densesusp.rundir

    enospc_on(monkeypatch, densesusp.rundir, "config.toml.tmp")
    rc, err = _main(f"run {files['cfg']} --out {files['full']} --from {files['state']}".split(), capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc != 0 and "Traceback" not in err, err
    assert lines[-1].startswith("densesusp: error:") and "ENOSPC" in lines[-1] and "config.toml" in lines[-1], err
    assert sum("error" in line for line in lines) == 1, err


def test_a_bug_is_reported_as_one(monkeypatch, files, capsys):
    """An unexpected exception keeps its traceback and is followed by a line saying it is a bug."""
    def boom(args):
        raise ZeroDivisionError("deliberate")

    monkeypatch.setattr(cli, "cmd_plot", boom)
    rc, err = _main(["plot", files["finished"]], capsys)
    assert rc == cli.EXIT_BUG
    assert "Traceback" in err and "ZeroDivisionError" in err
    assert err.strip().splitlines()[-1].startswith("densesusp: this is a bug")


def test_help_is_fast():
    """``densesusp --help`` imports no heavy module (measured in a fresh interpreter: well under a second of CPU time;
    CPU, not wall time, so that a loaded machine does not fail it)."""
    import subprocess
    import sys
    import time

    code = ("import sys, time; t = time.process_time(); import densesusp.cli as c; c.build_parser().format_help(); "
            "print(time.process_time() - t); print(' '.join(m for m in ('numpy', 'numba', 'scipy', 'freud', "
            "'matplotlib', 'gsd') if m in sys.modules))")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - t
    seconds, heavy = out.stdout.splitlines()[0], out.stdout.splitlines()[1:] or [""]
    assert heavy == [""], f"--help imports {heavy}"
    assert float(seconds) < 1.0 and wall < 20.0, (seconds, wall)


def test_full_disk_on_resume_names_thermo_csv_and_leaves_no_tmp(files, tmp_path, capsys, monkeypatch):
    """The resume rewrites thermo.csv through thermo.csv.tmp: on a full disk (ENOSPC injected on that name) the
    one line names thermo.csv and no half-written (0-byte) thermo.csv.tmp is left."""
    import densesusp.io.thermo

    run = tmp_path / "run"
    shutil.copytree(files["finished"], run)
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(dict(info, end_step=info["end_step"] * 2)))
    enospc_on(monkeypatch, densesusp.io.thermo, "thermo.csv.tmp")
    rc, err = _main(f"run {files['cfg']} --out {run} --quiet".split(), capsys)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == cli.EXIT_OS and "Traceback" not in err, err
    assert lines[-1].startswith("densesusp: error:") and "ENOSPC" in lines[-1] and "thermo.csv" in lines[-1], err
    assert not os.path.lexists(run / "thermo.csv.tmp")
    assert not (run / "run.lock").exists()


@pytest.mark.parametrize("command", ["run", "prepare"])
def test_sigterm_during_preparation_stops_cleanly(command, files, tmp_path):
    """SIGTERM while the start state is prepared (before any checkpoint): exit 143, one line saying to run the
    command again, and run.lock released (it was left behind, with no message)."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "p"
    argv = [sys.executable, "-m", "densesusp.cli", command, files["cfg"], "--out", str(out), "--quiet",
            "--set", "prepare.melt_time=30"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), NUMBA_NUM_THREADS="1")
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True, env=env)
    seen = []
    for line in proc.stderr:  # the preparation has begun once it names its start
        seen.append(line)
        if line.startswith("prepare:"):
            break
    time.sleep(2.0)  # into the melt (30 time units: many seconds), past the kernels' cache loading
    proc.send_signal(signal.SIGTERM)
    rest = proc.stderr.read()
    rc = proc.wait(timeout=120)
    err = "".join(seen) + rest
    assert rc == 128 + signal.SIGTERM, err
    assert "Traceback" not in err, err
    last = [line for line in rest.splitlines() if line.strip()]
    assert len(last) == 1 and "stopped by SIGTERM during the preparation" in last[0], err
    assert "run the same command again" in last[0]
    assert not (out / "run.lock").exists()


@pytest.mark.parametrize("start, cause", [("overlap", "overlap by"), ("overlap_npz", "overlap by"),
                                          ("far", "is outside the box"), ("inf_velocity", "not finite")])
def test_bad_starts_are_not_blamed_on_the_timestep(start, cause, files, capsys):
    """Overlapping, out-of-box starts and an infinite velocity were reported as blow-ups ("try run.timestep =
    5e-06"): now the start itself is named, before any step."""
    rc, err = _main(f"run {files['cfg']} --out {files['d']}/o --from {files[start]}".split(), capsys)
    assert rc == 2 and "timestep" not in err and "unstable" not in err and cause in err, err


def test_set_is_the_apis_override_syntax(files, tmp_path, capsys):
    """``--set section.key=value`` (a deeper dot for a sub-table) gives the config ``RunConfig.replace`` gives with
    the same dotted keys: written by ``lammps-deck``, which stops before any engine runs."""
    sets = {"shear.rate": 2.0, "run.implicit.cg_tolerance": 0.001, "model.friction_coefficient": 0.5,
            "run.sample_every": 5}
    argv = ["lammps-deck", files["cfg"], "--out", str(tmp_path / "deck"), "--from", files["state"], "--quiet"]
    for key, value in sets.items():
        argv += ["--set", f"{key}={value}"]
    rc, err = _main(argv, capsys)
    assert rc == 0, err
    written = RunConfig.load(tmp_path / "deck" / "config.toml").to_dict()
    expected = RunConfig.load(files["cfg"]).replace({**sets, "run.engine": "lammps"}).to_dict()
    for section in ("shear", "model", "run"):
        assert written[section] == expected[section], section
    assert written["run"]["implicit"]["cg_tolerance"] == 0.001 and written["shear"]["rate"] == 2.0


@pytest.mark.parametrize("link, fresh", [("config.toml.tmp", True), ("run.json.tmp", True),
                                         ("checkpoint.npz.tmp", False), ("thermo.csv.tmp", False)])
def test_a_temporary_file_that_is_a_link_is_not_written_through(link, fresh, files, tmp_path, capsys):
    """The atomic writes go through NAME.tmp: a symbolic link left under that name is removed, never followed, so
    its target keeps its bytes, and the run goes on as without it (a new run writes config.toml and run.json, a
    resume rewrites thermo.csv and writes checkpoints)."""
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    run = tmp_path / "run"
    if fresh:
        run.mkdir()
        argv = f"run {files['cfg']} --out {run} --from {files['state']} --quiet"
    else:
        shutil.copytree(files["finished"], run)
        info = json.loads((run / "run.json").read_text())
        (run / "run.json").write_text(json.dumps(dict(info, end_step=info["end_step"] * 2)))
        argv = f"run {files['cfg']} --out {run} --quiet"
    os.symlink(victim, run / link)
    rc, err = _main(argv.split(), capsys)
    assert rc == 0, err
    assert victim.read_text() == "precious\n"
    assert not os.path.lexists(run / link)  # written (and renamed) as a file of its own


def test_rewinding_a_trajectory_does_not_write_through_a_link(tmp_path):
    from densesusp.io.gsd import rewind

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    path = tmp_path / "trajectory.gsd"
    state = fcc_lattice_state(108, 0.5, 1)
    w = TrajectoryWriter(path)
    for step in (0, 10):
        state.step = step
        w.write(state, 0.0)
    w.close()
    os.symlink(victim, tmp_path / "trajectory.gsd.tmp")
    assert rewind(path, 0) == 1
    assert victim.read_text() == "precious\n" and not os.path.lexists(tmp_path / "trajectory.gsd.tmp")
