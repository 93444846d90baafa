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

"""
The numpy linear algebra of the offline commands against scipy, and what it saves.

building_vibration.linalg replaces scipy.linalg / scipy.optimize on the paths of
``simulate`` and ``model`` (their import cost more than the simulation); scipy is the
reference here.  fir.next_fast_length replaces scipy.fft.next_fast_len for the same
reason.  The last tests check, in a fresh interpreter, that those commands no longer
import scipy at all.
"""

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.fft
import scipy.interpolate
import scipy.linalg
import scipy.optimize

from building_vibration.fir import next_fast_length
from building_vibration.linalg import (
    CubicSpline,
    assign,
    expm,
    generalized_eigh,
    solve_lyapunov,
)

REPO = Path(__file__).resolve().parents[1]


def _augmented(model, dt):
    """The first-order-hold matrix integrate.discretise exponentiates."""
    a, bc = model.state_space()
    n, m = bc.shape
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n], big[:n, n:n + m], big[n:n + m, n + m:] = a * dt, bc * dt, np.eye(m)
    return big


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 5e-3, 0.02, 0.1])
def test_expm_of_the_models_discretisation_matches_scipy(model, dt):
    big = _augmented(model, dt)
    ours, ref = expm(big), scipy.linalg.expm(big)
    n = 12
    for rows, cols in ((slice(0, n), slice(0, n)), (slice(0, n), slice(n, n + 6)),
                       (slice(0, n), slice(n + 6, None))):
        block = ref[rows, cols]
        assert np.abs(ours[rows, cols] - block).max() <= 2e-13 * np.abs(block).max()


