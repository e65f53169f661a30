"""Run-level driver: every observable over the frames of a trajectory.

:class:`RunAnalysis` (a :class:`~densesusp.analysis.base.TrajectoryAnalysis`) applies :func:`analyze_frame` to each
frame and keeps the per-frame scalars, the running sums of the profiles and the last frame's objects;
``analyze(path, out_dir)`` runs it and writes the files below. It reads ``trajectory.gsd`` (``path`` a run directory or a .gsd file), applies each
analysis class to frames ``start:stop:stride`` with a progress bar, and writes into ``out_dir``:

- ``summary.json``: parameters, per-frame scalars (step, strain, ordered_fraction, mean_psi6, mean_psi4,
  mean_q4, mean_q6, layered, layer_spacing, n_layers, layer_contrast, crystallinity and the top Bragg peak (frames up to
  ``STRUCTURE_FACTOR_MAX_N`` particles: the cost grows as N²), the hexagonal and square domains (:mod:`.domains`:
  fraction, count, largest and its share of a layer, span, elongation, angle to the flow), mean_local_phi and the
  modes of the local φ distribution, high_stress_fraction, the stress quantile threshold and the local φ modes of the
  particles above it, contact-network numbers), and the rheology of ``thermo.csv`` when present
  (:func:`~densesusp.analysis.steady.steady_viscosity`: ``eta_r`` mean ± sem, the window, the steady verdict, and
  the statistics of every thermo column over the window);
- ``particles.npz``: per particle of the last analysed frame (psi6, psi4, psi6_coarse, psi4_coarse, q4, q6,
  w4hat, w6hat, local_phi, hex_domain and square_domain labels (−1: none), sigma_xz and its parts when present, cluster label with contacts, positions);
- ``rho_z.csv``, ``psi6_z.csv``, ``gr_xy.csv``, ``gr3d.csv``: profiles of the last frame, with the mean over
  the analysed frames beside it;
- spheres of several kinds (docs/model.md, Sizes: a frame with several sizes or types): ``gr_partial.csv``, the
  partial g_αβ(r) of every species pair of the last frame (:class:`~.pair_correlation.PartialRDF`), the species'
  names and counts in the per-frame scalars, and each particle's ``radius`` and ``species`` in particles.npz. The
  local φ is then that of the real volumes, the contacts (without a contact table) size-aware; ψ6, ψ4, the layers
  and Steinhardt's q_l ignore the sizes (their neighbour ranges are in d).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from .. import schema
from ..errors import InputError
from .base import TrajectoryAnalysis
from .bond_order import LayerBondOrder
from .contacts import ContactNetwork
from .density import DensityProfile
from .frame import missing_notes, resolve_trajectory, run_has_friction
from .domains import KINDS as DOMAIN_KINDS
from .domains import LayerDomains
from .local_density import RADIUS as LOCAL_PHI_RADIUS
from .local_density import LocalVolumeFraction, histogram_modes, local_phi_radius
from .pair_correlation import RDF3D, InLayerRDF, PartialRDF
from .rheology import thermo_note
from .steady import steady_viscosity
from .summary_schema import describe, writer_version
from .steinhardt import SteinhardtOrder
from .structure_factor import StructureFactor
from .stress import StressLocalisation, TimeAveragedStress


def _write_csv(path: Path, header, columns) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([f"{v:.8g}" for v in row])


def _clean(x):
    """JSON-safe scalars (NaN → None)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


STRUCTURE_FACTOR_MAX_N = 40000  # S(k) over the first-peak shell: 0.2 s at N = 2048, 3.4 s at 16,000, 83 s at 108,000


