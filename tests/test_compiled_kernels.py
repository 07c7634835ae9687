"""Compiled kernels: the compile step, the fallback to the source with its notice, and FMUs
with compiled kernels against FMUs that run the source, bit for bit."""
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import textwrap
import warnings
import zipfile
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from auv_cosim.engine import compile as kernel_compile
from auv_cosim.engine.build import (FMUS, MODELS, build_all, build_info, built_kernels,
                                    source_hash, validate)
from auv_cosim.engine.inprocess import run
from auv_cosim.engine.master import run_system
from auv_cosim.engine.runner import inprocess_setup
from auv_cosim.inputs.scenario import load_scenario, scenario_names

pytestmark = pytest.mark.skipif(kernel_compile.unavailable() != "", reason=kernel_compile.unavailable())

#: Simulated time compared on each shipped scenario (s); fig4 runs its full length.
COMPARED_SECONDS = 20.0
FULL_LENGTH = ("fig4",)
#: Bound of co-simulation against the in-process loop (as for the FMUs that run the source).
INPROCESS_BOUND = 1e-12

#: The name of the copies of the models package below (a top-level package, as in an FMU).
COPY = "auv_models_copy"
#: A kernel module the project does not have, compiled because it is in models/kernels: the
#: cases where a C translation could differ from Python (each value printed as float.hex).
PROBE = textwrap.dedent('''
    from __future__ import annotations

    import math

    from ..errors import NonFiniteError

    NAN = float("nan")


    def _catch(f):
        try:
            return repr(f())
        except Exception as exc:  # noqa: BLE001 - the probe reports any exception
            return f"{type(exc).__name__}: {exc}"


    def cases(a: float, b: float, c: float, zero: float, two: int, big: int) -> dict[str, str]:
        def fma():
            return (a * b + c).hex()

        def extremes():
            return [v.hex() if isinstance(v, float) else repr(v) for v in
                    (min(NAN, a), min(a, NAN), max(NAN, a), max(a, NAN), min(-zero, zero), max(zero, -zero),
                     abs(-zero), abs(-a), min(a, b, c), max([a, b, c]), math.copysign(1.0, -zero))]

        def powers():
            return [repr(v) for v in (a ** 0.5, (-a) ** 0.5, two ** -1, (-8 * two) ** (1.0 / 3.0), zero ** zero, a ** 3,
                                      a ** two, two ** big)]

        def nonfinite():
            raise NonFiniteError(f"eta.x = {a * NAN}")

        return {"fma": _catch(fma), "extremes": _catch(extremes), "powers": _catch(powers),
                "div0": _catch(lambda: a / zero), "div0_literal": _catch(lambda: a / 0.0),
                "floordiv0": _catch(lambda: two // 0), "mod0": _catch(lambda: a % zero), "mod0_int": _catch(lambda: two % 0),
                "floor": _catch(lambda: [-a // 0.03, -a % 0.03, -two // 3, -two % 3]),
                "pow0": _catch(lambda: zero ** -1.0), "overflow": _catch(lambda: 10.0 ** big),
                "inf": _catch(lambda: (a * 1e308 * 1e10).hex()), "bigint": _catch(lambda: two ** big + 1),
                "nonfinite": _catch(nonfinite), "sqrt": _catch(lambda: math.sqrt(-a)),
                "round": _catch(lambda: [round(a * 25), round(-a * 5)])}
''')
#: Inputs of the probe; a * b + c differs when fused into one multiply-add.
PROBE_ARGS = (0.1, 10.000000000000002, -1.0000000000000002, 0.0, 2, 400)

