"""Native engine: our own numba implementation of the model (cell/Verlet lists, one kernel module per force law)."""

from .engine import ForceSettings, NativeEngine, SimulationUnstable

__all__ = ["ForceSettings", "NativeEngine", "SimulationUnstable"]
