"""The ``auv-cosim`` command line.

Errors in what the user gave (files, names, values) end with one line on stderr and
exit code 2, never a traceback.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from models.errors import ModelError
from models.parameters import load_vehicle, vehicle_names
from models.roll import PAPER_BUOYANCY_EXCESS_MASS, eigenvalue_locus, is_stable, roll_matrix

from . import taguchi
from .taguchi import TaguchiError

#: Speeds of the roll analysis, the paper's Fig. 3 range (m/s).
ROLL_SPEEDS = np.round(np.linspace(0.0, 1.5, 16), 10)
EXIT_USAGE = 2


class CliError(ValueError):
    """A bad command-line request (unknown name, unusable path)."""


# --------------------------------------------------------------------------- roll

def _roll_report(vehicle: str, paper_values: bool) -> dict:
    p = load_vehicle(vehicle)
    if paper_values:
        p = p.with_buoyancy_excess(PAPER_BUOYANCY_EXCESS_MASS)
    locus = eigenvalue_locus(p, ROLL_SPEEDS)
    return {
        "vehicle": p.name,
        "buoyancy_N": p.B,
        "A_U0": roll_matrix(p, 0.0).tolist(),
        "A_U1.5": roll_matrix(p, 1.5).tolist(),
        "eigenvalues": [{"U": item.U, "values": [[v.real, v.imag] for v in item.values],
                         "verdict": item.verdict} for item in locus],
        "stable": is_stable(locus),
    }, locus


def cmd_roll(args: argparse.Namespace) -> int:
    report, locus = _roll_report(args.vehicle, args.paper_values)
    if args.plot:
        from .plots import plot_roll_locus
        plot_roll_locus(locus, Path(args.plot), title=f"Roll zero dynamics ({report['vehicle']})")
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    def fmt(A):
        return "\n".join("  [" + ", ".join(f"{v:9.4f}" for v in row) + "]" for row in A)
    print(f"Roll zero dynamics of {report['vehicle']} (B = {report['buoyancy_N']:.2f} N), eq. 26:")
    print("A(U = 0 m/s) =\n" + fmt(report["A_U0"]))
    print("A(U = 1.5 m/s) =\n" + fmt(report["A_U1.5"]))
    print("   U (m/s)   eigenvalues (1/s)                         verdict")
    for item in locus:
        vals = "   ".join(f"{v.real:+.4f}{v.imag:+.4f}j" for v in item.values)
        print(f"   {item.U:5.2f}     {vals:40s}  {item.verdict}")
    print("stable (no eigenvalue in the right half-plane):", "yes" if report["stable"] else "no")
    return 0


# --------------------------------------------------------------------------- taguchi

def cmd_taguchi_analyze(args: argparse.Namespace) -> int:
    if args.goal == "nominal" and args.target is None:
        raise CliError("--goal nominal needs --target S")
    analysis = taguchi.analyze_csv(args.csv, goal=args.goal, target=args.target,
                                   response=args.response)
    if args.plot:
        taguchi.main_effects_plot(analysis, Path(args.plot))
    if args.json:
        print(json.dumps(analysis.to_dict(), indent=1))
        return 0
    print(f"goal: {analysis.goal}-is-better; S/N per run (dB): "
          + ", ".join(f"{v:.2f}" for v in analysis.sn))
    for name in analysis.factor_names:
        sums = "  ".join(f"{v:8.2f}" for v in analysis.level_sums[name])
        print(f"  {name:10s} level sums: {sums}   best level {analysis.best_levels[name]}")
    return 0


# --------------------------------------------------------------------------- reproduce

def cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce
    reproduce(Path(args.out), quiet=args.quiet)
    return 0


# --------------------------------------------------------------------------- parser

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auv-cosim",
        description="Tracking control of an under-actuated AUV (Santhakumar & Asokan) "
                    "as FMI co-simulation components.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("reproduce", help="run the paper's cases on defaults: results, tables, plots")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("roll", help="roll zero-dynamics analysis (paper section 3.2, Fig. 3)")
    p.add_argument("--vehicle", default="flatfish", help=f"parameter set ({', '.join(vehicle_names())}) "
                   "or a TOML file")
    p.add_argument("--paper-values", action="store_true",
                   help="use the paper's buoyancy B = 14391.27 N (5 kg positive) as in its eq. 27")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE", help="write the eigenvalue locus (PNG or SVG)")
    p.set_defaults(func=cmd_roll)

    p = sub.add_parser("taguchi", help="Taguchi robust design (paper Annexure A.2)")
    tsub = p.add_subparsers(dest="taguchi_command", required=True, metavar="ACTION")
    a = tsub.add_parser("analyze", help="S/N analysis of means of a design CSV")
    a.add_argument("csv", help="CSV: one column of 1-based levels per factor and a response column")
    a.add_argument("--goal", choices=taguchi.GOALS, default="smaller")
    a.add_argument("--target", type=float, help="target value S of nominal-is-best")
    a.add_argument("--response", help="response column (default: the last column)")
    a.add_argument("--json", action="store_true", help="print the result as JSON")
    a.add_argument("--plot", metavar="FILE", help="write the main-effects plot (PNG or SVG)")
    a.set_defaults(func=cmd_taguchi_analyze)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ModelError, TaguchiError, CliError) as exc:
        print(f"auv-cosim: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"auv-cosim: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("auv-cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
