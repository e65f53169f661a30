"""densesusp: dense Brownian suspensions of spheres under simple shear (Goyal, Del Gado, Jones, Martys).

Simulate the model of docs/model.md with the native (numba) or LAMMPS engine, and analyse the trajectories:
rheology, layering, in-layer hexagonal order, local density, per-particle stress and contact networks.

The Python API (docs/api.md)::

    import densesusp as ds
    cfg = ds.RunConfig.from_toml("examples/quick.toml")
    ds.run(cfg, "runs/q")                        # prepare, shear; resumes a run directory
    summary = ds.analyze("runs/q")               # every observable; RUN/analysis/summary.json
    rows = ds.run_sweep(sweep_cfg, "runs/s")     # a [sweep] grid with replicas; summary.csv, ensemble.csv
    order = ds.LayerBondOrder().compute(frame)   # a Frame, a gsd.hoomd.Frame, a freud NeighborQuery or a (box, points) pair

Names are imported on first use (``import densesusp`` stays fast). Library messages go to the ``logging`` logger
``"densesusp"`` (silent unless the application configures logging); the command line prints them.
"""

from __future__ import annotations

import importlib
import logging

__version__ = "0.1.0"

logger = logging.getLogger("densesusp")
logger.addHandler(logging.NullHandler())

# public name -> (module, attribute)
_EXPORTS = {
    "RunConfig": ("densesusp.config", "RunConfig"),
    "LeesEdwardsBox": ("densesusp.box", "LeesEdwardsBox"),
    "State": ("densesusp.state", "State"),
    "run_sweep": ("densesusp.sweep", "run_sweep"),
    "write_report": ("densesusp.report", "write_report"),
    "write_view": ("densesusp.plots.view", "write_view"),
    "Frame": ("densesusp.analysis.frame", "Frame"),
    "read_frames": ("densesusp.analysis.frame", "read_frames"),
    "frame_from_gsd": ("densesusp.analysis.frame", "frame_from_gsd"),
    "as_frame": ("densesusp.analysis.base", "as_frame"),
    "Compute": ("densesusp.analysis.base", "Compute"),
    "TrajectoryAnalysis": ("densesusp.analysis.base", "TrajectoryAnalysis"),
    "DensityProfile": ("densesusp.analysis.density", "DensityProfile"),
    "LayerBondOrder": ("densesusp.analysis.bond_order", "LayerBondOrder"),
    "InLayerRDF": ("densesusp.analysis.pair_correlation", "InLayerRDF"),
    "RDF3D": ("densesusp.analysis.pair_correlation", "RDF3D"),
    "LocalVolumeFraction": ("densesusp.analysis.local_density", "LocalVolumeFraction"),
    "SteinhardtOrder": ("densesusp.analysis.steinhardt", "SteinhardtOrder"),
    "StructureFactor": ("densesusp.analysis.structure_factor", "StructureFactor"),
    "StressLocalisation": ("densesusp.analysis.stress", "StressLocalisation"),
    "TimeAveragedStress": ("densesusp.analysis.stress", "TimeAveragedStress"),
    "ContactNetwork": ("densesusp.analysis.contacts", "ContactNetwork"),
    "LayerDomains": ("densesusp.analysis.domains", "LayerDomains"),
    "Rheology": ("densesusp.analysis.rheology", "Rheology"),
    "read_thermo": ("densesusp.io.thermo", "read_thermo"),
    "DensesuspError": ("densesusp.errors", "DensesuspError"),
    "ConfigError": ("densesusp.errors", "ConfigError"),
    "InputError": ("densesusp.errors", "InputError"),
    "NotComputedError": ("densesusp.errors", "NotComputedError"),
    "SimulationUnstable": ("densesusp.errors", "SimulationUnstable"),
}


def run(config, out_dir, from_state=None, progress: bool = False):
    """Run (or resume) ``config`` in ``out_dir`` (prepared first unless ``from_state``); returns the final State.

    Messages go to the ``densesusp`` logger; ``progress=True`` shows a progress bar on stderr.
    """
    from .simulation import run as _run

    return _run(config, out_dir, from_state, progress=progress, prepare_log=logger.info)


def prepare(config, out_dir=None, progress: bool = False):
    """The amorphous start of ``config`` (lattice, melt, quench, check); writes OUT/prepared.gsd when given.
    Returns (State, check dict)."""
    from .protocol import prepare as _prepare

    return _prepare(config, out_dir, log=logger.info, progress=progress)


def analyze(path, out_dir=None, **options) -> dict:
    """Every observable over a trajectory (``densesusp.analysis.driver.analyze``); returns the summary dict."""
    from .analysis.driver import analyze as _analyze

    options.setdefault("progress", False)
    return _analyze(path, out_dir, **options)


def __getattr__(name):
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'densesusp' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = ["__version__", "logger", "run", "prepare", "analyze", *_EXPORTS]