def frame_ranges(frame, gr_r_max: float = 5.0, local_radius: float = LOCAL_PHI_RADIUS) -> tuple[dict, list[str]]:
    """The ranges a frame's box allows — the local-φ radius, g(r_xy)'s and the 3D g(r)'s r_max — and a note for
    each one clamped below what was asked (summary.json: ``parameters`` and ``notes``)."""
    box = frame.box
    used = {"local_phi_radius": local_phi_radius(box, local_radius),
            "gr_xy_r_max": min(gr_r_max, 0.999 * 0.5 * min(box.lx, box.ly)),
            "gr3d_r_max": min(gr_r_max, 0.9 * 0.5 * min(box.lx, box.ly, box.lz))}
    asked = {"local_phi_radius": local_radius, "gr_xy_r_max": gr_r_max, "gr3d_r_max": gr_r_max}
    why = {"local_phi_radius": "0.49 x the smallest box length", "gr_xy_r_max": "half the smallest in-plane length",
           "gr3d_r_max": "0.45 x the smallest box length"}
    notes = [f"{k} clamped from {asked[k]:g} d to {used[k]:.4g} d ({why[k]}, box {box.lx:.4g} x {box.ly:.4g} x "
             f"{box.lz:.4g} d)" for k in used if used[k] < asked[k]]
    return used, notes


def analyze_frame(frame, *, layer_tolerance=0.45, psi_mode="nearest", gr_r_max=5.0, local_radius=LOCAL_PHI_RADIUS,
                  stress_threshold=15000.0, stress_quantile=0.99, contacts=True, steinhardt=True, rdf3d=True,
                  gr_xy=True, domains=True):
    """All observables of one frame: returns (scalars dict, objects dict)."""
    ranges, _ = frame_ranges(frame, gr_r_max, local_radius)
    objs = {}
    objs["density"] = DensityProfile().compute(frame)
    objs["order"] = LayerBondOrder(layer_tolerance=layer_tolerance, mode=psi_mode).compute(frame)
    objs["local_phi"] = LocalVolumeFraction(ranges["local_phi_radius"]).compute(frame)
    if gr_xy:
        objs["gr_xy"] = InLayerRDF(r_max=ranges["gr_xy_r_max"], layer_tolerance=layer_tolerance).compute(frame)
    if rdf3d:
        objs["gr3d"] = RDF3D(r_max=ranges["gr3d_r_max"], clamp=True).compute(frame)
    names, kinds = frame.species
    if rdf3d and len(names) > 1:
        objs["gr_partial"] = PartialRDF(r_max=ranges["gr3d_r_max"]).compute(frame)
    if steinhardt:
        objs["steinhardt"] = SteinhardtOrder().compute(frame)
    if frame.n <= STRUCTURE_FACTOR_MAX_N:
        objs["structure_factor"] = StructureFactor().compute(frame)
    if frame.stress is not None:
        objs["stress"] = StressLocalisation(stress_threshold, stress_quantile).compute(
            frame, local_phi=objs["local_phi"].local_phi)
    if contacts and frame.contacts is not None:
        objs["contacts"] = ContactNetwork().compute(frame)
    d, o, lp = objs["density"], objs["order"], objs["local_phi"]
    s = {
        "step": int(frame.step), "strain": float(frame.strain), "n_particles": frame.n,
        "volume_fraction": frame.volume_fraction,
        "ordered_fraction": o.ordered_fraction, "mean_psi6": o.mean_psi6, "mean_psi4": o.mean_psi4,
        "mean_psi6_coarse": float(o.psi6_coarse.mean()), "mean_psi4_coarse": float(o.psi4_coarse.mean()),
        "layered": d.layered, "layer_spacing": d.layer_spacing, "n_layers": d.n_layers, "layer_contrast": d.contrast,
        "layer_noise_contrast": d.noise_contrast,
        "mean_local_phi": float(lp.local_phi.mean()), "std_local_phi": float(lp.local_phi.std()),
        "local_phi_radius": lp.radius,  # 5 d unless the box is smaller (frame_ranges)
    }
    if len(names) > 1:
        s.update(species=list(names), species_counts=np.bincount(kinds, minlength=len(names)).tolist())
    if domains:
        objs["domains"] = LayerDomains(layer_tolerance=layer_tolerance).compute(
            frame, order=o, layer_spacing=d.layer_spacing if d.layered else None)
        in_domain = {kind: objs["domains"].labels[kind] >= 0 for kind in DOMAIN_KINDS}
        for kind, member in in_domain.items():
            s.update(objs["domains"].summary(kind))
            # is the order denser? (the paper: 0.58 ordered, 0.49 defects)
            s[f"local_phi_in_{kind}_domains"] = float(lp.local_phi[member].mean()) if member.any() else None
    s["local_phi_modes"] = [list(m) for m in histogram_modes(lp.local_phi)]
    s["local_phi_percentiles_1_99"] = [float(v) for v in np.percentile(lp.local_phi, [1, 99])]
    if "steinhardt" in objs:
        s["mean_q4"] = objs["steinhardt"].mean_q4
        s["mean_q6"] = objs["steinhardt"].mean_q6
        s["mean_w6hat"] = float(np.mean(objs["steinhardt"].w6hat))
    if "structure_factor" in objs:
        top = objs["structure_factor"].peaks(1)
        s["crystallinity"] = objs["structure_factor"].crystallinity
        if top:
            s.update(bragg_index=list(top[0]["n"]), bragg_spacing=top[0]["spacing"],
                     bragg_normal=list(top[0]["normal"]))
    if "stress" in objs:
        st = objs["stress"]
        s.update(high_stress_fraction=st.high_fraction, stress_threshold=st.threshold,
                 stress_quantile=st.quantile, stress_quantile_threshold=st.quantile_threshold,
                 mean_phi_high_stress=st.mean_phi_high, mean_sigma_xz=float(st.sigma_xz.mean()),
                 high_stress_phi_modes=[list(m) for m in histogram_modes(lp.local_phi[st.high_stress_quantile])],
                 mean_phi_high_stress_quantile=st.mean_phi_high_quantile)
        if "domains" in objs:  # where the top particles sit: in hexagonal or square domains, against everyone
            for kind, member in in_domain.items():
                s[f"high_stress_in_{kind}_domains"] = float(member[st.high_stress_quantile].mean())
    if "contacts" in objs:
        c = objs["contacts"]
        s.update(n_contacts=c.n_contacts, mean_coordination=c.mean_coordination, n_clusters=c.n_clusters,
                 largest_cluster_size=c.largest_cluster_size, largest_cluster_fraction=c.largest_cluster_fraction,
                 percolating=c.largest_percolates, percolation_dimension=c.dimension(),
                 percolation_directions=[bool(v) for v in c.cluster_directions[c.largest_cluster]])
    return s, objs


