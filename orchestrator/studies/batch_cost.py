"""The fixed cost of a batch on a local Dask cluster: wall time of batches of tiny runs.

A batch of ``--runs`` runs of ``--duration`` simulated seconds (10 steps by default: a run
takes about 0.1 s here, mostly loading its FMUs) is timed ``--batches`` times, once with a cluster per
batch (``run_batch`` on its own) and once with one cluster for all batches (a
``BatchPool``; code from before it has only the first, run it with ``PYTHONPATH`` set to
such a checkout to compare). Usage::

    python -m auv_cosim.studies.batch_cost --fmus build/fmus [--workers 2] [--batches 5]
"""
from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

from auv_cosim.engine.build import build_all
from auv_cosim.inputs.scenario import parse_scenario
from auv_cosim.studies import sweep
from auv_cosim.studies.sweep import RunSpec, run_batch


def specs(fmu_dir: Path, runs: int, duration_s: float) -> list[RunSpec]:
    base = parse_scenario({"scenario": {"name": "tiny", "duration": duration_s}}, origin="tiny.toml")
    return [RunSpec(f"seed {k}", dataclasses.replace(base, seed=k), str(fmu_dir)) for k in range(runs)]


def timed(call) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", default="build/fmus")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--batches", type=int, default=5)
    parser.add_argument("--duration", type=float, default=0.1, help="simulated seconds per run")
    args = parser.parse_args()
    if args.batches < 2 or args.runs < 1 or args.workers < 1:
        parser.error("needs --batches >= 2, --runs >= 1 and --workers >= 1")
    fmu_dir = Path(args.fmus)
    build_all(fmu_dir)
    batch = specs(fmu_dir, args.runs, args.duration)
    serial = min(timed(lambda: run_batch(batch, workers=0)) for _ in range(3))
    print(f"serial batch of {args.runs} runs: {serial:.3f} s")
    alone = [timed(lambda: run_batch(batch, workers=args.workers, quiet=True)) for _ in range(args.batches)]
    print(f"a cluster per batch ({args.workers} workers): " + ", ".join(f"{t:.2f}" for t in alone)
          + f" s; median {statistics.median(alone):.2f} s per batch")
    pool_class = getattr(sweep, "BatchPool", None)
    if pool_class is None:
        return
    shared = []
    pool = pool_class(workers=args.workers, quiet=True)
    try:
        for _ in range(args.batches):
            shared.append(timed(lambda: pool.run(batch)))
    finally:
        close = timed(pool.close)
    print(f"one cluster for {args.batches} batches: the first {shared[0]:.2f} s (of which starting the cluster "
          f"{pool.opened_s:.2f} s), then " + ", ".join(f"{t:.3f}" for t in shared[1:])
          + f" s (median {statistics.median(shared[1:]):.3f} s); closing {close:.2f} s")


if __name__ == "__main__":
    main()
