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

r"""
Stochastic earthquake ground motion: Clough-Penzien and Kanai-Tajimi filters.

Drift-free real-time filter (docs/excitation.md) with states x = [xg, xg', y, y']:

.. math::
    x_g'' + 2\zeta_g\omega_g x_g' + \omega_g^2 x_g = -e(t) w(t), \qquad
    a_{KT} = -(2\zeta_g\omega_g x_g' + \omega_g^2 x_g) \\
    y'' + 2\zeta_f\omega_f y' + \omega_f^2 y = a_{KT}

with outputs U = y, U' = y', U'' = a_KT - 2 zeta_f omega_f y' - omega_f^2 y, and white
noise of two-sided intensity E[w(t) w(t+tau)] = 2 pi S0 delta(tau).  U'' then has the
Clough-Penzien spectrum S0 |H_KT|^2 |H_CP|^2 and U, U', U'' are exact derivatives of
each other.  ``kanai_tajimi`` uses the same structure with the high-pass placed far
below omega_g (``omega_f`` = 0.02 omega_g, zeta_f = 1/sqrt 2): a Kanai-Tajimi
acceleration over the band of interest whose displacement stays finite (a pure
Kanai-Tajimi displacement has an infinite variance and drifts); the targets below
include that high-pass, so they are exactly what is generated.

Discretisation: exact (Van Loan 1978): x_{k+1} = Phi x_k + q_k, q_k ~ N(0, Q_d), with
the envelope e(t) applied to the noise intensity at the step's midpoint (exact for an
envelope constant over a step).  Stationary runs start from the stationary covariance
(Lyapunov), enveloped runs from rest; after the shaking U returns to 0 by itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.fields import (
    Field,
    Section,
    bounded,
    choice,
    damping_ratio,
    nonnegative,
    optional,
    positive,
    text,
)
from building_vibration.linalg import expm, solve_lyapunov

__all__ = ["FilterParameters", "Envelope", "GroundMotionFilter", "SOIL_PRESETS",
           "ENVELOPES", "MODELS", "state_matrices", "stationary_covariance",
           "acceleration_psd", "output_psd", "unit_acceleration_variance",
           "GROUND_MOTION_FIELDS", "COMPONENTS", "GroundMotionSection"]

MODELS = ("clough_penzien", "kanai_tajimi")
ENVELOPES = ("stationary", "jennings_housner_tsai", "saragoni_hart")
#: omega_g [rad/s], zeta_g, omega_f [rad/s], zeta_f for firm / medium / soft soil
#: (typical Clough-Penzien values, docs/excitation.md).
SOIL_PRESETS = {
    "firm": (15.0, 0.6, 1.5, 0.6),
    "medium": (10.0, 0.4, 1.0, 0.6),
    "soft": (5.0, 0.2, 0.5, 0.6),
}
KT_HIGHPASS_RATIO = 0.02
KT_HIGHPASS_DAMPING = 1.0 / math.sqrt(2.0)

#: the directions a record may drive
COMPONENTS = ("horizontal", "vertical")

#: the ``ground_motion`` section of a configuration (the only home of its defaults)
GROUND_MOTION_FIELDS: dict[str, Field] = {
    "model": choice("ground-motion spectrum: clough_penzien or kanai_tajimi "
                    "(with a far high-pass so displacement stays finite)",
                    MODELS, "clough_penzien"),
    "soil": choice("filter preset: firm (15 rad/s, 0.6), medium (10, 0.4) or soft "
                   "(5, 0.2)", tuple(SOIL_PRESETS), "medium"),
    "omega_g": optional("angular_frequency", "ground filter frequency (overrides "
                        "the preset)"),
    "zeta_g": optional("dimensionless", "ground filter damping (overrides the "
                       "preset)", damping_ratio),
    "omega_f": optional("angular_frequency", "Clough-Penzien high-pass frequency "
                        "(overrides the preset)"),
    "zeta_f": optional("dimensionless", "Clough-Penzien high-pass damping "
                       "(overrides the preset)", damping_ratio),
    "pga": optional("acceleration", "target peak horizontal ground acceleration "
                    "= peak_factor x RMS of the stationary acceleration",
                    default=1.0),
    "s0": optional("psd_acceleration", "two-sided white-noise intensity S0 of the "
                   "horizontal motion (instead of pga)"),
    "peak_factor": optional("dimensionless", "peak / RMS ratio used with pga",
                            positive, 3.0),
    "vertical_ratio": optional("dimensionless", "vertical / horizontal amplitude "
                               "ratio", nonnegative, 2.0 / 3.0),
    "envelope": choice("modulating function: stationary, jennings_housner_tsai or "
                       "saragoni_hart", ENVELOPES, "stationary"),
    "start": optional("time", "onset of the shaking", nonnegative, 0.0),
    "rise": optional("time", "Jennings-Housner-Tsai rise time t1", default=2.0),
    "plateau_end": optional("time", "Jennings-Housner-Tsai end of strong motion t2",
                            default=12.0),
    "decay": optional("frequency", "Jennings-Housner-Tsai decay rate c [1/s]",
                      default=0.3),
    "sh_b": optional("dimensionless", "Saragoni-Hart exponent b", positive, 2.0),
    "sh_c": optional("frequency", "Saragoni-Hart decay rate c [1/s]", default=0.25),
    "record": Field("text", "recorded accelerogram (.AT2 in g, or .csv of time [s], "
                    "acceleration [m/s^2]) used instead of the stochastic model",
                    text, required=False),
    "record_component": choice("direction the record drives", COMPONENTS,
                               "horizontal"),
    "record_scale": optional("dimensionless", "factor on the record", positive, 1.0),
}
# physically sensible (least, greatest) SI values of the ground_motion keys
GROUND_MOTION_FIELDS = bounded(GROUND_MOTION_FIELDS, {
    "omega_g": (0.1, 200.0), "omega_f": (0.01, 100.0), "pga": (0.0001, 50.0),
    "s0": (1e-12, 10.0), "peak_factor": (1.0, 10.0), "vertical_ratio": (None, 2.0),
    "start": (None, 1000000.0), "rise": (0.01, 600.0), "plateau_end": (0.01, 3600.0),
    "decay": (0.001, 100.0), "sh_b": (0.1, 20.0), "sh_c": (0.001, 100.0),
    "record_scale": (0.001, 100.0)
})


@dataclass(frozen=True)
class GroundMotionSection(Section):
    """The validated ``ground_motion`` section (SI; keys: ``GROUND_MOTION_FIELDS``)."""

    model: str
    soil: str
    omega_g: float | None
    zeta_g: float | None
    omega_f: float | None
    zeta_f: float | None
    pga: float
    s0: float | None
    peak_factor: float
    vertical_ratio: float
    envelope: str
    start: float
    rise: float
    plateau_end: float
    decay: float
    sh_b: float
    sh_c: float
    record: str | None
    record_component: str
    record_scale: float


@dataclass(frozen=True)
class FilterParameters:
    """
    Filter of one ground-motion component.

    Attributes
    ----------
    omega_g, zeta_g : float
        Ground filter frequency [rad/s] and damping [-].
    omega_f, zeta_f : float
        High-pass (Clough-Penzien) filter frequency [rad/s] and damping [-].
    s0 : float
        Two-sided white-noise intensity S0 [m^2/s^3].
    """

    omega_g: float
    zeta_g: float
    omega_f: float
    zeta_f: float
    s0: float


@dataclass(frozen=True)
class Envelope:
    """
    Modulating function e(t) of the noise.

    Attributes
    ----------
    kind : str
        "stationary", "jennings_housner_tsai" or "saragoni_hart".
    start : float
        Onset time [s].
    rise, plateau_end, decay : float
        Jennings-Housner-Tsai (1969): (t'/rise)^2 for t' < rise, 1 until plateau_end,
        exp(-decay (t' - plateau_end)) after, with t' = t - start [s, s, 1/s].
    sh_b, sh_c : float
        Saragoni-Hart (1974): a t'^b exp(-c t'), a set so the peak is 1 [-, 1/s].
    """

    kind: str = GROUND_MOTION_FIELDS["envelope"].default
    start: float = GROUND_MOTION_FIELDS["start"].default
    rise: float = GROUND_MOTION_FIELDS["rise"].default
    plateau_end: float = GROUND_MOTION_FIELDS["plateau_end"].default
    decay: float = GROUND_MOTION_FIELDS["decay"].default
    sh_b: float = GROUND_MOTION_FIELDS["sh_b"].default
    sh_c: float = GROUND_MOTION_FIELDS["sh_c"].default

    def __call__(self, t: ArrayLike) -> NDArray[np.float64]:
        """e(t) [-] at times t [s]."""
        t = np.asarray(t, float)
        if self.kind == "stationary":
            return np.ones_like(t)
        tp = t - self.start
        out = np.zeros_like(t)
        on = tp > 0
        if self.kind == "jennings_housner_tsai":
            x = tp[on]
            out[on] = np.where(x < self.rise, (x / self.rise) ** 2,
                               np.where(x < self.plateau_end, 1.0,
                                        np.exp(-self.decay * (x - self.plateau_end))))
            return out
        b, c = self.sh_b, self.sh_c
        peak = (b / c) ** b * math.exp(-b)
        out[on] = tp[on] ** b * np.exp(-c * tp[on]) / peak
        return out

    def end_of_shaking(self, level: float = 1e-4) -> float:
        """Time after which e(t) < level [s] (inf for a stationary envelope)."""
        if self.kind == "stationary":
            return math.inf
        if self.kind == "jennings_housner_tsai":
            return self.start + self.plateau_end - math.log(level) / self.decay
        t = np.linspace(0.0, 200.0 * self.sh_b / self.sh_c, 200001)
        e = self(t + self.start)
        return self.start + float(t[np.nonzero(e >= level)[0][-1]])


def state_matrices(f: FilterParameters) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                  NDArray[np.float64]]:
    """(A, G, C) of x' = A x + G e w, [U, U', U''] = C x."""
    wg, zg, wf, zf = f.omega_g, f.zeta_g, f.omega_f, f.zeta_f
    a = np.zeros((4, 4))
    a[0, 1] = 1.0
    a[1] = [-wg ** 2, -2 * zg * wg, 0.0, 0.0]  # xg'' = a_KT - e w
    a[2, 3] = 1.0
    a[3] = [-wg ** 2, -2 * zg * wg, -wf ** 2, -2 * zf * wf]  # y'' = a_KT - ...
    g = np.array([0.0, -1.0, 0.0, 0.0])
    c = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], a[3]])
    return a, g, c


def stationary_covariance(f: FilterParameters) -> NDArray[np.float64]:
    """Stationary state covariance P: A P + P A^T + 2 pi S0 G G^T = 0 (4 x 4)."""
    a, g, _ = state_matrices(f)
    return solve_lyapunov(a, -2 * np.pi * f.s0 * np.outer(g, g))


def unit_acceleration_variance(f: FilterParameters) -> float:
    """Stationary variance of U'' per unit S0 [m^2/s^4 per m^2/s^3]."""
    unit = FilterParameters(f.omega_g, f.zeta_g, f.omega_f, f.zeta_f, 1.0)
    _, _, c = state_matrices(unit)
    return float(c[2] @ stationary_covariance(unit) @ c[2])


def acceleration_psd(f: FilterParameters, n: ArrayLike) -> NDArray[np.float64]:
    """
    One-sided PSD of U'' per Hz, G(n) = 4 pi S(omega) [m^2/s^4/Hz].

    S(omega) = S0 (1 + 4 zg^2 r^2) / ((1 - r^2)^2 + 4 zg^2 r^2)
               * rf^4 / ((1 - rf^2)^2 + 4 zf^2 rf^2), r = omega/omega_g, rf = omega/omega_f.
    """
    w = 2 * np.pi * np.asarray(n, float)
    r2 = (w / f.omega_g) ** 2
    rf2 = (w / f.omega_f) ** 2
    kt = (1 + 4 * f.zeta_g ** 2 * r2) / ((1 - r2) ** 2 + 4 * f.zeta_g ** 2 * r2)
    cp = rf2 ** 2 / ((1 - rf2) ** 2 + 4 * f.zeta_f ** 2 * rf2)
    return 4 * np.pi * f.s0 * kt * cp


def output_psd(f: FilterParameters, n: ArrayLike, order: int) -> NDArray[np.float64]:
    """One-sided PSD per Hz of U (order 0), U' (1) or U'' (2)."""
    n = np.asarray(n, float)
    w2 = (2 * np.pi * n) ** 2
    acc = acceleration_psd(f, n)
    if order == 2:
        return acc
    with np.errstate(divide="ignore", invalid="ignore"):
        # |H_CP|^2 ~ w^4 near 0, so the displacement PSD has a finite limit there.
        out = np.where(w2 > 0, acc / w2 ** (2 - order), 0.0)
    if order == 0 and n.size and n.flat[0] == 0:
        out = np.asarray(out)
        out[n == 0] = 4 * np.pi * f.s0 / f.omega_f ** 4
    return out


class GroundMotionFilter:
    """
    Stream of one ground-motion component [U, U', U''] [m, m/s, m/s^2].

    Parameters
    ----------
    params : FilterParameters
    envelope : Envelope
    rate : float
        Sample rate [Hz].
    rng : numpy.random.Generator
    """

    def __init__(self, params: FilterParameters, envelope: Envelope, rate: float,
                 rng: np.random.Generator) -> None:
        # the rate is checked where it enters (configuration, CLI, node, Excitation)
        self.params, self.envelope, self.rate, self._rng = params, envelope, float(rate), rng
        dt = 1.0 / self.rate
        a, g, self._c = state_matrices(params)
        # Van Loan: expm([[-A, G q G^T], [0, A^T]] dt) = [[., Phi^-1 Q_d], [0, Phi^T]].
        q = 2 * np.pi * params.s0 * np.outer(g, g)
        big = np.zeros((8, 8))
        big[:4, :4], big[:4, 4:], big[4:, 4:] = -a * dt, q * dt, a.T * dt
        e = expm(big)
        self._phi = e[4:, 4:].T
        qd = self._phi @ e[:4, 4:]
        qd = 0.5 * (qd + qd.T)
        self._chol = _psd_factor(qd)
        if envelope.kind == "stationary":
            self._x = _psd_factor(stationary_covariance(params)) @ rng.standard_normal(4)
        else:
            self._x = np.zeros(4)
        self._k = 0
        self._origin = 0  # sample at which the envelope's time starts
        self._gain = 1.0
        self.discrete_noise_covariance = qd

    def trigger(self) -> None:
        """
        Start the shaking now: the envelope's time origin moves to the next sample.

        The state is not reset, so the motion builds up from wherever it is (from rest
        after :meth:`silence` and the decay); a stationary envelope simply switches the
        noise on.
        """
        self._origin = self._k
        self._gain = 1.0

    def silence(self, *, at_rest: bool = False) -> None:
        """
        Stop feeding noise from the next sample; the motion decays to rest by itself.

        With ``at_rest`` the state is also set to rest (for a motion that has not
        started yet).
        """
        self._gain = 0.0
        if at_rest:
            self._x = np.zeros(4)

    @property
    def transition(self) -> NDArray[np.float64]:
        """Phi = expm(A dt) (4 x 4)."""
        return self._phi

    def next_block(self, n: int) -> NDArray[np.float64]:
        """Return the next n samples of [U, U', U''], shape (n, 3)."""
        n = int(n)
        noise = self._rng.standard_normal((n, 4)) @ self._chol.T
        t_mid = (self._k - self._origin + np.arange(n) + 0.5) / self.rate
        noise *= self._gain * self.envelope(t_mid)[:, None]
        if self._gain == 0.0 and not self._x.any():
            # silent and at rest (the earthquake off): the motion stays zero.  The
            # noise is drawn all the same, so the stream is the same whether or not
            # this shortcut is taken (3 us a sample per filter in the loop below).
            self._k += n
            return np.zeros((n, 3))
        states = np.empty((n, 4))
        x = self._x
        phi = self._phi
        for k in range(n):
            states[k] = x
            x = phi @ x + noise[k]
        self._x = x
        self._k += n
        return states @ self._c.T


def _psd_factor(cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """A factor F with F F^T = cov for a positive semi-definite covariance."""
    lam, vec = np.linalg.eigh(cov)
    return vec * np.sqrt(np.clip(lam, 0.0, None))
