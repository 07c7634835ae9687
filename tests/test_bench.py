"""The benchmark's pieces (never its timings): the do-nothing floor FMUs mirror the real
FMUs' shape and do nothing, the minimum of repeats is taken, the wrapper cost is the
difference of the two slaves."""
import json
import zipfile

import pytest

from auv_cosim.engine import native
from auv_cosim.engine.build import FMUS, built_binary
from auv_cosim.engine.master import CoSimulation, read_variables
from auv_cosim.inputs.scenario import load_scenario
from auv_cosim.studies import bench


@pytest.fixture(scope="module")
def floor_dir(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("floor")
    bench.build_floor_fmus(fmu_dir, out)
    return out


def test_floor_fmus_have_the_real_fmus_variables_and_binary(fmu_dir, floor_dir):
    for spec in FMUS:
        real_md, real = read_variables(fmu_dir / f"{spec.name}.fmu")
        floor_md, floor = read_variables(floor_dir / f"{spec.name}.fmu")  # validated by fmpy
        assert {n: (v.value_reference, v.type, v.causality) for n, v in floor.items()} == \
               {n: (v.value_reference, v.type, v.causality) for n, v in real.items()}, spec.name
        assert floor_md.coSimulation.modelIdentifier == spec.name
        binary = built_binary(fmu_dir / f"{spec.name}.fmu")
        assert built_binary(floor_dir / f"{spec.name}.fmu") == binary
        with zipfile.ZipFile(floor_dir / f"{spec.name}.fmu") as z:  # the native layer is really in place
            assert (f"resources/{native.CONFIG_NAME}" in z.namelist()) == (binary == native.NATIVE)


def test_the_floor_runs_fig4_under_the_master_and_computes_nothing(floor_dir):
    system = load_scenario("fig4").system()
    with CoSimulation(system, floor_dir) as sim:
        result = sim.run(50)
    assert result.failure is None and result.steps_done == 50
    data = result.series.data
    # every output stays at its start value (0): the parameters and inputs set do not leak into outputs
    assert (data[:, 1:] == 0.0).all()
    assert data[-1, 0] == pytest.approx(0.5)


def test_floor_source_keeps_starts_and_refuses_a_bad_name(fmu_dir):
    variables = bench.floor_variables(fmu_dir / "Vehicle.fmu")
    starts = {name: start for name, _, _, start in variables}
    assert starts["vehicle"] == "flatfish" and starts["added_mass_coriolis"] is True
    namespace = {}
    exec(bench.floor_source("Vehicle", variables), namespace)
    slave = namespace["Vehicle"](instance_name="v")
    vr = [k for k, v in enumerate(variables) if v[0] == "vehicle"]
    assert slave.get_string(vr) == ["flatfish"]
    slave.set_real([0, 3], [1.5, 2.5])
    assert slave.get_real([3, 0]) == [2.5, 1.5]
    with pytest.raises(bench.BenchError, match="not a Python identifier"):
        bench.floor_source("not a name", variables)


def test_least_takes_the_minimum_of_cpu_and_wall_after_a_warm_up():
    calls = iter([(9.0, 9.0), (3.0, 5.0), (2.0, 6.0), (4.0, 4.0)])
    t = bench.least(lambda: next(calls), 3, 100)
    assert (t.cpu_s, t.wall_s) == (2.0, 4.0)  # the warm-up (9, 9) is not counted
    assert t.us_per_step == pytest.approx(2e4) and t.rtf(0.01) == pytest.approx(0.5)


def test_wrapper_pairs_step_the_real_slaves_through_every_input_and_output(fmu_dir):
    system = load_scenario("fig4").system()
    pairs = bench.wrapper_pairs(system, fmu_dir)
    assert sorted(type(s).__name__ for s, *_ in pairs) == sorted(c.fmu for c in system.components)
    for slave, floor, inputs_vr, outputs_vr in pairs:
        _, variables = read_variables(fmu_dir / f"{type(slave).__name__}.fmu")
        by_vr = {v.value_reference: v for v in variables.values()}
        assert [by_vr[vr].causality for vr in inputs_vr] == ["input"] * len(slave.INPUTS)
        assert [by_vr[vr].causality for vr in outputs_vr] == ["output"] * len(slave.OUTPUTS)
        before = slave.get_real(outputs_vr)
        bench._step_calls(slave, inputs_vr, outputs_vr, 0.0)  # the real wrapper's checks run and pass
        assert slave._failed is None and slave.get_real(outputs_vr) == before
        bench._step_calls(floor, inputs_vr, outputs_vr, 0.0)
    w = bench.wrapper_cost_us(system, fmu_dir, 1)
    assert w["wrapper_us"] == pytest.approx(w["auv_slave_us"] - w["floor_slave_us"])


def test_report_names_every_figure():
    timing = bench.Timing(cpu_s=2.0, wall_s=2.5, steps=20000).as_dict()
    figures = {"steps": 20000, "repeat": 3, "clock": "CPU", "cosim": timing, "inprocess": timing, "floor": timing,
               "overhead_ratio": 1.0, "wall_overhead_ratio": 1.0, "boundary_us": 0.0, "floor_plus_kernels_ratio": 0.5,
               "wrapper": {"auv_slave_us": 20.0, "floor_slave_us": 5.0, "wrapper_us": 15.0},
               "per_call_us": {"plant (kernel)": 20.0}, "peak_rss_mb": 70.0}
    text = bench.format_report(json.loads(json.dumps(figures)))
    assert "RTF  100.0" in text and "the wrapper +15.0 us/step" in text and "plant (kernel) 20.0" in text
    assert "(a) / ((c) + the in-process loop on the same kernels) 0.50" in text
    assert "(e)" not in text and "the master's step: python" in text and "from Python" not in text
    figures.update(stepper="c", cosim_python_step=bench.Timing(cpu_s=3.0, wall_s=3.5, steps=20000).as_dict())
    text = bench.format_report(json.loads(json.dumps(figures)))
    assert "the master's step: c" in text and "the step from Python:        150.0 us/step CPU, RTF   66.7" in text
    assert "compiled kernels" not in text
    figures["per_call_us_compiled"] = {"plant (kernel)": 3.5}
    assert "the FMUs' compiled kernels: plant (kernel) 3.5" in bench.format_report(json.loads(json.dumps(figures)))
    figures.update(sweep_runs=25, sweep_seconds_per_run=50.0, sweep_workers=2, sweep_serial_s=13.8,
                   sweep_parallel_s=9.9, sweep_speedup=13.8 / 9.9, sweep_efficiency=13.8 / 9.9 / 2, sweep_warm_s=7.5,
                   sweep_warm_speedup=13.8 / 7.5, sweep_warm_efficiency=13.8 / 7.5 / 2, sweep_fixed_cost_s=2.4,
                   sweep_parallel_equals_serial=True)
    text = bench.format_report(json.loads(json.dumps(figures)))
    assert ("2 workers 9.9 s with the cluster's start and close, speed-up 1.39, efficiency 0.70; on a warm cluster "
            "7.5 s, speed-up 1.84, efficiency 0.92; fixed cost of a batch 2.4 s (results identical)") in text


def test_the_in_process_loop_runs_on_the_fmus_own_compiled_kernels(fmu_dir, tmp_path):
    from auv_cosim.engine import compile as kernel_compile
    from auv_cosim.engine.build import built_kernels
    if built_kernels(fmu_dir / "Vehicle.fmu") != kernel_compile.COMPILED:
        pytest.skip("the test FMUs carry no compiled kernels")
    timing, parts = bench.fmu_kernel_figures(fmu_dir / "Vehicle.fmu", 1)  # raises where they did not load
    assert timing.steps == bench.STEPS and 0.0 < timing.cpu_s and 0.0 < timing.wall_s
    assert {"plant (kernel)", "mbc (kernel)", "current (kernel)"} <= set(parts) and all(v > 0 for v in parts.values())
    assert not [k for k in parts if "(models)" in k]
    broken = tmp_path / "Vehicle.fmu"  # an FMU whose compiled plant does not load: refused, not timed on source
    package = json.loads(zipfile.ZipFile(fmu_dir / "Vehicle.fmu").read("resources/build_info.json"))["packages"]["models"]
    member = f"resources/{package}/kernels/plant_forms{kernel_compile.extension_suffix()}"
    with zipfile.ZipFile(fmu_dir / "Vehicle.fmu") as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, b"not a library" if item.filename == member else src.read(item.filename))
    with pytest.raises(bench.BenchError, match="did not load the compiled kernels of Vehicle.fmu: kernels run as"):
        bench.fmu_kernel_figures(broken, 1, parts=False)
