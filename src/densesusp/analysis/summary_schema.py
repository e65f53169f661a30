"""What every key of ``RUN/analysis/summary.json`` means, in which unit: the file carries this table itself.

:func:`describe` returns the ``schema`` block written into summary.json: the schema version, the unit system, a
pointer to docs/data_model.md ("RUN/analysis/summary.json"), and ``definitions`` — for every key of the summary, of
its ``parameters``, of a ``per_frame`` entry (and ``last``) and of ``rheology``, its unit and meaning. Keys that
repeat per domain kind (``hex``, ``square``) are given once with ``{kind}``. :func:`undefined` lists the keys of a
summary that the table does not define (the tests keep it empty, so the table cannot fall behind the driver).

Units: reduced, d = m = kT = η0 = 1 ("d" lengths in sphere diameters, "stress×volume" the per-particle virial in kT,
"1" dimensionless). Version history: 1 — the first self-describing summary (schema, parameters used, notes for
every clamp or fallback, ``rheology`` from :func:`densesusp.analysis.steady.steady_viscosity`).
"""

from __future__ import annotations

SCHEMA_VERSION = 1
DOCS = "docs/data_model.md#runanalysissummaryjson"
UNITS = "reduced: d = m = kT = eta0 = 1 (lengths in d, stress in kT/d^3, time in sqrt(m d^2/kT))"

TOP = {
    "schema": "this block: version, units, the pointer to the docs and these definitions",
    "densesusp_version": "the densesusp version that wrote the file",
    "trajectory": "path of the trajectory analysed",
    "frames": "indices of the frames analysed (start:stop:stride of the trajectory)",
    "n_frames_total": "frames in the trajectory",
    "parameters": "the parameters actually used (after any clamp; each clamp has a line in notes)",
    "per_frame": "one entry of scalars per analysed frame (definitions below)",
    "last": "per_frame's last entry (the last analysed frame)",
    "layer_peaks_last": "d; z of the ρ(z) peaks of the last frame",
    "notes": "one line per observable skipped, clamp or fallback (what was asked, what was used, why)",
    "time_averaged_stress": "high-stress fraction of the per-particle σ_xz averaged over the frames (n_frames, "
                            "high_stress_fraction, quantile_threshold in stress×volume)",
    "thermo_incomplete": "present only when thermo.csv is incomplete: where it ends and where the trajectory reaches",
    "rheology": "the steady η_r of thermo.csv (analysis.steady.steady_viscosity; definitions below)",
    "rheometer": "N1, N2, Π over the steady window; the oscillatory moduli or the stress-controlled flow point "
                 "(docs/rheometer.md)",
}

PARAMETERS = {
    "frames": "start, stop, stride given to analyze",
    "layer_tolerance": "d; layer-mates have |Δz| below it",
    "psi_mode": "ψ6/ψ4 neighbours: nearest layer-mates or all within the cutoff",
    "ordered_threshold": "1; a particle is ordered when ψ6 exceeds it",
    "slice_width": "d; ψ6(z) slice width",
    "local_phi_radius_requested": "d; the radius asked for the local volume fraction",
    "local_phi_radius": "d; the radius used (0.49 × the smallest box length when that is smaller)",
    "gr_r_max_requested": "d; the range asked for g(r_xy) and the 3D g(r)",
    "gr_xy_r_max": "d; the range of g(r_xy) used (below half the smallest in-plane box length)",
    "gr3d_r_max": "d; the range of the 3D g(r) reached (below half the sheared box's smallest width)",
    "gr_bin": "d; bin width of the g(r)s",
    "structure_factor": "whether S(k) was computed (frames up to STRUCTURE_FACTOR_MAX_N particles)",
    "stress_threshold": "stress×volume; the high-stress threshold on σ^i_xz",
    "stress_quantile": "1; the quantile of σ^i_xz above which particles are high-stress",
    "steinhardt_neighbors": "neighbours of q4, q6 (12 nearest)",
    "strain_window_requested": "strain; the steady window Δγ asked",
    "strain_window": "strain; the steady window Δγ used: min(requested, a third of the run's strain)",
}

