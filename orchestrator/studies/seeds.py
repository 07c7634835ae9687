"""Scenarios with random parts judged over several seeds, not by one lucky draw.

A scenario is random when its current has white disturbances or a Gauss-Markov variation
(:func:`is_random`); its seed then decides the draws. Its runs with the seeds s, s + 1,
..., s + N - 1 (s: the scenario's own seed) are summarised by :func:`seed_statistics`:
per degree of freedom the median and the worst (largest) of the window's max |error|, the
same for the total SAE and the settling time, and how many seeds stay within Table 2 and
how many are clean (:func:`auv_cosim.report.quality.clean_verdict`). The run of the
scenario's own seed is the one whose files and figures are written; the other seeds feed
only the statistics.
"""
from __future__ import annotations

import dataclasses
import math
import statistics
from pathlib import Path
from typing import Any, Mapping, Sequence

from auv_cosim.models.errors import AuvCosimError

from ..engine.system import CURRENT, SystemDescription, SystemError_
from ..inputs import bounds
from ..inputs.scenario import Scenario
from ..report.metrics import DOFS, settled_by
from .sweep import RunSpec

#: Seeds per random scenario in the main job.
MAIN_JOB_SEEDS = 20


class SeedError(AuvCosimError, ValueError):
    """A seed request cannot be served (a seed beyond the largest one)."""


#: The OceanCurrent parameters that make a run depend on its seed when positive.
RANDOM_PARAMETERS = ("force_amplitude", "moment_amplitude", "sigma_V", "sigma_alpha", "sigma_beta")


def is_random(scenario: Scenario, system: SystemDescription | None = None) -> bool:
    """Whether the seed changes the runs of the scenario's system (or of ``system``, e.g. with
    values set on the command line): white disturbances or a slowly varying current
    (Gauss-Markov) in its OceanCurrent component."""
    system = scenario.system() if system is None else system
    try:
        c = system.component(CURRENT).parameters
    except SystemError_:
        return False
    return any(float(c.get(k, 0.0)) > 0.0 for k in RANDOM_PARAMETERS)


def seeds_of(scenario: Scenario, n: int) -> list[int]:
    """The seeds s, s + 1, ..., s + n - 1 from the scenario's seed s."""
    seeds = [scenario.seed + k for k in range(n)]
    if seeds and seeds[-1] > bounds.MAX_SEED:
        raise SeedError(f"--seeds {n}: seed {seeds[-1]} is beyond the largest seed, {bounds.MAX_SEED}")
    return seeds


def extra_seed_specs(scenario: Scenario, n: int, fmu_dir: Path | str, coupling: str = "gauss-seidel"
                     ) -> list[RunSpec]:
    """The runs of the seeds after the scenario's own (seeds_of(...)[1:]), for statistics."""
    return [RunSpec(f"{scenario.name} {scenario.controller} seed {seed}", dataclasses.replace(scenario, seed=seed),
                    str(fmu_dir), coupling) for seed in seeds_of(scenario, n)[1:]]


def _max_abs(summary: Mapping[str, Any], dof: str) -> float:
    wm = (summary.get("window_metrics") or {}).get(dof)
    return float(wm["max_abs"]) if wm else math.inf


def seed_statistics(seeds: Sequence[int], summaries: Sequence[Mapping[str, Any] | None]) -> dict[str, Any]:
    """The statistics of one scenario and controller over its seeds (JSON-ready, SI units);
    a seed whose run gave no summary counts as neither within nor clean, with infinite
    errors (JSON: null)."""
    runs = [s or {} for s in summaries]
    per_seed = []
    for seed, s in zip(seeds, runs):
        per_seed.append({"seed": seed, "within_limits": bool(s.get("within_limits")), "clean": bool(s.get("clean")),
                         "clean_reasons": list(s.get("clean_reasons") or ([] if s else ["no result"])),
                         "total_sae": s.get("total_sae"), "settled_s": settled_by(s) if s else None,
                         "failure": (s.get("failure") or {}).get("message") if s else "no result",
                         "window_max_abs": {d: _finite(_max_abs(s, d)) for d in DOFS}})

    def pick(values: list[float], how: str) -> float | None:
        return _finite(statistics.median(values) if how == "median" else max(values))

    def settled(how: str) -> float | None:
        times = [p["settled_s"] for p in per_seed]
        if how == "worst":
            return None if any(t is None for t in times) else max(times)
        known = sorted(math.inf if t is None else t for t in times)
        return _finite(statistics.median(known))

    out = {"seeds": list(seeds), "runs": len(per_seed),
           "within_limits": sum(p["within_limits"] for p in per_seed), "clean": sum(p["clean"] for p in per_seed)}
    for how in ("median", "worst"):
        out[how] = {"window_max_abs": {d: pick([_max_abs(s, d) for s in runs], how) for d in DOFS},
                    "total_sae": pick([float(s.get("total_sae", math.inf)) for s in runs], how),
                    "settled_s": settled(how)}
    out["per_seed"] = per_seed
    return out


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


__all__ = ["MAIN_JOB_SEEDS", "SeedError", "is_random", "seeds_of", "extra_seed_specs", "seed_statistics"]
