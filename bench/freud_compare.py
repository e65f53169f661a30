"""Where freud could replace our own code: the numbers and the time of each, side by side, on one frame.

    PYTHONPATH=src python bench/freud_compare.py [--cells 8] [--threads 1]

One dense jittered-fcc frame (4 cells³ particles, φ = 0.54, strain 0.37, analysis/testing.dense_sheared_frame),
after a warm-up (numba kernels compiled, freud imported). For each pair: the largest difference of the results and
the wall time of one call (best of three). docs/analysis.md ("freud") records a run and what was switched.

- local φ: ``LocalVolumeFraction(5)`` (float64 cell list, self included) against freud.density.LocalDensity
  (r_max 5, diameter 0; float32) count + 1;
- ψ6 on slab neighbours: ``LayerBondOrder(mode="cutoff")`` (layer-mates with r_xy < 1.3, |ψ|²) against
  freud.order.Hexatic(k=6) on the same bonds, |ψ|²;
- S(k): ``StructureFactor`` binned by |k| against freud.diffraction.StaticStructureFactorDirect over the same bins;
- clusters: ``ContactNetwork`` on pairs r < 1.05 against freud.cluster.Cluster on the same query (the partition).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

import numpy as np  # noqa: E402


def best(fn, repeat=3):
    out, times = None, []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, min(times)


def same_partition(a, b) -> bool:
    """Two labelings describe the same clusters (up to renaming)."""
    a, b = np.asarray(a), np.asarray(b)
    pairs = np.unique(np.stack([a, b], axis=1), axis=0)
    return len(pairs) == len(np.unique(a)) == len(np.unique(b))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cells", type=int, default=8)
    p.add_argument("--threads", type=int, default=1, help="freud's threads (freud.parallel.set_num_threads)")
    args = p.parse_args(argv)
    import freud

    from densesusp.analysis import ContactNetwork, LayerBondOrder, LocalVolumeFraction, StructureFactor
    from densesusp.analysis.testing import dense_sheared_frame

    freud.parallel.set_num_threads(args.threads)
    warm = dense_sheared_frame(n_cells=4)
    LocalVolumeFraction(3.0).compute(warm), LayerBondOrder().compute(warm), ContactNetwork().compute(warm)
    f = dense_sheared_frame(n_cells=args.cells)
    f.contacts = None
    aq = f.aabb_query()
    print(f"N = {f.n}, box {f.box.lx:.2f}, strain {f.strain:.2f}, freud threads {args.threads}, "
          f"numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}")

    ours, t_ours = best(lambda: LocalVolumeFraction(5.0).compute(f).n_local)

    def freud_ld():
        ld = freud.density.LocalDensity(5.0, 0.0)
        ld.compute(aq)
        return np.asarray(ld.num_neighbors) + 1

    theirs, t_freud = best(freud_ld)
    diff = np.abs(theirs - ours)
    print(f"local phi (R = 5): ours {t_ours:.3f} s, freud LocalDensity {t_freud:.3f} s; "
          f"{int((diff > 0).sum())} particle(s) differ, by up to {diff.max():g} neighbour(s)")

    lbo = LayerBondOrder(mode="cutoff")  # the layer-mates within r_xy < 1.3: slab neighbours
    ours, t_ours = best(lambda: lbo.compute(f).psi6)
    sh = lbo.shell_pairs  # grouped by i, as freud's NeighborList wants
    # freud's Hexatic takes 2D systems only: the frame projected on x–y, the bond vectors' xy parts (which carry
    # the Lees–Edwards image), the same bonds
    flat = np.zeros_like(sh.d, dtype=np.float32)
    flat[:, :2] = sh.d[:, :2]
    nl = freud.locality.NeighborList.from_arrays(f.n, f.n, sh.i, sh.j, flat)
    box2d = freud.box.Box.from_box([f.box.lx, f.box.ly])
    xy = np.zeros((f.n, 3), dtype=np.float32)
    xy[:, :2] = f.freud_positions()[:, :2]
    hexatic = freud.order.Hexatic(k=6)

    def freud_hex():
        hexatic.compute((box2d, xy), neighbors=nl)
        return np.abs(np.asarray(hexatic.particle_order)) ** 2

    theirs, t_freud = best(freud_hex)
    print(f"psi6 on slab neighbours (layer-mates r_xy < 1.3): ours {t_ours:.3f} s (the bond search included), freud "
          f"Hexatic {t_freud:.4f} s (given the same bonds); max |difference| {np.abs(theirs - ours).max():.2g}, "
          f"{int((np.abs(theirs - ours) > 1e-5).sum())} particle(s) differ by > 1e-5 (freud recomputes the bond "
          f"vectors from the 2D positions: a bond across the sheared z face loses its Lees–Edwards shift)")

    sf, t_ours = best(lambda: StructureFactor(k_min=5.5, k_max=9.0).compute(f), repeat=1)
    bins = 14
    sd = freud.diffraction.StaticStructureFactorDirect(bins=bins, k_max=9.0, k_min=5.5)
    _, t_freud = best(lambda: sd.compute(aq, reset=True), repeat=1)
    kk = np.linalg.norm(sf.k, axis=1)
    edges = np.linspace(5.5, 9.0, bins + 1)
    idx = np.clip(np.digitize(kk, edges) - 1, 0, bins - 1)
    ours_binned = np.bincount(idx, weights=sf.S, minlength=bins) / np.maximum(np.bincount(idx, minlength=bins), 1)
    theirs = np.asarray(sd.S_k)
    ok = np.isfinite(theirs) & (np.bincount(idx, minlength=bins) > 0)
    rel = np.abs(theirs[ok] - ours_binned[ok]) / np.maximum(np.abs(ours_binned[ok]), 1e-12)
    print(f"S(k), 5.5 <= |k| <= 9 in {bins} bins: ours {t_ours:.3f} s (per k, then binned), freud "
          f"StaticStructureFactorDirect {t_freud:.3f} s; relative difference of the bin means up to {rel.max():.2g}; "
          f"peak S ours {sf.peak:.4g} (one k), freud's largest bin mean {np.nanmax(theirs):.4g}")

    cn, t_ours = best(lambda: ContactNetwork(contact_distance=1.05).compute(f))
    cl = freud.cluster.Cluster()
    _, t_freud = best(lambda: cl.compute(aq, neighbors={"r_max": 1.05}))
    print(f"clusters of pairs r < 1.05: ours {t_ours:.3f} s (with the percolation windings), freud Cluster "
          f"{t_freud:.3f} s; same partition: {same_partition(cn.labels, cl.cluster_idx)}; clusters ours "
          f"{len(cn.cluster_sizes)}, freud {cl.num_clusters}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
