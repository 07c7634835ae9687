"""The benchmark behind ``auv-cosim bench``: what a run costs and how it grows (on demand;
timings are never asserted in tests).

Every timing is taken as CPU time of this process (``time.process_time``) and as wall
time, after a warm-up, and the minimum of ``repeat`` repetitions is reported (the least
disturbed run on a shared machine; CPU time is the figure to compare, wall time what a
user waits). Loading and instantiating the FMUs is not part of a timed run.

(a) fig4 with the MBC through the FMU co-simulation (Gauss-Seidel): per-step cost and
    real-time factor (RTF = simulated time / time); where the master steps in C
    (:mod:`auv_cosim.engine.stepper`), also with its step from Python;
(b) the same closed loop in-process without FMI, on the project's kernels (Python source)
    and, where the FMUs carry compiled kernels, also on the FMUs' own kernels (their models
    package run in-process, in a fresh process); the overhead ratio is (a) over the
    in-process loop on the same kernels as the FMUs;
(c) the floor: the same master over do-nothing FMUs of the same shape (for each FMU of
    the build, a PythonFMU slave with the same variables, value references and binary,
    generated from the FMU's model description, whose ``doStep`` does nothing, and which
    declares ``fmi_io`` and ``fmi_hook`` like the FMUs' slaves, so that the binary keeps its
    values in C and steps without ``fmi_step``); ``wrapper_us`` is the cost of the FMUs'
    Python wrapper itself: the calls the binary makes in one step (the armed hook, else
    ``fmi_step``) on the configured slave classes in-process, less the same calls on the
    do-nothing slaves and less the work of the hooks; and (a) over the floor plus the
    in-process loop on the FMUs' kernels (the kernels' own cost with the least loop);
(d) the same FMUs in OSP libcosim, from the exported SSP (when libcosimpy is installed);
(e) the L25 tuning array of the MBC, serially and on a 2-worker local Dask cluster, on
    the first ``sweep_seconds`` of fig4 (wall time): as one command pays it (a cluster
    started and closed for the batch), and on a warm cluster (started, and its workers'
    FMUs loaded by a first batch, before the timed one) with the batch's fixed cost shown
    apart (the cold batch less the warm one); the efficiency is speed-up / workers;
(f) the cost per step of each part: the plant, each controller, the reference, the
    guidance and the current, through the matrix forms of ``models`` and through the
    plain-float kernels that the FMUs run (``auv_cosim.models.kernels``), from their source and, where
    the FMUs carry them, compiled (in the fresh process of (b));
(g) peak memory of a 200 s run and of a 2-hour mission (720,000 steps, every 100th
    recorded), each in a fresh process.
"""
from __future__ import annotations

import dataclasses
import json
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

#: Steps of the timed fig4 runs (200 s of simulated time at 0.01 s).
STEPS = 20000
#: Communication step (s).
H = 0.01
#: Calls per batch when a part is timed on its own (-).
PART_CALLS = 2000


class BenchError(RuntimeError):
    """A timed run failed (the figures would not mean anything)."""


@dataclass(frozen=True)
class Timing:
    """The least CPU and the least wall time of several runs of ``steps`` steps."""

    cpu_s: float
    wall_s: float
    steps: int

    @property
    def us_per_step(self) -> float:
        """CPU microseconds per step."""
        return self.cpu_s / self.steps * 1e6

    @property
    def wall_us_per_step(self) -> float:
        return self.wall_s / self.steps * 1e6

    def rtf(self, h: float = H) -> float:
        """Real-time factor on CPU time: simulated seconds per CPU second."""
        return self.steps * h / self.cpu_s

    def as_dict(self, h: float = H) -> dict[str, float]:
        return {"cpu_s": self.cpu_s, "wall_s": self.wall_s, "us_per_step": self.us_per_step,
                "wall_us_per_step": self.wall_us_per_step, "rtf": self.rtf(h), "wall_rtf": self.steps * h / self.wall_s}


def least(run: Callable[[], tuple[float, float]], repeat: int, steps: int) -> Timing:
    """Run ``run`` (returning (cpu_s, wall_s)) once to warm up, then ``repeat`` times; the
    minimum of each."""
    run()
    cpu, wall = zip(*(run() for _ in range(repeat)))
    return Timing(cpu_s=min(cpu), wall_s=min(wall), steps=steps)


