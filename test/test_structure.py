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

from building_vibration.structure import assemble, reaction_model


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


def test_state_effort_is_the_spring_and_dashpot_force_on_each_body(params, model):
    """
    Effort: soil reactions on the foundation, connection forces on the tower.

    With the accelerations of the equations of motion each body obeys Newton's second
    law with these forces (written out from the free-body diagrams, not from K and R).
    """
    p = params
    half = p.c / 2  # lever from s2 down to the connection [m]
    rng = np.random.default_rng(3)
    q, v = rng.normal(size=(50, 6)) * 1e-3, rng.normal(size=(50, 6)) * 1e-3
    u = rng.normal(size=(50, 6)) * np.array([1e-2, 1e-2, 1e-2, 1e-2, 1e6, 1e8])
    acc = np.linalg.solve(model.M, (u @ model.B.T - v @ model.R.T - q @ model.K.T).T).T
    f = reaction_model(p).forces(q, v, u)
    z1, y1, f1, z2, y2, f2 = q.T
    dz1, dy1, df1, dz2, dy2, df2 = v.T
    # the connection: two vertical springs at +-b/2, horizontal springs between the
    # foundation's centre of gravity and the tower's base c/2 below s2
    vertical = -2 * (p.k_V * (z2 - z1) + p.r_V * (dz2 - dz1))
    shear = -2 * (p.k_H * (y2 - half * f2 - y1) + p.r_H * (dy2 - half * df2 - dy1))
    rocking = -p.b ** 2 / 2 * (p.k_V * (f2 - f1) + p.r_V * (df2 - df1))
    moment = rocking - half * shear  # the shear acts c/2 below s2
    np.testing.assert_allclose(f[:, 3], vertical, rtol=1e-12)
    np.testing.assert_allclose(f[:, 4], shear, rtol=1e-12)
    np.testing.assert_allclose(f[:, 5], moment, rtol=1e-12)
    np.testing.assert_allclose(p.m2 * acc[:, 3], f[:, 3], rtol=1e-9)
    np.testing.assert_allclose(p.m2 * acc[:, 4], f[:, 4] + u[:, 4], rtol=1e-9)
    np.testing.assert_allclose(p.J2 * acc[:, 5], f[:, 5] + u[:, 5], rtol=1e-9)
    # the soil under the foundation, driven by the ground's displacement and velocity
    np.testing.assert_allclose(f[:, 0], -(p.k_EV * (z1 - u[:, 0]) + p.r_EV * (dz1 - u[:, 1])),
                               rtol=1e-12)
    np.testing.assert_allclose(f[:, 1], -(p.k_EH * (y1 - u[:, 2]) + p.r_EH * (dy1 - u[:, 3])),
                               rtol=1e-12)
    np.testing.assert_allclose(f[:, 2], -(p.k_EK * f1 + p.r_EK * df1), rtol=1e-12)
    # the foundation carries its soil reaction and the opposite of the connection's
    np.testing.assert_allclose(p.m1 * acc[:, 0], f[:, 0] - f[:, 3], rtol=1e-9)
    np.testing.assert_allclose(p.m1 * acc[:, 1], f[:, 1] - f[:, 4], rtol=1e-9)
    np.testing.assert_allclose(p.J1 * acc[:, 2], f[:, 2] - rocking, rtol=1e-9)
