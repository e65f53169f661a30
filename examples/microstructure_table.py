"""The microstructure table of docs/validation.md ("The paper's size") from ``densesusp analyze`` summaries.

    densesusp analyze runs/paper_size --start -3 --out runs/paper_size/analysis
    PYTHONPATH=src python examples/microstructure_table.py runs/paper_size/analysis/summary.json [more.json ...]

One column per analysed frame (the last of each summary unless ``--all``), the paper's numbers beside them: the
ordered fraction and ⟨ψ6⟩, the layers of ρ(z), the hexagonal and square domains (analysis/domains.py), the local φ
distribution and its modes, the per-particle σ_xz (99th percentile, the fraction above σ_t = 15,000 kT) and the
local φ of the particles above the 99th percentile, and the contact network when the frames have contacts.
Printed as Markdown.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

PAPER = {
    "ordered fraction (ψ6 > 0.6) / ⟨ψ6⟩": "most particles ψ6 ≈ 1; ⟨ψ6⟩ low",
    "ρ(z): layers, spacing": "layers ≈ 0.9 d apart",
    "hexagonal domains: fraction; largest (share of a layer); spanning": "stacked 2D crystals",
    "square domains: fraction; count; largest (share of a layer); spanning": "chains that do not span a layer",
    "square domains: elongation; angle to x (alignment)": "elongated, along the flow",
    "local φ (R = 5 d): mean ± std; modes (relative height)": "bimodal: 0.58 and 0.49",
    "local φ: 1st–99th percentile; mean in hexagonal / square domains": "ordered ≈ 0.58, defects ≈ 0.49",
    "σ^i_xz: mean; 99th percentile; fraction > 15,000": "top 1 % above 15,000",
    "local φ of the top 1 %: mean; modes": "one peak at 0.49",
    "top 1 % in hexagonal / square domains (all particles)": "in the defects",
    "contacts: coordination; largest cluster; percolates": "with friction: spanning network, 35 % > σ_t",
}


def _f(v, fmt=".3f"):
    return "–" if v is None else format(v, fmt)


def _modes(modes):
    return ", ".join(f"{p:.3f} ({h:.2f})" for p, h in modes) if modes else "–"


def column(s: dict) -> dict:
    """The rows of one frame's scalars (``per_frame`` entry of summary.json)."""
    layers = f"{s['n_layers']}, {s['layer_spacing']:.3f} d" if s.get("layered") else \
        f"none (contrast {s['layer_contrast']:.3f}, random {s['layer_noise_contrast']:.3f})"
    rows = {
        "ordered fraction (ψ6 > 0.6) / ⟨ψ6⟩": f"{s['ordered_fraction']:.3f} / {s['mean_psi6']:.3f}",
        "ρ(z): layers, spacing": layers,
    }
    if "hex_domains" in s:
        rows["hexagonal domains: fraction; largest (share of a layer); spanning"] = (
            f"{s['hex_domain_fraction']:.3f}; {s['largest_hex_domain']} "
            f"({s['largest_hex_domain_layer_fraction']:.2f}); {s['hex_domains_spanning']} of {s['hex_domains']}")
        rows["square domains: fraction; count; largest (share of a layer); spanning"] = (
            f"{s['square_domain_fraction']:.3f}; {s['square_domains']}; {s['largest_square_domain']} "
            f"({s['largest_square_domain_layer_fraction']:.3f}); {s['square_domains_spanning']}")
        rows["square domains: elongation; angle to x (alignment)"] = (
            f"{_f(s['square_domain_elongation'], '.2f')}; {_f(s['square_domain_angle'], '.0f')}° "
            f"({_f(s['square_domain_alignment'], '.2f')})")
    rows["local φ (R = 5 d): mean ± std; modes (relative height)"] = (
        f"{s['mean_local_phi']:.3f} ± {s['std_local_phi']:.3f}; {_modes(s.get('local_phi_modes'))}")
    if "local_phi_in_hex_domains" in s:
        lo, hi = s["local_phi_percentiles_1_99"]
        rows["local φ: 1st–99th percentile; mean in hexagonal / square domains"] = (
            f"{lo:.3f}–{hi:.3f}; {_f(s['local_phi_in_hex_domains'])} / {_f(s['local_phi_in_square_domains'])}")
    if "stress_quantile_threshold" in s:
        rows["σ^i_xz: mean; 99th percentile; fraction > 15,000"] = (
            f"{s['mean_sigma_xz']:.0f}; {s['stress_quantile_threshold']:.0f}; {s['high_stress_fraction']:.2g}")
        rows["local φ of the top 1 %: mean; modes"] = (
            f"{_f(s.get('mean_phi_high_stress_quantile'))}; {_modes(s.get('high_stress_phi_modes'))}")
        if "high_stress_in_hex_domains" in s:
            rows["top 1 % in hexagonal / square domains (all particles)"] = (
                f"{s['high_stress_in_hex_domains']:.2f} / {s['high_stress_in_square_domains']:.2f} "
                f"({s['hex_domain_fraction']:.2f} / {s['square_domain_fraction']:.2f})")
    if "n_contacts" in s:
        rows["contacts: coordination; largest cluster; percolates"] = (
            f"{s['mean_coordination']:.2f}; {s['largest_cluster_fraction']:.3f}; "
            f"{'yes' if s['percolating'] else 'no'} (dimension {s['percolation_dimension']})")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("summaries", nargs="+", type=Path, help="summary.json files written by densesusp analyze")
    p.add_argument("--all", action="store_true", help="every analysed frame, not only the last of each summary")
    args = p.parse_args(argv)
    cols = []
    for path in args.summaries:
        summary = json.loads(path.read_text())
        frames = summary["per_frame"] if args.all else [summary["last"]]
        for s in frames:
            cols.append((f"N = {s['n_particles']:,}, γ = {s['strain']:.1f}", column(s)))
    print("| | " + " | ".join(name for name, _ in cols) + " | the paper |")
    print("|---" * (len(cols) + 2) + "|")
    for key, paper in PAPER.items():
        if any(key in c for _, c in cols):
            print(f"| {key} | " + " | ".join(c.get(key, "–") for _, c in cols) + f" | {paper} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
