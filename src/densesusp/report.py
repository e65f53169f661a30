"""``densesusp report DIR``: the answer, the paper's figures and an interactive 3D view, in one self-contained
report.html for a run or a sweep.

The page leads with the answer. For a run: the steady relative viscosity η_r = 1 + σ_xz/(η0 γ̇) ± its block
standard error over the strain window (the last Δγ = 5, or from the detected steady state when the run is shorter),
the verdict of the steady test (analysis/steady.py), the ordered fraction (ψ6 > 0.6) and the layers (the layering
test of analysis/density.py) of the last frame, N, φ, γ̇, Pe, the integrator and engine. For a sweep: one row per
point of ensemble.csv (η_r and ordered fraction, mean ± standard error over the seeds).
Then, for a run directory: viscosity against strain, ρ(z) at several strains, g(r_xy) at several z, ψ6(z) against
strain, layer snapshots coloured by ψ6 and ψ4, a slab coloured by local φ, the φ_l histogram of high-stress
particles and the σ_xz distribution, q4/q6 and ŵ4/ŵ6 maps, the 3D g(r), S(k), (friction runs) the contact
network, and the interactive view of the last frame (plots/view.py). For a sweep directory (summary.json): η_r
against Pe with error bars from the replicas and the ordered fraction (the paper's Fig. 1a), the stress through the
friction switch, and the run figures of the highest-rate frictionless point. Images are embedded (base64) so the
page opens anywhere, without network access; a small script checks that every image decoded.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

from .errors import InputError
from .plots import figures
from .plots.rheology import plot_viscosity_vs_strain
from .plots.rheometer import rheometer_figures

CAPTIONS = {
    "viscosity_vs_strain": "Relative viscosity η_r = 1 + σ_xz/(η0 γ̇) against strain, and its split by force.",
    "viscosity_vs_peclet": "Relative viscosity against Pe (left, ± standard error over the seeds) and the ordered "
                           "fraction, ψ6 > 0.6 (right): the paper's Fig. 1a.",
    "density_profiles": "Density profile ρ(z) along the gradient at several strains (offset upwards): peaks mark "
                        "layers.",
    "pair_correlation_3d": "3D pair correlation g(r) of the last frame.",
    "structure_factor": "Structure factor S(k) on the sheared box's reciprocal lattice: Bragg peaks of crystals.",
    "inlayer_gr": "In-layer pair correlation g(r_xy, z) at several heights.",
    "psi6_vs_strain": "ψ6(z) against strain: ordered layers as bright bands.",
    "layer_snapshots": "The densest layer seen from above, coloured by ψ6 and by ψ4.",
    "local_phi_snapshot": "A slab coloured by the local volume fraction (5 d spheres).",
    "stress_localisation": "Local φ of all vs high-stress particles, and the per-particle σ_xz distribution.",
    "steinhardt_maps": "q4–q6 and ŵ4–ŵ6 of every particle with the fcc, hcp and bcc values.",
    "contact_network": "Contacts between high-stress particles (friction).",
    "stress_through_switch": "Shear stress through the switch from frictionless to frictional contacts.",
    "viscosity_and_order_vs_strain": "Viscosity against strain for every rate (dashed: after the friction switch), "
                                     "and the ordered fraction (ψ6 > 0.6) of the trajectory frames.",
    "normal_stresses": "Normal stress differences N1 = σ_xx − σ_zz, N2 = σ_zz − σ_yy and the particle pressure "
                       "Π = −tr σ/3 split by force, against strain (docs/rheometer.md).",
    "lissajous": "Lissajous loops of the last cycles: σ_xz against γ (elastic) and against γ̇ (viscous).",
}


def _pick_frames(traj: Path, count: int = 5):
    from .analysis.frame import gsd_length, read_frames

    n = gsd_length(traj)
    if n == 0:
        return []
    idx = sorted({int(round(k)) for k in _linspace(0, n - 1, min(count, n))})
    frames = []
    for k in idx:
        frames.extend(read_frames(traj, k, k + 1))
    return frames


def _linspace(a, b, n):
    return [a + (b - a) * k / max(n - 1, 1) for k in range(n)]


def run_figures(run_dir: Path, out: Path) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    figs: dict[str, Path] = {}
    figs["viscosity_vs_strain"] = plot_viscosity_vs_strain(run_dir, out / "viscosity_vs_strain.png")
    figs.update(rheometer_figures(run_dir, out))
    traj = run_dir / "trajectory.gsd"
    frames = _pick_frames(traj) if traj.exists() else []
    if frames:
        last = frames[-1]
        figs["density_profiles"] = figures.density_profiles(frames, out / "density_profiles.png")
        figs["inlayer_gr"] = figures.inlayer_gr(last, out / "inlayer_gr.png")
        if len(frames) > 1:
            figs["psi6_vs_strain"] = figures.psi6_vs_strain(_pick_frames(traj, 12), out / "psi6_vs_strain.png")
        figs["layer_snapshots"] = figures.layer_snapshots(last, out / "layer_snapshots.png")
        figs["local_phi_snapshot"] = figures.local_phi_snapshot(last, out / "local_phi_snapshot.png")
        for name, fn in (("stress_localisation", figures.stress_localisation),
                         ("contact_network", figures.contact_network)):
            path = fn(last, out / f"{name}.png")
            if path is not None:
                figs[name] = path
        figs["steinhardt_maps"] = figures.steinhardt_maps(last, out / "steinhardt_maps.png")
        figs["pair_correlation_3d"] = figures.pair_correlation_3d(last, out / "pair_correlation_3d.png")
        sk = figures.structure_factor(last, out / "structure_factor.png")
        if sk is not None:
            figs["structure_factor"] = sk
    return figs


def run_notes(run_dir: Path) -> list[str]:
    """What the run's frames cannot show (lean ``run.frame_contents``): the figures skipped, one line each."""
    from .analysis.frame import missing_notes, read_frames, run_has_friction

    traj = run_dir / "trajectory.gsd"
    if not traj.exists():
        return []
    last = next(read_frames(traj, -1), None)
    return [] if last is None else missing_notes(last, run_has_friction(run_dir))


