"""Shared fixtures: the default vehicle and its model."""
import numpy as np
import pytest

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
    """In-process fig4 runs of the three controllers with the paper's gains (Gauss-Seidel timing)."""
    from models.control import MBC, PID, SMC
    from models.trajectory import get_trajectory
    from orchestrator.inprocess import LoopSetup, run
    traj = get_trajectory("fig4")
    return {cls.name: run(LoopSetup(plant=model, controller=cls(model=model), trajectory=traj))
            for cls in (MBC, PID, SMC)}


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The six FMUs built once per test session into a temp folder."""
    from orchestrator.build import build_all
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out