#: A kernel module typed by a .pxd (:data:`TYPED_PROBE_PXD`): the same cases on C doubles
#: (powers are refused in typed modules, see test_a_typed_module_that_raises_to_a_power_stays_source).
TYPED_PROBE = textwrap.dedent('''
    import math

    NAN = float("nan")


    def _error(exc):
        return f"{type(exc).__name__}: {exc}"


    def cases(a, b, c, zero):
        out = {}
        s = a * b + c
        out["fma"] = s.hex()
        n = NAN * a
        values = [min(n, a), min(a, n), max(n, a), max(a, n), min(-zero, zero), max(zero, -zero), abs(-zero),
                  abs(-a), min(a, b, c), max(a, b, c), n < a, n == n, n != n, -zero == zero, math.copysign(1.0, -zero)]
        out["extremes"] = [v.hex() if isinstance(v, float) else repr(v) for v in values]
        for key, divide in (("div0", 0), ("mod0", 1), ("floordiv0", 2)):
            try:
                s = a / zero if divide == 0 else a % zero if divide == 1 else a // zero
                out[key] = s.hex()
            except ZeroDivisionError as exc:
                out[key] = _error(exc)
        s = -a // 0.03
        t = -a % 0.03
        out["floor"] = [s.hex(), t.hex()]
        s = a * 1e308 * 1e10
        out["inf"] = s.hex()
        for key, value in (("sqrt", -a), ("cos_inf", a * 1e308 * 1e10)):
            try:
                s = math.sqrt(value) if key == "sqrt" else math.cos(value)
                out[key] = s.hex()
            except ValueError as exc:
                out[key] = _error(exc)
        out["round"] = [round(a * 25), round(-a * 5), int(a * 25.0), int(-a * 25.0)]
        return out
''')
TYPED_PROBE_PXD = textwrap.dedent('''
    cimport cython

    @cython.locals(s=cython.double, t=cython.double, n=cython.double)
    cpdef dict cases(double a, double b, double c, double zero)
''')


def _python(code: str, path: Path, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(path)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=path,
                          timeout=300, **kwargs)


@pytest.fixture(scope="module")
def compiled_copy(tmp_path_factory):
    """A copy of models/ (as the top-level package :data:`COPY`, as in an FMU) with the probe
    module, its kernels compiled and installed in place."""
    root = tmp_path_factory.mktemp("compiled_copy")
    shutil.copytree(MODELS, root / COPY, ignore=shutil.ignore_patterns("__pycache__"))
    (root / COPY / "kernels" / "probe.py").write_text(PROBE)
    (root / COPY / "kernels" / "probe_typed.py").write_text(TYPED_PROBE)
    (root / COPY / "kernels" / "probe_typed.pxd").write_text(TYPED_PROBE_PXD)
    kernels = kernel_compile.compile_kernels(root / COPY, root / "out")
    assert kernels.failed == {}
    kernel_compile.install(kernels, root / COPY / "kernels")
    return root


def _copy(compiled_copy: Path, tmp_path: Path) -> Path:
    shutil.copytree(compiled_copy / COPY, tmp_path / COPY)
    return tmp_path


LOADED = textwrap.dedent('''
    import importlib, json, pathlib, sys
    import auv_models_copy.kernels
    for source in sorted(pathlib.Path(auv_models_copy.kernels.__path__[0]).glob("*.py")):  # every module, also those
        if source.stem != "__init__":                                           # the package does not import
            importlib.import_module("auv_models_copy.kernels." + source.stem)
    from auv_models_copy.compiled import fallback_notice
    files = {n.rpartition(".")[2]: m.__file__ for n, m in sys.modules.items() if n.startswith("auv_models_copy.kernels.")}
    print(json.dumps({"files": files, "notice": fallback_notice()}))
''')


