"""Where the main job's time goes, and how long the rest of it will take.

A :class:`Stopwatch` adds up, per kind of work (:data:`KINDS`), the CPU time of the thread
that does it (``time.thread_time``: a worker's task, or this process) and its wall time;
a kind measured inside another one is taken out of the outer kind, so that every second
counts once. Each run of the main job reports its own stopwatch with its outcome.

:class:`CostModel` predicts the wall time of a run that has not run yet from the runs that
have: per simulated step of the stepping (per controller, whose laws differ in cost), of
the files and figures of a run that writes them, and of the trims and authority bound of a
run that may need one (a run of a scenario whose steady trim says something,
:func:`auv_cosim.report.authority.trim_matters`; the bound is solved only where the run
then leaves the limits). The rates are the measured seconds over the steps of the runs
done so far, so that the model predicts the runs done exactly and the rest by their kind.
"""
from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator, Mapping, Sequence

#: The kinds of work of the main job, in the order they are reported.
KINDS = ("build", "runs", "authority", "figures", "files")
#: How each kind is named in the report.
KIND_NAMES = {"build": "FMU build", "runs": "runs", "authority": "trims and authority bounds",
              "figures": "figures", "files": "files"}


class Stopwatch:
    """CPU seconds (of the measuring thread) and wall seconds per kind of work.

    ``with watch("figures"): ...`` adds the block's time to ``figures``; a block of another
    kind inside it counts for its own kind only."""

    def __init__(self) -> None:
        self.cpu_s: dict[str, float] = {kind: 0.0 for kind in KINDS}
        self.wall_s: dict[str, float] = {kind: 0.0 for kind in KINDS}
        self._open: list[list[float]] = []  # per open block: the CPU and wall time of its inner blocks

    @contextmanager
    def __call__(self, kind: str) -> Iterator[None]:
        if kind not in self.cpu_s:
            raise ValueError(f"unknown kind of work {kind!r} (the kinds: {', '.join(KINDS)})")
        inner = [0.0, 0.0]
        self._open.append(inner)
        cpu, wall = time.thread_time(), time.perf_counter()
        try:
            yield
        finally:
            cpu, wall = time.thread_time() - cpu, time.perf_counter() - wall
            self._open.pop()
            self.cpu_s[kind] += cpu - inner[0]
            self.wall_s[kind] += wall - inner[1]
            if self._open:
                self._open[-1][0] += cpu
                self._open[-1][1] += wall

    def add(self, costs: Mapping[str, Mapping[str, float]]) -> None:
        """Add the times of another stopwatch (its :meth:`as_dict`, e.g. from a worker)."""
        for kind, seconds in costs.get("cpu_s", {}).items():
            self.cpu_s[kind] += float(seconds)
        for kind, seconds in costs.get("wall_s", {}).items():
            self.wall_s[kind] += float(seconds)

    def as_dict(self) -> dict[str, dict[str, float]]:
        """JSON-ready: ``cpu_s`` and ``wall_s`` per kind (s)."""
        return {"cpu_s": dict(self.cpu_s), "wall_s": dict(self.wall_s)}


@dataclass(frozen=True)
class RunShape:
    """What a run's cost depends on: its steps, its controller, whether it writes its
    files and figures, whether it may need the authority bound."""

    steps: int
    controller: str
    writes: bool
    may_need_authority: bool


class CostModel:
    """Predicted wall seconds of runs from the measured runs (:meth:`observe`): per step,
    the stepping's rate of the run's controller (of every run where none of that controller
    has finished), plus the files' and figures' rate where the run writes, plus the
    authority's rate where it may need the bound."""

    def __init__(self) -> None:
        self._seconds: dict[str, float] = {}
        self._steps: dict[str, float] = {}

    def _add(self, key: str, seconds: float, steps: int) -> None:
        self._seconds[key] = self._seconds.get(key, 0.0) + seconds
        self._steps[key] = self._steps.get(key, 0.0) + steps

    def _rate(self, key: str, fallback: str | None = None) -> float:
        steps = self._steps.get(key, 0.0)
        if steps > 0.0:
            return self._seconds[key] / steps
        return self._rate(fallback) if fallback else 0.0

    def observe(self, shape: RunShape, wall_s: Mapping[str, float]) -> None:
        """Learn from a finished run: its wall seconds per kind (a stopwatch's ``wall_s``)."""
        runs = float(wall_s.get("runs", 0.0))
        self._add("runs", runs, shape.steps)
        self._add(f"runs:{shape.controller}", runs, shape.steps)
        if shape.writes:
            self._add("writes", float(wall_s.get("figures", 0.0)) + float(wall_s.get("files", 0.0)), shape.steps)
        if shape.may_need_authority:
            self._add("authority", float(wall_s.get("authority", 0.0)), shape.steps)

    def predict(self, shape: RunShape) -> float:
        """The run's wall seconds as the model has learnt them so far (0 before any run)."""
        rate = self._rate(f"runs:{shape.controller}", "runs")
        if shape.writes:
            rate += self._rate("writes")
        if shape.may_need_authority:
            rate += self._rate("authority")
        return rate * shape.steps


def time_left(model: CostModel, done: Sequence[RunShape], remaining: Sequence[RunShape], elapsed_s: float) -> float:
    """The wall time the ``remaining`` runs will take (s): the elapsed time scaled by their
    predicted cost over that of the runs ``done`` (which carries the job's parallelism and
    whatever else it spends its time on)."""
    spent = sum(model.predict(shape) for shape in done)
    if spent <= 0.0:
        return 0.0
    return elapsed_s * sum(model.predict(shape) for shape in remaining) / spent


def costs_sentence(cpu_s: Mapping[str, float], other_cpu_s: float, wall_s: float, where: str) -> str:
    """One line of where the time went: CPU seconds per kind, summed over the workers and
    this process, the rest of this process's CPU time, and the wall time."""
    parts = [f"{KIND_NAMES[kind]} {cpu_s.get(kind, 0.0):.1f} s" for kind in KINDS]
    return (f"time: {', '.join(parts)}, other work of this process {max(other_cpu_s, 0.0):.1f} s (CPU seconds, "
            f"summed over {where}); wall {wall_s:.1f} s")


__all__ = ["KINDS", "KIND_NAMES", "Stopwatch", "RunShape", "CostModel", "time_left", "costs_sentence"]