def sweep_figures(sweep_dir: Path, out: Path) -> tuple[dict[str, Path], list[dict], list[dict]]:
    """Figures of a sweep directory; returns (figures, summary rows, ensemble rows)."""
    from .sweep import ensemble

    every = json.loads((sweep_dir / "summary.json").read_text())
    rows = [r for r in every if r.get("status", "done") == "done"]  # failed / held points: notes, no figures
    ens_path = sweep_dir / "ensemble.json"
    ens = json.loads(ens_path.read_text()) if ens_path.exists() else ensemble(rows)
    out.mkdir(parents=True, exist_ok=True)
    figs = {"viscosity_vs_peclet": figures.viscosity_vs_peclet(ens, out / "viscosity_vs_peclet.png")}
    points = sweep_dir / "points"
    first_seed = rows[0].get("seed") if rows else None
    base = [r for r in rows if r.get("seed") == first_seed]  # strain series of one replica
    series = []
    for r in base:
        if not r["friction"]:
            children = [c for c in base if c.get("parent") == r["point"]]
            child = points / children[0]["point"] if children else None
            series.append((r["rate"], points / r["point"], child))
    if series:
        figs["viscosity_and_order_vs_strain"] = figures.viscosity_and_order_vs_strain(
            series, out / "viscosity_and_order_vs_strain.png")
    fric = [r for r in base if r["friction"] and r.get("parent")]
    if fric:
        top = max(fric, key=lambda r: r["rate"])
        figs["stress_through_switch"] = figures.stress_through_switch(points / top["parent"], points / top["point"],
                                                                      out / "stress_switch.png")
    frictionless = [r for r in base if not r["friction"]]
    if frictionless:
        top = max(frictionless, key=lambda r: r["rate"])
        for name, path in run_figures(points / top["point"], out / top["point"]).items():
            figs.setdefault(name, path)
    if fric:
        top = max(fric, key=lambda r: r["rate"])
        sub = run_figures(points / top["point"], out / top["point"])
        for name in ("contact_network", "stress_localisation"):
            if name in sub:
                figs[f"{name}_friction"] = sub[name]
    return figs, rows, ens


