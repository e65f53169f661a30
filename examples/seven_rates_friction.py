"""Fig. 7c at N = 2048: friction switched on (μ = 1) from the frictionless end states of the seven-rate sweep
(examples/seven_rates_2048.toml), at γ̇ = 10, 1, 0.1 and 0.01, each point as soon as its parent is done.

    densesusp sweep examples/seven_rates_2048.toml --out runs/seven_rates &        # the frictionless parents
    PYTHONPATH=src python examples/seven_rates_friction.py runs/seven_rates --out runs/seven_rates_friction

Each frictional point is the configuration the sweep would give it (``sweep.sweep_points`` with ``friction =
[false, true]``), with ``run.implicit.drift = "midpoint"`` (friction below γ̇ = 10 needs it: docs/implicit.md),
started from its parent's trajectory.gsd and run for the strain of RATES after the switch. The frictionless
points use no drift, so they are one sweep and these runs are another. Resumable: run it again.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

RATES = {10.0: 10.0, 1.0: 10.0, 0.1: 5.0, 0.01: 2.0}  # rate: strain after the switch


def parent_done(sweep: Path, name: str) -> bool:
    """Whether the frictionless point ``name`` of the sweep reached its end (``sweep --status``'s rule)."""
    from densesusp.cluster.status import finished

    return finished(sweep / "points" / name)


def main(argv=None) -> None:
    from densesusp import simulation, sweep
    from densesusp.config import RunConfig

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", type=Path, help="the frictionless seven-rate sweep directory")
    ap.add_argument("--out", type=Path, required=True, help="where the frictional points go (OUT/points/NAME)")
    ap.add_argument("--poll", type=float, default=60.0, help="seconds between looks at an unfinished parent")
    args = ap.parse_args(argv)
    base = RunConfig.load(args.sweep / "sweep.toml")
    cfg = base.replace({"sweep.friction": [False, True], "sweep.friction_rates": list(RATES),
                        "sweep.friction_strains": [RATES.get(r, 1.0) for r in base.sweep.rates],
                        "run.implicit.drift": "midpoint"})
    for p in (p for p in sweep.sweep_points(cfg, 1) if p.friction):
        while not parent_done(args.sweep, p.parent):
            time.sleep(args.poll)
        print(f"{time.strftime('%H:%M:%S')} friction at rate {p.rate:g}: {p.name} from {p.parent}", flush=True)
        start = args.sweep / "points" / p.parent / "trajectory.gsd"
        simulation.run(p.config, args.out / "points" / p.name, start, progress=False, prepare_log=lambda m: None)


if __name__ == "__main__":
    main()
