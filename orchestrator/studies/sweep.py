"""Batches of independent runs on Dask distributed (design §9): tuning arrays and sweeps.

Each run is one task that loads its own FMU instances in a worker process (every FMU
holds the GIL, so the workers are processes, one thread each). A local cluster is
started by default; ``scheduler`` connects to an existing one instead. The FMUs go to the
workers with the work (:mod:`auv_cosim.studies.fmu_cache`): a worker needs neither the
client's FMU folder nor a shared file system. One :class:`BatchPool` keeps one cluster
for all the batches of a command. A task never raises: a
failed run comes back as an outcome with its error, and the others' results are kept;
Dask retries a task whose worker died. Runs are deterministic, so a batch gives the
same results serially (``workers=0``) and on any cluster.
"""
from __future__ import annotations

import itertools
import math
import queue
import sys
import time
import traceback
from contextlib import ExitStack
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from auv_cosim.models.errors import AuvCosimError, number_text

from ..inputs import bounds
from ..inputs.scenario import Scenario
from ..report.metrics import DOFS

#: Task retries when a worker dies (design §9).
RETRIES = 2
#: Most runs of one sweep (-).
MAX_RUNS = 10_000
#: Longest wait of a batch on Dask for a run to end before it looks at the signals again (s).
_POLL_S = 0.1


class SweepError(AuvCosimError, ValueError):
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


class BatchInterrupted(Exception):
    """A signal stopped the batch: the outcomes of the runs that finished (None for the
    others, in the order of the specs); no interrupted run is among them."""

    def __init__(self, outcomes: list[RunOutcome | None], signum: int) -> None:
        super().__init__(f"batch interrupted after {sum(o is not None for o in outcomes)} of {len(outcomes)} runs")
        self.outcomes, self.signum = outcomes, signum


