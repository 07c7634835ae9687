"""The main job on defaults: build the FMUs, run the paper's scenarios with the three
controllers through the co-simulation, and write results, tables and plots.

Writes under the output folder ``<scenario>-compare/`` per scenario (``comparison.md``,
figures, and one folder per controller with ``results.csv``, ``units.json``,
``summary.json``), ``roll/`` with the zero-dynamics analysis (Fig. 3), and ``README.md``
with all comparison tables.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


from models.parameters import load_vehicle
from models.roll import PAPER_BUOYANCY_EXCESS_MASS, roll_report

from ..engine import signals
from ..engine.build import build_all
from ..report.plots import plot_roll_locus
from ..engine.runner import run_scenario
from ..report.output import claim, write_file
from ..report.results import Progress, write_comparison, write_run
from ..inputs.scenario import ScenarioError, load_scenario

#: The scenarios of the main job, in the paper's order.
PAPER_SCENARIOS = ("fig4", "fig6", "fig8", "fig10", "fig10_scaled", "fig11", "fig13_still", "fig13", "table2", "servo_rate")
CONTROLLERS = ("mbc", "pid", "smc")


def reproduce(out: Path, *, fmu_dir: Path, quiet: bool = False) -> int:
    """Run everything; returns 0, 1 if a run failed (its results are still written), or 128 +
    the signal number after SIGINT, SIGTERM or SIGHUP (the results so far are written)."""
    def say(text: str) -> None:
        if not quiet:
            print(text, file=sys.stderr, flush=True)

    claim(out)  # created, writable and locked before anything runs
    build_all(fmu_dir, log=say)
    (out / "roll").mkdir(exist_ok=True)
    for vehicle, stem, title in (("flatfish", "roll", "paper values, Fig. 3"), ("remus100", "remus100", "REMUS 100")):
        params = load_vehicle(vehicle)
        if vehicle == "flatfish":
            params = params.with_buoyancy_excess(PAPER_BUOYANCY_EXCESS_MASS)
        report, locus = roll_report(params)
        (out / "roll" / f"{stem}.json").write_text(json.dumps(report, indent=1) + "\n")
        plot_roll_locus(locus, out / "roll" / f"{stem}_locus.png", title=f"Roll zero dynamics ({title})")

    report, failed = ["# Results of `auv-cosim reproduce`\n"], False
    for name in PAPER_SCENARIOS:
        try:
            base = load_scenario(name)
        except ScenarioError as exc:
            say(f"{name}: skipped: {exc}")
            report.append(f"## {name}\n\nskipped: {exc}\n")
            continue
        folder = out / f"{name}-compare"
        summaries, series = {}, {}
        for ctrl in CONTROLLERS:
            scenario = base.with_controller(ctrl)
            bar = Progress(f"{name} {ctrl}", enabled=not quiet)
            result = run_scenario(scenario, fmu_dir=fmu_dir, progress=bar)
            bar.close()
            summaries[ctrl] = write_run(folder / ctrl, scenario, result, plots=False)
            series[ctrl] = result.series
            failed |= result.failure is not None
            say(f"{name} {ctrl}: {result.wall_s:.1f} s" + (f" -- {result.failure}" if result.failure else ""))
            if result.interrupted_by is not None:
                write_comparison(folder, base, series, summaries)
                write_file(out, "README.md", "\n".join(report))
                return signals.exit_code(signals.number(result.interrupted_by))
        text = write_comparison(folder, base, series, summaries)
        report.append(text.replace("# ", "## ", 1))
        if not quiet:
            print(text)
    write_file(out, "README.md", "\n".join(report))
    return 1 if failed else 0
