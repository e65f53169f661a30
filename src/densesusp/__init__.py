"""densesusp: dense Brownian suspensions of spheres under simple shear (Goyal, Del Gado, Jones, Martys).

Simulate the model of shared/MODEL.md with the native (numba) or LAMMPS engine, and analyse the trajectories:
rheology, layering, in-layer hexagonal order, local density, per-particle stress and contact networks.
"""

__version__ = "0.1.0"
