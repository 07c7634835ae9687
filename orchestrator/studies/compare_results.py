"""Run every shipped scenario with every controller through the FMUs of one source tree
and compare the results.csv files with those of another run of this script, value by value.

    python -m auv_cosim.studies.compare_results run OUT [--scenarios a,b] [--controllers mbc,pid,smc]
    python -m auv_cosim.studies.compare_results compare OLD NEW

``run`` uses the project importable from the working directory (run it from the source
tree to measure, e.g. with PYTHONPATH=. from an exported older commit); each run's folder
is OUT/<scenario>-<controller>. ``compare`` prints, per run, whether the two files are
identical to the bit (the same text) and otherwise the largest absolute difference per
signal, and exits 1 if any run differs.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _run(out: Path, scenarios: list[str] | None, controllers: list[str]) -> int:
    from auv_cosim.engine.build import build_all
    from auv_cosim.engine.master import run_system
    from auv_cosim.inputs.scenario import load_scenario
    fmu_dir = out / "fmus"
    build_all(fmu_dir)
    names = scenarios or sorted(p.stem for p in (Path("orchestrator") / "scenarios").glob("*.toml"))
    for name in names:
        for controller in controllers:
            scenario = load_scenario(name).with_controller(controller)
            result = run_system(scenario.system(), fmu_dir, scenario.steps())
            folder = out / f"{name}-{controller}"
            folder.mkdir(parents=True, exist_ok=True)
            result.series.write_csv(folder / "results.csv")
            print(f"{name}-{controller}: {result.steps_done} steps, {result.wall_s:.1f} s"
                  + (f", failed: {result.failure}" if result.failure else ""), flush=True)
    return 0


def _compare(old: Path, new: Path) -> int:
    differ = 0
    for a in sorted(old.glob("*/results.csv")):
        b = new / a.parent.name / "results.csv"
        if not b.is_file():
            print(f"{a.parent.name}: missing in {new}")
            differ += 1
            continue
        if a.read_bytes() == b.read_bytes():
            print(f"{a.parent.name}: identical")
            continue
        differ += 1
        head = a.read_text().splitlines()[0].split(",")
        x, y = np.loadtxt(a, delimiter=",", skiprows=1, ndmin=2), np.loadtxt(b, delimiter=",", skiprows=1, ndmin=2)
        if x.shape != y.shape:
            print(f"{a.parent.name}: {x.shape[0]} rows against {y.shape[0]}")
            continue
        diff = np.abs(x - y).max(axis=0)
        same_bits = (x.view(np.int64) == y.view(np.int64)).all(axis=0)
        changed = [n for n, same in zip(head, same_bits) if not same]
        worst = sorted(((d, n) for d, n in zip(diff, head) if d > 0), reverse=True)[:4]
        states = [k for k, n in enumerate(head) if n.split(".")[-2:-1] and n.split(".")[-2] in ("eta", "nu")]
        print(f"{a.parent.name}: {len(changed)} of {len(head)} columns differ ({', '.join(changed[:6])}"
              f"{', ...' if len(changed) > 6 else ''}); largest |difference|: "
              + ", ".join(f"{n} {d:.3g}" for d, n in worst)
              + f"; eta and nu: {max(diff[k] for k in states):.3g}")
    return 1 if differ else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run")
    p.add_argument("out", type=Path)
    p.add_argument("--scenarios")
    p.add_argument("--controllers", default="mbc,pid,smc")
    p = sub.add_parser("compare")
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    args = parser.parse_args(argv)
    if args.command == "run":
        return _run(args.out, args.scenarios.split(",") if args.scenarios else None, args.controllers.split(","))
    return _compare(args.old, args.new)


if __name__ == "__main__":
    sys.exit(main())
