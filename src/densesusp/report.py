"""``densesusp report DIR``: the answer, the paper's figures and an interactive 3D view, in one self-contained
report.html for a run or a sweep.

The page leads with the answer of the run's shear mode (docs/rheometer.md), from the same functions that write
analysis/summary.json, so the two agree:

- rate control: the steady relative viscosity η_r = 1 + σ_xz/(η0 γ̇) ± its block standard error over the steady
  window (analysis.rheology.steady_window) and the verdict of the steady test (analysis/steady.py,
  ``steady_viscosity``: the same numbers as summary.json and a sweep's summary.csv);
- oscillatory shear: G′, G″ and η′ = G″/ω ± their cycle-to-cycle standard errors, γ0, ω, the cycles used and the
  third harmonic (G′_3, G″_3, I3/I1) (analysis/rheometer.oscillatory_moduli);
- stress control: the controlled ⟨γ̇⟩ at the held σ* and η_r = 1 + σ*/(η0⟨γ̇⟩) (the particle part σ*/(η0⟨γ̇⟩) is
  summary.json's ``rheometer.stress_control.viscosity``; not the row-by-row σ/γ̇, which is biased), with the steady
  test applied to the rate over the window the average uses;

then the ordered fraction (ψ6 > 0.6) and the layers (the layering test of analysis/density.py) of the last frame,
N, φ, the mode's own settings, Pe, the integrator and engine. The headline numbers are also in the page as JSON
(``<script id="ds-answer">``). For a sweep: one row per
point of ensemble.csv (η_r and ordered fraction, mean ± standard error over the seeds).
Then, for a run directory: viscosity against strain (an oscillation instead: γ, γ̇, σ_xz and each cycle's
G′, G″ against cycles, and the Lissajous loops; stress control adds the controlled rate against strain), ρ(z) at several strains, g(r_xy) at several z, ψ6(z) against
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
import math
from pathlib import Path

from . import schema
from .errors import InputError
from .plots import figures
from .plots.rheology import plot_viscosity_vs_strain
from .plots.rheometer import rheometer_figures
from .report_labels import frame_table
from .rundir import RunDirectory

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
    "local_phi_snapshot": "A slab coloured by the local volume fraction within {local_phi_radius} d of each "
                          "particle.",
    "stress_localisation": "Local φ (within {local_phi_radius} d) of all vs high-stress particles, and the "
                           "per-particle σ_xz distribution.",
    "steinhardt_maps": "q4–q6 and ŵ4–ŵ6 of every particle with the fcc, hcp and bcc values.",
    "contact_network": "Contacts between high-stress particles (friction).",
    "stress_through_switch": "Shear stress through the switch from frictionless to frictional contacts.",
    "viscosity_and_order_vs_strain": "Viscosity against strain for every rate (dashed: after the friction switch), "
                                     "and the ordered fraction (ψ6 > 0.6) of the trajectory frames.",
    "normal_stresses": "Normal stress differences N1 = σ_xx − σ_zz, N2 = σ_zz − σ_yy and the particle pressure "
                       "Π = −tr σ/3 split by force, against strain (docs/rheometer.md).",
    "lissajous": "Lissajous loops of the last cycles: σ_xz against γ (elastic) and against γ̇ (viscous), with "
                 "the first-harmonic fit whose G′ and G″ lead the page.",
    "oscillation_series": "The oscillation against cycles (t − t0)/T: strain and γ̇/ω, σ_xz with the first-harmonic "
                          "fit over the analysed cycles (grey: the transient left out), and G′, G″ of each cycle.",
    "controlled_rate": "Stress control: the rate the controller chose against strain, with ⟨γ̇⟩ ± s.e. over the "
                       "averaged window (after the rate's transient), and σ_xz against the held σ*.",
}
CAPTIONS_BY_MODE = {
    ("oscillatory", "normal_stresses"): "Normal stress differences N1 = σ_xx − σ_zz, N2 = σ_zz − σ_yy and the particle "
                                        "pressure Π = −tr σ/3 split by force, against cycles (docs/rheometer.md).",
    ("oscillatory", "psi6_vs_strain"): "ψ6(z) against cycles: ordered layers as bright bands.",
    ("stress", "viscosity_vs_strain"): "Row-by-row η_r = 1 + σ_xz/(η0 γ̇) against strain (biased by the rate's "
                                       "fluctuations: the page's η_r is 1 + σ*/(η0⟨γ̇⟩)), and its split by force.",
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


def _shear(run_dir: Path):
    rd = RunDirectory(run_dir)
    return rd.config().shear if rd.config_path.is_file() else None


def frame_cycles(run_dir: Path, frames, frequency: float) -> list[float]:
    """The cycles (t − t0)/T of trajectory frames (the clock of analysis.rheometer.cycles_elapsed): an oscillation
    runs at a fixed step, so a frame's time is thermo.csv's first time plus its steps since that row times Δt (a
    frame before the first sample, the start, included)."""
    from .analysis.rheometer import cycle_origin

    t = RunDirectory(run_dir).thermo()
    step, time = t["step"], t["time"]
    dt = (time[-1] - time[0]) / (step[-1] - step[0]) if len(step) > 1 and step[-1] > step[0] else 0.0
    t0 = cycle_origin(time)
    return [float((time[0] + (f.step - step[0]) * dt - t0) * frequency / (2 * math.pi)) for f in frames]


def run_figures(run_dir: Path, out: Path, summary: dict | None = None) -> dict[str, Path]:
    """The figures of a run directory, for its shear mode; ``summary``: its rheometer summary when computed."""
    out.mkdir(parents=True, exist_ok=True)
    figs: dict[str, Path] = {}
    shear = _shear(run_dir)
    oscillating = shear is not None and shear.mode == "oscillatory"
    if not oscillating:  # σ/γ̇ of an oscillation divides by a rate that passes through zero
        figs["viscosity_vs_strain"] = plot_viscosity_vs_strain(run_dir, out / "viscosity_vs_strain.png")
    figs.update(rheometer_figures(run_dir, out, summary))
    traj = RunDirectory(run_dir).trajectory_path
    frames = _pick_frames(traj) if traj.exists() else []
    if frames:
        last = frames[-1]
        cycles = dict(clock=frame_cycles(run_dir, frames, shear.frequency)) if oscillating else {}
        figs["density_profiles"] = figures.density_profiles(frames, out / "density_profiles.png", **cycles)
        figs["inlayer_gr"] = figures.inlayer_gr(last, out / "inlayer_gr.png")
        if len(frames) > 1:
            series = _pick_frames(traj, 12)
            clock = dict(clock=frame_cycles(run_dir, series, shear.frequency),
                         clock_label="cycles (t − t0)/T") if oscillating else {}
            figs["psi6_vs_strain"] = figures.psi6_vs_strain(series, out / "psi6_vs_strain.png", **clock)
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


def caption_values(run_dir: Path | None) -> dict[str, str]:
    """The values the captions name, as the figures used them (the local-φ radius of the last frame's box)."""
    from .analysis.local_density import RADIUS, local_phi_radius

    rd = RunDirectory(run_dir) if run_dir is not None else None
    last = next(rd.frames(-1), None) if rd is not None and rd.trajectory_path.exists() else None
    return {"local_phi_radius": f"{local_phi_radius(last.box) if last is not None else RADIUS:.3g}"}


def run_notes(run_dir: Path) -> list[str]:
    """What the run's frames cannot show (lean ``run.frame_contents``): the figures skipped, one line each."""
    from .analysis.frame import missing_notes, run_has_friction

    rd = RunDirectory(run_dir)
    if not rd.trajectory_path.exists():
        return []
    last = next(rd.frames(-1), None)
    return [] if last is None else missing_notes(last, run_has_friction(run_dir))


def sweep_figures(sweep_dir: Path, out: Path) -> tuple[dict[str, Path], list[dict], list[dict]]:
    """Figures of a sweep directory; returns (figures, summary rows, ensemble rows)."""
    from .sweep import ensemble

    sweep = RunDirectory(sweep_dir)
    every = sweep.summary()
    rows = [r for r in every if r.get("status", "done") == "done"]  # failed / held points: notes, no figures
    ens = sweep.ensemble()
    ens = ens if ens is not None else ensemble(rows)
    out.mkdir(parents=True, exist_ok=True)
    figs = {"viscosity_vs_peclet": figures.viscosity_vs_peclet(ens, out / "viscosity_vs_peclet.png")}
    points = sweep_dir / schema.SWEEP_POINTS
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
    from .analysis.steady import steady_viscosity

    rd = RunDirectory(run_dir)
    cfg = rd.config() if rd.config_path.exists() else None
    ans: dict = {}
    thermo = rd.thermo()
    if len(thermo.get("strain", [])):  # the one η_r of the run: the same as summary.json and summary.csv
        sv = steady_viscosity(rd.thermo_path)
        ans.update(eta_r=sv["eta_r"]["mean"], eta_r_sem=sv["eta_r"]["sem"], window=tuple(sv["strain_window"]),
                   steady=sv["steady"], steady_reason=sv["steady_reason"], strain=float(thermo["strain"][-1]))
    frames = list(rd.frames(-1, None)) if rd.trajectory_path.exists() else []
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
    ans["mode"] = cfg.shear.mode if cfg is not None else "rate"
    if ans["mode"] != "rate" and len(thermo.get("strain", [])):
        ans.update(mode_answer(run_dir, cfg, thermo))
    return ans


def _peclet(cfg, rate: float) -> float:
    """Pe = 6π η0 a³ γ̇/kT at ``rate`` (config.RunConfig.peclet's rule at another rate)."""
    kT = cfg.model.kT if cfg.model.kT > 0 else 1.0
    return 6.0 * math.pi * cfg.model.solvent_viscosity * 0.125 * rate / kT


def mode_answer(run_dir: Path, cfg, thermo: dict) -> dict:
    """The answer of an oscillatory or stress-controlled run: analysis.rheometer.rheometer_summary (what
    ``densesusp analyze`` writes as summary.json's ``rheometer``), the mode's settings and, under stress control,
    the steady test of the rate over the window its mean uses."""
    import numpy as np

    from .analysis.rheology import steady_state_start
    from .analysis.rheometer import rheometer_summary
    from .analysis.steady import steady_test

    sh = cfg.shear
    rh = rheometer_summary(run_dir)
    out: dict = {"rheometer": rh}
    if sh.mode == "oscillatory":
        peak = sh.strain_amplitude * sh.frequency
        t = np.asarray(thermo["time"], dtype=float)
        out.update(strain_amplitude=sh.strain_amplitude, frequency=sh.frequency, period=2 * math.pi / sh.frequency,
                   peak_rate=peak, peclet=_peclet(cfg, peak),
                   cycles_run=float((t[-1] - t[0]) * sh.frequency / (2 * math.pi)) if len(t) > 1 else 0.0)
    elif sh.mode == "stress":
        sc = rh.get("stress_control", {})
        rate = np.asarray(thermo["rate"], dtype=float) if "rate" in thermo else np.zeros(0)
        out.update(target_stress=sh.stress, response_time=sh.response_time, start_rate=sh.rate)
        if "rate" in sc:
            out["peclet"] = _peclet(cfg, sc["rate"]["mean"])
            test = steady_test(rate, len(rate) - steady_state_start(rate))
            out.update(rate_steady=test["steady"], rate_steady_reason=test["reason"])
    return out


def headline(ans: dict) -> dict:
    """The numbers a run's page leads with, by mode, as {name: value} (what the page shows and its JSON holds)."""
    mode = ans.get("mode", "rate")
    if mode == "oscillatory":
        o = ans.get("rheometer", {}).get("oscillatory", {})
        if "G1_loss" not in o:
            return {}
        out = {k: o[k]["mean"] for k in ("G1_storage", "G1_loss", "dynamic_viscosity", "G3_storage", "G3_loss",
                                         "I3_over_I1")}
        out.update({f"{k}_sem": o[k]["sem"] for k in ("G1_storage", "G1_loss", "dynamic_viscosity")})
        out.update(strain_amplitude=o["strain_amplitude"], frequency=o["frequency"])
        return out
    if mode == "stress":
        sc = ans.get("rheometer", {}).get("stress_control", {})
        if "rate" not in sc:
            return {}
        eta = sc["viscosity"]
        return {"rate": sc["rate"]["mean"], "rate_sem": sc["rate"]["sem"], "target_stress": sc["target_stress"],
                "viscosity": eta["mean"], "eta_r": 1.0 + eta["mean"], "eta_r_sem": eta["sem"]}
    if "eta_r" in ans:
        return {"eta_r": ans["eta_r"], "eta_r_sem": ans["eta_r_sem"]}
    return {}


def _num(v, fmt=".4g") -> str:
    return "—" if v is None or (isinstance(v, float) and v != v) else format(v, fmt)


def _pm(stat: dict, fmt: str = ".4g") -> str:
    return f"{_num(stat.get('mean'), fmt)} ± {_num(stat.get('sem'), '.2g')}"


def _oscillatory_lead(ans: dict) -> str:
    o = ans.get("rheometer", {}).get("oscillatory", {})
    if "G1_loss" not in o:
        return f'<p class="lead warn">no moduli: {html.escape(str(o.get("error", "no oscillation analysed")))}</p>'
    g1, g2, eta = o["G1_storage"], o["G1_loss"], o["dynamic_viscosity"]
    lead = (f'<p class="lead">G′ = <b data-g1-storage="{g1["mean"]:.6g}">{_pm(g1)}</b>, '
            f'G″ = <b data-g1-loss="{g2["mean"]:.6g}">{_pm(g2)}</b> kT/d³; '
            f'η′ = G″/ω = <b data-eta-prime="{eta["mean"]:.6g}">{_pm(eta)}</b> η0 (particle part)</p>')
    lead += (f'<p class="lead">at γ0 = {o["strain_amplitude"]:.4g}, ω = {o["frequency"]:g} rad/τ: '
             f'{o["cycles_used"]} of {o["cycles_total"]} whole cycles analysed ({o["transient_cycles"]} transient '
             f'left out); harmonics: G′_3 = {_pm(o["G3_storage"], ".3g")}, G″_3 = {_pm(o["G3_loss"], ".3g")}, '
             f'I3/I1 = {_pm(o["I3_over_I1"], ".3g")}</p>')
    if not math.isfinite(g2["sem"]):
        lead += ('<p class="warn">one cycle analysed: no error estimate (run more cycles, shear.cycles)</p>')
    return lead


def _stress_lead(ans: dict) -> str:
    sc = ans.get("rheometer", {}).get("stress_control", {})
    if "rate" not in sc:
        return f'<p class="lead warn">no controlled rate: {html.escape(str(sc.get("error", "no samples")))}</p>'
    r, eta = sc["rate"], sc["viscosity"]
    steady = "steady" if ans.get("rate_steady") else f"NOT steady: {ans.get('rate_steady_reason', '')}"
    lead = (f'<p class="lead">⟨γ̇⟩ = <b data-rate="{r["mean"]:.6g}">{_pm(r)}</b> /τ at the held σ* = '
            f'{sc["target_stress"]:g} kT/d³ (⟨σ_xz⟩ = {_pm(sc["sigma_xz"])}): η<sub>r</sub> = 1 + σ*/(η0⟨γ̇⟩) = '
            f'<b data-eta-r="{1 + eta["mean"]:.6g}">{_num(1 + eta["mean"])} ± {_num(eta["sem"], ".2g")}</b></p>')
    lo, hi = sc["strain_window"]
    lead += (f'<p class="lead">averaged over strain {lo:.3g}–{hi:.3g} (the steady window, docs/data_model.md) '
             f'<span class="{"ok" if ans.get("rate_steady") else "warn"}">({html.escape(steady)})</span>; '
             f'particle part σ*/(η0⟨γ̇⟩) = <span data-viscosity="{eta["mean"]:.6g}">{_num(eta["mean"])}</span></p>')
    return lead


def _facts(ans: dict) -> list:
    mode = ans.get("mode", "rate")
    common = [("N", ans.get("n")), ("φ", _num(ans.get("phi"), ".4g"))]
    if mode == "oscillatory":
        own = [("mode", "oscillatory shear"), ("γ0", _num(ans.get("strain_amplitude"), "g")),
               ("ω (rad/τ)", _num(ans.get("frequency"), "g")), ("period (τ)", _num(ans.get("period"), ".4g")),
               ("peak rate γ0ω", _num(ans.get("peak_rate"), ".4g")), ("Pe at the peak rate", _num(ans.get("peclet"), ".3g")),
               ("cycles run", _num(ans.get("cycles_run"), ".3g"))]
    elif mode == "stress":
        own = [("mode", "stress control"), ("σ* (kT/d³)", _num(ans.get("target_stress"), "g")),
               ("τ_c (τ)", _num(ans.get("response_time"), "g")), ("starting rate", _num(ans.get("start_rate"), "g")),
               ("Pe at ⟨γ̇⟩", _num(ans.get("peclet"), ".3g")), ("strain reached", _num(ans.get("strain"), ".4g"))]
    else:
        own = [("γ̇", _num(ans.get("rate"), "g")), ("Pe", _num(ans.get("peclet"), ".3g")),
               ("strain reached", _num(ans.get("strain"), ".4g"))]
    rest = [("integrator", ans.get("integrator")), ("engine", ans.get("engine")), ("friction", ans.get("friction")),
            ("Δt", _num(ans.get("timestep"), "g"))]
    return [(k, v) for k, v in common + own + rest if v is not None]


def answer_html(ans: dict) -> str:
    """The lead block of a run's page: the mode's answer, the structure of the last frame, the settings."""
    mode = ans.get("mode", "rate")
    if mode == "oscillatory":
        lead = _oscillatory_lead(ans)
    elif mode == "stress":
        lead = _stress_lead(ans)
    elif "eta_r" in ans:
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
    head = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in headline(ans).items()}
    data = json.dumps({"mode": mode, "headline": head}).replace("</", "<\\/")
    return (lead + _keyvalue(_facts(ans)) +
            f'<script type="application/json" id="ds-answer">{data}</script>')


