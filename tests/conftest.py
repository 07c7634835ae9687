"""Shared fixtures: the default vehicle and its model, the built FMUs, fig4 runs.

The session works in a temporary folder of its own (``auv-cosim-tests-*`` in the
caller's temporary folder), which becomes the temporary folder of the session and of
every process it starts (TMPDIR): pytest's ``tmp_path`` folders, extracted FMUs, Dask's
scratch space and the other tools' files all go there, and the folder is removed at the
end, so that a session leaves nothing behind and a cleaner of a shared /tmp cannot
remove files under a running session.
"""
import os
import shutil
import sys
import tempfile

import numpy as np
import pytest

_EXIT_STATUS = {"code": 0}
_SESSION = {"tmp": None}


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config):
    base = tempfile.mkdtemp(prefix="auv-cosim-tests-")
    _SESSION["tmp"] = base
    os.environ["TMPDIR"] = base
    tempfile.tempdir = base
    if not config.option.basetemp:
        config.option.basetemp = os.path.join(base, "pytest")


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS["code"] = int(exitstatus)


def pytest_unconfigure(config):
    """End the test process at once after the report (see auv_cosim.cli.entry): the
    PythonFMU binaries loaded by the tests can corrupt the heap in the process teardown
    (upstream NTNU-IHB/PythonFMU#228), which would turn a passing run into exit code 134.
    The session's temporary folder is removed first."""
    from auv_cosim.engine.master import cleanup_extracted
    cleanup_extracted()
    if _SESSION["tmp"]:
        shutil.rmtree(_SESSION["tmp"], ignore_errors=True)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(_EXIT_STATUS["code"])

from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.parameters import load_vehicle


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
    from auv_cosim.models.control import MBC, PID, SMC
    from auv_cosim.models.trajectory import get_trajectory
    from auv_cosim.engine.inprocess import LoopSetup, run
    traj = get_trajectory("fig4")
    laws = {"mbc": MBC(model=model), "pid": PID(model=model), "smc": SMC(model=model),
            "smc_paper": SMC(model=model, form="paper")}
    return {name: run(LoopSetup(plant=model, controller=law, trajectory=traj)) for name, law in laws.items()}


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The FMUs built once per test session into a temp folder."""
    from auv_cosim.engine.build import build_all
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out