def _loaded(path: Path) -> dict:
    proc = _python(LOADED, path)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_the_compile_step_compiles_every_module_of_the_kernels_package(compiled_copy):
    expected = sorted(p.stem for p in (compiled_copy / COPY / "kernels").glob("*.py")
                      if p.name not in kernel_compile.NOT_COMPILED)
    assert {"probe", "probe_typed", "plant", "plant_forms"} <= set(expected) and "plant_codegen" not in expected
    manifest = json.loads((compiled_copy / COPY / "kernels" / kernel_compile.MANIFEST).read_text())
    assert manifest["modules"] == expected
    assert manifest["suffix"] == kernel_compile.extension_suffix()
    loaded = _loaded(compiled_copy)
    assert loaded["notice"] is None
    compiled = {n: f for n, f in loaded["files"].items() if n in expected}
    assert sorted(compiled) == expected
    assert all(f.endswith(kernel_compile.extension_suffix()) for f in compiled.values())
    assert loaded["files"]["plant_codegen"].endswith("plant_codegen.py")  # the generator stays source


def _probe_cases(compiled_copy: Path, module: str, args: tuple) -> tuple[dict, dict]:
    """``cases(*args)`` of a probe module, compiled and from its source."""
    code = textwrap.dedent(f'''
        import importlib.util, json
        import auv_models_copy.kernels.{module} as compiled
        spec = importlib.util.spec_from_file_location("auv_models_copy.kernels.probe_source", "auv_models_copy/kernels/{module}.py")
        source = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(source)
        assert compiled.__file__.endswith(".so") and source.__file__.endswith(".py")
        print(json.dumps([compiled.cases{args!r}, source.cases{args!r}]))
    ''')
    proc = _python(code, compiled_copy)
    assert proc.returncode == 0, proc.stderr
    compiled, source = json.loads(proc.stdout)
    return compiled, source


def test_compiled_code_keeps_python_semantics_of_floats_and_exceptions(compiled_copy):
    compiled, source = _probe_cases(compiled_copy, "probe", PROBE_ARGS)
    assert compiled == source
    assert source["div0"] == "ZeroDivisionError: float division by zero"
    assert source["nonfinite"] == "NonFiniteError: eta.x = nan"
    assert source["overflow"].startswith("OverflowError") and source["pow0"].startswith("ZeroDivisionError")
    a, b, c = (Fraction(v) for v in PROBE_ARGS[:3])
    fused = float(a * b + c)  # one rounding, as a fused multiply-add
    assert source["fma"] == repr((PROBE_ARGS[0] * PROBE_ARGS[1] + PROBE_ARGS[2]).hex()) != repr(fused.hex())


def test_typed_compiled_code_keeps_python_semantics_of_floats_and_exceptions(compiled_copy):
    """A module whose .pxd makes its floats C doubles: the same bits, NaN and signed-zero
    behaviour and exceptions as Python floats; a division by zero raises the same error
    with Cython's shorter message."""
    args = PROBE_ARGS[:4]
    compiled, source = _probe_cases(compiled_copy, "probe_typed", args)
    divisions = ("div0", "mod0", "floordiv0")
    assert {k: v for k, v in compiled.items() if k not in divisions} == {k: v for k, v in source.items()
                                                                         if k not in divisions}
    for key in divisions:
        assert source[key].startswith("ZeroDivisionError: float") and compiled[key].startswith("ZeroDivisionError: float")
    assert compiled["div0"] == "ZeroDivisionError: float division" != source["div0"]  # C doubles: the .pxd took effect
    assert source["sqrt"] == "ValueError: math domain error" and source["cos_inf"] == "ValueError: math domain error"
    assert source["fma"] == (PROBE_ARGS[0] * PROBE_ARGS[1] + PROBE_ARGS[2]).hex()


def test_a_typed_module_that_raises_to_a_power_stays_source(tmp_path):
    package = tmp_path / "pkg"
    (package / "kernels").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "kernels" / "__init__.py").write_text("")
    for name in ("typed", "untyped"):
        (package / "kernels" / f"{name}.py").write_text("def f(x):\n    y = x ** 0.5\n    return y\n")
    (package / "kernels" / "typed.pxd").write_text("cimport cython\n@cython.locals(y=cython.double)\n"
                                                    "cpdef double f(double x)\n")
    kernels = kernel_compile.compile_kernels(package, tmp_path / "out")
    assert sorted(kernels.modules) == ["untyped"]
    assert kernels.failed["typed"] == ("typed.py is typed by typed.pxd and raises to a power (line 2: x ** 0.5), "
                                       "which Cython computes in C on typed doubles, not as Python does: use "
                                       "math.pow or a product")