class BatchPool:
    """Where the batches of one command run: in this process one after the other
    (``workers=0`` and no ``scheduler``), or on one Dask cluster for all of them.

    The cluster (:mod:`auv_cosim.studies.cluster`: a local cluster of ``workers``
    processes, or the one at ``scheduler``) is started or connected at the first batch
    and kept until :meth:`close`, so that its fixed cost (start, the workers' imports and
    FMU extraction, close) is paid once per command: its workers stay the same processes
    from batch to batch and keep what they prepared. The FMUs travel to the workers
    (:mod:`auv_cosim.studies.fmu_cache`), each content once per worker; a task never
    reads the client's FMU folder. From the first batch on a cluster until :meth:`close`,
    SIGINT, SIGTERM and SIGHUP are only recorded: the batch running then, or the next one,
    stops with :class:`BatchInterrupted`; one that arrives after the last batch stays
    recorded (the command line's front end then exits with 128 + its number after the
    command has written its results).
    """

    def __init__(self, workers: int = 2, scheduler: str | None = None, *, quiet: bool = False) -> None:
        self.workers, self.scheduler, self.quiet = workers, scheduler, quiet
        self._stack: ExitStack | None = None
        self._client: Any = None
        self._received: list[int] = []
        self._shipped: set[str] = set()
        #: Wall time the cluster took to start or connect (s; 0 until one is opened).
        self.opened_s = 0.0

    @property
    def serial(self) -> bool:
        """True: the batches run in this process."""
        return self.scheduler is None and self.workers == 0

    def __enter__(self) -> "BatchPool":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the cluster, if one is open."""
        stack, self._stack, self._client = self._stack, None, None
        if stack is not None:
            stack.close()

    def _open(self) -> Any:
        from ..engine import signals
        from .cluster import ClusterError, batch_client
        if self._client is not None:
            return self._client
        start = time.perf_counter()
        stack = ExitStack()
        try:
            self._received = stack.enter_context(signals.deferred())
            self._client = stack.enter_context(batch_client(self.workers, self.scheduler, quiet=self.quiet))
        except ClusterError as exc:
            stack.close()
            raise SweepError(str(exc)) from None
        except BaseException:
            stack.close()
            raise
        self._stack = stack
        self.opened_s = time.perf_counter() - start
        return self._client

    def _ship(self, client: Any, specs: Sequence[RunSpec]) -> dict[str, Any]:
        """The FMUs of the specs sent to the workers; the manifest of each client folder."""
        from . import fmu_cache
        manifests = {}
        for fmu_dir in fmu_cache.client_folders(specs):
            blobs = fmu_cache.read_fmus(Path(fmu_dir), fmu_cache.shipped_names())
            try:
                fmu_cache.ship(client, blobs, self._shipped)
            except Exception as exc:  # noqa: BLE001 - a worker's error comes back as whatever it raised
                raise SweepError(f"sending the FMUs of {fmu_dir} to the Dask workers failed: "
                                 f"{type(exc).__name__}: {exc} (the workers need the client's auv-cosim, "
                                 "Python and platform)") from None
            manifests[fmu_dir] = fmu_cache.manifest(blobs)
        return manifests

    def run(self, specs: Sequence[RunSpec], *, progress: Callable[[int, int], None] | None = None,
            task: Callable[[Any], RunOutcome] | None = None,
            on_result: Callable[[int, RunOutcome], None] | None = None) -> list[RunOutcome]:
        """Run the specs and return their outcomes in the order of ``specs``.

        ``task`` runs one spec (a module-level function, so that Dask can send it; None:
        :func:`execute`); ``on_result(k, outcome)`` is called as each run ``specs[k]``
        ends, in the order they end. A signal stops the whole batch:
        :class:`BatchInterrupted` carries the finished runs (they have gone to
        ``on_result`` too).
        """
        from ..engine import signals
        from ..engine.build import build_all
        task = execute if task is None else task
        for fmu_dir in {s.fmu_dir for s in specs}:
            build_all(Path(fmu_dir))
        total = len(specs)
        outcomes: list[RunOutcome | None] = [None] * total
        if self.serial:
            with signals.deferred() as received:
                for k, spec in enumerate(specs):
                    outcome = task(spec)
                    if received:  # the run was cut short: not a result
                        raise BatchInterrupted(outcomes, received[0])
                    outcomes[k] = outcome
                    if on_result:
                        on_result(k, outcome)
                    if progress:
                        progress(k + 1, total)
            return outcomes
        client = self._open()
        if self._received:  # while the cluster started, or since the last batch
            raise BatchInterrupted(outcomes, self._received[0])
        from .fmu_cache import run_from_cache
        manifests = self._ship(client, specs)
        futures = client.map(partial(run_from_cache, task), specs, [manifests[s.fmu_dir] for s in specs],
                             pure=False, retries=RETRIES)
        index = {f.key: k for k, f in enumerate(futures)}
        ended: queue.Queue = queue.Queue()
        for future in futures:
            future.add_done_callback(ended.put)
        pending = set(futures)
        while pending:
            try:  # back at once when a run ends, or after _POLL_S: signals are looked at in between
                future = ended.get(timeout=_POLL_S)
            except queue.Empty:
                future = None
            if future is not None and future in pending:
                pending.discard(future)
                k = index[future.key]
                try:
                    outcomes[k] = future.result()
                except Exception as exc:  # noqa: BLE001 - e.g. the worker died more than RETRIES times
                    outcomes[k] = RunOutcome(specs[k].label, None, f"task failed: {type(exc).__name__}: {exc}",
                                             0.0)
                if on_result:
                    on_result(k, outcomes[k])
                if progress:
                    progress(total - len(pending), total)
            if self._received:
                client.cancel(list(pending))
                raise BatchInterrupted(outcomes, self._received[0])
        return outcomes


def run_batch(specs: Sequence[RunSpec], *, workers: int = 2, scheduler: str | None = None,
              progress: Callable[[int, int], None] | None = None, quiet: bool = False,
              task: Callable[[Any], RunOutcome] | None = None,
              on_result: Callable[[int, RunOutcome], None] | None = None,
              pool: BatchPool | None = None) -> list[RunOutcome]:
    """Run the specs as one batch and return their outcomes in the order of ``specs``.

    On ``pool`` (see :class:`BatchPool`, which documents ``task``, ``on_result`` and the
    signals), or, without one, on a pool of its own for this batch: serially in this
    process with ``workers=0``, otherwise on a local cluster of ``workers`` worker
    processes (at most one per core) or the cluster at ``scheduler``.
    """
    if pool is not None:
        return pool.run(specs, progress=progress, task=task, on_result=on_result)
    with BatchPool(workers, scheduler, quiet=quiet) as own:
        return own.run(specs, progress=progress, task=task, on_result=on_result)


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
        problem = bounds.seed_problem(value)
        if problem:
            raise SweepError(f"seed = {number_text(value)}: {problem}")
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
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise SweepError(f"--vary {key}={number_text(value)}: must be a finite number")
        limits = bounds.CURRENT[name]
        if value < limits.get("minimum", -math.inf) or value > limits["maximum"] or (
                limits.get("positive") and value <= 0):
            raise SweepError(f"--vary {key}={number_text(value)}: must be between {limits.get('minimum', 0.0):g} "
                             f"and {limits['maximum']:g}")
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
    count = math.prod(len(values) for _, values in vary) * seeds
    if count > MAX_RUNS:
        raise SweepError(f"the sweep would be {count} runs, more than the limit of {MAX_RUNS}")
    specs = []
    keys = [k for k, _ in vary]
    for combo in itertools.product(*[values for _, values in vary]) if vary else [()]:
        scenario = base
        for key, value in zip(keys, combo):
            scenario = vary_scenario(scenario, key, value)
        for s in range(seeds):
            import dataclasses
            run = dataclasses.replace(scenario, seed=scenario.seed + s) if seeds > 1 else scenario
            if run.seed > bounds.MAX_SEED:
                raise SweepError(f"--seeds {seeds}: seed {run.seed} is beyond the largest seed, {bounds.MAX_SEED}")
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


def sweep_report(name: str, factors: Sequence[str], seeds: int, specs: Sequence[RunSpec],
                 outcomes: Sequence[RunOutcome | None], interrupted: bool = False) -> dict[str, Any]:
    """The record of a sweep (sweep.json without its list of files): the scenario's name,
    the varied keys, the seeds per combination, whether a signal stopped it, a row per run
    that finished (:func:`sweep_rows`; ``None`` outcomes: not run) and the statistics per
    combination (:func:`statistics`)."""
    finished = [(s, o) for s, o in zip(specs, outcomes) if o is not None]
    rows = sweep_rows([s for s, _ in finished], [o for _, o in finished])
    return {"scenario": name, "factors": list(factors), "seeds": seeds, "interrupted": interrupted,
            "runs_done": len(rows), "runs_total": len(specs), "runs": rows, "statistics": statistics(rows, factors)}


def sweep_title(report: Mapping[str, Any]) -> str:
    """The title of a sweep's figure (:func:`auv_cosim.report.plots.sweep_figure`)."""
    seeds = report["seeds"]
    return f"Sweep of {report['scenario']}: total SAE over {seeds} seed{'s' if seeds > 1 else ''} per combination"