def _keyvalue(items) -> str:
    """A wrapping grid of name: value pairs (fits any page width)."""
    cells = "".join(f'<div><span class="k">{html.escape(str(k))}</span> {html.escape(str(v))}</div>'
                    for k, v in items)
    return f'<div class="kv">{cells}</div>'


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img class="fig" alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def _cell(r: dict, key) -> str:
    """One table cell: a value, or ``mean ± sem`` for a (mean key, sem key) pair."""
    if isinstance(key, tuple):
        m, e = r.get(key[0]), r.get(key[1])
        return "" if m is None else f"{_num(m)} ± {_num(e, '.2g')}"
    v = r.get(key, "")
    if isinstance(v, bool):
        return "yes" if v else "no"
    return _num(v) if isinstance(v, float) else str(v)


def _table(rows: list[dict], columns) -> str:
    """An HTML table of ``rows``; ``columns`` [(header, key or (mean key, sem key)), ...]."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h, _ in columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(r, k))}</td>" for _, k in columns) + "</tr>"
                   for r in rows)
    return f'<div class="scroll"><table><tr>{head}</tr>{body}</table></div>'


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
.frametables {{ display: flex; flex-wrap: wrap; gap: 0.8em 1.5em; align-items: flex-start; }}
table.frame caption {{ text-align: left; font-weight: 600; padding: 2px 0; }}
table.frame td.v {{ text-align: right; font-variant-numeric: tabular-nums; }} table.frame td.u {{ color: #666; }}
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


SWEEP_COLUMNS = [("point", "point"), ("seeds", "n_seeds"), ("Pe", "peclet"),
                 ("η_r = 1 + σ_xz/(η0 γ̇)", ("eta_r_mean", "eta_r_sem")),
                 ("ordered fraction (ψ6 > 0.6)", ("ordered_fraction_mean", "ordered_fraction_sem")),
                 ("steady", "steady")]
RUN_COLUMNS = [("point", "point"), ("seed", "seed"), ("Pe", "peclet"), ("strain reached", "strain_reached"),
               ("η_r", ("eta_r_mean", "eta_r_sem")), ("η_r without the Brownian virial", "eta_r_nonbrownian_mean"),
               ("ordered fraction", "ordered_fraction"), ("steady", "steady"), ("why not steady", "steady_reason")]
# the answers of the other shear modes (analysis.rheometer.rheometer_row), shown when the rows have them
MODE_COLUMNS = [("G′ (kT/d³)", ("G1_storage_mean", "G1_storage_sem")), ("G″ (kT/d³)", ("G1_loss_mean", "G1_loss_sem")),
                ("⟨γ̇⟩ at σ*", ("rate_mean", "rate_sem")), ("η_r = 1 + σ*/(η0⟨γ̇⟩)", ("flow_eta_r_mean", "flow_eta_r_sem"))]


def _columns(rows: list[dict], columns) -> list:
    """The columns some row has; the rate-based η_r left out when every row oscillates (σ/γ̇ with γ̇ through 0)."""
    oscillating = bool(rows) and all("G1_loss_mean" in r for r in rows)
    out = []
    at = next(k for k, (_, key) in enumerate(columns) if key == "steady")  # the mode's answers before the verdict
    for header, key in columns[:at] + MODE_COLUMNS + columns[at:]:
        name = key[0] if isinstance(key, tuple) else key
        if oscillating and name in ("eta_r_mean", "eta_r_nonbrownian_mean"):
            continue
        if any(name in r for r in rows):
            out.append((header, key))
    return out


def write_report(directory: str | Path, out: str | Path | None = None, view: bool = True) -> Path:
    """Figures (PNG under DIR/report/) and DIR/report.html for a run or a sweep directory."""
    directory = Path(directory)
    rd = RunDirectory(directory)
    fig_dir = directory / "report"
    tables = view_html = ""
    notes: list[str] = []
    mode = "rate"
    if rd.summary_path.exists() and rd.points_path.exists():
        figs, rows, ens = sweep_figures(directory, fig_dir)
        notes = [f"point {r['point']} {r['status']}: {r.get('error', '')}" for r in
                 rd.summary() if r.get("status", "done") != "done"]
        answer = "<h2>Answer: one row per point (mean ± s.e. over the seeds)</h2>" + _table(ens, _columns(ens, SWEEP_COLUMNS))
        tables = "<h2>Every run</h2>" + _table(rows, _columns(rows, RUN_COLUMNS))
        config_text = rd.sweep_config_path.read_text() if rd.sweep_config_path.exists() else ""
        title = f"sweep {directory.name}"
        view_dir = next((directory / schema.SWEEP_POINTS / r["point"] for r in sorted(rows, key=lambda r: -r["rate"])
                         if not r["friction"]), None)
    elif rd.thermo_path.exists():
        ans = run_answer(directory)
        figs = run_figures(directory, fig_dir, ans.get("rheometer"))
        notes = run_notes(directory)
        answer = answer_html(ans)
        mode = ans["mode"]
        config_text = rd.config_path.read_text() if rd.config_path.exists() else ""
        if rd.analysis_summary_path.exists():
            last = json.loads(rd.analysis_summary_path.read_text()).get("last", {})
            tables = "<h2>Last analysed frame (densesusp analyze)</h2>" + frame_table(last)
        title = f"run {directory.name}"
        view_dir = directory
    elif rd.sweep_config_path.exists() and rd.points_path.is_dir():
        raise InputError(f"report: sweep {str(directory)!r} has no summary.json yet (its points are still running "
                         f"or were stopped): see densesusp sweep {directory} --status, and run the sweep's command "
                         "again to finish it")
    else:
        raise InputError(f"report: {directory} is neither a run directory (thermo.csv) nor a sweep "
                         f"(summary.json + points/)")
    if view and view_dir is not None and RunDirectory(view_dir).trajectory_path.exists():
        from .plots.view import view_section

        view_html = view_section(view_dir)
    parts = [f'<p class="warn">note: {html.escape(n)}</p>' for n in notes]
    values = caption_values(view_dir)
    for name, path in figs.items():
        base = name.replace("_friction", "")
        caption = CAPTIONS_BY_MODE.get((mode, base), CAPTIONS.get(base, name))
        caption += " (frictional point)" if name.endswith("_friction") else ""
        for key, value in values.items():
            caption = caption.replace("{" + key + "}", value)
        parts.append(f"<figure>{_img(path)}<figcaption>{html.escape(caption)}</figcaption></figure>")
    page = PAGE.format(title=html.escape(title), answer=answer, tables=tables, figures="\n".join(parts),
                       view=view_html, config=html.escape(config_text))
    out = Path(out) if out else directory / schema.REPORT
    out.write_text(page, encoding="utf-8")
    return out
