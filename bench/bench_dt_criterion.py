"""The adaptive Δt criterion of the implicit step at different N (engines/native/dt_criterion.py): one run per call.

    python bench/bench_dt_criterion.py run --from PREPARED.gsd --out DIR [--over 2048] [--strain 5] [--rate 10]
    python bench/bench_dt_criterion.py summary DIR [DIR ...] [--from-strain 1] [--to-strain INF]

``run``: examples/implicit.toml (frictionless, φ = 0.54; ``--set model.friction=true`` and other overrides) from the
given state at γ̇ = ``--rate`` to ``--strain``, one thread, thermo every 5 steps, ``run.implicit.adapt_over =
--over`` (0: the maximum over all particles). Beside the run it records, after every step, in DIR/criterion.csv:
the Δt chosen for the next step, the largest r_i and the 99.9 % quantile of the r_i (dt_criterion.py: the rate at
which a particle's fastest pair closes its floored gap, or |v'|/d), the close pairs (lubricated pairs at h < 0.01 d,
the Yukawa length) per particle and the maxima of the blocks of ``--over`` rows (2048 with ``--over 0``),
";"-separated. Δt_next × r_i is the fraction of its floored gap that particle's fastest pair closes in the next step
(x^{n+2} = x^{n+1} + Δt U^{n+1}).

``summary``: a Markdown row per run over the strain window [``--from-strain``, ``--to-strain``]: steps, mean Δt, η_r,
P, kinetic T, the frictional contact pairs per particle (with friction; block means with standard errors, 10 blocks), close pairs per
particle, the largest approach fraction of a step (mean and maximum over the steps) and its 99.9 % quantile over
the particles (mean over the steps).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
import tomllib
from pathlib import Path

import numpy as np

CLOSE = 0.01  # d: a "close pair" (frictionless near-contact) is a lubricated pair at h < the Yukawa length


def run(args) -> None:
    from densesusp import simulation
    from densesusp.config import RunConfig
    from densesusp.engines.native.dt_criterion import block_maxima
    from densesusp.engines.native.implicit import ImplicitPairDrag

    rows = []
    original = ImplicitPairDrag.next_dt

    def recording(self, state):
        dt = original(self, state)
        r = self.rates
        res = self.resistance
        live = res.cres[: res.cstart[-1], 0] != 0.0
        close = int(np.count_nonzero(live & (res.ch[: res.cstart[-1]] < CLOSE)))
        blocks = ";".join(f"{m:.6g}" for m in block_maxima(r, args.over or 2048))
        rows.append((state.step, self.timestep, dt, float(r.max()), float(np.quantile(r, 0.999)),
                     2.0 * close / state.n, blocks))
        return dt

    ImplicitPairDrag.next_dt = recording
    cfg = RunConfig.load(Path(__file__).resolve().parent.parent / "examples" / "implicit.toml").replace({
        "shear.rate": args.rate, "shear.strain": args.strain, "run.threads": 1, "run.sample_every": 5,
        "run.trajectory_every": 100000, "run.checkpoint_every": 100000, "run.progress": False,
        "run.implicit.adapt_over": args.over,
        **{k: tomllib.loads(f"v = {v}")["v"] for k, v in (kv.split("=", 1) for kv in args.set)}})
    t0 = time.time()
    simulation.run(cfg, args.out, from_state=args.from_state)
    wall = time.time() - t0
    with open(Path(args.out) / "criterion.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "dt", "dt_next", "r_max", "r_q999", "close_pairs", "block_maxima"])
        w.writerows(rows)
    n = simulation.load_start(args.from_state).n
    (Path(args.out) / "criterion.json").write_text(json.dumps({"n": n, "adapt_over": args.over, "wall_s": wall}))
    print(f"{args.out}: {len(rows)} steps in {wall:.0f} s")


def summary(args) -> None:
    from densesusp.analysis.rheology import block_average
    from densesusp.io.thermo import read_thermo

    friction = any("contacts" in read_thermo(Path(d) / "thermo.csv") for d in args.dirs)
    columns = ("eta_r", "pressure", "temperature") + (("contacts",) if friction else ())
    print("| run | N | adapt_over | steps | mean Δt | η_r | P | kinetic T | " + ("contacts / particle | " if friction
          else "") + "close pairs / particle | worst approach per step: mean, max | 99.9 % quantile per step: mean |")
    print("|---" * (11 + friction) + "|")
    for d in args.dirs:
        d = Path(d)
        t = read_thermo(d / "thermo.csv")
        c = np.genfromtxt(d / "criterion.csv", delimiter=",", names=True, usecols=range(6))
        meta = json.loads((d / "criterion.json").read_text())
        keep = (t["strain"] >= args.from_strain) & (t["strain"] <= args.to_strain)
        ck = (c["step"] >= t["step"][keep][0]) & (c["step"] <= t["step"][keep][-1])
        worst = c["dt_next"][ck] * c["r_max"][ck]
        q999 = c["dt_next"][ck] * c["r_q999"][ck]
        cells = []
        for col in columns:
            if col not in t:
                cells.append("–")
                continue
            scale = 1.0 / meta["n"] if col == "contacts" else 1.0  # contact pairs per particle
            m, e = block_average(scale * t[col][keep])
            cells.append(f"{m:.3f} ± {e:.3f}" if col == "contacts" else f"{m:.2f} ± {e:.2f}")
        close, close_e = block_average(c["close_pairs"][ck])
        print(f"| {d.name} | {meta['n']} | {meta['adapt_over']} | {ck.sum()} | {c['dt'][ck].mean():.3e} | "
              + " | ".join(cells) + f" | {close:.3f} ± {close_e:.3f} | {worst.mean():.3f}, {worst.max():.3f} | "
              f"{q999.mean():.3f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--from", dest="from_state", required=True)
    r.add_argument("--out", required=True)
    r.add_argument("--over", type=int, default=2048)
    r.add_argument("--strain", type=float, default=5.0)
    r.add_argument("--rate", type=float, default=10.0)
    r.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="another config override, e.g. model.friction=true")
    s = sub.add_parser("summary")
    s.add_argument("dirs", nargs="+")
    s.add_argument("--from-strain", type=float, default=1.0)
    s.add_argument("--to-strain", type=float, default=float("inf"))
    args = ap.parse_args()
    (run if args.cmd == "run" else summary)(args)


if __name__ == "__main__":
    main()
