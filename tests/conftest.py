"""Shared fixtures: the default vehicle and its model, the built FMUs, fig4 runs."""
import os
import sys

import numpy as np
import pytest

_EXIT_STATUS = {"code": 0}


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS["code"] = int(exitstatus)


def pytest_unconfigure(config):
    """End the test process at once after the report (see orchestrator.cli.entry): the
    PythonFMU binaries loaded by the tests can corrupt the heap in the process teardown
    (upstream NTNU-IHB/PythonFMU#228), which would turn a passing run into exit code 134."""
    from orchestrator.engine.master import cleanup_extracted
    cleanup_extracted()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(_EXIT_STATUS["code"])

from models.dynamics import VehicleModel
from models.parameters import load_vehicle


@pytest.fixture(scope="session")
def flatfish():
    return load_vehicle("flatfish")


@pytest.fixture(scope="session")
def model(flatfish):
    return VehicleModel.from_parameters(flatfish)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def fig4_runs(model):
    """In-process fig4 runs of the three controllers with the paper's gains (Gauss-Seidel timing),
    the SMC in its default form (the full actuated rows) and, as ``smc_paper``, in the paper's
    literal eq. 11 block."""
    from models.control import MBC, PID, SMC
    from models.trajectory import get_trajectory
    from orchestrator.engine.inprocess import LoopSetup, run
    traj = get_trajectory("fig4")
    laws = {"mbc": MBC(model=model), "pid": PID(model=model), "smc": SMC(model=model),
            "smc_paper": SMC(model=model, form="paper")}
    return {name: run(LoopSetup(plant=model, controller=law, trajectory=traj)) for name, law in laws.items()}


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The FMUs built once per test session into a temp folder."""
    from orchestrator.engine.build import build_all
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out