def test_expm_of_random_and_exact_cases():
    rng = np.random.default_rng(3)
    for size, norm in itertools.product((1, 3, 8, 24), (1e-6, 0.3, 5.0, 60.0, 900.0)):
        a = rng.normal(size=(size, size))
        a *= norm / np.abs(a).sum(axis=0).max()
        # a stable matrix (eigenvalues shifted left) keeps the result's scale near 1
        a -= (np.abs(np.linalg.eigvals(a).real).max() + 0.1) * np.eye(size) * (norm > 1)
        ref = scipy.linalg.expm(a)
        assert np.abs(expm(a) - ref).max() <= 1e-11 * max(np.abs(ref).max(), 1.0), (size,
                                                                                    norm)
    d = np.diag([-3.0, 0.0, 0.5, 2.0])
    assert np.allclose(expm(d), np.diag(np.exp(np.diag(d))), rtol=1e-14, atol=0)
    assert np.allclose(expm(np.zeros((5, 5))), np.eye(5), rtol=0, atol=1e-15)
    rot = np.array([[0.0, -np.pi / 2], [np.pi / 2, 0.0]])  # a quarter turn
    assert np.allclose(expm(rot), [[0.0, -1.0], [1.0, 0.0]], atol=1e-15)
    with pytest.raises(ValueError, match="square"):
        expm(np.ones((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        expm(np.array([[1e308, np.inf], [0.0, 1.0]]))


def test_generalized_eigh_matches_scipy_and_is_mass_orthonormal(model):
    w, x = generalized_eigh(model.K, model.M)
    w_ref = scipy.linalg.eigh(model.K, model.M, eigvals_only=True)
    assert np.allclose(w, w_ref, rtol=1e-12, atol=0)
    assert np.allclose(x.T @ model.M @ x, np.eye(6), atol=1e-12)
    residual = model.K @ x - model.M @ x * w
    assert np.abs(residual).max() <= 1e-10 * np.abs(model.K @ x).max()
    rng = np.random.default_rng(4)
    a = rng.normal(size=(5, 5))
    m = a @ a.T + 5 * np.eye(5)
    k = rng.normal(size=(5, 5))
    k = k + k.T
    assert np.allclose(generalized_eigh(k, m)[0], scipy.linalg.eigh(k, m)[0], rtol=1e-12)


def test_solve_lyapunov_matches_scipy():
    rng = np.random.default_rng(6)
    a = rng.normal(size=(4, 4)) - 3 * np.eye(4)
    q = rng.normal(size=(4, 4))
    q = q @ q.T
    x = solve_lyapunov(a, q)
    assert np.allclose(a @ x + x @ a.T, q, atol=1e-12 * np.abs(q).max())
    assert np.allclose(x, scipy.linalg.solve_continuous_lyapunov(a, q), rtol=1e-11,
                       atol=1e-14)


@pytest.mark.parametrize("rows,cols", [(1, 1), (3, 6), (6, 6), (8, 8), (5, 10), (12, 12),
                                       (6, 1), (7, 3), (11, 9)])
def test_assign_reaches_the_same_total_as_scipy(rows, cols):
    rng = np.random.default_rng(rows * 100 + cols)
    pairs = min(rows, cols)
    for _ in range(5):
        score = rng.random((rows, cols))
        r, c = assign(score)
        ref_r, ref_c = scipy.optimize.linear_sum_assignment(-score)
        assert len(r) == len(c) == pairs and np.array_equal(r, np.sort(r))
        assert len(set(r.tolist())) == len(set(c.tolist())) == pairs
        assert score[r, c].sum() == pytest.approx(score[ref_r, ref_c].sum(), rel=1e-14)
    assert [len(x) for x in assign(np.zeros((0, 4)))] == [0, 0]
    with pytest.raises(ValueError, match="finite"):  # as scipy: no silent choice
        assign(np.array([[1.0, np.nan], [0.5, 0.2]]))


@pytest.mark.parametrize("n", [4, 5, 12, 181])
def test_cubic_spline_is_scipys_not_a_knot_spline(n):
    rng = np.random.default_rng(n)
    x = np.cumsum(rng.uniform(0.05, 1.0, n))
    y = np.column_stack([np.sin(x), rng.normal(size=n), np.exp(-x)])
    ours, ref = CubicSpline(x, y), scipy.interpolate.CubicSpline(x, y)
    at = np.concatenate([x, np.linspace(x[0] - 0.5, x[-1] + 0.5, 997)])
    assert np.abs(ours(at) - ref(at)).max() <= 1e-11 * np.abs(ref(at)).max()
    assert np.allclose(CubicSpline(x, y[:, 0])(at), ref(at)[:, 0], rtol=0, atol=1e-11)
    assert CubicSpline(x, y[:, 1])(x).shape == (n,)
    cubic = 1.0 - 2.0 * x + 0.5 * x ** 3  # reproduced exactly
    assert np.allclose(CubicSpline(x, cubic)(at), 1.0 - 2.0 * at + 0.5 * at ** 3,
                       rtol=1e-12, atol=1e-12 * np.abs(cubic).max())
    with pytest.raises(ValueError, match="4 strictly increasing"):
        CubicSpline(x[:3], y[:3])
    with pytest.raises(ValueError, match="4 strictly increasing"):
        CubicSpline(x[::-1], y)


def test_next_fast_length_is_scipys():
    targets = list(range(1, 3000)) + [10 ** k + j for k in range(4, 9) for j in (-1, 0, 1)]
    assert [next_fast_length(n) for n in targets] == \
        [scipy.fft.next_fast_len(n, real=True) for n in targets]


def _modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys\nprint(' '.join("
                          "sorted(m for m in sys.modules)))"], capture_output=True,
                         text=True, check=True, cwd=REPO)
    return set(out.stdout.split())


def test_simulate_and_model_import_no_scipy(tmp_path):
    source = tmp_path / "in.csv"
    source.write_text("t,W,Mw\n" + "".join(f"{k * 0.01:g},{1e5 * np.sin(k):.6g},0\n"
                                           for k in range(500)))
    code = (f"from building_vibration.cli import main\n"
            f"assert main(['simulate', '--input', {str(source)!r}, '--output', "
            f"{str(tmp_path / 'out.csv')!r}]) == 0\n"
            f"assert main(['model', '--json']) == 0")  # builds the wind's FIR kernel
    loaded = _modules_after(code)
    assert (tmp_path / "out.csv").exists()
    assert sorted(m for m in loaded if m.split(".")[0] in ("scipy", "mcap", "rclpy")) == []


@pytest.mark.parametrize("shape,axis", [((4096,), 0), ((3000, 2), 0), ((2, 2500), 1),
                                        ((1024, 2, 2), 0), ((2048, 40), 0)])
def test_the_generators_ffts_are_the_same_bits_from_numpy_and_scipy(shape, axis,
                                                                     monkeypatch):
    from building_vibration import fir
    x = np.random.default_rng(len(shape)).normal(size=shape)
    n = 2 * shape[axis]
    spec = fir.rfft(x, n=n, axis=axis)
    assert np.array_equal(spec, scipy.fft.rfft(x, n=n, axis=axis))
    assert np.array_equal(fir.irfft(spec, n=n, axis=axis),
                          scipy.fft.irfft(spec, n=n, axis=axis))
    monkeypatch.setattr(fir, "NUMPY_COLUMNS", 10 ** 9)  # numpy for every shape
    assert np.array_equal(fir.rfft(x, n=n, axis=axis), spec)
