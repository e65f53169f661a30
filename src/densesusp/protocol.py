"""The preparation protocol of shared/MODEL.md: start → melt → quench → amorphous check.

1. The start (``prepare.start``): "random", N spheres at random positions in a cubic box at the target φ pushed
   apart until no two overlap (:mod:`densesusp.packing`; any N, φ < 0.62, set by the seed alone), or "fcc", N
   spheres on fcc sites (:func:`densesusp.state.fcc_lattice_state`). The fcc start has to melt at ``melt_kT``,
   where the Yukawa spheres' effective φ (Barker–Henderson diameter 0.972 d at kT = 300, φ_eff = 0.496 at φ =
   0.54) is at the hard-sphere freezing point: a perfect lattice melts only after a wait for a liquid nucleus
   (2–2.5 τ at N = 2048) and a large box keeps crystallites (coexistence): 0.049 solid-like after 3 τ at N =
   108,000 (docs/preparation.md). The random start has no crystal to melt.
2. Melt at ``prepare.melt_kT`` without shear, with the isolated-sphere drag, its Brownian forces and the Yukawa
   repulsion only (lubrication changes the dynamics, not the equilibrium structure, and would need a 10× smaller
   timestep): the liquid's structure at high kT. Velocity Verlet at ``prepare.timestep`` and the frictionless
   model, whatever ``run.integrator`` and ``model.friction`` say.
3. Quench to the model's kT and relax.
4. Amorphous check: the fraction of solid-like particles (ten Wolde–Frenkel criterion: at least 7 neighbours
   within 1.4 d whose normalised q6 vectors overlap by more than 0.7; fcc gives 1, a liquid ≈ 0) must stay below
   ``prepare.max_ordered_fraction``. Mean Steinhardt q6 (12 nearest neighbours; fcc 0.575, dense liquid ≈ 0.40)
   and the first g(r) peak are reported beside it. (A plain q6 > 0.45 cut is no crystal test here: a quenched
   dense liquid has ≈ 20 % of its particles above it, without any crystal.)

Spheres of several sizes (config_sizes.py): the random start is overlap-free by the real radii (a_i + a_j), the
particles carry their radii and masses. The melt and the quench run the native engine's unequal-sphere laws
(velocity Verlet); were its ``verlet`` not to declare ``sizes``, :func:`prepare` would refuse them up front (one
line naming the engine); with ``prepare.melt_time = 0`` and ``prepare.quench_time = 0`` the preparation is the
random start alone, with its amorphous check (which ignores the sizes: its neighbour ranges are in d). The fcc start is for one size
(config_rules.py refuses it with sizes).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from . import config_sizes, registry
from .atomic import temporary
from .config import RunConfig
from .errors import ConfigError, PreparationFailed
from .state import State, fcc_lattice_state, fcc_site_distance

SOLID_Q_THRESHOLD = 0.7
SOLID_CONNECTIONS = 7
SOLID_NEIGHBOR_RANGE = 1.4


def amorphous_check(state: State) -> dict:
    """Solid-like fraction, mean q6 (12 nearest neighbours) and the g(r) peak (see the module docstring)."""
    import freud

    box = freud.box.Box(state.box.lx, state.box.ly, state.box.lz, 0.0, state.box.tilt_factor, 0.0)
    points = state.box.to_gsd_positions(state.positions)
    ql = freud.order.Steinhardt(6)
    ql.compute((box, points), neighbors={"num_neighbors": 12, "exclude_ii": True})
    q6 = np.asarray(ql.particle_order)
    solid = freud.order.SolidLiquid(l=6, q_threshold=SOLID_Q_THRESHOLD, solid_threshold=SOLID_CONNECTIONS)
    solid.compute((box, points), neighbors={"r_max": SOLID_NEIGHBOR_RANGE, "exclude_ii": True})
    solid_fraction = float((np.asarray(solid.num_connections) >= SOLID_CONNECTIONS).mean())
    rdf = freud.density.RDF(bins=60, r_max=min(3.0, 0.45 * min(state.box.lx, state.box.ly, state.box.lz)))
    rdf.compute((box, points), reset=True)
    g = np.asarray(rdf.rdf)
    return {"solid_fraction": solid_fraction, "mean_q6": float(q6.mean()),
            "g_peak": float(g.max()), "g_peak_r": float(np.asarray(rdf.bin_centers)[np.argmax(g)])}


def start_state(config: RunConfig, attempt: int = 0) -> State:
    """The state the melt starts from: ``prepare.start`` = "random" (spheres at random, pushed apart until no two
    overlap: :mod:`densesusp.packing`; ``attempt`` > 0 draws another one) or "fcc"
    (:func:`densesusp.state.fcc_lattice_state`)."""
    sys_ = config.system
    if config.prepare.start == "fcc":
        gap = fcc_site_distance(sys_.n_particles, config.box_length)
        if gap < 1.0:
            raise PreparationFailed(f"prepare.start = \"fcc\": no fcc lattice of the cube holds system.n_particles = "
                                    f"{sys_.n_particles} at volume_fraction {sys_.volume_fraction} without overlaps "
                                    f"(sites {gap:.3f} d apart): use prepare.start = \"random\"")
        return fcc_lattice_state(sys_.n_particles, sys_.volume_fraction, sys_.seed)
    from .packing import random_nonoverlapping_state_positions

    seed = sys_.seed if attempt == 0 else [sys_.seed, attempt]
    radii = masses = None
    if sys_.polydisperse:  # the sizes of config_sizes.py, the same at every attempt
        radii = config_sizes.particle_radii(sys_)
        masses = config_sizes.particle_masses(sys_, radii)
    box, positions, _ = random_nonoverlapping_state_positions(sys_.n_particles, sys_.volume_fraction, seed,
                                                              radii=radii)
    zeros = np.zeros_like(positions)
    return State(positions, zeros, zeros.copy(), box, seed=sys_.seed, radii=radii, masses=masses)


def _sizes_refusal(config: RunConfig) -> str | None:
    """The one line refusing a melt or quench of spheres of several sizes (the stages' engine cannot run them)."""
    p = config.prepare
    stages = [name for name, t in (("melt_time", p.melt_time), ("quench_time", p.quench_time))
              if int(round(t / p.timestep))]
    if not (config.system.polydisperse and stages):
        return None
    refusal = registry.sizes_refusal("native", "verlet", config_sizes.key_of(config.system))
    if refusal is None:
        return None
    return (f"prepare: {refusal.rstrip('.')}; the melt and quench run it: set "
            + " and ".join(f"prepare.{k} = 0" for k in stages) + " for the random overlap-free start alone")


def _stage(state: State, config: RunConfig, kT: float, duration: float, label: str, progress: bool) -> None:
    from .engines.base import QuietObserver
    from .engines.native import ForceSettings, NativeEngine
    from .progress import Progress

    dt = config.prepare.timestep
    steps = int(round(duration / dt))
    if steps == 0:
        return
    # the preparation is the frictionless Yukawa model under velocity Verlet whatever the run will use: the
    # implicit step is not made for the kT = 300 melt, and friction would replace the Yukawa barrier
    config = config.replace({"run.integrator": "verlet", "model.friction": False})
    engine = NativeEngine(config, settings=ForceSettings(lubrication=False, brownian=True, repulsion=True),
                          kT=kT, rate=0.0, timestep=dt)
    bar = Progress(steps, 0, progress, label)
    start = state.step
    engine.run(state, steps, QuietObserver((lambda step: bar.update(step - start)) if progress else None))
    bar.close()


def _attempt(config: RunConfig, attempt: int, log, progress: bool):
    """One start → melt → quench → check; ``attempt`` > 0 draws another random start (see :func:`prepare`)."""
    p = config.prepare
    clock = [time.perf_counter()]

    def lap() -> float:
        clock.append(time.perf_counter())
        return round(clock[-1] - clock[-2], 2)

    state = start_state(config, attempt)
    wall = {"start": lap()}
    where = "at random, no overlaps" if p.start == "random" else "on fcc sites"
    log(f"prepare: {state.n} spheres {where}, phi = {state.volume_fraction:.4f}, box {state.box.lx:.4g} d"
        + (f" (attempt {attempt + 1} of {p.attempts})" if attempt else ""))
    before = amorphous_check(state)
    wall["check"] = lap()
    _stage(state, config, p.melt_kT, p.melt_time, f"melt kT={p.melt_kT:g}", progress)
    wall["melt"] = lap()
    melted = amorphous_check(state)
    wall["check"] += lap()
    _stage(state, config, config.model.kT, p.quench_time, f"quench kT={config.model.kT:g}", progress)
    wall["quench"] = lap()
    after = amorphous_check(state)
    wall["check"] += lap()
    report = {"start": before, "melted": melted, "quenched": after,
              "amorphous": after["solid_fraction"] < p.max_ordered_fraction, "attempt": attempt + 1, "wall_s": wall}
    log("prepare: solid-like fraction {:.3f} (start) -> {:.3f} (melted) -> {:.3f} (quenched); mean q6 {:.3f} -> "
        "{:.3f} -> {:.3f}; g(r) peak {:.2f} at r = {:.2f}: {}".format(
            before["solid_fraction"], melted["solid_fraction"], after["solid_fraction"], before["mean_q6"],
            melted["mean_q6"], after["mean_q6"], after["g_peak"], after["g_peak_r"],
            "amorphous" if report["amorphous"] else "NOT amorphous"))
    log("prepare: wall {}".format(", ".join(f"{k} {v:.1f} s" for k, v in wall.items())))
    return state, report


def prepare(config: RunConfig, out_dir: str | Path | None = None, log=print, progress: bool = True):
    """Prepare the amorphous start state of ``config``; writes ``prepared.gsd`` and ``prepare.json`` if asked.

    A small box (N ≈ 100–130 at φ = 0.54) can crystallise within the quench (docs/preparation.md); then, with the
    random start, another random start is drawn, up to ``prepare.attempts`` in all (the first from the seed alone, the
    k-th from numpy's seed sequence [seed, k − 1]), so the result still depends on the config alone.
    """
    p = config.prepare
    refusal = _sizes_refusal(config)
    if refusal:
        raise ConfigError(refusal)
    attempts = p.attempts if p.start == "random" else 1  # the fcc start is the same lattice every time
    for attempt in range(attempts):
        state, report = _attempt(config, attempt, log, progress)
        if report["amorphous"]:
            break
    after = report["quenched"]
    # the preparation's clock is not the shear run's: start the shear run at step 0, strain 0, at rest
    state.step = 0
    state.time = 0.0
    state.box.strain = 0.0
    if out_dir is not None:
        from .io.gsd import TrajectoryWriter
        from .rundir import RunDirectory

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        rd = RunDirectory(out)
        target = rd.prepared_path
        try:  # whole or not at all (a kill mid-write leaves only the .tmp); a full disk reports no name: name it
            tmp = temporary(target)
            writer = TrajectoryWriter(tmp)
            writer.write(state, 0.0)
            writer.close()
            tmp.replace(target)
            target = rd.prepare_report_path
            target.write_text(json.dumps(report, indent=2))
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror or str(exc), str(exc.filename or target)) from None
    if not report["amorphous"]:
        advice = ("start at random (prepare.start = \"random\") or melt longer (prepare.melt_time)"
                  if p.start == "fcc" else f"the quench crystallised {attempts} random starts: raise prepare.attempts "
                  "or shorten prepare.quench_time")
        raise PreparationFailed(f"prepare: the state is not amorphous (solid-like fraction "
                                f"{after['solid_fraction']:.3f} >= prepare.max_ordered_fraction = "
                                f"{p.max_ordered_fraction}); {advice}")
    return state, report
