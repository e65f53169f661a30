"""Readable names and units for the per-frame scalars of ``analysis/summary.json`` (``last``, ``per_frame``), as
the report's "last analysed frame" table shows them: :func:`frame_quantity` gives (group, name, unit) for a key,
:func:`frame_table` the HTML (one small table per group). Keys of the hexagonal and square domains
(analysis/domains.py) share one pattern; a key not listed here is shown with spaces for its underscores, in the
group "other", so a new scalar of the analysis is never dropped.
"""

from __future__ import annotations

import html

# key: (group, readable name, unit); units "" for numbers without one, "d" the particle diameter
FRAME_QUANTITIES = {
    "step": ("frame", "step", ""),
    "strain": ("frame", "strain γ", ""),
    "n_particles": ("frame", "particles N", ""),
    "volume_fraction": ("frame", "volume fraction φ", ""),
    "ordered_fraction": ("order", "ordered fraction (ψ6 > 0.6)", ""),
    "mean_psi6": ("order", "mean ψ6", ""),
    "mean_psi4": ("order", "mean ψ4", ""),
    "mean_psi6_coarse": ("order", "mean ψ̄6 (coarse-grained)", ""),
    "mean_psi4_coarse": ("order", "mean ψ̄4 (coarse-grained)", ""),
    "mean_q4": ("order", "mean Steinhardt q4", ""),
    "mean_q6": ("order", "mean Steinhardt q6", ""),
    "mean_w6hat": ("order", "mean Steinhardt ŵ6", ""),
    "crystallinity": ("order", "crystallinity S_max/N", ""),
    "bragg_index": ("order", "top Bragg peak (reciprocal index)", ""),
    "bragg_spacing": ("order", "top Bragg peak's plane spacing", "d"),
    "bragg_normal": ("order", "top Bragg peak's plane normal", ""),
    "layered": ("layers", "layered", ""),
    "layer_spacing": ("layers", "layer spacing", "d"),
    "n_layers": ("layers", "layers", ""),
    "layer_contrast": ("layers", "ρ(z) contrast", ""),
    "layer_noise_contrast": ("layers", "ρ(z) contrast of random positions", ""),
    "mean_local_phi": ("local φ", "mean local φ", ""),
    "std_local_phi": ("local φ", "std of local φ", ""),
    "local_phi_radius": ("local φ", "local φ radius used", "d"),
    "local_phi_modes": ("local φ", "local φ modes (φ, relative height)", ""),
    "local_phi_percentiles_1_99": ("local φ", "local φ 1st, 99th percentiles", ""),
    "high_stress_fraction": ("stress", "fraction above σ_t", ""),
    "stress_threshold": ("stress", "threshold σ_t", "kT"),
    "stress_quantile": ("stress", "quantile of the top particles", ""),
    "stress_quantile_threshold": ("stress", "per-particle σ_xz at that quantile", "kT"),
    "mean_phi_high_stress": ("stress", "mean local φ above σ_t", ""),
    "mean_phi_high_stress_quantile": ("stress", "mean local φ of the top quantile", ""),
    "mean_sigma_xz": ("stress", "mean per-particle σ_xz", "kT"),
    "high_stress_phi_modes": ("stress", "local φ modes of the top quantile", ""),
    "n_contacts": ("contacts", "contacts", ""),
    "mean_coordination": ("contacts", "mean contacts per particle", ""),
    "n_clusters": ("contacts", "clusters", ""),
    "largest_cluster_size": ("contacts", "largest cluster (particles)", ""),
    "largest_cluster_fraction": ("contacts", "largest cluster's fraction", ""),
    "percolating": ("contacts", "largest cluster percolates", ""),
    "percolation_dimension": ("contacts", "directions it spans", ""),
    "percolation_directions": ("contacts", "spans x, y, z", ""),
}

KIND_NAMES = {"hex": "hexagonal", "square": "square"}
# domain keys with {k} for the kind: (readable name with {name}, unit)
DOMAIN_QUANTITIES = {
    "{k}_domain_fraction": ("fraction in {name} domains", ""),
    "{k}_domains": ("{name} domains", ""),
    "largest_{k}_domain": ("largest {name} domain (particles)", ""),
    "largest_{k}_domain_layer_fraction": ("largest {name} domain's share of a layer", ""),
    "{k}_domains_spanning": ("{name} domains spanning the box", ""),
    "{k}_spanning_particle_fraction": ("share of {name}-domain particles in spanning ones", ""),
    "{k}_domain_elongation": ("{name} domain elongation (median)", ""),
    "{k}_domain_angle": ("{name} domain angle to the flow", "°"),
    "{k}_domain_alignment": ("{name} domain alignment", ""),
    "local_phi_in_{k}_domains": ("mean local φ in {name} domains", ""),
    "high_stress_in_{k}_domains": ("top-stress particles in {name} domains", ""),
}
GROUPS = ("frame", "order", "layers", "local φ", "domains", "stress", "contacts", "other")


def frame_quantity(key: str) -> tuple[str, str, str]:
    """(group, readable name, unit) of a per-frame scalar of summary.json."""
    if key in FRAME_QUANTITIES:
        return FRAME_QUANTITIES[key]
    for kind, name in KIND_NAMES.items():
        for pattern, (label, unit) in DOMAIN_QUANTITIES.items():
            if pattern.format(k=kind) == key:
                return "domains", label.format(name=name), unit
    return "other", key.replace("_", " "), ""


def _value(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return format(v, ".4g")
    if isinstance(v, (list, tuple)):
        if v and all(isinstance(x, (list, tuple)) for x in v):
            return "; ".join("(" + ", ".join(_value(y) for y in x) + ")" for x in v)
        return ", ".join(_value(x) for x in v) or "none"
    return str(v)


def frame_table(last: dict) -> str:
    """The per-frame scalars of ``last`` as HTML: one table per group, each row name | value | unit."""
    groups: dict[str, list[tuple[str, str, str]]] = {}
    for key, v in last.items():
        group, name, unit = frame_quantity(key)
        groups.setdefault(group, []).append((name, _value(v), unit))
    parts = []
    for group in GROUPS:
        if group not in groups:
            continue
        rows = "".join(f'<tr><td class="q">{html.escape(n)}</td><td class="v">{html.escape(v)}</td>'
                       f'<td class="u">{html.escape(u)}</td></tr>' for n, v, u in groups[group])
        parts.append(f'<table class="frame"><caption>{html.escape(group)}</caption>{rows}</table>')
    return f'<div class="frametables">{"".join(parts)}</div>'
