"""Counter-based random numbers for the Brownian forces.

Every number is a pure function of (seed, step, stream, index, slot) — a SplitMix64 hash — so a run is
reproducible independently of the thread count, the neighbour-list order and restarts: (seed, step) is the
whole RNG state. Numbers are zero-mean uniform with unit variance, ``u = √3 (2U − 1)``, as LAMMPS
``pair brownian`` draws them (uniform rather than Gaussian; both satisfy fluctuation–dissipation).
"""

import numpy as np
from numba import njit, uint64

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2^-53
_SQRT3 = np.sqrt(3.0)

STREAM_PARTICLE = np.uint64(0x1234567)
STREAM_PAIR = np.uint64(0x7654321)


@njit(inline="always", cache=True)
def mix64(x):
    """SplitMix64 finaliser (bijective avalanche of a 64-bit word)."""
    z = uint64(x)
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(inline="always", cache=True)
def counter_key(seed, step, stream, index):
    """The hash key of one particle (stream PARTICLE, index i) or pair (stream PAIR, index i·N + j)."""
    k = mix64(uint64(seed) * _GOLDEN + uint64(step))
    k = mix64(k ^ (uint64(stream) * _GOLDEN))
    return mix64(k ^ uint64(index))


@njit(inline="always", cache=True)
def unit_uniform(key, slot):
    """Zero-mean, unit-variance uniform number number ``slot`` of ``key``: √3 (2U − 1), U ∈ [0, 1)."""
    z = mix64(key + (uint64(slot) + uint64(1)) * _GOLDEN)
    u = float(z >> _S11) * _INV53
    return _SQRT3 * (2.0 * u - 1.0)
