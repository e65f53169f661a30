"""``densesusp analyze DIR_OR_GSD --out DIR [--start --stop --stride --layer-tolerance ...]``.

Wire into the main CLI with ``add_parser(subparsers)`` and ``run_from_args(args)``, or call
``main_analyze(argv)`` directly (``python -m densesusp.analysis.cli RUN_DIR``).
"""

from __future__ import annotations

import argparse
import sys

from .. import schema


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("path", metavar="DIR_OR_GSD", help="run directory holding trajectory.gsd, or a .gsd file")
    p.add_argument("--out", default=None, help="output directory (default: RUN/analysis)")
    p.add_argument("--start", type=int, default=0, help="first frame (Python index, negative counts from the end)")
    p.add_argument("--stop", type=int, default=None, help="stop before this frame (default: the end)")
    p.add_argument("--stride", type=int, default=1, help="analyse every STRIDE-th frame")
    p.add_argument("--layer-tolerance", type=float, default=0.45,
                   help="layer-mates have |dz| < this (d; paper: 0.45, methods 0.4)")
    p.add_argument("--psi-mode", choices=("nearest", "cutoff"), default="nearest",
                   help="psi6/psi4 neighbours: N nearest layer-mates (6/4) or all with r_xy < 1.3 d")
    p.add_argument("--stress-threshold", type=float, default=15000.0,
                   help="high-stress threshold on sigma^i_xz (stress x volume, kT)")
    p.add_argument("--stress-quantile", type=float, default=0.99, help="high-stress selection by quantile")
    p.add_argument("--strain-window", type=float, default=5.0, help="steady-state strain window of thermo.csv")
    p.add_argument("--quiet", "--no-progress", dest="quiet", action="store_true",
                   help="no progress bar or lines (--no-progress: the old name)")
    return p


def add_parser(subparsers):
    """Add the ``analyze`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("analyze", help="every observable of MODEL.md over a trajectory",
                              description="Analyse a run: density profile and layers, in-layer g and psi6/psi4, "
                                          "local volume fraction, stress localisation, contact network, "
                                          "Steinhardt order, 3D g(r), rheology. Writes summary.json, "
                                          "particles.npz and profile CSVs.")
    add_arguments(p)
    p.set_defaults(func=run_from_args)
    return p


def check_args(args):
    """Every flag and the input file before any frame is analysed: InputError (one line) naming what is wrong."""
    from pathlib import Path

    from ..errors import InputError
    from ..io.gsd import open_gsd, read_gsd_frame

    if args.stride < 1:
        raise InputError(f"analyze: --stride {args.stride} is not allowed: an integer >= 1")
    if not 0.0 < args.stress_quantile < 1.0:
        raise InputError(f"analyze: --stress-quantile {args.stress_quantile:g} is not allowed: 0 < quantile < 1")
    for flag, value in (("--layer-tolerance", args.layer_tolerance), ("--strain-window", args.strain_window)):
        if not value > 0:
            raise InputError(f"analyze: {flag} {value:g} is not allowed: a number > 0")
    path = Path(args.path)
    if not path.exists():
        raise InputError(f"analyze: {str(path)!r} does not exist: give a run directory or a .gsd file")
    traj = path / schema.TRAJECTORY if path.is_dir() else path
    if path.is_dir() and not traj.is_file():
        raise InputError(f"analyze: the directory {str(path)!r} holds no trajectory.gsd: give a run directory "
                         "or a .gsd file")
    with open_gsd(traj, "analyze: trajectory") as f:
        n_frames = len(f)
        selected = range(*slice(args.start, args.stop, args.stride).indices(n_frames))
        if not selected:
            raise InputError(f"analyze: --start {args.start} --stop {args.stop} --stride {args.stride} selects no "
                             f"frame of {str(traj)!r} ({n_frames} frames): indices run 0..{n_frames - 1}")
        n = int(read_gsd_frame(f, selected[0], traj, "analyze: trajectory").particles.N)
        if n < 2:
            raise InputError(f"analyze: {str(traj)!r} holds {n} particle(s): the observables need at least 2")
    return traj


def run_from_args(args) -> int:
    from .driver import analyze

    check_args(args)
    summary = analyze(args.path, args.out, start=args.start, stop=args.stop, stride=args.stride,
                      progress=not args.quiet, layer_tolerance=args.layer_tolerance, psi_mode=args.psi_mode,
                      stress_threshold=args.stress_threshold, stress_quantile=args.stress_quantile,
                      strain_window=args.strain_window)
    print(summary_line(summary))
    for note in summary.get("notes", []):
        print(f"note: {note}", file=sys.stderr)
    return 0


def summary_line(summary: dict) -> str:
    """One line for the terminal: rounded numbers, layers only when the layering test says yes."""
    last = summary["last"]
    if last.get("layered"):
        layers = (f"{last['n_layers']} layers, spacing {last['layer_spacing']:.3f} d "
                  f"(contrast {last['layer_contrast']:.2f})")
    else:
        layers = (f"not layered (rho(z) contrast {last['layer_contrast']:.2f} <= 3 x random "
                  f"{last.get('layer_noise_contrast', float('nan')):.2f})")
    line = (f"analysed {len(summary['frames'])} frame(s); last: strain {last['strain']:.4g}, "
            f"ordered fraction {last['ordered_fraction']:.3f}, <psi6> {last['mean_psi6']:.3f}, {layers}")
    modes = last.get("local_phi_modes") or []
    if modes:
        line += "; local phi mode" + ("s " if len(modes) > 1 else " ") + " / ".join(f"{m[0]:.3f}" for m in modes)
    if "square_domains" in last:
        line += (f"; {last['square_domains']} square domain(s), the largest "
                 f"{last['largest_square_domain_layer_fraction']:.2f} of a layer, "
                 f"{last['square_domains_spanning']} spanning")
    rheology = summary.get("rheology", {})
    eta = rheology.get("eta_r")
    if eta and eta.get("mean") is not None:  # eta_r = 1 + sigma_xz/(eta0 rate): analysis.steady.steady_viscosity
        lo, hi = rheology["strain_window"]
        verdict = "steady" if rheology.get("steady") else f"not steady: {rheology.get('steady_reason', '')}"
        line += (f"; eta_r = {eta['mean']:.4g} +- {eta['sem'] or float('nan'):.2g} over strain {lo:.3g}..{hi:.3g} "
                 f"({verdict})")
    return line


def main_analyze(argv=None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog="densesusp analyze"))
    return run_from_args(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main_analyze())