PER_FRAME = {
    "step": "the frame's step", "strain": "1; accumulated strain γ", "n_particles": "N",
    "volume_fraction": "1; φ = N π/6 / V (Σ_i (4/3)π a_i³ / V with sizes)",
    "species": "the particle kinds of a frame with several (one per size, or the file's types)",
    "species_counts": "particles of each kind in species",
    "ordered_fraction": "1; fraction of particles with ψ6 > ordered_threshold",
    "mean_psi6": "1; ⟨ψ6⟩ over particles", "mean_psi4": "1; ⟨ψ4⟩ over particles",
    "mean_psi6_coarse": "1; ⟨ψ6⟩ coarse-grained over layer-mates", "mean_psi4_coarse": "1; ⟨ψ4⟩ coarse-grained",
    "layered": "whether ρ(z) passes the layering test (contrast > 3 × random, two peaks)",
    "layer_spacing": "d; mean distance between ρ(z) peaks", "n_layers": "number of ρ(z) peaks",
    "layer_contrast": "1; std(ρ_smoothed)/⟨ρ⟩", "layer_noise_contrast": "1; the same of N random centres",
    "mean_local_phi": "1; ⟨φ_l⟩ within local_phi_radius", "std_local_phi": "1; std of φ_l",
    "local_phi_radius": "d; the radius used for φ_l (see parameters)",
    "local_phi_modes": "[(φ_l, relative height)] modes of the φ_l histogram",
    "local_phi_percentiles_1_99": "1; the 1st and 99th percentiles of φ_l",
    "{kind}_domain_fraction": "1; fraction of particles in {kind} domains",
    "{kind}_domains": "number of {kind} domains", "largest_{kind}_domain": "particles in the largest {kind} domain",
    "largest_{kind}_domain_layer_fraction": "1; the largest {kind} domain over the particles of a layer",
    "{kind}_domains_spanning": "{kind} domains that span the box",
    "{kind}_spanning_particle_fraction": "1; fraction of {kind}-domain particles in spanning domains",
    "{kind}_domain_elongation": "1; size-weighted median length/width of non-spanning {kind} domains",
    "{kind}_domain_angle": "degrees; mean orientation of {kind} domains to the flow",
    "{kind}_domain_alignment": "1; |mean orientation vector|: 0 isotropic, 1 all aligned",
    "local_phi_in_{kind}_domains": "1; ⟨φ_l⟩ of particles in {kind} domains",
    "mean_q4": "1; ⟨q4⟩ (Steinhardt)", "mean_q6": "1; ⟨q6⟩ (Steinhardt)", "mean_w6hat": "1; ⟨ŵ6⟩",
    "crystallinity": "1; the largest S(k) over N (≈ 0 liquid, → 1 a crystal)",
    "bragg_index": "reciprocal-lattice index of the top Bragg peak", "bragg_spacing": "d; its plane spacing",
    "bragg_normal": "unit normal of its planes",
    "high_stress_fraction": "1; fraction with σ^i_xz > stress_threshold",
    "stress_threshold": "stress×volume; the threshold used",
    "stress_quantile": "1; the quantile used", "stress_quantile_threshold": "stress×volume; σ^i_xz at that quantile",
    "mean_phi_high_stress": "1; ⟨φ_l⟩ of the particles above stress_threshold",
    "mean_phi_high_stress_quantile": "1; ⟨φ_l⟩ of the particles above the quantile",
    "mean_sigma_xz": "stress×volume; ⟨σ^i_xz⟩", "high_stress_phi_modes": "modes of φ_l of the quantile's particles",
    "high_stress_in_{kind}_domains": "1; fraction of the quantile's particles in {kind} domains",
    "n_contacts": "frictional contacts (r < d)", "mean_coordination": "contacts per particle",
    "n_clusters": "contact clusters", "largest_cluster_size": "particles in the largest",
    "largest_cluster_fraction": "1; its fraction of N", "percolating": "whether it percolates",
    "percolation_dimension": "rank of its winding vectors (0–3)",
    "percolation_directions": "[x, y, z]: the directions it spans",
}

RHEOLOGY = {
    "eta_r": "1; η_r = 1 + σ_xz/(η0 γ̇) over the window: mean, sem (block standard error, 10 blocks), std, n",
    "strain_window": "strain; first and last sample of the window",
    "window": "strain; the window's Δγ: min(requested, a third of the strain the run travelled)",
    "steady_state_strain": "strain; where the transient ends (MSER on η_r)",
    "stats": "{column: {mean, std, sem, n}} of the thermo columns over the window (η_r, η_r without the Brownian "
             "virial, σ_xz, pressure, temperatures)",
    "steady": "the steady test's verdict (analysis/steady.py)", "steady_reason": "why not, when not",
    "drift_z": "1; the window's halves' difference in standard errors",
    "error": "why the rheology could not be computed",
}

KINDS = ("hex", "square")


def _expand(table: dict) -> dict:
    out = {}
    for key, text in table.items():
        if "{kind}" in key:
            for kind in KINDS:
                out[key.format(kind=kind)] = text.format(kind=kind)
        else:
            out[key] = text
    return out


def writer_version() -> str | None:
    """The installed densesusp's version (None when it is not installed, e.g. run from a source tree)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("densesusp")
    except PackageNotFoundError:
        return None


def describe() -> dict:
    """The ``schema`` block of summary.json."""
    return {"version": SCHEMA_VERSION, "units": UNITS, "docs": DOCS,
            "definitions": {"summary": TOP, "parameters": PARAMETERS, "per_frame": PER_FRAME,
                            "rheology": RHEOLOGY}}


def undefined(summary: dict) -> list[str]:
    """Keys of ``summary`` (top level, parameters, every per-frame entry, rheology) without a definition."""
    per_frame = _expand(PER_FRAME)
    missing = [k for k in summary if k not in TOP]
    missing += [f"parameters.{k}" for k in summary.get("parameters", {}) if k not in PARAMETERS]
    for entry in summary.get("per_frame", []):
        missing += [f"per_frame.{k}" for k in entry if k not in per_frame and f"per_frame.{k}" not in missing]
    missing += [f"rheology.{k}" for k in summary.get("rheology", {}) if k not in RHEOLOGY]
    return missing
