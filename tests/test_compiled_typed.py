"""Kernels typed by a .pxd (C doubles in the compiled module) against their Python source,
bit for bit, on in-process runs of every controller and form: the shipped scenarios run the
MBC's default form only, so the other laws and forms of the compiled controllers are
compared here (the PID, both SMC forms, the MBC's rows and full forms, the desired damping
velocity, bandwidth scaling, a measured current, the guidance, the second vehicle)."""
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import auv_cosim
from auv_cosim.engine import compile as kernel_compile
from auv_cosim.engine.build import FMU_SOURCES, MODELS
from auv_cosim.engine.inprocess import run
from auv_cosim.engine.runner import inprocess_setup
from auv_cosim.inputs.scenario import load_scenario

pytestmark = pytest.mark.skipif(kernel_compile.unavailable() != "", reason=kernel_compile.unavailable())

#: Simulated time of each run (s).
SECONDS = 15.0
#: (name, scenario, controller, its parameters, vehicle): what each run changes of a shipped scenario.
RUNS = (
    ("pid", "fig10", "pid", {}, None),
    ("pid_current", "table2_guided", "pid", {}, None),
    ("smc_rows", "fig10", "smc", {"form": "rows"}, None),
    ("smc_paper_current", "fig11_guided", "smc", {"form": "paper"}, None),
    ("mbc_rows_desired", "fig10", "mbc", {"form": "rows", "damping_velocity": "desired"}, None),
    ("mbc_rows_current", "table2_guided", "mbc", {"form": "rows"}, None),
    ("mbc_full_scaled", "fig10", "mbc", {"form": "full", "bandwidth_scaling": True}, None),
    ("mbc_full_current", "fig11_guided", "mbc", {"form": "full", "bandwidth_scaling": True}, None),
    ("mbc_paper_desired_scaled", "fig13_guided", "mbc", {"damping_velocity": "desired", "bandwidth_scaling": True},
     None),
    ("mbc_remus", "fig4_guided", "mbc", {}, "remus100"),
    ("smc_remus", "fig4", "smc", {}, "remus100"),
)

RUN = textwrap.dedent('''
    import dataclasses, json, sys
    import numpy as np
    from auv_cosim.engine.inprocess import run
    from auv_cosim.engine.runner import inprocess_setup
    from auv_cosim.inputs.scenario import load_scenario
    sys.path.insert(0, {tests!r})
    from test_compiled_typed import RUNS, scenario
    data = {{name: np.asarray(run(inprocess_setup(scenario(*spec))).series.data) for name, *spec in RUNS}}
    np.savez({out!r}, **data)
    files = {{n: m.__file__ for n, m in sys.modules.items() if n.startswith("auv_cosim.models.kernels.")}}
    print(json.dumps(files))
''')


def scenario(base: str, controller: str, parameters: dict, vehicle: str | None):
    """A shipped scenario with another controller, its parameters and vehicle, SECONDS long."""
    s = dataclasses.replace(load_scenario(base), controller=controller, duration=SECONDS)
    if vehicle is not None:
        s = dataclasses.replace(s, vehicle=vehicle)
    return s.with_parameters(parameters)


def typed_modules() -> list[str]:
    """The kernel modules with a .pxd next to them."""
    return sorted(p.stem for p in kernel_compile.kernel_sources(MODELS) if p.with_suffix(".pxd").is_file())


@pytest.fixture(scope="module")
def typed_copy(tmp_path_factory):
    """A copy of the auv_cosim package whose models/ has the typed controller and guidance
    kernels compiled in place (the plant's forms stay source here: the FMUs' test compares the
    compiled plant)."""
    root = tmp_path_factory.mktemp("typed_copy")
    top = Path(auv_cosim.__file__).resolve().parent
    for source, target, nested in ((top, root / "auv_cosim", ("models", "fmus")),
                                   (MODELS, root / "auv_cosim" / "models", ()),
                                   (FMU_SOURCES, root / "auv_cosim" / "fmus", ())):
        shutil.copytree(source, target, ignore=lambda folder, names, source=source, nested=nested: [
            n for n in names if n == "__pycache__" or (Path(folder) == source and n in nested)])
    package = root / "auv_cosim" / "models"
    names = [m for m in typed_modules() if m != "plant_forms"]
    kernel_compile.unavailable()  # sysconfig's variables read before the threads
    modules, failed = {}, {}
    for name in names:
        path, why = kernel_compile.compile_module(package / "kernels" / f"{name}.py",
                                                  f"auv_cosim.models.kernels.{name}", root / "out")
        if path is None:
            failed[name] = why
        else:
            modules[name] = path
    assert failed == {}
    kernel_compile.install(kernel_compile.CompiledKernels(modules=modules), package / "kernels")
    return root, names


def test_the_controller_and_guidance_kernels_are_typed():
    assert {"mapping", "actuated", "mbc", "pid", "smc", "guidance"} <= set(typed_modules())


def test_typed_kernels_give_the_results_of_their_source_bit_for_bit(typed_copy, tmp_path):
    root, names = typed_copy
    out = tmp_path / "typed.npz"
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.run([sys.executable, "-c", RUN.format(tests=os.path.dirname(__file__), out=str(out))],
                          capture_output=True, text=True, env=env, cwd=root, timeout=600)
    assert proc.returncode == 0, proc.stderr
    files = json.loads(proc.stdout)
    for name in names:
        assert files[f"auv_cosim.models.kernels.{name}"].endswith(kernel_compile.extension_suffix())
    typed = np.load(out)
    for name, *spec in RUNS:
        source = np.asarray(run(inprocess_setup(scenario(*spec))).series.data)
        assert typed[name].shape == source.shape, name
        assert np.array_equal(typed[name].view(np.int64), source.view(np.int64)), name