def run_answer(run_dir: Path) -> dict:
    """The numbers the page leads with (see the module docstring)."""
    from .analysis.bond_order import LayerBondOrder
    from .analysis.density import DensityProfile
    from .analysis.frame import read_frames
    from .analysis.rheology import Rheology
    from .analysis.steady import steady_test
    from .config import RunConfig
    from .io.thermo import read_thermo

    cfg = RunConfig.load(run_dir / "config.toml") if (run_dir / "config.toml").exists() else None
    ans: dict = {}
    thermo = read_thermo(run_dir / "thermo.csv")
    if len(thermo.get("strain", [])):
        rh = Rheology(window=5.0).compute(thermo)
        eta = rh.stats.get("viscosity", {})
        lo, hi = rh.strain_window
        n_window = int((thermo["strain"] >= lo).sum())
        test = steady_test(thermo["viscosity"], n_window)
        ans.update(eta_r=1.0 + eta.get("mean", float("nan")), eta_r_sem=eta.get("sem", float("nan")),
                   window=(lo, hi), steady=test["steady"], steady_reason=test["reason"],
                   strain=float(thermo["strain"][-1]))
    frames = list(read_frames(run_dir / "trajectory.gsd", -1, None)) if (run_dir / "trajectory.gsd").exists() else []
    if frames:
        f = frames[-1]
        d = DensityProfile().compute(f)
        ans.update(ordered_fraction=LayerBondOrder().compute(f).ordered_fraction, layered=d.layered,
                   n_layers=d.n_layers, layer_spacing=d.layer_spacing, layer_contrast=d.contrast,
                   frame_strain=f.strain, n=f.n, phi=f.volume_fraction)
    if cfg is not None:
        ans.setdefault("n", cfg.system.n_particles)
        ans.setdefault("phi", cfg.system.volume_fraction)
        ans.update(rate=cfg.shear.rate, peclet=cfg.peclet, integrator=cfg.run.integrator, engine=cfg.run.engine,
                   friction=cfg.model.friction, timestep=cfg.run.timestep)
    return ans


def _num(v, fmt=".4g") -> str:
    return "—" if v is None or (isinstance(v, float) and v != v) else format(v, fmt)


def answer_html(ans: dict) -> str:
    """The lead block of a run's page."""
    if "eta_r" in ans:
        lo, hi = ans["window"]
        steady = ("steady" if ans["steady"] else f"NOT steady: {ans['steady_reason']}")
        lead = (f'<p class="lead">η<sub>r</sub> = <b data-eta-r="{ans["eta_r"]:.6g}">{_num(ans["eta_r"])} ± '
                f'{_num(ans["eta_r_sem"], ".2g")}</b> (block standard error) over strain {lo:.3g} … {hi:.3g} '
                f'<span class="{"ok" if ans["steady"] else "warn"}">({html.escape(steady)})</span></p>')
    else:
        lead = '<p class="lead">no thermo samples yet</p>'
    if "ordered_fraction" in ans:
        layers = (f'{ans["n_layers"]} layers {_num(ans["layer_spacing"], ".3f")} d apart' if ans["layered"]
                  else "not layered")
        lead += (f'<p class="lead">ordered fraction (ψ6 &gt; 0.6) <b>{_num(ans["ordered_fraction"], ".3f")}</b>; '
                 f'{layers} (ρ(z) contrast {_num(ans["layer_contrast"], ".2f")}) at γ = {ans["frame_strain"]:.3g}'
                 '</p>')
    facts = [("N", ans.get("n")), ("φ", _num(ans.get("phi"), ".4g")), ("γ̇", _num(ans.get("rate"), "g")),
             ("Pe", _num(ans.get("peclet"), ".3g")), ("integrator", ans.get("integrator")),
             ("engine", ans.get("engine")), ("friction", ans.get("friction")),
             ("Δt", _num(ans.get("timestep"), "g")), ("strain reached", _num(ans.get("strain"), ".4g"))]
    return lead + _keyvalue([(k, v) for k, v in facts if v is not None])