def test_numbers_computed_from_literals_keep_a_module_out_of_the_compiled_ones(tmp_path):
    package = tmp_path / "pkg"
    (package / "kernels").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "kernels" / "__init__.py").write_text("")
    (package / "kernels" / "fine.py").write_text("def f(x):\n    return x ** 2 + 1.0 / 6.0\n")
    (package / "kernels" / "folded.py").write_text("def f(x):\n    return x + (-8.0) ** (1.0 / 3.0)\n")
    kernels = kernel_compile.compile_kernels(package, tmp_path / "out")
    assert sorted(kernels.modules) == ["fine"]
    assert kernels.failed["folded"] == ("folded.py computes with numbers written in the source (line 2: (-8.0) ** "
                                        "(1.0 / 3.0)), which Cython evaluates in C: write the result, or compute it "
                                        "from a named constant")


def _corrupt(folder: Path, module: str) -> None:
    (folder / (module + kernel_compile.extension_suffix())).write_bytes(b"\x7fELF not a library")


def _missing(folder: Path, module: str) -> None:
    (folder / (module + kernel_compile.extension_suffix())).unlink()


def _foreign(folder: Path, module: str) -> None:
    manifest_path = folder / kernel_compile.MANIFEST
    manifest = json.loads(manifest_path.read_text())
    for name in manifest["modules"]:
        so = folder / (name + kernel_compile.extension_suffix())
        so.rename(folder / (name + ".cpython-399-sparc-solaris.so"))
    manifest["suffix"] = ".cpython-399-sparc-solaris.so"
    manifest_path.write_text(json.dumps(manifest))


@pytest.mark.parametrize("damage, reason, only_plant", [
    (_corrupt, f"plant{kernel_compile.extension_suffix()} does not load: ", True),
    (_missing, f"plant{kernel_compile.extension_suffix()} is missing", True),
    (_foreign, "compiled for '.cpython-399-sparc-solaris.so', this Python loads ", False),
])
def test_a_compiled_module_that_cannot_load_falls_back_to_its_source_with_one_notice(
        compiled_copy, tmp_path, damage, reason, only_plant):
    root = _copy(compiled_copy, tmp_path)
    damage(root / COPY / "kernels", "plant")
    loaded = _loaded(root)
    assert loaded["files"]["plant"].endswith("plant.py")
    notice = loaded["notice"]
    others = {n: f for n, f in loaded["files"].items() if n != "plant" and f"{n}.py" not in kernel_compile.NOT_COMPILED}
    if only_plant:
        assert notice.startswith(f"kernels run as Python source (same results, slower): plant: {reason}")
        assert all(f.endswith(kernel_compile.extension_suffix()) for f in others.values())
    else:
        assert notice.startswith("kernels run as Python source (same results, slower): "
                                 f"{', '.join(sorted([*others, 'plant']))}: {reason}")
        assert all(f.endswith(".py") for f in others.values())
    assert notice.count(";") == 0
    proc = _python("from auv_models_copy.kernels import plant; print(plant.PlantKernel.__name__)", root)
    assert proc.returncode == 0 and proc.stdout.strip() == "PlantKernel", proc.stderr


def test_a_package_imported_again_keeps_one_finder_and_its_compiled_modules(compiled_copy):
    code = textwrap.dedent('''
        import json, sys
        import auv_models_copy.kernels
        for name in [n for n in sys.modules if n == "auv_models_copy" or n.startswith("auv_models_copy.")]:
            del sys.modules[name]  # as a build does after importing a staged copy
        import auv_models_copy.kernels
        finders = [f for f in sys.meta_path if getattr(f, "kernels_package", None) == "auv_models_copy.kernels"]
        print(json.dumps([len(finders), auv_models_copy.kernels.plant.__file__]))
    ''')
    proc = _python(code, compiled_copy)
    assert proc.returncode == 0, proc.stderr
    count, plant = json.loads(proc.stdout)
    assert count == 1 and plant.endswith(kernel_compile.extension_suffix())


