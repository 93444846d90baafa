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

"""Configuration loading: units, overrides and refusal of bad values."""

import math

import pytest

from building_vibration.config import ConfigError, load_config, parse_override
from building_vibration.units import KILOPOND, UnitError, to_si


def test_technical_units_convert_once_to_si():
    assert to_si("1200 kp/m^3", "specific_weight") == pytest.approx(1200 * 9.80665)
    assert to_si("30.6e6 kp/m^2", "stress") == pytest.approx(30.6e6 * 9.80665)
    assert to_si("2 kp s/m", "damping") == pytest.approx(2 * KILOPOND)
    assert to_si(3, "length") == 3.0
    assert to_si("150 m", "length") == 150.0


def test_reference_soil_is_the_papers_in_si(config):
    assert config["soil"]["unit_weight"] == pytest.approx(1200 * 9.80665)
    assert config["soil"]["E_d"] == pytest.approx(30.6e6 * 9.80665)
    assert config["soil"]["v_S"] == 500.0


def test_override_changes_one_value():
    cfg = load_config(overrides=["building.c=200", "soil.E_d=1e8 Pa"])
    assert cfg["building"]["c"] == 200.0
    assert cfg["soil"]["E_d"] == 1e8


@pytest.mark.parametrize("override, message", [
    ("building.c=-3", "building.c = -3: must be > 0 m (tower height)"),
    ("building.c=0", "building.c = 0: must be > 0 m"),
    ("foundation.rho_1=-2500", "foundation.rho_1 = -2500: must be > 0 kg/m^3"),
    ("foundation.d=.nan", "foundation.d = nan: expected a finite number"),
    ("building.a=nan", "building.a = 'nan': expected a finite number"),
    ("building.b=true", "building.b = True: expected a number in m"),
    ("building.b=[1, 2]", "building.b = [1, 2]: expected a number in m, got list"),
    ("connection.sway_damping_ratio=-0.01",
     "connection.sway_damping_ratio = -0.01: must be in [0, 1)"),
    ("soil.poisson=0.5", "soil.poisson = 0.5: must be in [0, 0.5)"),
    ("soil.E_d=3e7 kp/m^3", "soil.E_d = '3e7 kp/m^3': unit 'kp/m^3' is not a unit of stress"),
    ("building.c=150 furlong", "unit 'furlong' is not a unit of length (allowed: 'm', 'cm'"),
    ("soil.colour=red", "unknown key soil.colour (allowed: unit_weight, E_d"),
    ("roof.height=3", "unknown section 'roof'"),
    ("soil.model=clay", "soil.model = 'clay': one of richart_circular, direct"),
    ("connection.shear_frequency_ratio=1", "must be > 1"),
    ("soil.k_EV=-1e9", "soil.k_EV = '-1e9': must be > 0 N/m (vertical soil spring"),
    ("soil.r_EK=-5", "soil.r_EK = -5: must be >= 0 N m s/rad"),
    ("connection.r_V=-1 kp s/m", "connection.r_V = '-1 kp s/m': must be >= 0 N s/m"),
    ("connection.k_H=0", "connection.k_H = 0: must be > 0 N/m"),
])
def test_bad_values_are_refused_with_key_value_and_range(override, message):
    with pytest.raises(ConfigError) as info:
        load_config(overrides=[override])
    assert message in str(info.value)


def test_missing_required_key_is_named(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text("building: {a: 1, b: 2}\n")
    with pytest.raises(ConfigError, match=r"missing key building.c: tower height"):
        load_config(path)


def test_malformed_override_and_file(tmp_path):
    with pytest.raises(ConfigError, match="expected section.key=value"):
        parse_override("building_c=3")
    bad = tmp_path / "bad.yaml"
    bad.write_text("building: [1, 2\n")
    with pytest.raises(ConfigError, match="is not valid YAML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="cannot read configuration"):
        load_config(tmp_path / "absent.yaml")


def test_unit_error_for_non_number():
    with pytest.raises(UnitError, match="expected '<number> <unit>'"):
        to_si("tall", "length")
    assert math.isclose(to_si("36 km/h", "velocity"), 10.0)