def _keyvalue(items) -> str:
    """A wrapping grid of name: value pairs (fits any page width)."""
    cells = "".join(f'<div><span class="k">{html.escape(str(k))}</span> {html.escape(str(v))}</div>'
                    for k, v in items)
    return f'<div class="kv">{cells}</div>'


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img class="fig" alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def _table(rows: list[dict], keys: list[str]) -> str:
    head = "".join(f"<th>{html.escape(k)}</th>" for k in keys)
    body = []
    for r in rows:
        cells = []
        for k in keys:
            v = r.get(k, "")
            cells.append(f"<td>{v:.4g}</td>" if isinstance(v, float) else f"<td>{html.escape(str(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f'<div class="scroll"><table><tr>{head}</tr>{"".join(body)}</table></div>'


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>densesusp report</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1150px; padding: 0 1em; color: #222; }}
figure {{ margin: 1.5em 0; }} img.fig {{ max-width: 100%; border: 1px solid #ddd; }}
.scroll {{ max-width: 100%; overflow-x: auto; }}
table {{ border-collapse: collapse; font-size: 0.85em; }} td, th {{ border: 1px solid #ccc; padding: 2px 6px; }}
.lead {{ font-size: 1.25em; margin: 0.4em 0; }} .ok {{ color: #2a7a2a; }} .warn {{ color: #b03030; }}
.kv {{ display: grid; grid-template-columns: repeat(auto-fill, minmax(210px, 1fr)); gap: 2px 1em;
      font-size: 0.9em; margin: 0.8em 0; }} .kv .k {{ color: #666; }}
section.answer {{ border: 1px solid #cdd; background: #f6fafa; padding: 0.6em 1em; border-radius: 6px; }}
pre {{ background: #f6f6f6; padding: 0.8em; font-size: 0.8em; overflow-x: auto; }}
</style></head><body>
<h1>densesusp report: {title}</h1>
<section class="answer">{answer}</section>
<p>Model of Goyal, Del Gado, Jones &amp; Martys (Ball–Melrose lubrication, Brownian forces, Yukawa repulsion or
frictional contacts; docs/model.md). Reduced units d = m = kT = η0 = 1; flow x, gradient z, vorticity y.</p>
{figures}
{view}
{tables}
<h2>Parameters</h2><pre>{config}</pre>
<script>
window.addEventListener("load", function () {{
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (im) {{ return im.complete && im.naturalWidth > 0; }}).length;
  document.title = "densesusp report: " + ok + "/" + imgs.length + " images decoded";
  document.body.setAttribute("data-images-ok", ok + "/" + imgs.length);
}});
</script>
</body></html>
"""


SWEEP_KEYS = ["point", "n_seeds", "peclet", "eta_r_mean", "eta_r_sem", "ordered_fraction_mean",
              "ordered_fraction_sem", "steady"]
RUN_TABLE_KEYS = ["point", "seed", "peclet", "strain_reached", "eta_r_mean", "eta_r_sem",
                  "viscosity_nonbrownian_mean", "ordered_fraction", "steady", "steady_reason"]


def write_report(directory: str | Path, out: str | Path | None = None, view: bool = True) -> Path:
    """Figures (PNG under DIR/report/) and DIR/report.html for a run or a sweep directory."""
    directory = Path(directory)
    fig_dir = directory / "report"
    tables = view_html = ""
    notes: list[str] = []
    if (directory / "summary.json").exists() and (directory / "points").exists():
        figs, rows, ens = sweep_figures(directory, fig_dir)
        notes = [f"point {r['point']} {r['status']}: {r.get('error', '')}" for r in
                 json.loads((directory / "summary.json").read_text()) if r.get("status", "done") != "done"]
        answer = "<h2>Answer: one row per point (mean ± s.e. over the seeds)</h2>" + _table(ens, SWEEP_KEYS)
        tables = "<h2>Every run</h2>" + _table(rows, [k for k in RUN_TABLE_KEYS if any(k in r for r in rows)])
        config_text = (directory / "sweep.toml").read_text() if (directory / "sweep.toml").exists() else ""
        title = f"sweep {directory.name}"
        view_dir = next((directory / "points" / r["point"] for r in sorted(rows, key=lambda r: -r["rate"])
                         if not r["friction"]), None)
    elif (directory / "thermo.csv").exists():
        figs = run_figures(directory, fig_dir)
        notes = run_notes(directory)
        answer = answer_html(run_answer(directory))
        config_text = (directory / "config.toml").read_text() if (directory / "config.toml").exists() else ""
        summary = directory / "analysis" / "summary.json"
        if summary.exists():
            last = json.loads(summary.read_text()).get("last", {})
            tables = "<h2>Last analysed frame (densesusp analyze)</h2>" + _keyvalue(
                [(k, f"{v:.4g}" if isinstance(v, float) else v) for k, v in last.items() if not isinstance(v, list)])
        title = f"run {directory.name}"
        view_dir = directory
    elif (directory / "sweep.toml").exists() and (directory / "points").is_dir():
        raise InputError(f"report: sweep {str(directory)!r} has no summary.json yet (its points are still running "
                         f"or were stopped): see densesusp sweep {directory} --status, and run the sweep's command "
                         "again to finish it")
    else:
        raise InputError(f"report: {directory} is neither a run directory (thermo.csv) nor a sweep "
                         f"(summary.json + points/)")
    if view and view_dir is not None and (view_dir / "trajectory.gsd").exists():
        from .plots.view import view_section

        view_html = view_section(view_dir)
    parts = [f'<p class="warn">note: {html.escape(n)}</p>' for n in notes]
    for name, path in figs.items():
        base = name.replace("_friction", "")
        caption = CAPTIONS.get(base, name) + (" (frictional point)" if name.endswith("_friction") else "")
        parts.append(f"<figure>{_img(path)}<figcaption>{html.escape(caption)}</figcaption></figure>")
    page = PAGE.format(title=html.escape(title), answer=answer, tables=tables, figures="\n".join(parts),
                       view=view_html, config=html.escape(config_text))
    out = Path(out) if out else directory / "report.html"
    out.write_text(page, encoding="utf-8")
    return out