def test_the_source_tree_has_no_manifest_and_loads_the_source():
    assert not (MODELS / "kernels" / kernel_compile.MANIFEST).exists()
    from auv_cosim.models import kernels
    from auv_cosim.models.compiled import fallback_notice
    assert kernels.plant.__file__ == str(MODELS / "kernels" / "plant.py")
    assert fallback_notice() is None


def test_the_kernels_kind_is_part_of_the_source_hash():
    assert source_hash(kernel_compile.COMPILED) != source_hash(kernel_compile.PYTHON)
    assert source_hash() == source_hash(kernel_compile.COMPILED)


@pytest.mark.parametrize("logged", [False, True])
def test_a_build_without_cython_makes_working_fmus_with_one_notice(tmp_path, monkeypatch, logged):
    monkeypatch.setattr(kernel_compile, "cython_version", lambda: None)
    lines = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        built = build_all(tmp_path, names=("Reference",), log=lines.append if logged else None)
    notices = [str(w.message) for w in caught if issubclass(w.category, kernel_compile.KernelCompileWarning)]
    notices += [line.removeprefix("warning: ") for line in lines if "Cython" in line]
    assert notices == ["the kernels stay Python source in the FMUs (same results, slower): Cython is not installed "
                       "(pip install cython); auv-cosim build --no-compile skips compiling"]
    fmu = built["Reference"]
    assert build_info(fmu)["kernels"] == {"kind": kernel_compile.PYTHON}
    assert not [n for n in zipfile.ZipFile(fmu).namelist() if n.endswith(".so") and "/kernels/" in n]
    assert validate(fmu) == []


# --------------------------------------------------------------------------- real FMUs


@pytest.fixture(scope="module")
def builds(tmp_path_factory):
    """The FMUs built twice: with compiled kernels, and with ``auv-cosim build --no-compile``."""
    compiled = tmp_path_factory.mktemp("fmus_compiled")
    source = tmp_path_factory.mktemp("fmus_source")
    build_all(compiled)
    proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "build", "--no-compile", "--quiet", "--out",
                           str(source)], capture_output=True, text=True, cwd=source)
    assert proc.returncode == 0, proc.stderr
    return compiled, source


def test_the_builds_record_their_kernels(builds):
    compiled, source = builds
    for spec in FMUS:
        info = build_info(compiled / f"{spec.name}.fmu")["kernels"]
        assert info["kind"] == kernel_compile.COMPILED
        assert info["suffix"] == kernel_compile.extension_suffix() and info["not_compiled"] == {}
        assert info["modules"] == [p.stem for p in kernel_compile.kernel_sources(MODELS)]
        assert built_kernels(source / f"{spec.name}.fmu") == kernel_compile.PYTHON
        assert validate(compiled / f"{spec.name}.fmu") == []
    names = zipfile.ZipFile(compiled / "Vehicle.fmu").namelist()
    package = build_info(compiled / "Vehicle.fmu")["packages"]["models"]
    for module in info["modules"]:
        assert f"resources/{package}/kernels/{module}{kernel_compile.extension_suffix()}" in names


def test_fmus_built_without_compiled_kernels_stay_so_for_the_other_commands(builds):
    _, source = builds
    before = {spec.name: (source / f"{spec.name}.fmu").stat().st_mtime_ns for spec in FMUS}
    build_all(source)  # as run, bench, reproduce and sweep do
    assert {spec.name: (source / f"{spec.name}.fmu").stat().st_mtime_ns for spec in FMUS} == before
    assert built_kernels(source / "Vehicle.fmu") == kernel_compile.PYTHON