def _clock() -> tuple[float, float]:
    return time.process_time(), time.perf_counter()


def _since(start: tuple[float, float]) -> tuple[float, float]:
    cpu, wall = _clock()
    return cpu - start[0], wall - start[1]


def time_cosimulation(system: Any, fmu_dir: Path, steps: int, stepper: str = "auto") -> tuple[float, float]:
    """(CPU s, wall s) of ``steps`` steps of the system through its FMUs, loading excluded."""
    from ..engine import signals
    from ..engine.master import CoSimulation
    with signals.deferred():
        with CoSimulation(system, fmu_dir, stepper=stepper) as sim:
            start = _clock()
            result = sim.run(steps)
            spent = _since(start)
    if result.failure is not None or result.steps_done != steps:
        raise BenchError(f"the timed co-simulation in {fmu_dir} failed: {result.failure}")
    return spent


def time_inprocess(setup: Any) -> tuple[float, float]:
    """(CPU s, wall s) of the in-process loop of ``setup``."""
    from ..engine.inprocess import run
    start = _clock()
    result = run(setup)
    spent = _since(start)
    if result.failure is not None:
        raise BenchError(f"the timed in-process run failed: {result.failure}")
    return spent


#: Run in a fresh process: the in-process loop of fig4 on the ``models`` package of an FMU,
#: put in place of ``auv_cosim.models`` (argv: the FMU's resources folder, the package's name
#: there, repeats); prints a Timing.
_INPROCESS_ON_FMU_KERNELS = """
import dataclasses, importlib, json, pkgutil, sys
resources, package, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])
sys.path.insert(0, resources)
root = importlib.import_module(package)
for info in pkgutil.walk_packages(root.__path__, package + "."):
    if not info.name.endswith(".plant_codegen"):  # the generator of plant_forms is never run
        importlib.import_module(info.name)
import auv_cosim
for name in [n for n in sys.modules if n == package or n.startswith(package + ".")]:
    sys.modules["auv_cosim.models" + name[len(package):]] = sys.modules[name]  # the project's code runs on them
auv_cosim.models = sys.modules["auv_cosim.models"]
from auv_cosim.models.compiled import fallback_notice
from auv_cosim.engine.runner import inprocess_setup
from auv_cosim.inputs.scenario import load_scenario
from auv_cosim.studies.bench import STEPS, least, part_costs_us, time_inprocess
setup = inprocess_setup(load_scenario("fig4"))
timing = least(lambda: time_inprocess(setup), repeat, STEPS)
parts = {k: v for k, v in part_costs_us(setup, repeat).items() if "(models)" not in k} if "--parts" in sys.argv else {}
print(json.dumps({**dataclasses.asdict(timing), "notice": fallback_notice(), "parts": parts,
                  "plant_forms": sys.modules["auv_cosim.models.kernels.plant_forms"].__file__}))
"""


