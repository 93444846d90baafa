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

"""Derived quantities of the paper's appendix, soil impedances and the connection rule."""

import math

import numpy as np
import pytest

from building_vibration.config import ConfigError, load_config
from building_vibration.parameters import resolve
from building_vibration.structure import coupling_matrix


def test_appendix_quantities_by_hand(params):
    # Reference: raft 60 x 60 x 4 m, rho 2500; soil 1200 kg/m^3; tower 40 x 40 x 150 m.
    m_f = 2500 * 60 * 60 * 4
    m_s = 835 * 3600 ** (4 / 3)
    h = m_s / (3600 * 1200.0)  # W_S / (A_F gamma_S) with gamma_S = 1200 kp/m^3
    l_f = (m_s / m_f) * (4 + h) / 2 / (1 + m_s / m_f)
    l_s = (4 + h) / 2 - l_f
    j1 = m_f * (16 + 3600) / 12 + m_f * l_f ** 2 + m_s * (h ** 2 + 3600) / 12 + m_s * l_s ** 2
    m2 = 250 * 40 * 40 * 150
    assert params.m_F == pytest.approx(m_f, rel=1e-12)
    assert params.m_S == pytest.approx(m_s, rel=1e-12)
    assert params.h == pytest.approx(h, rel=1e-12)
    assert params.l_F + params.l_S == pytest.approx((4 + h) / 2)
    assert params.m_F * params.l_F == pytest.approx(params.m_S * params.l_S)  # centroid
    assert params.m1 == pytest.approx(m_f + m_s)
    assert params.J1 == pytest.approx(j1, rel=1e-12)
    assert params.m2 == pytest.approx(m2)
    assert params.J2 == pytest.approx(m2 * (40 ** 2 + 150 ** 2) / 12)
    assert params.r_b == pytest.approx(30.6e6 * 9.80665 / 500)


def test_richart_impedances(params):
    g = 30.6e6 * 9.80665 / (2 * 1.35)
    r = math.sqrt(3600 / math.pi)
    r_phi = (60 ** 4 / (3 * math.pi)) ** 0.25
    assert params.G_S == pytest.approx(g)
    assert params.k_EV == pytest.approx(4 * g * r / 0.65)
    assert params.k_EH == pytest.approx(32 * 0.65 * g * r / (7 - 2.8))
    assert params.k_EK == pytest.approx(8 * g * r_phi ** 3 / (3 * 0.65))
    assert params.r_EV == pytest.approx(3.4 * r ** 2 * math.sqrt(1200 * g) / 0.65)
    b_phi = 3 * 0.65 * params.J1 / (8 * 1200 * r_phi ** 5)
    assert params.r_EK == pytest.approx(0.8 * r_phi ** 4 * math.sqrt(1200 * g)
                                        / (0.65 * (1 + b_phi)))


@pytest.mark.parametrize("f_s, zeta", [(0.3, 0.02), (0.5, 0.05), (0.15, 0.01)])
def test_sway_target_gives_exact_fixed_base_mode(f_s, zeta):
    p = resolve(load_config(overrides=[f"connection.sway_frequency={f_s}",
                                       f"connection.sway_damping_ratio={zeta}"]))
    args = dict(soil_vertical=0, soil_horizontal=0, rocking=0, b=p.b, c=p.c)
    k = coupling_matrix(vertical=p.k_V, horizontal=p.k_H, **args)[4:, 4:]
    r = coupling_matrix(vertical=p.r_V, horizontal=p.r_H, **args)[4:, 4:]
    m = np.diag([p.m2, p.J2])
    w2, vec = np.linalg.eig(np.linalg.solve(m, k))
    i = np.argmin(w2)
    assert math.sqrt(w2[i]) / (2 * math.pi) == pytest.approx(f_s, rel=1e-12)
    v = vec[:, i]
    ratio = (v @ r @ v) / (2 * math.sqrt(w2[i]) * (v @ m @ v))
    assert ratio == pytest.approx(zeta, rel=1e-12)
    assert 2 * p.k_H / p.m2 == pytest.approx((4.0 * 2 * math.pi * f_s) ** 2)


def test_direct_models_take_given_values_and_need_all():
    sets = ["soil.model=direct", "soil.k_EV=1e10", "soil.k_EH=2e10", "soil.k_EK=3e13",
            "soil.r_EV=1e8", "soil.r_EH=2e8", "soil.r_EK=3e10",
            "connection.model=direct", "connection.k_V=1e9", "connection.k_H=2e9",
            "connection.r_V=1e7", "connection.r_H=2e7"]
    p = resolve(load_config(overrides=sets))
    assert (p.k_EV, p.k_EK, p.r_EK, p.k_V, p.r_H) == (1e10, 3e13, 3e10, 1e9, 2e7)
    with pytest.raises(ConfigError, match="soil.model = 'direct' needs soil.r_EK"):
        resolve(load_config(overrides=sets[:6]))
    with pytest.raises(ConfigError, match="connection.k_V is given but connection.model"):
        resolve(load_config(overrides=["connection.k_V=1e9"]))
    with pytest.raises(ConfigError, match="soil.k_EV is given but soil.model"):
        resolve(load_config(overrides=["soil.k_EV=1e9"]))
