"""The main job on defaults: the paper's cases for the three controllers, and Fig. 3.

Writes under the output folder, per case and controller, ``<case>-<controller>/``
with ``results.csv``, ``units.json`` and ``summary.json``; per case ``<case>/`` with
``comparison.md`` and the figures; and ``roll/`` with the zero-dynamics analysis.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.control import MBC, PID, SMC, TrackingController
from models.dynamics import VehicleModel
from models.parameters import load_vehicle
from models.roll import eigenvalue_locus, is_stable, roll_matrix
from models.trajectory import get_trajectory

from .inprocess import LoopResult, LoopSetup, run
from .metrics import format_table, summarize
from .plots import plot_commands, plot_errors, plot_path_3d, plot_roll_locus

CONTROLLERS: tuple[type[TrackingController], ...] = (MBC, PID, SMC)


@dataclass(frozen=True)
class PaperCase:
    """One of the paper's simulated cases (the scenario files will supersede this list)."""

    name: str
    trajectory: str
    description: str


PAPER_CASES = (
    PaperCase("fig4", "fig4", "nominal 3-D trajectory (paper Fig. 4/5)"),
    PaperCase("fig6", "complex", "complex 3-D trajectory (paper Fig. 6/7)"),
    PaperCase("fig8", "depth", "depth-only trajectory (paper Fig. 8/9)"),
)


def run_summary(case: str, controller: str, result: LoopResult) -> dict:
    """The JSON summary of one run."""
    duration = result.series["time"][-1] if result.series.rows else 0.0
    summary = {"scenario": case, "controller": controller, "coupling": "in-process",
               "duration_s": float(duration), "steps": result.steps_done,
               "wall_s": result.wall_s,
               "realtime_factor": float(duration / result.wall_s) if result.wall_s > 0 else None,
               "failure": None if result.failure is None else str(result.failure)}
    summary.update(summarize(result.series))
    return summary


def write_run(folder: Path, summary: dict, result: LoopResult) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    result.series.write_csv(folder / "results.csv")
    result.series.write_units(folder / "units.json")
    (folder / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")


def reproduce(out: Path, *, quiet: bool = False) -> dict[str, dict[str, dict]]:
    """Run every paper case with every controller; returns the summaries."""
    def say(text: str) -> None:
        if not quiet:
            print(text, file=sys.stderr, flush=True)

    out.mkdir(parents=True, exist_ok=True)
    params = load_vehicle("flatfish")
    model = VehicleModel.from_parameters(params)
    locus = eigenvalue_locus(params, np.linspace(0.0, 1.5, 16))
    (out / "roll").mkdir(exist_ok=True)
    (out / "roll" / "roll.json").write_text(json.dumps({
        "vehicle": params.name, "A_U0": roll_matrix(params, 0.0).tolist(),
        "A_U1.5": roll_matrix(params, 1.5).tolist(), "stable": is_stable(locus)}, indent=1) + "\n")
    plot_roll_locus(locus, out / "roll" / "roll_locus.png")

    all_summaries: dict[str, dict[str, dict]] = {}
    for case in PAPER_CASES:
        trajectory = get_trajectory(case.trajectory)
        series, summaries = {}, {}
        for cls in CONTROLLERS:
            say(f"{case.name}: {cls.name} ...")
            result = run(LoopSetup(plant=model, controller=cls(model=model), trajectory=trajectory))
            summary = run_summary(case.name, cls.name, result)
            write_run(out / f"{case.name}-{cls.name}", summary, result)
            series[cls.name.upper()] = result.series
            summaries[cls.name.upper()] = summary
            say(f"{case.name}: {cls.name} done in {result.wall_s:.1f} s"
                + (f" -- {result.failure}" if result.failure else ""))
        folder = out / case.name
        table = format_table(summaries)
        folder.mkdir(exist_ok=True)
        (folder / "comparison.md").write_text(f"# {case.name}: {case.description}\n\n"
                                              "Cruise part (reference speed >= 1 m/s).\n\n"
                                              + table + "\n")
        plot_errors(series, folder / "errors.png", title=f"{case.name}: tracking errors")
        plot_path_3d(series, folder / "path3d.png", title=f"{case.name}: {case.description}")
        plot_commands(series, folder / "actuators.png", title=f"{case.name}: actuators")
        print(f"\n## {case.name}: {case.description}\n\n{table}")
        all_summaries[case.name] = summaries
    return all_summaries