def fmu_kernel_figures(fmu: Path, repeat: int, parts: bool = True) -> tuple[Timing, dict[str, float]]:
    """:func:`time_inprocess` of fig4 in a fresh process whose ``models`` is the package
    inside ``fmu`` (refused where its compiled kernels do not load), and with ``parts`` the
    kernels' entries of :func:`part_costs_us` on those kernels."""
    import zipfile
    from ..engine.build import build_info
    from ..engine.compile import extension_suffix
    package = build_info(fmu)["packages"]["models"]
    with tempfile.TemporaryDirectory(prefix="auv_bench_kernels_") as tmp:
        with zipfile.ZipFile(fmu) as z:
            z.extractall(tmp, [n for n in z.namelist() if n.startswith(f"resources/{package}/")])
        proc = subprocess.run([sys.executable, "-c", _INPROCESS_ON_FMU_KERNELS, str(Path(tmp) / "resources"),
                               package, str(repeat), *(["--parts"] if parts else [])], capture_output=True, text=True)
    if proc.returncode != 0:
        raise BenchError(f"the in-process run on the kernels of {fmu.name} failed: {proc.stderr.strip()[-500:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    if out["notice"] is not None or not out["plant_forms"].endswith(extension_suffix()):
        raise BenchError(f"the in-process run did not load the compiled kernels of {fmu.name}: {out['notice']}")
    return Timing(cpu_s=out["cpu_s"], wall_s=out["wall_s"], steps=out["steps"]), out["parts"]


# --------------------------------------------------------------------------- the floor

_FLOOR_TEMPLATE = '''"""A do-nothing FMU of the shape of {name}: the same variables, nothing computed.

Generated by orchestrator/studies/bench.py for the benchmark's floor.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial
from pythonfmu.variables import Boolean, Integer, Real, String

#: (name, causality, type, start) by value reference.
VARIABLES = {variables!r}
_TYPES = {{"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}}


class {name}(Fmi2Slave):
    """Stores what is set, returns it when asked; a step does nothing."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values = [start for _, _, _, start in VARIABLES]
        for vr, (name, causality, kind, start) in enumerate(VARIABLES):
            options = dict(causality=getattr(Fmi2Causality, causality), getter=lambda vr=vr: self.values[vr],
                           setter=lambda value, vr=vr: self.values.__setitem__(vr, value))
            if causality == "parameter":
                options["variability"] = Fmi2Variability.fixed
            elif kind == "Real":
                options["variability"] = Fmi2Variability.continuous
            else:
                options["variability"] = Fmi2Variability.discrete
            if causality == "output":
                options["initial"] = Fmi2Initial.calculated
            else:
                options["start"] = start
            self.register_variable(_TYPES[kind](name, **options), nested=False)

    def get_real(self, vrs):
        values = self.values
        return [values[vr] for vr in vrs]

    def set_real(self, vrs, values):
        stored = self.values
        for vr, value in zip(vrs, values):
            stored[vr] = value

    get_integer = get_boolean = get_string = get_real
    set_integer = set_boolean = set_string = set_real

    def do_step(self, current_time, step_size):
        return True

    def fmi_step(self, current_time, step_size, inputs):
        if inputs is not None:
            self.values[IN] = inputs
        return self.values[OUT]

    def hook(self, t_next, h, inputs):
        return self.values[OUT]

    def fmi_hook(self, step_size):  # like the FMUs' slaves: the binary steps without fmi_step
        return self.hook, step_size, 0.0, self.values


def _run(causality):
    """The value references of one causality as a slice, if they are one run of Reals, else None."""
    refs = [vr for vr, (_, c, _, _) in enumerate(VARIABLES) if c == causality]
    start = refs[0] if refs else 0
    real = all(VARIABLES[vr][2] == "Real" for vr in refs)
    return slice(start, start + len(refs)) if real and refs == list(range(start, start + len(refs))) else None


IN, OUT = _run("input"), _run("output")
# like the FMUs' slaves: the binary keeps the inputs and outputs in C (fmi_step once per step)
{name}.fmi_io = None if IN is None or OUT is None else (IN.start, IN.stop - IN.start, OUT.start, OUT.stop - OUT.start)
'''


def floor_variables(fmu: Path) -> list[tuple[str, str, str, Any]]:
    """(name, causality, type, start) of every variable of a built FMU, by value reference;
    the value references must be 0 .. n-1 (as PythonFMU numbers them)."""
    from ..engine.master import read_variables
    md, _ = read_variables(fmu, validate=False)
    ordered = sorted(md.modelVariables, key=lambda v: v.valueReference)
    if [v.valueReference for v in ordered] != list(range(len(ordered))):
        raise BenchError(f"{fmu.name}: value references are not 0..{len(ordered) - 1}; no floor FMU can mirror it")
    out = []
    for v in ordered:
        start = v.start
        if v.causality == "output":
            start = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[v.type]
        elif v.type == "Real":
            start = float(start)
        elif v.type == "Integer":
            start = int(start)
        elif v.type == "Boolean":
            start = start in (True, "true", "1")
        out.append((v.name, v.causality, v.type, start))
    return out


def floor_source(name: str, variables: Sequence[tuple[str, str, str, Any]]) -> str:
    """The Python source of the do-nothing slave ``name`` with these variables."""
    if not name.isidentifier():
        raise BenchError(f"FMU name {name!r} is not a Python identifier")
    return _FLOOR_TEMPLATE.format(name=name, variables=list(variables))


def build_floor_fmus(fmu_dir: Path, out: Path, names: Sequence[str] | None = None) -> dict[str, Path]:
    """Do-nothing FMUs into ``out`` for the FMUs of :data:`~auv_cosim.engine.build.FMUS`
    (or ``names``) built in ``fmu_dir``, each with the binary its real FMU carries."""
    from pythonfmu.builder import FmuBuilder
    from ..engine import build, native
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    built: dict[str, Path] = {}
    with tempfile.TemporaryDirectory(prefix="auv_floor_") as tmp:
        library = None
        for spec in build.FMUS:
            if names is not None and spec.name not in names:
                continue
            real = Path(fmu_dir) / f"{spec.name}.fmu"
            script = Path(tmp) / f"floor_{spec.name.lower()}.py"
            script.write_text(floor_source(spec.name, floor_variables(real)))
            binary = build.built_binary(real)
            info = Path(tmp) / "build_info.json"
            info.write_text(json.dumps({"fmu": spec.name, "floor": True, "binary": binary}))
            path = Path(FmuBuilder.build_FMU(script, dest=out, project_files=[info], needsExecutionTool=False))
            sys.modules.pop(script.stem, None)
            if binary == native.NATIVE:
                if library is None:
                    library, why = native.compile_library(Path(tmp) / "native")
                    if library is None:
                        raise BenchError(f"the floor FMUs need the FMUs' native binary: {why}")
                build._install_native(path, library)  # the same binary as the real FMU
            built[spec.name] = path
    return built


# --------------------------------------------------------------------------- the wrapper

def _step_calls(slave: Any, inputs_vr: Sequence[int], outputs_vr: Sequence[int], t: float) -> None:
    slave.set_real(inputs_vr, [0.0] * len(inputs_vr))
    slave.do_step(t, H)
    slave.get_real(outputs_vr)


def _step_calls_us(slave: Any, inputs_vr: Sequence[int], outputs_vr: Sequence[int], repeat: int) -> float:
    """CPU us of one step's calls on ``slave``, the least of ``repeat`` batches: what the
    project's FMI binary calls (the hook that ``fmi_hook`` arms it with, or ``fmi_step``,
    where the slave declares ``fmi_io``, else set_real, do_step and get_real)."""
    inputs = [0.0] * len(inputs_vr)
    direct = getattr(slave, "fmi_io", None) is not None
    armed = None
    if direct and hasattr(slave, "fmi_hook") and slave.fmi_step(0.0, H, inputs) is not False:
        armed = slave.fmi_hook(H)

    def batch() -> float:
        start = time.process_time()
        if armed is not None:
            hook, h = armed[0], armed[1]
            for k in range(PART_CALLS):
                hook(k * H + H, h, inputs)
        elif direct:
            fmi_step = slave.fmi_step
            for k in range(PART_CALLS):
                fmi_step(k * H, H, inputs)
        else:
            for k in range(PART_CALLS):
                _step_calls(slave, inputs_vr, outputs_vr, k * H)
        return (time.process_time() - start) / PART_CALLS * 1e6
    batch()
    return min(batch() for _ in range(repeat))


def wrapper_pairs(system: Any, fmu_dir: Path) -> list[tuple[Any, Any, tuple[int, ...], tuple[int, ...]]]:
    """Per component of the system: (its slave class, started in-process with its ``step``
    hook replaced by returning the outputs of the start, the do-nothing slave of the same
    shape, the input and the output value references, each one tuple for every call as
    the FMUs' binary passes them)."""
    from ..engine.preflight import configured_slaves
    pairs = []
    for slave in configured_slaves(system).values():
        name = type(slave).__name__
        n_par, n_in = len(slave.PARAMETERS), len(slave.INPUTS)
        inputs_vr = tuple(range(n_par, n_par + n_in))
        outputs_vr = tuple(range(n_par + n_in, n_par + n_in + len(slave.OUTPUTS)))
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        if not slave._started:
            raise BenchError(f"{name}: the slave does not start in-process: {slave._failed}")
        outputs = slave._real[slave._out].copy()
        slave.step = lambda t_next, h, inputs, outputs=outputs: outputs  # the wrapper alone
        namespace: dict[str, Any] = {}
        exec(floor_source(name, floor_variables(Path(fmu_dir) / f"{name}.fmu")), namespace)  # noqa: S102
        pairs.append((slave, namespace[name](instance_name=name), inputs_vr, outputs_vr))
    return pairs


def wrapper_cost_us(system: Any, fmu_dir: Path, repeat: int) -> dict[str, float]:
    """Per step, in-process (no FMI): the cost of the binary's calls of a step on the
    system's slave classes without their work (:func:`wrapper_pairs`) and on the do-nothing
    slaves of the same shape (CPU us, the least of ``repeat`` batches), and the difference."""
    results = {"auv_slave_us": 0.0, "floor_slave_us": 0.0}
    for slave, floor, inputs_vr, outputs_vr in wrapper_pairs(system, fmu_dir):
        results["auv_slave_us"] += _step_calls_us(slave, inputs_vr, outputs_vr, repeat)
        results["floor_slave_us"] += _step_calls_us(floor, inputs_vr, outputs_vr, repeat)
    results["wrapper_us"] = results["auv_slave_us"] - results["floor_slave_us"]
    return results


# --------------------------------------------------------------------------- parts

def per_call_us(call: Callable[[], object], repeat: int, n: int = PART_CALLS) -> float:
    """CPU microseconds per call: the least of ``repeat`` batches of ``n`` calls."""
    call()
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        for _ in range(n):
            call()
        best = min(best, time.process_time() - start)
    return best / n * 1e6


def part_costs_us(setup: Any, repeat: int) -> dict[str, float]:
    """CPU us per call of each part at a representative cruise state."""
    from auv_cosim.models import current, kernels, plant
    from auv_cosim.models.control import MBC, PID, SMC
    from auv_cosim.models.guidance import Guidance, PathReference, PlaneGuidance
    from auv_cosim.models.trajectory import reference, reference_floats
    model, traj = setup.plant, setup.trajectory
    x = plant.initial_state(np.array([30.0, 0.5, 0.2, 0.01, 0.05, 0.1]),
                            np.array([1.5, 0.02, 0.01, 0.005, 0.01, 0.01]), np.array([120.0, 0.1, -0.1]))
    ref = reference(traj, 50.0)
    path = PathReference(point=ref.path, eta_d=ref.eta_d, eta_d_dot=ref.eta_d_dot, eta_d_ddot=ref.eta_d_ddot)
    alos = Guidance(lateral=PlaneGuidance(law="alos"), vertical=PlaneGuidance(law="alos", plane="vertical"))
    g_state = alos.initial_state(path, x[:6])
    g_out = alos.evaluate(g_state, path, x[:6])
    cmd, v_c, tau_d = np.array([120.0, 0.1, -0.1]), np.array([0.3, 0.2, 0.1]), np.ones(6)
    costs = {"plant (models)": per_call_us(lambda: plant.step(model, x, cmd, H, v_c, tau_d), repeat)}
    vehicle, xl, cl, vl, tl = kernels.PlantKernel(model), x.tolist(), cmd.tolist(), v_c.tolist(), tau_d.tolist()
    costs["plant (kernel)"] = per_call_us(lambda: vehicle.step(xl, cl, H, vl, tl), repeat)
    r = [kernels.floats(v) for v in (ref.eta_d, ref.eta_d_dot, ref.eta_d_ddot)]
    for cls in (MBC, PID, SMC):
        law = cls(model=model)
        state = law.initial_state()
        costs[f"{cls.name} (models)"] = per_call_us(
            lambda: law.command(x[:6], x[6:12], ref.eta_d, ref.eta_d_dot, ref.eta_d_ddot, state), repeat)
        kernel = kernels.controller_kernel(law)
        if not isinstance(kernel, kernels.ReferenceLaw):  # with its own state (floats, as the FMUs step it)
            costs[f"{cls.name} (kernel)"] = per_call_us(
                lambda: kernel.command(xl[:6], xl[6:12], *r, kernel.initial_state()), repeat)
    guided = kernels.controller_kernel(MBC(model=model, form="full", bandwidth_scaling=True))  # the recommended MBC
    costs["mbc full+scaling (kernel)"] = per_call_us(lambda: guided.command(xl[:6], xl[6:12], *r, ()), repeat)
    costs["reference (models)"] = per_call_us(lambda: reference(traj, 50.0), repeat)
    costs["reference (floats)"] = per_call_us(lambda: reference_floats(traj, 50.0), repeat)
    costs["guidance (ALOS)"] = per_call_us(lambda: (alos.evaluate(g_state, path, x[:6]),
                                                   alos.advance(g_state, g_out, H)), repeat)
    alos_k, path_k = kernels.GuidanceKernel(alos), reference_floats(traj, 50.0)
    gk_state = alos_k.initial_state(xl[:6], path_k)
    gk_out = alos_k.evaluate(gk_state, xl[:6], path_k)
    costs["guidance (ALOS, kernel)"] = per_call_us(lambda: (alos_k.evaluate(gk_state, xl[:6], path_k),
                                                           alos_k.advance(gk_state, gk_out, H)), repeat)
    rng = current.make_generator(setup.current)
    dev = current.initial_deviation()
    costs["current (models)"] = per_call_us(lambda: current.sample(setup.current, dev, rng, H), repeat)
    ocean, dev_k = kernels.CurrentKernel(setup.current), dev.tolist()

    def current_kernel_step() -> None:
        draws = ocean.draw(rng)
        ocean.environment(dev_k, draws)
        ocean.advance(dev_k, draws, H)
    costs["current (kernel)"] = per_call_us(current_kernel_step, repeat)
    return costs


# --------------------------------------------------------------------------- the rest

def _child_peak_rss_mb(duration: float, record_every: int, fmu_dir: Path) -> float:
    """Peak resident memory (MB) of a fresh process running fig4 for ``duration`` seconds.

    Read from VmHWM in /proc/self/status: getrusage's ru_maxrss would include the
    parent's peak, which a forked child inherits on Linux.
    """
    code = (
        "import dataclasses, resource\n"
        "from auv_cosim.inputs.scenario import load_scenario\n"
        "from auv_cosim.engine.master import run_system\n"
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


def _libcosim(system: Any, fmu_dir: Path, repeat: int, say: Callable[[str], None]) -> Timing | None:
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        say("(d) libcosimpy is not installed: skipped")
        return None
    say("(d) the same FMUs in libcosim ...")
    import zipfile
    from ..interop.export import write_ssp
    log_output_level(CosimLogLevel.ERROR)
    with tempfile.TemporaryDirectory(prefix="auv_bench_") as tmp:
        ssp = write_ssp(system, fmu_dir, Path(tmp) / "fig4.ssp", stop_time=STEPS * H)
        with zipfile.ZipFile(ssp) as z:
            z.extractall(Path(tmp) / "ssp")

        def run() -> tuple[float, float]:
            execution = CosimExecution.from_ssp_file(str(Path(tmp) / "ssp" / "SystemStructure.ssd"))
            start = _clock()
            execution.step(STEPS)
            return _since(start)
        return least(run, max(1, repeat - 1), STEPS)


#: Workers of the bench's sweep (e).
SWEEP_WORKERS = 2


def _sweep(scenario: Any, fmu_dir: Path, sweep_seconds: float) -> dict[str, Any]:
    from .sweep import BatchPool, RunSpec, run_batch
    from .tune import PAPER_FACTORS, _with_levels
    from . import taguchi
    short = dataclasses.replace(scenario, duration=sweep_seconds)
    design = taguchi.design("L25", 6)
    specs = [RunSpec(f"run {k + 1}", _with_levels(short, PAPER_FACTORS["mbc"], row), str(fmu_dir))
             for k, row in enumerate(design)]
    start = time.perf_counter()
    serial_outcomes = run_batch(specs, workers=0)
    serial = time.perf_counter() - start
    start = time.perf_counter()
    parallel_outcomes = run_batch(specs, workers=SWEEP_WORKERS, quiet=True)
    parallel = time.perf_counter() - start
    with BatchPool(workers=SWEEP_WORKERS, quiet=True) as pool:
        pool.run(specs[:2 * SWEEP_WORKERS])  # start the cluster, load the FMUs in every worker
        start = time.perf_counter()
        warm_outcomes = pool.run(specs)
        warm = time.perf_counter() - start
    sae = [[o.summary["total_sae"] if o.summary else None for o in outcomes]
           for outcomes in (serial_outcomes, parallel_outcomes, warm_outcomes)]
    return {"sweep_runs": len(specs), "sweep_seconds_per_run": sweep_seconds, "sweep_workers": SWEEP_WORKERS,
            "sweep_serial_s": serial, "sweep_parallel_s": parallel, "sweep_speedup": serial / parallel,
            "sweep_efficiency": serial / parallel / SWEEP_WORKERS, "sweep_warm_s": warm,
            "sweep_warm_speedup": serial / warm, "sweep_warm_efficiency": serial / warm / SWEEP_WORKERS,
            "sweep_fixed_cost_s": parallel - warm, "sweep_parallel_equals_serial": sae[0] == sae[1] == sae[2]}


def benchmark(fmu_dir: Path, *, repeat: int = 3, sweep_seconds: float = 50.0, long_run: bool = True,
              sweep: bool = True, libcosim: bool = True,
              say: Callable[[str], None] = lambda text: None) -> dict:
    """Measure everything listed in the module docstring; returns the JSON-ready figures."""
    from ..engine.build import build_all, built_kernels
    from ..engine.compile import COMPILED
    from ..engine.runner import inprocess_setup
    from ..inputs.scenario import load_scenario
    build_all(fmu_dir)
    scenario = load_scenario("fig4")
    system = scenario.system()
    figures: dict[str, Any] = {"steps": STEPS, "repeat": repeat, "clock": "process_time (CPU), minimum of repeats"}

    say(f"(a) co-simulation of fig4 with the MBC ({STEPS} steps, minimum of {repeat}) ...")
    cosim = least(lambda: time_cosimulation(system, fmu_dir, STEPS), repeat, STEPS)
    from ..engine.stepper import library
    c_step, why = library()
    figures["stepper"] = "c" if c_step is not None else f"python ({why})"
    if c_step is not None:
        say("(a) the same with the master's step from Python ...")
        figures["cosim_python_step"] = least(lambda: time_cosimulation(system, fmu_dir, STEPS, "python"),
                                             repeat, STEPS).as_dict()
    say("(b) the same loop in-process ...")
    setup = inprocess_setup(scenario)
    inproc = least(lambda: time_inprocess(setup), repeat, STEPS)
    same_kernels = inproc
    if built_kernels(fmu_dir / "Vehicle.fmu") == COMPILED:
        say("(b) the same loop in-process on the FMUs' compiled kernels ...")
        same_kernels, figures["per_call_us_compiled"] = fmu_kernel_figures(fmu_dir / "Vehicle.fmu", repeat)
        figures["inprocess_fmu_kernels"] = same_kernels.as_dict()
    say("(c) the floor: the same master over do-nothing FMUs of the same shape ...")
    with tempfile.TemporaryDirectory(prefix="auv_floor_fmus_") as tmp:
        build_floor_fmus(fmu_dir, Path(tmp), [c.fmu for c in system.components])
        floor = least(lambda: time_cosimulation(system, Path(tmp), STEPS), repeat, STEPS)
    figures["floor_plus_kernels_ratio"] = cosim.cpu_s / (floor.cpu_s + same_kernels.cpu_s)
    figures.update(cosim=cosim.as_dict(), inprocess=inproc.as_dict(), floor=floor.as_dict(),
                   overhead_ratio=cosim.cpu_s / same_kernels.cpu_s,
                   wall_overhead_ratio=cosim.wall_s / same_kernels.wall_s,
                   boundary_us=cosim.us_per_step - same_kernels.us_per_step)
    figures["wrapper"] = wrapper_cost_us(system, fmu_dir, repeat)

    if libcosim:
        lib = _libcosim(system, fmu_dir, repeat, say)
        figures["libcosim"] = None if lib is None else {**lib.as_dict(), "ratio": lib.cpu_s / cosim.cpu_s}
    if sweep:
        say(f"(e) the L25 array on the first {sweep_seconds:g} s of fig4, serial and on 2 workers ...")
        figures.update(_sweep(scenario, fmu_dir, sweep_seconds))

    say("(f) cost per call of each part ...")
    figures["per_call_us"] = part_costs_us(setup, repeat)

    figures["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    if long_run:
        say("(g) peak memory: 200 s run and a 2-hour mission, each in a fresh process ...")
        figures["rss_200s_mb"] = _child_peak_rss_mb(STEPS * H, 1, fmu_dir)
        figures["rss_2h_mb"] = _child_peak_rss_mb(7200.0, 100, fmu_dir)
        figures["rss_ratio_2h_to_200s"] = figures["rss_2h_mb"] / figures["rss_200s_mb"]
    return figures


def _timing_line(label: str, t: dict[str, float]) -> str:
    return (f"{label}{t['us_per_step']:7.1f} us/step CPU, RTF {t['rtf']:6.1f} "
            f"(wall {t['wall_us_per_step']:.1f} us/step, RTF {t['wall_rtf']:.1f})")


def format_report(b: dict) -> str:
    """The figures of :func:`benchmark` as text."""
    w = b["wrapper"]
    lines = [f"fig4 with the MBC, {b['steps']} steps; {b['clock']} of {b['repeat']}",
             _timing_line("(a) co-simulation (FMUs):     ", b["cosim"])
             + f" (the master's step: {b.get('stepper', 'python')})"]
    if "cosim_python_step" in b:
        lines.append(_timing_line("    the step from Python:      ", b["cosim_python_step"]))
    lines.append(_timing_line("(b) in-process, same loop:    ", b["inprocess"]) + " (the kernels' Python source)")
    if "inprocess_fmu_kernels" in b:
        lines.append(_timing_line("    in-process, FMUs' kernels: ", b["inprocess_fmu_kernels"]) + " (compiled)")
    lines += [
        f"    overhead ratio (a)/(b) on the same kernels {b['overhead_ratio']:.2f} (wall {b['wall_overhead_ratio']:.2f}); "
        f"FMI boundary and wrapper {b['boundary_us']:.1f} us/step",
        _timing_line("(c) floor (do-nothing FMUs):  ", b["floor"]),
        f"    (a) / ((c) + the in-process loop on the same kernels) {b['floor_plus_kernels_ratio']:.2f}",
        f"    Python the binary calls per step, in-process: {w['auv_slave_us']:.1f} us/step on the FMUs' slaves "
        f"(hooks doing nothing), {w['floor_slave_us']:.1f} on do-nothing slaves: the wrapper "
        f"{w['wrapper_us']:+.1f} us/step",
    ]
    if "libcosim" in b:
        lib = b["libcosim"]
        lines.append("(d) libcosim, same FMUs:       " + ("not measured (libcosimpy missing)" if lib is None else
                     f"{lib['us_per_step']:.1f} us/step CPU; libcosim / ours {lib['ratio']:.2f}"))
    if "sweep_runs" in b:
        same = "identical" if b["sweep_parallel_equals_serial"] else "DIFFERENT"
        lines.append(f"(e) L25 array ({b['sweep_runs']} runs of {b['sweep_seconds_per_run']:g} s, wall): serial "
                     f"{b['sweep_serial_s']:.1f} s; {b['sweep_workers']} workers {b['sweep_parallel_s']:.1f} s with "
                     f"the cluster's start and close, speed-up {b['sweep_speedup']:.2f}, efficiency "
                     f"{b['sweep_efficiency']:.2f}; on a warm cluster {b['sweep_warm_s']:.1f} s, speed-up "
                     f"{b['sweep_warm_speedup']:.2f}, efficiency {b['sweep_warm_efficiency']:.2f}; fixed cost of a "
                     f"batch {b['sweep_fixed_cost_s']:.1f} s (results {same})")
    lines.append("(f) per call (us CPU): " + ", ".join(f"{k} {v:.1f}" for k, v in b["per_call_us"].items()))
    if b.get("per_call_us_compiled"):
        lines.append("    the FMUs' compiled kernels: "
                     + ", ".join(f"{k} {v:.1f}" for k, v in b["per_call_us_compiled"].items()))
    lines.append(f"(g) peak RSS of this process {b['peak_rss_mb']:.0f} MB")
    if "rss_2h_mb" in b:
        lines.append(f"    200 s run {b['rss_200s_mb']:.0f} MB, 2-hour mission (every 100th step recorded) "
                     f"{b['rss_2h_mb']:.0f} MB, ratio {b['rss_ratio_2h_to_200s']:.2f}")
    return "\n".join(lines)


__all__ = ["BenchError", "Timing", "benchmark", "build_floor_fmus", "floor_source", "floor_variables",
           "fmu_kernel_figures", "format_report", "least", "time_cosimulation", "time_inprocess",
           "wrapper_cost_us", "wrapper_pairs"]