class RunAnalysis(TrajectoryAnalysis):
    """Every observable of :func:`analyze_frame` over a trajectory, in ``results``: ``per_frame`` (scalars),
    ``sums`` (profiles), ``last`` ((frame, objects) of the last frame), ``time_averaged`` (σ^i_xz over the
    frames)."""

    PROFILES = (("rho", "density", "rho"), ("psi6_z", "order", "psi6_z"), ("psi4_z", "order", "psi4_z"),
                ("gr_xy", "gr_xy", "gr_all"), ("gr3d", "gr3d", "gr"))

    def __init__(self, **frame_options):
        super().__init__()
        self.frame_options = frame_options

    def _prepare(self) -> None:
        r = self.results
        r.per_frame, r.sums, r.last = [], {}, None
        r.time_averaged = TimeAveragedStress()

    def _single_frame(self, frame) -> None:
        r = self.results
        s, objs = analyze_frame(frame, **self.frame_options)
        r.per_frame.append(s)
        r.time_averaged.accumulate(frame)
        for key, name, attr in self.PROFILES:
            val = getattr(objs[name], attr)
            if key in r.sums and r.sums[key].shape == val.shape:
                r.sums[key] += val
            else:
                r.sums[key] = val.astype(float).copy()
        r.last = (frame, objs)


