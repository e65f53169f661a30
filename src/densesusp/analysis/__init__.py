"""Analysis layer: one freud-style class per observable of shared/MODEL.md ("Observables").

Each class (on :class:`~densesusp.analysis.base.Compute`) is constructed with its parameters, ``compute(system)``
returns self (a Frame, a gsd.hoomd.Frame, a freud NeighborQuery or a (box, points) pair), results are read-only
attributes guarded before a compute, and the equations are in the class's module docstring. :class:`TrajectoryAnalysis` drives a per-frame
analysis over a trajectory; :func:`analyze` applies all of them.

The names below are imported on first use (PEP 562), so ``densesusp --help`` does not pay for scipy and freud.
"""

from importlib import import_module

_WHERE = {
    "Compute": "base", "TrajectoryAnalysis": "base", "as_frame": "base",
    "LayerBondOrder": "bond_order", "ContactNetwork": "contacts", "LayerDomains": "domains", "DensityProfile": "density",
    "Frame": "frame", "frame_from_gsd": "frame", "read_frames": "frame", "LocalVolumeFraction": "local_density",
    "histogram_modes": "local_density",
    "RDF3D": "pair_correlation", "InLayerRDF": "pair_correlation", "PartialRDF": "pair_correlation",
    "Rheology": "rheology",
    "block_average": "rheology", "read_thermo": "rheology", "steady_state_start": "rheology",
    "steady_window": "rheology", "steady_test": "steady", "steady_viscosity": "steady",
    "SteinhardtOrder": "steinhardt", "StressLocalisation": "stress", "TimeAveragedStress": "stress",
    "StructureFactor": "structure_factor",
}


def __getattr__(name):
    if name == "STEINHARDT_REFERENCE":
        return import_module(".steinhardt", __name__).REFERENCE
    if name in _WHERE:
        return getattr(import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def analyze(*args, **kwargs):
    """Run every observable over a trajectory; see :func:`densesusp.analysis.driver.analyze`."""
    from .driver import analyze as _analyze

    return _analyze(*args, **kwargs)


__all__ = [
    "Compute", "TrajectoryAnalysis", "as_frame", "Frame", "frame_from_gsd", "read_frames", "DensityProfile", "InLayerRDF",
    "RDF3D", "PartialRDF", "LayerBondOrder",
    "LocalVolumeFraction", "StructureFactor", "StressLocalisation", "TimeAveragedStress", "ContactNetwork",
    "SteinhardtOrder", "LayerDomains", "histogram_modes",
    "STEINHARDT_REFERENCE", "Rheology", "read_thermo", "block_average", "steady_state_start", "analyze",
    "steady_window", "steady_test", "steady_viscosity",
]
