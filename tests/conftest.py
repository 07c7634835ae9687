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
