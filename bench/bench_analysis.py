"""Benchmark of the analysis layer on one 108,000-particle frame (the paper's system size).

    PYTHONPATH=src python bench/bench_analysis.py [--cells 30] [--repeat 1]

Builds a dense jittered-fcc configuration at φ = 0.54 in a sheared box (strain 0.37), with a synthetic
per-particle stress and ~all touching pairs as contacts, times each observable (after a warm-up on a small frame
that compiles the numba kernels) and the total, and reports the peak resident memory (ru_maxrss).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

import numpy as np  # noqa: E402

from densesusp.analysis import (ContactNetwork, DensityProfile, InLayerRDF, LayerBondOrder,  # noqa: E402
                                LayerDomains, LocalVolumeFraction, RDF3D, SteinhardtOrder, StressLocalisation)
from densesusp.analysis.testing import dense_sheared_frame  # noqa: E402


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def run_all(frame, timings=None):
    steps = [
        ("density profile + layers", lambda: DensityProfile().compute(frame)),
        ("psi6/psi4 (nearest 6/4) + coarse + psi6(z)", lambda: LayerBondOrder().compute(frame)),
        ("psi6/psi4 (cutoff 1.3)", lambda: LayerBondOrder(mode="cutoff").compute(frame)),
        ("in-layer g(r_xy, z), r<5", lambda: InLayerRDF(r_max=5.0).compute(frame)),
        ("local phi (R = 5)", lambda: LocalVolumeFraction().compute(frame)),
        ("3D g(r), r<5 (freud)", lambda: RDF3D(r_max=5.0).compute(frame)),
        ("Steinhardt q4 q6 w4 w6 (freud)", lambda: SteinhardtOrder().compute(frame)),
        ("contact network + percolation", lambda: ContactNetwork().compute(frame)),
    ]
    results = {}
    for name, fn in steps:
        t = time.perf_counter()
        results[name] = fn()
        if timings is not None:
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - t
    t = time.perf_counter()
    LayerDomains().compute(frame, order=results["psi6/psi4 (nearest 6/4) + coarse + psi6(z)"])
    if timings is not None:
        timings["hex and square domains (reusing psi)"] = timings.get("hex and square domains (reusing psi)", 0.0) + \
            time.perf_counter() - t
    t = time.perf_counter()
    StressLocalisation().compute(frame, local_phi=results["local phi (R = 5)"].local_phi)
    if timings is not None:
        timings["stress localisation"] = timings.get("stress localisation", 0.0) + time.perf_counter() - t
    return results


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cells", type=int, default=30, help="fcc cells per side (N = 4 cells³; 30 → 108,000)")
    p.add_argument("--repeat", type=int, default=1)
    args = p.parse_args(argv)
    import numba

    # warm-up: compile numba kernels, import freud
    run_all(dense_sheared_frame(n_cells=8))
    base = peak_mb()
    t0 = time.perf_counter()
    frame = dense_sheared_frame(n_cells=args.cells)
    t_build = time.perf_counter() - t0
    timings = {}
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        frame._cache.clear()
        res = run_all(frame, timings)
    total = (time.perf_counter() - t0) / args.repeat
    print(f"N = {frame.n}, phi = {frame.volume_fraction:.3f}, strain = {frame.strain}, contacts = {len(frame.contacts)}, "
          f"threads = {numba.get_num_threads()}, build {t_build:.1f} s")
    print(f"{'observable':48s} {'time (s)':>9s}")
    for name, t in timings.items():
        print(f"{name:48s} {t / args.repeat:9.2f}")
    print(f"{'TOTAL (all observables)':48s} {total:9.2f}")
    print(f"peak RSS {peak_mb():.0f} MB (after warm-up {base:.0f} MB)")
    import tempfile

    from densesusp.analysis.driver import analyze
    from densesusp.analysis.testing import write_gsd

    with tempfile.TemporaryDirectory() as tmp:
        write_gsd(os.path.join(tmp, "trajectory.gsd"), [frame])
        t = time.perf_counter()
        analyze(tmp, os.path.join(tmp, "analysis"), progress=False)
        t_drv = time.perf_counter() - t
    print(f"{'driver analyze() on a 1-frame GSD (read + all + write)':48s} {t_drv:9.2f}")
    print(f"peak RSS incl. driver {peak_mb():.0f} MB")
    b = res["psi6/psi4 (nearest 6/4) + coarse + psi6(z)"]
    print(f"check: <psi6> = {b.mean_psi6:.3f}, <local phi> = {res['local phi (R = 5)'].local_phi.mean():.4f}, "
          f"largest cluster = {res['contact network + percolation'].largest_cluster_size}")


if __name__ == "__main__":
    main()
