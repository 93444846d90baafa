# Copyright 2026 building_vibration developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Shared fixtures: the reference building and its model."""

import os
import shutil
import tempfile
from importlib.metadata import entry_points

import numpy as np
import pytest

from building_vibration.config import load_config
from building_vibration.modal import modal_analysis
from building_vibration.parameters import resolve
from building_vibration.structure import assemble

# The package's pytest plugin (its fixtures are used by the integration tests): loaded
# by its pytest11 entry point once installed, from the source tree otherwise.
PLUGIN = "building_vibration.nodes.testing"
if not any(ep.value == PLUGIN for ep in entry_points(group="pytest11")):
    pytest_plugins = [PLUGIN]


def pytest_configure(config):
    """
    The suite's own cache of computed load spectra (unless one is named already).

    Shared by the suite's processes (nodes inherit the environment), never the user's.
    """
    if "BUILDING_VIBRATION_CACHE" not in os.environ:
        config._bv_cache = tempfile.mkdtemp(prefix="building_vibration_cache_")
        os.environ["BUILDING_VIBRATION_CACHE"] = config._bv_cache


def pytest_unconfigure(config):
    folder = getattr(config, "_bv_cache", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
        os.environ.pop("BUILDING_VIBRATION_CACHE", None)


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