def analyze(path, out_dir=None, start: int = 0, stop: int | None = None, stride: int = 1, progress: bool = False,
            layer_tolerance: float = 0.45, psi_mode: str = "nearest", stress_threshold: float = 15000.0,
            stress_quantile: float = 0.99, strain_window: float = 5.0) -> dict:
    """Analyse frames ``start:stop:stride`` of a run; writes into ``out_dir`` (default RUN/analysis).

    Returns the summary dict (also written as summary.json). ``progress``: frames done on stderr (a bar on a
    terminal, plain lines elsewhere: :class:`densesusp.progress.Progress`); silent by default.
    """
    traj = resolve_trajectory(path)
    out = Path(out_dir) if out_dir is not None else traj.parent / schema.ANALYSIS
    if out.exists() and not out.is_dir():
        raise InputError(f"analyze: --out {str(out)!r} is a file, not a directory")
    ra = RunAnalysis(layer_tolerance=layer_tolerance, psi_mode=psi_mode, stress_threshold=stress_threshold,
                     stress_quantile=stress_quantile)
    bar = None

    def tick(frame):
        nonlocal bar
        if bar is None:
            from ..progress import Progress

            bar = Progress(len(ra.frames), 0, True, "analyze", "frame")
        bar.update(len(ra.results.per_frame))

    try:
        ra.run(traj, start, stop, stride, progress=tick if progress else None)
    finally:
        if bar is not None:
            bar.close()
    out.mkdir(parents=True, exist_ok=True)  # after the frames were read: a trajectory refused leaves nothing behind
    res = ra.results
    indices, n_total, per_frame, sums, tavg = ra.frames, ra.n_frames_total, res.per_frame, res.sums, res.time_averaged
    nf = len(per_frame)
    frame, objs = res.last
    # ------------------------------------------------------------ particles.npz
    o, st, lp = objs["order"], objs.get("steinhardt"), objs["local_phi"]
    arrays = dict(positions=frame.positions, psi6=o.psi6, psi4=o.psi4, psi6_coarse=o.psi6_coarse,
                  psi4_coarse=o.psi4_coarse, local_phi=lp.local_phi, n_local=lp.n_local,
                  layer_coordination=o.shell_count, step=np.array(frame.step), strain=np.array(frame.strain),
                  box=np.array(frame.box.gsd_box()))
    if "domains" in objs:
        arrays.update({f"{kind}_domain": objs["domains"].labels[kind] for kind in DOMAIN_KINDS})
    if frame.radii is not None or "gr_partial" in objs:
        arrays.update(radius=frame.radius, species=frame.species[1])
    if st is not None:
        arrays.update(q4=st.q4, q6=st.q6, w4hat=st.w4hat, w6hat=st.w6hat)
    if frame.stress is not None:
        arrays["sigma_xz"] = frame.stress[:, 2]
        arrays["sigma_zx"] = frame.stress[:, 6]
        arrays["stress"] = frame.stress
        arrays["high_stress"] = objs["stress"].high_stress
        if tavg.n_frames > 1:
            arrays["sigma_xz_time_averaged"] = tavg.sigma_xz
        for k, v in frame.stress_xz_parts.items():
            arrays[f"sigma_xz_{k}"] = v
    if "contacts" in objs:
        arrays["cluster"] = objs["contacts"].labels
        arrays["contact_coordination"] = objs["contacts"].coordination
    np.savez_compressed(out / "particles.npz", **arrays)
    # ------------------------------------------------------------ profiles
    d = objs["density"]
    _write_csv(out / "rho_z.csv", ["z", "rho", "rho_mean"], [d.z, d.rho, sums["rho"] / nf])
    _write_csv(out / "psi6_z.csv", ["z", "psi6", "psi4", "psi6_mean", "psi4_mean", "count"],
               [o.z, o.psi6_z, o.psi4_z, sums["psi6_z"] / nf, sums["psi4_z"] / nf, o.slice_count])
    g = objs["gr_xy"]
    _write_csv(out / "gr_xy.csv", ["r", "g_all", "g_all_mean"] + [f"g_z{zc:.3f}" for zc in g.z],
               [g.r, g.gr_all, sums["gr_xy"] / nf] + list(g.gr))
    g3 = objs["gr3d"]
    _write_csv(out / "gr3d.csv", ["r", "g", "g_mean"], [g3.r, g3.gr, sums["gr3d"] / nf])
    if "gr_partial" in objs:
        gp, k = objs["gr_partial"], len(objs["gr_partial"].species)
        pairs = [(a, b) for a in range(k) for b in range(a, k)]
        _write_csv(out / "gr_partial.csv", ["r"] + [f"g_{gp.species[a]}{gp.species[b]}" for a, b in pairs],
                   [gp.r] + [gp.gr[a, b] for a, b in pairs])
    # ------------------------------------------------------------ summary
    ranges, notes = frame_ranges(frame)
    if g3.r.size and g3.r[-1] + 0.5 * (g3.r[1] - g3.r[0]) < ranges["gr3d_r_max"] - 1e-9:  # RDF3D's own limit
        reached = float(g3.r[-1] + 0.5 * (g3.r[1] - g3.r[0]))
        notes.append(f"gr3d_r_max: the 3D g(r) reaches {reached:.4g} d, not {ranges['gr3d_r_max']:.4g} d (half the "
                     "sheared box's smallest width)")
        ranges["gr3d_r_max"] = reached
    if frame.n > STRUCTURE_FACTOR_MAX_N:
        notes.append(f"structure factor not computed: N = {frame.n} > {STRUCTURE_FACTOR_MAX_N} (its cost grows as "
                     "N^2)")
    summary = {
        "schema": describe(), "densesusp_version": writer_version(),
        "trajectory": str(traj), "frames": indices, "n_frames_total": n_total,
        "parameters": {"frames": [start, stop, stride], "layer_tolerance": layer_tolerance, "psi_mode": psi_mode,
                       "ordered_threshold": 0.6, "slice_width": 2.0, "local_phi_radius_requested": LOCAL_PHI_RADIUS,
                       "gr_r_max_requested": 5.0, **ranges, "gr_bin": 0.05,
                       "structure_factor": frame.n <= STRUCTURE_FACTOR_MAX_N, "stress_threshold": stress_threshold,
                       "stress_quantile": stress_quantile, "steinhardt_neighbors": 12},
        "per_frame": per_frame,
        "last": per_frame[-1],
        "layer_peaks_last": objs["density"].peaks.tolist(),
        "notes": missing_notes(frame, run_has_friction(traj.parent)) + notes,
    }
    if frame.stress is not None and tavg.n_frames > 1:
        ta = StressLocalisation(stress_threshold, stress_quantile).compute(sigma_xz=tavg.sigma_xz,
                                                                           local_phi=lp.local_phi)
        summary["time_averaged_stress"] = {"n_frames": tavg.n_frames, "high_stress_fraction": ta.high_fraction,
                                           "quantile_threshold": ta.quantile_threshold}
    thermo = traj.parent / schema.THERMO
    if thermo.is_file():
        note = thermo_note(traj.parent)
        if note:
            summary["notes"].append(note)
            summary["thermo_incomplete"] = note
        summary["parameters"]["strain_window_requested"] = strain_window
        try:  # the one η_r of the run: the same window, mean, error and verdict as report and sweep
            summary["rheology"] = steady_viscosity(thermo, window=strain_window)
            used = summary["rheology"]["window"]
            summary["parameters"]["strain_window"] = used
            if used < strain_window:
                summary["notes"].append(f"strain_window shortened from {strain_window:g} to {used:.4g}: a third of "
                                        "the strain the run travelled (the steady window rule, docs/data_model.md)")
        except (ValueError, StopIteration) as exc:  # a thermo table without the needed columns
            summary["rheology"] = {"error": str(exc)}
            summary["notes"].append(f"rheology not computed: {exc}")
        from .rheometer import rheometer_summary  # normal stresses, oscillatory moduli, stress control

        summary["rheometer"] = rheometer_summary(traj.parent, strain_window)
    else:
        summary["notes"].append(f"rheology not computed: no thermo.csv beside {traj.name}")
    with open(out / schema.SUMMARY, "w") as fh:
        json.dump(_clean(summary), fh, indent=1)
    return summary