def has_figure(report: Mapping[str, Any]) -> bool:
    """Whether a sweep has a figure: a combination with a total SAE."""
    return any(r["total_sae_mean"] is not None for r in report["statistics"])


def write_sweep(folder: Path, report: Mapping[str, Any], fmt: str = "png") -> None:
    """sweep.csv (a row per run), sweep_stats.csv (a row per combination), the figure
    ``sweep.<fmt>`` and sweep.json (the record, last), committed at once
    (:func:`auv_cosim.report.output.staged`)."""
    from ..report.output import staged, write_rows_csv
    from ..report.plots import plot_sweep
    rows, stats = report["runs"], report["statistics"]
    with staged(folder, record="sweep.json") as stage:
        if rows:
            write_rows_csv(stage.path("sweep.csv"), rows)
            write_rows_csv(stage.path("sweep_stats.csv"), stats)
        if has_figure(report):
            plot_sweep(stats, report["factors"], stage.path(f"sweep.{fmt}"), title=sweep_title(report))
        stage.write_record(report)


def print_progress(label: str) -> Callable[[int, int], None]:
    """A progress callback printing 'label: k/n runs' on stderr."""
    def report(done: int, total: int) -> None:
        tty = sys.stderr.isatty()  # a terminal gets one line that counts up, a file a line per run
        end = "\n" if done == total or not tty else ""
        sys.stderr.write(f"{chr(13) if tty else ''}{label}: {done}/{total} runs done{end}")
        sys.stderr.flush()
    return report
