"""Shared fixtures: the reference building and its model."""

import numpy as np
import pytest

from building_vibration.config import load_config
from building_vibration.modal import modal_analysis
from building_vibration.parameters import resolve
from building_vibration.structure import assemble


@pytest.fixture(scope="session")
def config():
    return load_config()


@pytest.fixture(scope="session")
def params(config):
    return resolve(config)


@pytest.fixture(scope="session")
def model(params):
    return assemble(params)


@pytest.fixture(scope="session")
def modal(model):
    return modal_analysis(model)


@pytest.fixture
def rng():
    return np.random.default_rng(20261211)
