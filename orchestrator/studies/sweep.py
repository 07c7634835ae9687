"""Batches of independent runs on Dask distributed (SPEC 9): tuning arrays and sweeps.

Each run is one task that loads its own FMU instances in a worker process (every FMU
holds the GIL, so the workers are processes, one thread each). A local cluster is
started by default; ``scheduler`` connects to an existing one instead (the FMU folder
must then be reachable from the workers at the same path). A task never raises: a
failed run comes back as an outcome with its error, and the others' results are kept;
Dask retries a task whose worker died. Runs are deterministic, so a batch gives the
same results serially (``workers=0``) and on any cluster.
"""
from __future__ import annotations

import itertools
import math
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from models.errors import number_text

from ..inputs.scenario import Scenario
from ..report.metrics import DOFS

#: Task retries when a worker dies (SPEC 9).
RETRIES = 2


class SweepError(ValueError):
    """A sweep request is malformed (bad --vary, unknown key, no values)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a batch."""

    label: str
    scenario: Scenario
    fmu_dir: str
    coupling: str = "gauss-seidel"
    factors: tuple[tuple[str, Any], ...] = ()   #: the varied keys and their values in this run


@dataclass(frozen=True)
class RunOutcome:
    """What one run gave: its summary (metrics), or the error that stopped it."""

    label: str
    summary: dict | None
    error: str | None
    wall_s: float

    @property
    def ok(self) -> bool:
        return self.error is None


def execute(spec: RunSpec) -> RunOutcome:
    """Run one spec (in a worker); never raises."""
    start = time.perf_counter()
    try:
        from ..engine.master import run_system
        from ..report.results import summary_of
        result = run_system(spec.scenario.system(), Path(spec.fmu_dir), spec.scenario.steps(),
                            coupling=spec.coupling, record_every=1)
        summary = summary_of(spec.scenario, result)
        error = None if result.failure is None else str(result.failure)
        return RunOutcome(spec.label, summary, error, time.perf_counter() - start)
    except Exception as exc:  # noqa: BLE001 - a task reports, never raises
        detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        return RunOutcome(spec.label, None, detail, time.perf_counter() - start)


#: What the master says when the user pressed Ctrl-C during a run.
INTERRUPTED = "interrupted by the user"


def run_batch(specs: Sequence[RunSpec], *, workers: int = 2, scheduler: str | None = None,
              progress: Callable[[int, int], None] | None = None,
              task: Callable[[Any], RunOutcome] = execute,
              on_result: Callable[[int, RunOutcome], None] | None = None) -> list[RunOutcome]:
    """Run the specs and return their outcomes in the order of ``specs``.

    ``workers=0`` runs serially in this process (no Dask); otherwise a LocalCluster with
    ``workers`` worker processes is started, or the cluster at ``scheduler`` is used.
    ``task`` runs one spec (a module-level function, so that Dask can send it; default
    :func:`execute`); ``on_result(k, outcome)`` is called as each run ``specs[k]`` ends,
    in the order they end. A serial batch stops with KeyboardInterrupt after a run that
    the user interrupted (Ctrl-C); the outcomes so far have gone to ``on_result``.
    """
    from ..engine.build import build_all
    for fmu_dir in {s.fmu_dir for s in specs}:
        build_all(Path(fmu_dir))
    total = len(specs)
    if scheduler is None and workers == 0:
        outcomes = []
        for k, spec in enumerate(specs):
            outcomes.append(task(spec))
            if on_result:
                on_result(k, outcomes[-1])
            if progress:
                progress(k + 1, total)
            if outcomes[-1].error and INTERRUPTED in outcomes[-1].error:
                raise KeyboardInterrupt
        return outcomes
    from distributed import Client, LocalCluster, as_completed
    cluster = None
    try:
        if scheduler is None:
            import dask
            # the workers' statistical profiler samples every thread's stack every 10 ms: CPU
            # the runs need (about 8 % of a batch of runs, measured)
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=40)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise SweepError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}") from None
    try:
        futures = client.map(task, specs, pure=False, retries=RETRIES)
        index = {f.key: k for k, f in enumerate(futures)}
        outcomes: list[RunOutcome | None] = [None] * total
        done = 0
        for future in as_completed(futures):
            k = index[future.key]
            try:
                outcomes[k] = future.result()
            except Exception as exc:  # noqa: BLE001 - e.g. the worker died more than RETRIES times
                outcomes[k] = RunOutcome(specs[k].label, None, f"task failed: {type(exc).__name__}: {exc}", 0.0)
            if on_result:
                on_result(k, outcomes[k])
            done += 1
            if progress:
                progress(done, total)
        return [o for o in outcomes if o is not None]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# --------------------------------------------------------------------------- sweeps

def parse_vary(items: Iterable[str]) -> list[tuple[str, list[Any]]]:
    """``key=v1,v2,...`` items: a scenario key (``current.V_c``, ``current.beta_deg``,
    ``seed``, ``controller``, or an FMU parameter as ``vehicle.<name>``,
    ``controller.<name>``) and its values."""
    out = []
    for item in items:
        if "=" not in item:
            raise SweepError(f"--vary {item!r}: must be key=v1,v2,...")
        key, _, values = item.partition("=")
        parsed = []
        for text in values.split(","):
            text = text.strip()
            if not text:
                continue
            try:
                value: Any = int(text)
            except ValueError:
                try:
                    value = float(text)
                except ValueError:
                    value = {"true": True, "false": False}.get(text.lower(), text)
            parsed.append(value)
        if not parsed:
            raise SweepError(f"--vary {key!r}: no values")
        out.append((key.strip(), parsed))
    return out


