"""The benchmark behind ``auv-cosim bench``: what a run costs and how it grows (on demand;
timings are never asserted in tests).

All figures come from one process run, with a warm-up and the median of several
repetitions where a figure is a wall time:

(a) fig4 with the MBC through the FMU co-simulation (Gauss-Seidel): wall time and
    real-time factor (simulated time / wall time);
(b) the same closed loop in-process without FMI;
(c) the same FMUs in OSP libcosim, from the exported SSP (when libcosimpy is installed);
(d) the L25 tuning array of the MBC, serially and on a 2-worker local Dask cluster, on
    the first ``sweep_seconds`` of fig4;
(e) the cost per step of the plant, of each controller, of the reference and of the
    current, measured on their own, and the master's own share of a co-simulation step;
(f) peak memory of a 200 s run and of a 2-hour mission (720,000 steps, every 100th
    recorded), each in a fresh process.
"""
from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

STEPS = 20000
H = 0.01


def _median_wall(run: Callable[[], float], repeat: int) -> float:
    run()  # warm-up
    return statistics.median(run() for _ in range(repeat))


def _per_call_us(call: Callable[[], object], n: int = 2000) -> float:
    call()
    start = time.perf_counter()
    for _ in range(n):
        call()
    return (time.perf_counter() - start) / n * 1e6


