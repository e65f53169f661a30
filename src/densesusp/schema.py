"""Names shared by the writers and the readers: the files of a run directory and the GSD log keys.

A run directory (docs/data_model.md) holds the files below; ``trajectory.gsd`` follows the HOOMD schema plus
``log/`` chunks under :data:`PREFIX` (full-precision state, strain, per-particle stress, contact history). Code
that writes or reads one of these names uses the constant here instead of a literal, so a rename is one edit.
"""

from __future__ import annotations

# ---------------------------------------------------------------------- run-directory files
CONFIG = "config.toml"  # the resolved configuration the run uses (every key, defaults included)
RUNINFO = "run.json"  # protocol bookkeeping: start/end step or strain, engine, where the start state came from
THERMO = "thermo.csv"  # one row per sample
TRAJECTORY = "trajectory.gsd"  # frames every run.trajectory_every steps and at the end
CHECKPOINT = "checkpoint.npz"  # the exact state (and last forces) to continue from
LOCK = "run.lock"  # held (flock) by the process running in the directory; holds its PID
PREPARED = "prepared.gsd"  # the amorphous start written by ``densesusp prepare``
PREPARE_REPORT = "prepare.json"  # the amorphous check of the preparation
SWEEP_CONFIG = "sweep.toml"  # a sweep directory: its resolved configuration
SWEEP_POINTS = "points"  # a sweep directory: one run directory per point under it
SWEEP_PREPARED = "prepared"  # a sweep directory: one preparation directory per amorphous start under it
SWEEP_JOBS = "jobs"  # a SLURM sweep: the job scripts and the <name>.failed marks under it
FAILED_SUFFIX = ".failed"  # jobs/<point>.failed, jobs/prepare_<name>.failed: a job that failed
SUMMARY = "summary.json"  # a sweep's rows (summary.csv's), or a run's analysis summary under ANALYSIS
SUMMARY_CSV = "summary.csv"  # a sweep's rows, one per point
ENSEMBLE = "ensemble.json"  # a sweep's means over the seeds
ENSEMBLE_CSV = "ensemble.csv"
RUN_LOG = "run.log"  # a sweep point's log (its last line the error of a failed point)
PREPARE_LOG = "prepare.log"  # a sweep preparation's log
ANALYSIS = "analysis"  # ``densesusp analyze``'s output directory inside a run directory
REPORT = "report.html"  # ``densesusp report``'s page
VIEW = "view.html"  # ``densesusp view``'s interactive page
# the files a run writes in place (never through a symbolic link: rundir.RunDirectory.check_no_links)
RUN_FILES = (CONFIG, RUNINFO, THERMO, TRAJECTORY, CHECKPOINT, PREPARED, PREPARE_REPORT)

# ---------------------------------------------------------------------- GSD log keys (gsd.hoomd ``frame.log``)
PREFIX = "densesusp"
STRAIN = f"{PREFIX}/strain"  # accumulated strain (the tilt factor alone loses it)
TIME = f"{PREFIX}/time"
SHEAR_RATE = f"{PREFIX}/shear_rate"
SEED = f"{PREFIX}/seed"
POSITION = f"particles/{PREFIX}/position"  # internal positions in [0, L), float64
VELOCITY = f"particles/{PREFIX}/velocity"
OMEGA = f"particles/{PREFIX}/omega"
RADIUS = f"particles/{PREFIX}/radius"  # per-particle radius, float64 (frame 0; only when not every a = 1/2)
MASS = f"particles/{PREFIX}/mass"  # per-particle mass, float64 (frame 0; with RADIUS)
STRESS = f"particles/{PREFIX}/stress"  # N x 9, row-major, stress x volume
STRESS_XZ_PREFIX = f"particles/{PREFIX}/stress_xz_"  # + force name: the xz split by force
PARTICLE_PREFIX = f"particles/{PREFIX}/"
BOND_PREFIX = f"bonds/{PREFIX}/"  # + normal_force, tangential_force, sliding, overlap, spring
SPRING = f"bonds/{PREFIX}/spring"  # tangential contact springs (friction history)

# ---------------------------------------------------------------------- what a trajectory frame holds
# run.frame_contents: "full" (every group), "positions" (the first group only) or a list of groups; the positions
# group (box, HOOMD float32 positions, the float64 internal positions, strain, time, shear rate, seed) is always
# written. velocities: HOOMD velocity, VELOCITY, OMEGA (and the moment of inertia); stress: STRESS and the
# STRESS_XZ_PREFIX split; contacts: the bonds (pairs) and their BOND_PREFIX chunks (the SPRING history included).
FRAME_GROUPS = ("positions", "velocities", "stress", "contacts")
FRAME_PRESETS = {"full": FRAME_GROUPS, "positions": ("positions",)}