def vary_scenario(base: Scenario, key: str, value: Any) -> Scenario:
    """The scenario with one key set (see :func:`parse_vary`)."""
    import dataclasses
    if key == "seed":
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise SweepError(f"seed = {number_text(value)}: must be a non-negative integer")
        return dataclasses.replace(base, seed=value)
    if key == "controller":
        return base.with_controller(str(value))
    section, _, name = key.partition(".")
    if not name:
        raise SweepError(f"--vary {key!r}: unknown key (use seed, controller, current.<key>, "
                         "vehicle.<parameter> or controller.<parameter>)")
    if section == "current":
        field, factor = {"V_c": ("V_c", 1.0), "alpha_deg": ("alpha", math.pi / 180),
                         "beta_deg": ("beta", math.pi / 180), "force_amplitude": ("force_amplitude", 1.0),
                         "moment_amplitude": ("moment_amplitude", 1.0)}.get(name, (None, None))
        if field is None:
            raise SweepError(f"--vary {key!r}: unknown current key")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SweepError(f"--vary {key}={number_text(value)}: must be a number")
        return dataclasses.replace(base, current={**base.current, field: float(value) * factor})
    if section == "vehicle":
        return base.with_parameters(vehicle_parameters={name: value})
    if section == "controller":
        return base.with_parameters(controller_parameters={name: value})
    raise SweepError(f"--vary {key!r}: unknown section {section!r}")


def sweep_specs(base: Scenario, vary: list[tuple[str, list[Any]]], seeds: int, fmu_dir: Path,
                coupling: str = "gauss-seidel") -> list[RunSpec]:
    """The full factorial of the varied keys, times ``seeds`` seeds (0 .. seeds-1 added to the
    scenario's seed)."""
    if seeds < 1:
        raise SweepError(f"--seeds {seeds}: must be at least 1")
    specs = []
    keys = [k for k, _ in vary]
    for combo in itertools.product(*[values for _, values in vary]) if vary else [()]:
        scenario = base
        for key, value in zip(keys, combo):
            scenario = vary_scenario(scenario, key, value)
        for s in range(seeds):
            import dataclasses
            run = dataclasses.replace(scenario, seed=scenario.seed + s) if seeds > 1 else scenario
            label = ",".join(f"{k}={v}" for k, v in zip(keys, combo)) or base.name
            if seeds > 1:
                label += f",seed={run.seed}"
            specs.append(RunSpec(label, run, str(fmu_dir), coupling, tuple(zip(keys, combo))))
    return specs


#: Per-run results of a sweep that get statistics over the runs of a combination
#: (total SAE in m + rad; maxima of |error| over the evaluation window in m or rad).
SWEEP_METRICS = ("total_sae",) + tuple(f"window_max_{d}" for d in DOFS)


def sweep_rows(specs: Sequence[RunSpec], outcomes: Sequence[RunOutcome]) -> list[dict[str, Any]]:
    """One row per run: a column per varied key, the seed, the metrics, whether it
    stayed within Table 2 and whether it diverged, its wall time and error."""
    rows = []
    for spec, o in zip(specs, outcomes):
        s = o.summary or {}
        wm = s.get("window_metrics") or {}
        row: dict[str, Any] = {"run": spec.label, **dict(spec.factors)}
        row.setdefault("seed", spec.scenario.seed)
        row.update({"total_sae": s.get("total_sae"), "within_limits": s.get("within_limits"),
                    "diverged": s.get("diverged"),
                    **{f"window_max_{d}": (wm.get(d) or {}).get("max_abs") for d in DOFS},
                    "wall_s": o.wall_s, "error": o.error or ""})
        rows.append(row)
    return rows


def statistics(rows: Sequence[Mapping[str, Any]], factors: Sequence[str]) -> list[dict[str, Any]]:
    """Per combination of the factors' values (in the order first met): the number of
    runs, of failed, diverged and within-Table-2 runs, and the mean, standard deviation
    (sample, n - 1; None under two runs), minimum and maximum of each of
    :data:`SWEEP_METRICS` over the runs that gave a value."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[f] for f in factors), []).append(row)
    table = []
    for values, members in groups.items():
        entry: dict[str, Any] = dict(zip(factors, values))
        entry.update({"runs": len(members), "failed": sum(bool(r["error"]) for r in members),
                      "diverged": sum(bool(r["diverged"]) for r in members),
                      "within_limits": sum(bool(r["within_limits"]) for r in members)})
        for metric in SWEEP_METRICS:
            v = np.array([r[metric] for r in members if r[metric] is not None], dtype=float)
            entry.update({f"{metric}_mean": float(v.mean()) if v.size else None,
                          f"{metric}_std": float(v.std(ddof=1)) if v.size > 1 else None,
                          f"{metric}_min": float(v.min()) if v.size else None,
                          f"{metric}_max": float(v.max()) if v.size else None})
        table.append(entry)
    return table


def print_progress(label: str) -> Callable[[int, int], None]:
    """A progress callback printing 'label: k/n runs' on stderr."""
    def report(done: int, total: int) -> None:
        tty = sys.stderr.isatty()  # a terminal gets one line that counts up, a file a line per run
        end = "\n" if done == total or not tty else ""
        sys.stderr.write(f"{chr(13) if tty else ''}{label}: {done}/{total} runs done{end}")
        sys.stderr.flush()
    return report
