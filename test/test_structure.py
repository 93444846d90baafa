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

"""M, R, K, B: structure, definiteness and the paper's second (Lagrange) derivation."""

import numpy as np
import pytest
import sympy as sp

from building_vibration.structure import assemble


def test_matrices_are_symmetric_and_definite(model):
    for name in ("M", "R", "K"):
        mat = getattr(model, name)
        np.testing.assert_allclose(mat, mat.T, rtol=0, atol=0, err_msg=name)
    assert np.all(np.linalg.eigvalsh(model.M) > 0)
    assert np.all(np.linalg.eigvalsh(model.K) > 0)
    assert np.all(np.linalg.eigvalsh(model.R) > -1e-9 * np.abs(model.R).max())


def test_input_matrix_pattern(model, params):
    expected = np.zeros((6, 6))
    expected[0, :2] = params.k_EV, params.r_EV
    expected[1, 2:4] = params.k_EH, params.r_EH
    expected[4, 4] = expected[5, 5] = 1.0
    np.testing.assert_array_equal(model.B, expected)


def _lagrange_matrices():
    """Derive M, R, K, B symbolically from T, U and the Rayleigh function (docs/model.md)."""
    t = sp.symbols("t")
    m1, j1, m2, j2, b, c = sp.symbols("m1 J1 m2 J2 b c", positive=True)
    kev, keh, kek, kv, kh = sp.symbols("k_EV k_EH k_EK k_V k_H", positive=True)
    rev, reh, rek, rv, rh = sp.symbols("r_EV r_EH r_EK r_V r_H", positive=True)
    names = ["z1", "y1", "phi1", "z2", "y2", "phi2"]
    q = [sp.Function(n)(t) for n in names]
    uz, uy, w, mw = (sp.Function(n)(t) for n in ("Uz", "Uy", "W", "Mw"))
    z1, y1, p1, z2, y2, p2 = q
    d = sp.diff

    def kinematics(s):
        """Connection-point coordinates of docs/model.md, for positions (s=0) or velocities."""
        z1_, y1_, p1_, z2_, y2_, p2_ = [d(x, t, s) if s else x for x in q]
        return dict(zC=z2_ + b / 2 * p2_, zD=z2_ - b / 2 * p2_, yC=y2_ - c / 2 * p2_,
                    yD=y2_ - c / 2 * p2_, zE=z1_ + b / 2 * p1_, zF=z1_ - b / 2 * p1_,
                    yE=y1_, yF=y1_)

    def quadratic(kin, k_ev, k_eh, k_ek, k_v, k_h, gz, gy, z1_, y1_, p1_):
        return (k_ev * (z1_ - gz) ** 2 + k_eh * (y1_ - gy) ** 2 + k_ek * p1_ ** 2
                + k_v * (kin["zE"] - kin["zC"]) ** 2 + k_v * (kin["zF"] - kin["zD"]) ** 2
                + k_h * (kin["yE"] - kin["yC"]) ** 2 + k_h * (kin["yF"] - kin["yD"]) ** 2) / 2

    tk = (m1 * d(z1, t) ** 2 + m1 * d(y1, t) ** 2 + j1 * d(p1, t) ** 2
          + m2 * d(z2, t) ** 2 + m2 * d(y2, t) ** 2 + j2 * d(p2, t) ** 2) / 2
    pot = quadratic(kinematics(0), kev, keh, kek, kv, kh, uz, uy, z1, y1, p1)
    ray = quadratic(kinematics(1), rev, reh, rek, rv, rh, d(uz, t), d(uy, t),
                    d(z1, t), d(y1, t), d(p1, t))
    forces = [0, 0, 0, 0, w, mw]
    lag = tk - pot
    eqs = [d(sp.diff(lag, d(qi, t)), t) - sp.diff(lag, qi) + sp.diff(ray, d(qi, t)) - f
           for qi, f in zip(q, forces)]
    # Replace functions by plain symbols, then read off the (linear) coefficients.
    acc = sp.symbols("a0:6")
    vel = sp.symbols("v0:6")
    pos = sp.symbols("x0:6")
    ins = sp.symbols("uz duz uy duy w mw")
    subs = {}
    for i, qi in enumerate(q):
        subs[d(qi, t, 2)] = acc[i]
        subs[d(qi, t)] = vel[i]
    subs.update({d(uz, t): ins[1], d(uy, t): ins[3]})
    eqs = [e.subs(subs) for e in eqs]
    subs2 = {qi: pos[i] for i, qi in enumerate(q)}
    subs2.update({uz: ins[0], uy: ins[2], w: ins[4], mw: ins[5]})
    eqs = [sp.expand(e.subs(subs2)) for e in eqs]
    mat = {key: sp.Matrix(eqs).jacobian(list(v)) for key, v in
           (("M", acc), ("R", vel), ("K", pos), ("B", ins))}
    mat["B"] = -mat["B"]
    # Every equation is linear: nothing is left once the matrix terms are removed.
    residual = sp.Matrix(eqs) - (mat["M"] * sp.Matrix(acc) + mat["R"] * sp.Matrix(vel)
                                 + mat["K"] * sp.Matrix(pos) - mat["B"] * sp.Matrix(ins))
    assert sp.simplify(residual) == sp.zeros(6, 1)
    symbols = dict(m1=m1, J1=j1, m2=m2, J2=j2, b=b, c=c, k_EV=kev, k_EH=keh, k_EK=kek,
                   k_V=kv, k_H=kh, r_EV=rev, r_EH=reh, r_EK=rek, r_V=rv, r_H=rh)
    return mat, symbols


@pytest.fixture(scope="module")
def lagrange():
    return _lagrange_matrices()


def test_lagrange_derivation_reproduces_the_coded_matrices(lagrange, params, rng):
    mat, symbols = lagrange
    # Random positive parameter values, so that no term can hide behind a coincidence.
    values = {name: float(rng.uniform(0.5, 3.0)) * (10.0 ** rng.integers(0, 6))
              for name in symbols}
    p = params.replace(**values)
    coded = assemble(p)
    numeric = {sym: values[name] for name, sym in symbols.items()}
    for key in ("M", "R", "K", "B"):
        derived = np.array(mat[key].subs(numeric), dtype=float)
        np.testing.assert_allclose(getattr(coded, key), derived, rtol=1e-13, atol=0,
                                   err_msg=key)


def test_lagrange_stiffness_term_by_term(lagrange):
    mat, s = lagrange
    k = mat["K"]
    assert sp.simplify(k[1, 5] - s["c"] * s["k_H"]) == 0
    assert sp.simplify(k[2, 5] + s["b"] ** 2 / 2 * s["k_V"]) == 0
    assert sp.simplify(k[5, 5] - (s["c"] ** 2 / 2 * s["k_H"] + s["b"] ** 2 / 2 * s["k_V"])) == 0
    assert sp.simplify(mat["R"][4, 5] + s["c"] * s["r_H"]) == 0