def _series_equal(a, b) -> bool:
    return a.series.names == b.series.names and all(np.array_equal(a.series[n], b.series[n], equal_nan=True)
                                                    for n in a.series.names)


@pytest.mark.parametrize("name", scenario_names())
def test_compiled_kernels_give_the_results_of_the_source_bit_for_bit(builds, name):
    compiled, source = builds
    scenario = load_scenario(name)
    if name not in FULL_LENGTH:
        scenario = dataclasses.replace(scenario, duration=min(scenario.duration, COMPARED_SECONDS))
    fast = run_system(scenario.system(), compiled, scenario.steps(), validate=True)
    package = build_info(compiled / "Vehicle.fmu")["packages"]["models"]
    modules = build_info(compiled / "Vehicle.fmu")["kernels"]["modules"]
    used = {m: sys.modules.get(f"{package}.kernels.{m}") for m in modules}
    used = {m: module for m, module in used.items() if module is not None}  # not the generator of plant_forms
    assert {"plant", "plant_forms", "current", "guidance", "mapping", scenario.controller} <= set(used)
    assert all(module.__file__.endswith(kernel_compile.extension_suffix()) for module in used.values())
    slow = run_system(scenario.system(), source, scenario.steps(), validate=True)
    assert fast.series.rows == slow.series.rows == scenario.steps() + 1
    assert _series_equal(fast, slow)
    inproc = run(inprocess_setup(scenario))
    worst = max(float(np.max(np.abs(inproc.series[n] - fast.series[n]))) for n in inproc.series.names)
    assert worst <= INPROCESS_BOUND


def _break_in_fmu(fmu: Path, out: Path, module: str) -> Path:
    """A copy of an FMU whose compiled ``module`` is not a library."""
    package = build_info(fmu)["packages"]["models"]
    member = f"resources/{package}/kernels/{module}{kernel_compile.extension_suffix()}"
    with zipfile.ZipFile(fmu) as z, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as broken:
        for item in z.infolist():
            broken.writestr(item, b"\x7fELF broken" if item.filename == member else z.read(item.filename))
    return out


def test_an_fmu_whose_compiled_kernel_does_not_load_logs_one_notice_and_gives_the_same_results(builds, tmp_path):
    compiled, _ = builds
    folder = tmp_path / "fmus"
    shutil.copytree(compiled, folder)
    _break_in_fmu(compiled / "Vehicle.fmu", folder / "Vehicle.fmu", "plant")
    code = textwrap.dedent(f'''
        import dataclasses, json, sys
        from pathlib import Path
        import numpy as np
        from auv_cosim.engine.master import CoSimulation
        from auv_cosim.inputs.scenario import load_scenario
        scenario = dataclasses.replace(load_scenario("fig4"), duration=5.0)
        with CoSimulation(scenario.system(), Path({str(folder)!r})) as sim:
            result = sim.run(scenario.steps())
            messages = {{inst.name: inst.messages for inst in sim.instances}}
        np.save({str(tmp_path / "eta_x.npy")!r}, result.series["vehicle.eta.x"])
        files = {{n: m.__file__ for n, m in sys.modules.items() if ".kernels." in n}}
        print(json.dumps({{"messages": messages, "files": files}}))
    ''')
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    notices = [(inst, status, text) for inst, msgs in out["messages"].items() for status, text in msgs
               if "kernels run as Python source" in text]
    first = notices[0]
    assert first[1] == "warning" and f"slower): plant: plant{kernel_compile.extension_suffix()} does not load" in first[2]
    assert len([n for n in notices if n[0] == first[0]]) == 1  # one notice per instance
    assert {f.rpartition("/")[2] for n, f in out["files"].items() if n.endswith(".plant")} == {"plant.py"}
    scenario = dataclasses.replace(load_scenario("fig4"), duration=5.0)
    reference = run_system(scenario.system(), compiled, scenario.steps())
    assert np.array_equal(np.load(tmp_path / "eta_x.npy"), reference.series["vehicle.eta.x"])