def _child_peak_rss_mb(duration: float, record_every: int, fmu_dir: Path) -> float:
    """Peak resident memory (MB) of a fresh process running fig4 for ``duration`` seconds.

    Read from VmHWM in /proc/self/status: getrusage's ru_maxrss would include the
    parent's peak, which a forked child inherits on Linux.
    """
    code = (
        "import dataclasses, resource\n"
        "from orchestrator.inputs.scenario import load_scenario\n"
        "from orchestrator.engine.master import run_system\n"
        f"s = dataclasses.replace(load_scenario('fig4'), duration={duration!r})\n"
        f"r = run_system(s.system(), {str(fmu_dir)!r}, s.steps(), record_every={record_every})\n"
        "assert r.failure is None, r.failure\n"
        "try:\n"
        "    hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]\n"
        "    print(float(hwm.split()[1]) / 1024.0)\n"
        "except (OSError, IndexError):\n"
        "    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def benchmark(fmu_dir: Path, *, repeat: int = 3, sweep_seconds: float = 50.0, long_run: bool = True,
              say: Callable[[str], None] = lambda text: None) -> dict:
    """Measure everything listed in the module docstring; returns the JSON-ready figures."""
    import dataclasses
    from ..engine.build import build_all
    from ..engine.inprocess import run
    from ..engine.master import run_system
    from ..engine.runner import inprocess_setup
    from ..inputs.scenario import load_scenario
    build_all(fmu_dir)
    scenario = load_scenario("fig4")
    system = scenario.system()
    simulated = STEPS * H

    say("(a) co-simulation of fig4 with the MBC ...")
    cosim = _median_wall(lambda: run_system(system, fmu_dir, STEPS).wall_s, repeat)
    say("(b) the same loop in-process ...")
    setup = inprocess_setup(scenario)
    inproc = _median_wall(lambda: run(setup).wall_s, repeat)

    libcosim = None
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        say("(c) libcosimpy is not installed: skipped")
    else:
        say("(c) the same FMUs in libcosim ...")
        from ..interop.export import write_ssp
        log_output_level(CosimLogLevel.ERROR)
        with tempfile.TemporaryDirectory(prefix="auv_bench_") as tmp:
            import zipfile
            ssp = write_ssp(system, fmu_dir, Path(tmp) / "fig4.ssp", stop_time=simulated)
            with zipfile.ZipFile(ssp) as z:
                z.extractall(Path(tmp) / "ssp")

            def libcosim_run() -> float:
                execution = CosimExecution.from_ssp_file(str(Path(tmp) / "ssp" / "SystemStructure.ssd"))
                start = time.perf_counter()
                execution.step(STEPS)
                return time.perf_counter() - start
            libcosim = _median_wall(libcosim_run, max(1, repeat - 1))

    say(f"(d) the L25 tuning array on the first {sweep_seconds:g} s of fig4, serial and on 2 workers ...")
    from .sweep import RunSpec, run_batch
    from .tune import PAPER_FACTORS, _with_levels
    from . import taguchi
    short = dataclasses.replace(scenario, duration=sweep_seconds)
    design = taguchi.design("L25", 6)
    specs = [RunSpec(f"run {k + 1}", _with_levels(short, PAPER_FACTORS["mbc"], row), str(fmu_dir))
             for k, row in enumerate(design)]
    start = time.perf_counter()
    serial_outcomes = run_batch(specs, workers=0)
    sweep_serial = time.perf_counter() - start
    start = time.perf_counter()
    parallel_outcomes = run_batch(specs, workers=2)
    sweep_parallel = time.perf_counter() - start
    same = [a.summary["total_sae"] if a.summary else None for a in serial_outcomes] == \
           [b.summary["total_sae"] if b.summary else None for b in parallel_outcomes]

    say("(e) cost per step of each part ...")
    from models import current, plant
    from models.control import MBC, PID, SMC
    from models.guidance import Guidance, PathReference, PlaneGuidance
    from models.trajectory import reference
    model, traj = setup.plant, setup.trajectory
    x = plant.initial_state(np.array([30.0, 0.5, 0.2, 0.01, 0.05, 0.1]),
                            np.array([1.5, 0.02, 0.01, 0.005, 0.01, 0.01]), np.array([120.0, 0.1, -0.1]))
    ref = reference(traj, 50.0)
    path = PathReference(point=ref.path, eta_d=ref.eta_d, eta_d_dot=ref.eta_d_dot, eta_d_ddot=ref.eta_d_ddot)
    alos = Guidance(lateral=PlaneGuidance(law="alos"), vertical=PlaneGuidance(law="alos", plane="vertical"))
    g_state = alos.initial_state(path, x[:6])
    g_out = alos.evaluate(g_state, path, x[:6])
    cmd = np.array([120.0, 0.1, -0.1])
    per_step = {"plant": _per_call_us(lambda: plant.step(model, x, cmd, H, np.array([0.3, 0.2, 0.1]), np.ones(6)))}
    for cls in (MBC, PID, SMC):
        law = cls(model=model)
        state = law.initial_state()
        per_step[cls.name] = _per_call_us(lambda: law.command(x[:6], x[6:12], ref.eta_d, ref.eta_d_dot,
                                                             ref.eta_d_ddot, state))
    per_step["reference"] = _per_call_us(lambda: reference(traj, 50.0))
    per_step["guidance (ALOS)"] = _per_call_us(lambda: (alos.evaluate(g_state, path, x[:6]),
                                                        alos.advance(g_state, g_out, H)))
    rng = current.make_generator(setup.current)
    dev = current.initial_deviation()
    per_step["current"] = _per_call_us(lambda: current.sample(setup.current, dev, rng, H))
    step_us = cosim / STEPS * 1e6
    parts = per_step["plant"] + per_step["mbc"] + per_step["reference"] + per_step["current"]
    per_step["cosim_step"] = step_us
    per_step["inprocess_step"] = inproc / STEPS * 1e6
    per_step["master_and_fmi"] = step_us - parts

    memory = {"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    if long_run:
        say("(f) peak memory: 200 s run and a 2-hour mission, each in a fresh process ...")
        memory["rss_200s_mb"] = _child_peak_rss_mb(simulated, 1, fmu_dir)
        memory["rss_2h_mb"] = _child_peak_rss_mb(7200.0, 100, fmu_dir)
        memory["rss_ratio_2h_to_200s"] = memory["rss_2h_mb"] / memory["rss_200s_mb"]
    return {
        "cosim_wall_s": cosim, "realtime_factor": simulated / cosim,
        "inprocess_wall_s": inproc, "overhead_ratio": cosim / inproc,
        "libcosim_wall_s": libcosim, "libcosim_ratio": None if libcosim is None else libcosim / cosim,
        "sweep_runs": len(specs), "sweep_seconds_per_run": sweep_seconds,
        "sweep_serial_s": sweep_serial, "sweep_parallel_s": sweep_parallel,
        "sweep_speedup": sweep_serial / sweep_parallel, "sweep_parallel_equals_serial": same,
        "per_step_us": per_step, **memory,
    }


def format_report(b: dict) -> str:
    lines = [
        f"(a) co-simulation, fig4 MBC:   {b['cosim_wall_s']:.2f} s for 200 s, real-time factor {b['realtime_factor']:.1f}",
        f"(b) in-process, same loop:     {b['inprocess_wall_s']:.2f} s; overhead ratio (a/b) {b['overhead_ratio']:.2f}",
        "(c) libcosim, same FMUs:       " + ("not measured (libcosimpy missing)" if b["libcosim_wall_s"] is None else
                                         f"{b['libcosim_wall_s']:.2f} s; libcosim / ours {b['libcosim_ratio']:.2f}"),
        f"(d) L25 array ({b['sweep_runs']} runs of {b['sweep_seconds_per_run']:g} s): serial {b['sweep_serial_s']:.1f} s, "
        f"2 workers {b['sweep_parallel_s']:.1f} s, speed-up {b['sweep_speedup']:.2f} "
        f"(results {'identical' if b['sweep_parallel_equals_serial'] else 'DIFFERENT'})",
        "(e) per step (us): " + ", ".join(f"{k} {v:.1f}" for k, v in b["per_step_us"].items()),
        f"(f) peak RSS of this process {b['peak_rss_mb']:.0f} MB",
    ]
    if "rss_2h_mb" in b:
        lines.append(f"    200 s run {b['rss_200s_mb']:.0f} MB, 2-hour mission (every 100th step recorded) "
                     f"{b['rss_2h_mb']:.0f} MB, ratio {b['rss_ratio_2h_to_200s']:.2f}")
    return "\n".join(lines)


__all__ = ["benchmark", "format_report"]
