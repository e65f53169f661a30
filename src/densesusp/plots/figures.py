"""The paper's figures, each a function that takes data and writes one PNG (matplotlib's object-oriented API: no
backend is chosen, :mod:`.canvas`).

The figures of one analysis take its computed object (``inlayer_gr(InLayerRDF(...).compute(frame), out)``), which
draws itself with its ``plot(ax)``; given a Frame instead, they compute it with the figure's parameters. Run-level
figures read a run directory (thermo.csv, trajectory.gsd frames); sweep-level figures read the sweep
summary rows. Every function returns the path it wrote, or None when the data do not support the figure; with
``out=None`` it returns the open matplotlib Figure instead (what the tests compare with the data).
Viscosities are plotted as η_r = η/η0 = 1 + σ_xz/(η0 γ̇) everywhere (run and sweep figures alike).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.base import Compute
from ..analysis.bond_order import LayerBondOrder
from ..analysis.density import DensityProfile
from ..analysis.domains import LayerDomains
from ..analysis.local_density import LocalVolumeFraction, histogram_modes, local_phi_radius
from ..analysis.pair_correlation import InLayerRDF
from ..analysis.steinhardt import SteinhardtOrder
from ..analysis.stress import StressLocalisation
from ..rundir import RunDirectory
from .canvas import save, subplots
from .rheology import legend_outside, plain_log_labels


def _save(fig, path: Path | None):
    return save(fig, path, dpi=110)


def _computed(obj, make):
    """An analysis as given when it is computed, else ``make().compute(obj)`` (a Frame); and the frame's strain
    (None for a computed object: the title then leaves the strain out)."""
    if isinstance(obj, Compute):
        return obj, None
    return make().compute(obj), obj.strain


def _at(strain) -> str:
    return f", γ = {strain:.2f}" if strain is not None else ""


def profile_offset(frames_rho) -> float:
    """Vertical offset between stacked ρ(z) curves: the largest peak-to-trough range, so curves never cross."""
    return float(max(np.ptp(r) for r in frames_rho)) * 1.05 if len(frames_rho) else 0.0


def density_profiles(frames, out: Path | None, clock=None, clock_name: str = "t/T") -> Path:
    """ρ(z) at several strains, each curve shifted up by k × offset (shear-induced layering: peaks ≈ 0.9 d apart);
    ``clock``: the frames' values on another axis (an oscillation's cycles), named ``clock_name`` in the labels."""
    fig, ax = subplots(figsize=(8.5, 4.5), constrained_layout=True)
    profiles = [f if isinstance(f, Compute) else DensityProfile(bin_width=0.1).compute(f) for f in frames]
    offset = profile_offset([d.rho for d in profiles])
    for k, (f, d) in enumerate(zip(frames, profiles)):
        layers = f"{d.n_layers} layers" if d.layered else "not layered"
        when = f"{clock_name} = {clock[k]:.2f}" if clock is not None else (
            f"γ = {f.strain:.2f}" if not isinstance(f, Compute) else f"profile {k}")
        d.plot(ax, offset * k, label=f"{when} (+{offset * k:.2f}; {layers})")
    ax.set_xlabel("z / d (gradient)")
    ax.set_ylabel(f"ρ(z) (d⁻³), curves offset by {offset:.2f}")
    ax.set_title("density profile along the gradient")
    ax.legend(frameon=False, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the curves
    return _save(fig, out)


def inlayer_gr(frame, out: Path) -> Path:
    """g(r_xy) within layers at several heights z (slice width 2 d): a computed InLayerRDF, or a frame."""
    g, strain = _computed(frame, lambda: InLayerRDF(r_max=min(5.0, 0.49 * min(frame.box.lx, frame.box.ly))))
    fig, ax = subplots(figsize=(6.5, 4), constrained_layout=True)
    g.plot(ax)
    ax.set_title(f"in-layer pair correlation{_at(strain)}")
    legend_outside(ax, fontsize=7)
    return _save(fig, out)


def cell_edges(centres) -> np.ndarray:
    """Edges of cells centred on increasing ``centres``: midpoints inside, half a spacing beyond the ends."""
    c = np.asarray(centres, dtype=float)
    if len(c) == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def psi6_vs_strain(frames, out: Path | None, clock=None, clock_label: str = "strain γ") -> Path:
    """ψ6(z) against strain as a map (ordered layers appear as bright bands): row k is the frame at strain γ_k,
    drawn over the cell [midpoint to γ_{k−1}, midpoint to γ_{k+1}], so each strain sits at its cell's centre.
    ``clock``: the frames' values on another increasing axis (the cycles of an oscillation, whose strain goes back
    and forth), labelled ``clock_label``."""
    rows, strains, z = [], [], None
    for f in frames:
        o = LayerBondOrder().compute(f)
        rows.append(np.asarray(o.psi6_z))
        strains.append(f.strain)
        z = np.asarray(o.z)
    if clock is not None:
        strains = [float(v) for v in clock]
    width = min(len(r) for r in rows)
    data = np.array([r[:width] for r in rows])
    fig, ax = subplots(figsize=(6.5, 4), constrained_layout=True)
    im = ax.pcolormesh(cell_edges(z[:width]), cell_edges(strains), data, vmin=0, vmax=1, cmap="viridis",
                       shading="flat")
    fig.colorbar(im, ax=ax, label="ψ6(z)")
    ax.set_xlabel("z / d")
    ax.set_ylabel(clock_label)
    ax.set_title(f"in-layer hexagonal order against {clock_label.split()[0]}")
    return _save(fig, out)


def _densest_layer(frame, tol=0.45):
    d = DensityProfile().compute(frame)
    peaks = np.asarray(d.peaks)
    z0 = float(peaks[np.argmax(np.interp(peaks, d.z, d.rho))]) if len(peaks) else 0.5 * frame.box.lz
    dz = frame.positions[:, 2] - z0
    dz -= frame.box.lz * np.round(dz / frame.box.lz)
    return np.abs(dz) < tol, z0


def _discs(ax, xy, values, cmap, vmin, vmax, diameter=1.0):
    """Particles as discs of the true diameter (data units), coloured by ``values``."""
    from matplotlib.collections import EllipseCollection

    n = len(xy)
    col = EllipseCollection(np.full(n, diameter), np.full(n, diameter), np.zeros(n), units="xy", offsets=xy,
                            offset_transform=ax.transData, cmap=cmap, edgecolors="none")
    col.set_array(np.asarray(values, dtype=float))
    col.set_clim(vmin, vmax)
    ax.add_collection(col)
    return col


def layer_snapshots(frame, out: Path | None) -> Path:
    """The densest layer seen from above (x–y), coloured by ψ6, by ψ4 (square-lattice defect chains) and by the
    domains of :class:`~densesusp.analysis.domains.LayerDomains` (hexagonal, square, neither); the particles are
    drawn to scale (discs of diameter d)."""
    from matplotlib.colors import ListedColormap

    o = LayerBondOrder().compute(frame)
    dom = LayerDomains().compute(frame, order=o)
    sel, z0 = _densest_layer(frame)
    pos = frame.positions[sel]
    box = frame.box
    kind = np.where(dom.labels["hex"][sel] >= 0, 1.0, np.where(dom.labels["square"][sel] >= 0, 2.0, 0.0))
    n_hex, n_sq = (len(np.unique(dom.labels[k][sel][dom.labels[k][sel] >= 0])) for k in ("hex", "square"))
    fig, axes = subplots(1, 3, figsize=(16, 5.2), constrained_layout=True)
    layer = f", layer |z − {z0:.1f}| < 0.45 d"
    # (axis, values, name, where, colour map, upper limit, colour-bar ticks and labels: None for a continuous bar)
    panels = ((axes[0], o.psi6[sel], "ψ6", layer, "coolwarm", 1.0, None),
              (axes[1], o.psi4[sel], "ψ4", layer, "coolwarm", 1.0, None),
              (axes[2], kind, f"domains: {n_hex} hexagonal, {n_sq} square", "",
               ListedColormap(["0.8", "tab:blue", "tab:red"]), 2.0,
               ([1 / 3, 1, 5 / 3], ["neither", "ψ̄6 > 0.6", "ψ̄4 > 0.3, > ψ̄6"])))
    for ax, values, name, where, cmap, vmax, categories in panels:
        col = _discs(ax, pos[:, :2], values, cmap, 0, vmax)
        ax.set_xlim(-0.5, box.lx + 0.5)
        ax.set_ylim(-0.5, box.ly + 0.5)
        ax.set_aspect("equal")
        ax.set_xlabel("x / d (flow)")
        ax.set_ylabel("y / d (vorticity)")
        ax.set_title(f"{name}{where}, γ = {frame.strain:.2f}", fontsize=9)
        if categories is None:
            fig.colorbar(col, ax=ax, shrink=0.8, label=name)
        else:
            bar = fig.colorbar(col, ax=ax, shrink=0.8, ticks=categories[0])
            bar.ax.set_yticklabels(categories[1])
    return _save(fig, out)


def local_phi_snapshot(frame, out: Path) -> Path:
    """A slab through the box (x–z, |y − Ly/2| < 1) coloured by the local volume fraction within
    :func:`~densesusp.analysis.local_density.local_phi_radius` (5 d, less in a small box)."""
    radius = local_phi_radius(frame.box)
    lp = LocalVolumeFraction(radius).compute(frame)
    sel = np.abs(frame.positions[:, 1] - 0.5 * frame.box.ly) < 1.0
    fig, ax = subplots(figsize=(6.5, 5.5), constrained_layout=True)
    values = lp.local_phi[sel]
    sc = _discs(ax, frame.positions[sel][:, [0, 2]], values, "magma", float(values.min()), float(values.max()))
    fig.colorbar(sc, ax=ax, label=f"local φ (r = {radius:g} d)")
    ax.set_xlim(-0.5, frame.box.lx + 0.5)
    ax.set_ylim(-0.5, frame.box.lz + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x / d (flow)")
    ax.set_ylabel("z / d (gradient)")
    ax.set_title(f"local volume fraction, slab |y − Ly/2| < d, γ = {frame.strain:.2f}")
    return _save(fig, out)


def pair_correlation_3d(frame, out: Path | None) -> Path:
    """The 3D g(r) (freud on the sheared box) of a computed RDF3D or a frame: liquid peaks near 1 d, 2 d; crystal
    split peaks."""
    from ..analysis.pair_correlation import RDF3D

    g, strain = _computed(frame, lambda: RDF3D(r_max=min(5.0, 0.9 * (0.5 * min(frame.box.lx, frame.box.ly,
                                                                                frame.box.lz))), clamp=True))
    fig, ax = subplots(figsize=(6.5, 4), constrained_layout=True)
    g.plot(ax)
    ax.set_title(f"3D pair correlation{_at(strain)}")
    return _save(fig, out)


def structure_factor(frame, out: Path | None, k_min: float = 2.0, k_max: float = 12.0) -> Path | None:
    """S(k) at the wave vectors of the sheared box's reciprocal lattice, against |k|, with the bin means; Bragg
    peaks of a crystal stand out by a factor ~N. A computed StructureFactor, or a frame (None above N = 20000)."""
    from ..analysis.structure_factor import StructureFactor

    if not isinstance(frame, Compute) and frame.n > 20000:  # the direct sum costs N × M
        return None
    sf, strain = _computed(frame, lambda: StructureFactor(k_min=k_min, k_max=k_max))
    fig, ax = subplots(figsize=(6.5, 4), constrained_layout=True)
    sf.plot(ax)
    ax.set_title(f"structure factor{_at(strain)} (crystallinity S_max/N = {sf.crystallinity:.2f})")
    legend_outside(ax)
    return _save(fig, out)


def stress_localisation(frame, out: Path) -> Path | None:
    """φ_l histogram of all vs high-stress particles, and the σ^i_xz distribution."""
    if frame.stress is None:
        return None
    radius = local_phi_radius(frame.box)
    lp = LocalVolumeFraction(radius).compute(frame)
    st = StressLocalisation().compute(frame, local_phi=lp.local_phi)
    high = st.high_stress if st.high_stress.any() else st.sigma_xz >= st.quantile_threshold
    fig, (a1, a2) = subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    bins = np.linspace(lp.local_phi.min(), lp.local_phi.max(), 30)
    a1.hist(lp.local_phi, bins=bins, density=True, alpha=0.6, label="all")
    a1.hist(lp.local_phi[high], bins=bins, density=True, alpha=0.6, label=f"high stress ({high.mean():.1%})")
    for phi, _ in histogram_modes(lp.local_phi):
        a1.axvline(phi, color="C0", ls=":", lw=1)
        a1.annotate(f" {phi:.3f}", (phi, 0.97), xycoords=("data", "axes fraction"), ha="left", va="top",
                    fontsize=8, color="C0")
    a1.set_xlabel(f"local φ within {radius:.3g} d (dotted: the modes)")
    a1.set_ylabel("probability density")
    legend_outside(a1)
    a2.hist(st.sigma_xz, bins=80, log=True, color="C2")
    a2.axvline(st.threshold, color="k", ls="--", label=f"σ_t = {st.threshold:g}")
    a2.axvline(st.quantile_threshold, color="C3", ls=":", label=f"{st.quantile:.0%} quantile")
    a2.set_xlabel("σ^i_xz (stress × volume, kT units)")
    a2.set_ylabel("count")
    legend_outside(a2)
    a1.set_title("local φ (r = 5 d) of all and high-stress particles")
    a2.set_title("per-particle σ_xz (instantaneous, Brownian incl.)")
    return _save(fig, out)


def steinhardt_maps(frame, out: Path) -> Path:
    """q4–q6 and ŵ4–ŵ6 distributions with the fcc, hcp and bcc values marked (a computed SteinhardtOrder, or a
    frame)."""
    s, _ = _computed(frame, SteinhardtOrder)
    fig, (a1, a2) = subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    s.plot(a1, "q")
    s.plot(a2, "w")
    legend_outside(a1)
    a1.set_title("Steinhardt q4–q6 (12 nearest neighbours)")
    a2.set_title("Steinhardt ŵ4–ŵ6 (12 nearest neighbours)")
    return _save(fig, out)


def contact_network(frame, out: Path) -> Path | None:
    """Contacts between high-stress particles in a slab (friction runs), x–z view."""
    if frame.contacts is None or len(frame.contacts) == 0:
        return None
    pairs = np.asarray(frame.contacts)
    pos = frame.positions
    high = None
    if frame.stress is not None:
        st = StressLocalisation().compute(frame)
        high = st.sigma_xz >= st.quantile_threshold if not st.high_stress.any() else st.high_stress
    fig, ax = subplots(figsize=(6.5, 6), constrained_layout=True)
    box = frame.box
    for i, j in pairs:
        if high is not None and not (high[i] and high[j]):
            continue
        d = box.minimum_image((pos[j] - pos[i])[None].copy())[0]
        ax.plot([pos[i, 0], pos[i, 0] + d[0]], [pos[i, 2], pos[i, 2] + d[2]], color="C3", lw=0.6)
    ax.set_xlim(0, box.lx)
    ax.set_ylim(0, box.lz)
    ax.set_aspect("equal")
    ax.set_xlabel("x / d")
    ax.set_ylabel("z / d")
    ax.set_title("contact network of high-stress particles (projection)")
    return _save(fig, out)


def stress_through_switch(parent_dir: Path, child_dir: Path, out: Path) -> Path:
    """Shear stress against strain through the switch from frictionless to frictional contacts (strain-bin means,
    the zero-mean Brownian virial left out)."""
    fig, ax = subplots(figsize=(6.5, 4), constrained_layout=True)
    for d, label, color in ((parent_dir, "frictionless", "C0"), (child_dir, "friction on", "C3")):
        t = RunDirectory(d).thermo()
        sxz = t["sigma_xz"] - t.get("sigma_xz_brownian", 0.0)
        ax.plot(*strain_binned(t["strain"], sxz), color=color, label=label)
    ax.set_xlabel("strain γ")
    ax.set_ylabel("σ_xz without the Brownian virial (bin means)")
    ax.set_title("shear stress through the friction switch")
    legend_outside(ax)
    return _save(fig, out)


def viscosity_vs_peclet(ensemble: list[dict], out: Path | None) -> Path:
    """The paper's Fig. 1a: η_r against Pe (log axes) with error bars from the replicas (standard error of the mean
    over seeds; one seed: the run's block standard error), and the ordered fraction on the right axis. One series
    per combination of the other axes (friction, φ, any ``sweep.axes`` key); ``ensemble`` rows from sweep.ensemble."""
    fig, ax = subplots(figsize=(7, 5.6), constrained_layout=True)
    ax2 = ax.twinx()
    series: dict[str, list[dict]] = {}
    for r in ensemble:
        series.setdefault(r.get("series", ""), []).append(r)
    for k, (label, sel) in enumerate(sorted(series.items())):
        sel = sorted(sel, key=lambda r: r["peclet"])
        pe = [r["peclet"] for r in sel]
        color = f"C{k}"
        ax.errorbar(pe, [r["eta_r_mean"] for r in sel], yerr=[r["eta_r_sem"] for r in sel], marker="o",
                    color=color, capsize=3, label=f"η_r {label}".strip())
        ax2.errorbar(pe, [r["ordered_fraction_mean"] for r in sel], yerr=[r["ordered_fraction_sem"] for r in sel],
                     marker="s", mfc="none", ls="--", color=color, capsize=2,
                     label=f"ordered fraction {label}".strip())
    n_seeds = sorted({int(r["n_seeds"]) for r in ensemble})
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain_log_labels(ax.xaxis)
    plain_log_labels(ax.yaxis)
    ax.set_xlabel("Pe = 6π η0 a³ γ̇ / kT")
    ax.set_ylabel("η_r = 1 + σ_xz/(η0 γ̇)")
    ax2.set_ylabel("fraction with ψ6 > 0.6")
    ax2.set_ylim(0, 1)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    # below the axes: the right side holds the second axis, and inside it would cover points
    ax.legend(h1 + h2, l1 + l2, frameon=False, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13),
              ncol=2)
    seeds = "/".join(str(n) for n in n_seeds)
    ax.set_title(f"viscosity and order against Pe ({seeds} seed(s) per point, ± s.e.)")
    return _save(fig, out)


def ordered_fraction_series(traj: Path, max_frames: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """(strain, fraction with ψ6 > 0.6) over up to ``max_frames`` evenly spaced frames of a trajectory."""
    from ..analysis.frame import gsd_length, read_frames

    n = gsd_length(traj) if traj.exists() else 0
    if n == 0:
        return np.zeros(0), np.zeros(0)
    stride = max(1, int(np.ceil(n / max_frames)))
    strain, ordered = [], []
    for frame in read_frames(traj, 0, None, stride):
        strain.append(frame.strain)
        ordered.append(LayerBondOrder().compute(frame).ordered_fraction)
    return np.asarray(strain), np.asarray(ordered)


def strain_binned(strain, values, min_width: float = 0.2, max_bins: int = 100, min_bins: int = 10):
    """Means of ``values`` in strain bins of width max(range/max_bins, min(min_width, range/min_bins)) (a short run
    still gets ``min_bins`` bins): (mean strain of each bin's samples, means), so every point lies on the data."""
    strain, values = np.asarray(strain, dtype=float), np.asarray(values, dtype=float)
    if len(strain) == 0:
        return strain, values
    lo, hi = strain[0], strain[-1]
    span = hi - lo
    if not span > 0:
        return np.array([strain.mean()]), np.array([values.mean()])
    width = max(span / max_bins, min(min_width, span / min_bins))
    n_bins = max(int(span / width), 1)
    k = np.clip(((strain - lo) / width).astype(np.int64), 0, n_bins - 1)
    counts = np.bincount(k, minlength=n_bins)
    ok = counts > 0
    return (np.bincount(k, weights=strain, minlength=n_bins)[ok] / counts[ok],
            np.bincount(k, weights=values, minlength=n_bins)[ok] / counts[ok])


def viscosity_and_order_vs_strain(points: list[tuple[float, Path, Path | None]], out: Path) -> Path:
    """The paper's Fig. 1b and 5a with the ordering behind them: for each rate (``(rate, frictionless run,
    frictional continuation or None)``) η against strain, solid frictionless, dashed after the friction switch
    (log scale), and below the ordered fraction (ψ6 > 0.6) of the trajectory frames."""
    from ..analysis.rheology import with_nonbrownian_viscosity

    fig, (ax1, ax2) = subplots(2, 1, figsize=(7.5, 6.5), sharex=True, constrained_layout=True,
                                   gridspec_kw={"height_ratios": [3, 2]})
    for k, (rate, parent, child) in enumerate(sorted(points, key=lambda p: -p[0])):
        color = f"C{k}"
        for run, style, tag in ((parent, "-", ""), (child, "--", ", friction on")):
            rd = RunDirectory(run) if run is not None else None
            if rd is None or not rd.thermo_path.exists():
                continue
            t = with_nonbrownian_viscosity(rd.thermo())
            key = "eta_r_nonbrownian" if "eta_r_nonbrownian" in t else "eta_r"
            s_mid, eta = strain_binned(t["strain"], np.asarray(t[key]))
            ax1.plot(s_mid, np.where(eta > 0, eta, np.nan), style, color=color, lw=1.5, label=f"γ̇ = {rate:g}{tag}",
                     marker="o" if len(s_mid) < 30 else None, ms=3)
            s, f = ordered_fraction_series(rd.trajectory_path)
            if len(s):
                ax2.plot(s, f, style, marker="o", ms=3, color=color, label=f"γ̇ = {rate:g}{tag}")
    ax1.set_yscale("log")
    plain_log_labels(ax1.yaxis)
    ax1.set_ylabel("η_r (non-Brownian estimate, strain-bin means)")
    ax1.set_title("viscosity and order against strain")
    legend_outside(ax1)
    ax2.set_xlabel("strain γ")
    ax2.set_ylabel("fraction with ψ6 > 0.6")
    ax2.set_ylim(0, 1)
    return _save(fig, out)
