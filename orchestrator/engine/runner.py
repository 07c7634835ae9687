"""Run scenarios through the FMU co-simulation, or the same loop in-process (design §7, §11)."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..inputs.scenario import Scenario
from .build import DEFAULT_OUT, build_all
from .inprocess import LoopSetup
from .master import MasterResult, run_system
from .preflight import configured_slaves
from .system import SystemDescription


def run_scenario(scenario: Scenario, *, fmu_dir: Path = DEFAULT_OUT, coupling: str = "gauss-seidel",
                 record_every: int = 1, progress: Callable[[int, int], None] | None = None,
                 system: SystemDescription | None = None) -> MasterResult:
    """Build the FMUs if needed and run the scenario's system (or ``system``, e.g. the
    scenario's with start values set on the command line)."""
    build_all(fmu_dir)
    return run_system(scenario.system() if system is None else system, fmu_dir, scenario.steps(),
                      coupling=coupling, record_every=record_every, progress=progress)


def inprocess_setup(scenario: Scenario) -> LoopSetup:
    """The in-process loop of a scenario, configured by the FMU slave classes themselves,
    so that both paths map parameters to models objects with one piece of code."""
    slaves = configured_slaves(scenario.system())
    v, c, r, g, k = (slaves[name] for name in ("vehicle", "current", "reference", "guidance", "controller"))
    return LoopSetup(plant=v.model, controller=k.law, trajectory=r.traj, guidance=g.law, current=c.params,
                     current_aware=k.current_aware, eta0=tuple(v.x0[:6]), nu0=tuple(v.x0[6:12]),
                     duration=scenario.steps() * 0.01)


__all__ = ["run_scenario", "inprocess_setup"]
