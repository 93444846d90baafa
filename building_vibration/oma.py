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
Operational modal analysis from the sensor stream: covariance-driven SSI, fed live.

The channels are what a monitoring system has: the two virtual IMUs' along-wind and
vertical specific forces and their rocking rates (:data:`SENSOR_CHANNELS`), never the
model's hidden states.  The method (docs/identification.md):

1. :class:`CovarianceAccumulator` adds every sample to the output covariances
   R_k = E[y_{t+k} y_t^T] at the lags k = 0, s, 2s, ... (s the lag step, so that the
   identification sees the record at rate / s) - O(channels^2 x lags) per sample, no
   record kept.  Sums are kept per segment of the record, so that the covariances of
   the record without one group of segments are at hand for the uncertainty.
2. :func:`ssi_poles`: the block Hankel matrix of R_1 .. R_{2i-1} (channels scaled to
   unit variance) factors as observability x controllability; for each model order n
   its n leading singular vectors give C and A (shift invariance) and the poles
   lambda = ln(mu) / (s dt).  Frequency |lambda| / 2 pi, damping -Re(lambda) / |lambda|:
   the same definitions as :func:`building_vibration.modal.complex_modes`.
3. :func:`identify`: a pole is stable when the next lower order has one within the
   frequency, damping and MAC tolerances (:class:`Stabilisation`); stable poles
   gathered over the orders (frequency within 2 %, MAC > 0.9) and found at enough
   orders are physical.  The standard deviation of each identified frequency and
   damping ratio is the delete-one-group jackknife over contiguous groups of segments.
4. :func:`reference_modes` and :func:`match`: the model's exact complex modes in sensor
   space, how much of the sensor response the excitation gives each mode, and a
   one-to-one matching that reports each mode identified, or not identified with the
   reason (not excited, record too short, too heavily damped, too little excited,
   no stable pole).

Nothing here imports ROS; the monitor node and ``building-vibration identify`` use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from building_vibration.linalg import assign
from building_vibration.sensors import SENSORS, sensor_records
from building_vibration.structure import StructuralModel
from building_vibration.units import STANDARD_GRAVITY

__all__ = ["SENSOR_CHANNELS", "CHANNEL_UNITS", "CovarianceAccumulator", "Stabilisation",
           "IdentifiedPole", "ReferenceMode", "ModeResult", "Identification",
           "sensor_matrix", "significant_channels", "channels_from_outputs",
           "channels_from_imu", "batch_covariances", "ssi_poles", "identify",
           "reference_modes", "match", "mac", "OperationalModalAnalysis", "update_from",
           "identify_record"]

#: the identification's channels: both IMUs' along-wind (y) and vertical (z) specific
#: force [m/s^2] and rate about x [rad/s], in the sensor frame
SENSOR_CHANNELS = ("roof_accel_y", "roof_accel_z", "roof_rate_x",
                   "foundation_accel_y", "foundation_accel_z", "foundation_rate_x")
CHANNEL_UNITS = ("m/s^2", "m/s^2", "rad/s", "m/s^2", "m/s^2", "rad/s")
_SENSOR_ORDER = ("roof", "foundation")
#: a physical pole's estimate is the mean over its lowest this many stable orders
#: (higher orders fit the noise too: their poles scatter more, measured)
ORDERS_AVERAGED = 6
#: a channel whose standard deviation is below this fraction of the largest channel of
#: the same unit is left out of the identification [-]
SIGNIFICANT = 1e-3


def significant_channels(std: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Channels (of :data:`SENSOR_CHANNELS`) worth identifying from, by their std."""
    units = np.array(CHANNEL_UNITS[:len(std)])
    return np.array([std[i] > SIGNIFICANT * std[units == units[i]].max() and std[i] > 0
                     for i in range(len(std))])


def sensor_matrix(c: float) -> NDArray[np.float64]:
    """
    The channels' linearisation about rest: channels = S @ [q, q', q''] + (0, g, 0, ...).

    Parameters
    ----------
    c : float
        Tower height [m] (the roof sensor is c/2 above the tower's centre of gravity).

    Returns
    -------
    (6, 18) ndarray
        f_y = a_y - g phi (the tilt reads gravity), f_z - g = a_z, omega_x = -phi' for
        the roof and the foundation sensor (:mod:`building_vibration.sensors`).
    """
    s = np.zeros((6, 18))
    for k, sensor in enumerate(_SENSOR_ORDER):
        body, lever = SENSORS[sensor]
        z, y, phi = 3 * body, 3 * body + 1, 3 * body + 2
        s[3 * k, 12 + y] = 1.0
        s[3 * k, 12 + phi] = lever * c
        s[3 * k, phi] = -STANDARD_GRAVITY
        s[3 * k + 1, 12 + z] = 1.0
        s[3 * k + 2, 6 + phi] = -1.0
    return s


def channels_from_outputs(y: NDArray[np.float64], c: float) -> NDArray[np.float64]:
    """The sensor channels (N, 6) of model outputs [q, q', q''] (N, 18): the IMU readings."""
    columns = []
    for sensor in _SENSOR_ORDER:
        accel, gyro, _ = sensor_records(np.asarray(y, dtype=float), c, sensor)
        columns += [accel[:, 1], accel[:, 2], gyro[:, 0]]
    return np.column_stack(columns)


def channels_from_imu(roof_accel: NDArray[np.float64], roof_gyro: NDArray[np.float64],
                      foundation_accel: NDArray[np.float64],
                      foundation_gyro: NDArray[np.float64]) -> NDArray[np.float64]:
    """The sensor channels (N, 6) of the two IMUs' linear accelerations and rates (N, 3)."""
    return np.column_stack([roof_accel[:, 1], roof_accel[:, 2], roof_gyro[:, 0],
                            foundation_accel[:, 1], foundation_accel[:, 2],
                            foundation_gyro[:, 0]])


@dataclass
class _Sums:
    """Sums of one segment: lagged products, pair counts, samples and their sum."""

    products: NDArray[np.float64]   # (lags + 1, l, l): sum of y_t y_{t-k s}^T
    pairs: NDArray[np.int64]        # (lags + 1,)
    total: NDArray[np.float64]      # (l,)
    samples: int = 0

    @classmethod
    def zeros(cls, lags: int, channels: int) -> "_Sums":
        return cls(np.zeros((lags + 1, channels, channels)), np.zeros(lags + 1, np.int64),
                   np.zeros(channels))

    def __iadd__(self, other: "_Sums") -> "_Sums":
        self.products += other.products
        self.pairs += other.pairs
        self.total += other.total
        self.samples += other.samples
        return self


def _total(parts: list[_Sums]) -> _Sums:
    total = _Sums.zeros(len(parts[0].pairs) - 1, len(parts[0].total))
    for p in parts:
        total += p
    return total


def _covariances(sums: _Sums) -> NDArray[np.float64]:
    """R_k = sum / pairs - mean mean^T of offset-removed samples."""
    if sums.samples == 0 or np.any(sums.pairs == 0):
        raise ValueError("not enough samples for the covariances at every lag")
    mean = sums.total / sums.samples
    return sums.products / sums.pairs[:, None, None] - np.outer(mean, mean)[None]


class CovarianceAccumulator:
    """
    Output covariances at lags 0, s, ..., L s, accumulated sample by sample.

    Parameters
    ----------
    channels : int
        Number of channels l.
    lags : int
        Largest lag L in lag steps.
    lag_step : int
        s: the covariances are those of the record seen at rate / s.
    segment_samples : int
        Samples per segment; each segment keeps its own sums (for the uncertainty).
    offset : (l,) array, optional
        Removed from every sample before the products (rounding: a specific force
        carries g); default the mean of the first block added.

    Notes
    -----
    A pair of samples is counted once, in the segment of its later sample; a gap in
    the record (:meth:`restart`) leaves out the pairs that would span it.
    """

    def __init__(self, channels: int, lags: int, lag_step: int = 1,
                 segment_samples: int = 6000, offset: NDArray[np.float64] | None = None
                 ) -> None:
        if channels < 1 or lags < 1 or lag_step < 1 or segment_samples < 1:
            raise ValueError("channels, lags, lag_step and segment_samples must be >= 1")
        self.channels, self.lags, self.lag_step = int(channels), int(lags), int(lag_step)
        self.segment_samples = int(segment_samples)
        self.offset = None if offset is None else np.asarray(offset, dtype=float)
        self.segments: list[_Sums] = []
        self._current = _Sums.zeros(self.lags, self.channels)
        self._history = np.zeros((0, self.channels))

    @property
    def samples(self) -> int:
        """Samples added so far."""
        return sum(s.samples for s in self.segments) + self._current.samples

    def restart(self) -> None:
        """A gap in the record: no pair spans it."""
        self._history = np.zeros((0, self.channels))

    def add(self, block: NDArray[np.float64]) -> None:
        """Add consecutive samples (n, channels); a non-finite sample is refused."""
        y = np.asarray(block, dtype=float)
        if y.ndim != 2 or y.shape[1] != self.channels:
            raise ValueError(f"samples of shape {y.shape}; expected (n, {self.channels})")
        if not np.all(np.isfinite(y)):
            raise ValueError("a sample is not finite (NaN or infinity)")
        if len(y) == 0:
            return
        if self.offset is None:
            self.offset = y.mean(axis=0)
        y = y - self.offset
        while len(y):
            take = min(len(y), self.segment_samples - self._current.samples)
            self._accumulate(y[:take])
            y = y[take:]
            if self._current.samples == self.segment_samples:
                self.segments.append(self._current)
                self._current = _Sums.zeros(self.lags, self.channels)

    def _accumulate(self, y: NDArray[np.float64]) -> None:
        ext = np.vstack([self._history, y]) if len(self._history) else y
        h, n = len(self._history), len(y)
        cur = self._current
        for k in range(self.lags + 1):
            d = k * self.lag_step
            start = max(h, d)
            if start >= h + n:
                break
            cur.products[k] += ext[start:h + n].T @ ext[start - d:h + n - d]
            cur.pairs[k] += h + n - start
        cur.total += y.sum(axis=0)
        cur.samples += n
        keep = self.lags * self.lag_step
        self._history = ext[-keep:].copy()

    def groups(self, count: int) -> list[_Sums]:
        """The segments (and the one in progress) in up to ``count`` contiguous groups."""
        parts = self.segments + ([self._current] if self._current.samples else [])
        if not parts:
            return [_Sums.zeros(self.lags, self.channels)]
        groups = []
        for idx in np.array_split(np.arange(len(parts)), min(count, len(parts))):
            g = _Sums.zeros(self.lags, self.channels)
            for i in idx:
                g += parts[i]
            groups.append(g)
        return groups

    def covariances(self) -> NDArray[np.float64]:
        """(L + 1, l, l) covariances R_{k s} of the whole record so far."""
        return _covariances(_total(self.groups(1)))


def batch_covariances(y: NDArray[np.float64], lags: int, lag_step: int,
                      offset: NDArray[np.float64]) -> NDArray[np.float64]:
    """The covariances of a whole record at once (the reference for the accumulator)."""
    y = np.asarray(y, dtype=float) - offset
    mean = y.mean(axis=0)
    out = np.empty((lags + 1, y.shape[1], y.shape[1]))
    for k in range(lags + 1):
        d = k * lag_step
        out[k] = y[d:].T @ y[:len(y) - d] / (len(y) - d) - np.outer(mean, mean)
    return out


def mac(a: NDArray[np.complex128], b: NDArray[np.complex128]) -> float:
    """Modal assurance criterion |a^H b|^2 / (|a|^2 |b|^2) of two (complex) shapes [-]."""
    den = float(np.vdot(a, a).real * np.vdot(b, b).real)
    return float(abs(np.vdot(a, b)) ** 2 / den) if den > 0 else 0.0


@dataclass(frozen=True)
class _OrderPoles:
    order: int
    eigenvalues: NDArray[np.complex128]   # continuous-time lambda, Im > 0
    shapes: NDArray[np.complex128]        # (l, poles), in the scaled channels


def _hankel(cov: NDArray[np.float64], block_rows: int) -> NDArray[np.float64]:
    """Block Hankel matrix H[p, q] = R_{p+q+1} (p, q < i)."""
    ch = cov.shape[1]
    h = np.empty((block_rows * ch, block_rows * ch))
    for p in range(block_rows):
        for q in range(block_rows):
            h[p * ch:(p + 1) * ch, q * ch:(q + 1) * ch] = cov[p + q + 1]
    return h


def ssi_poles(cov: NDArray[np.float64], dt: float, block_rows: int, orders: list[int]
              ) -> list[_OrderPoles]:
    """
    Poles of SSI-cov at each model order.

    Parameters
    ----------
    cov : (>= 2 i, l, l) ndarray
        R_0 .. R_{2i-1} at the identification's sample step (channels already scaled).
    dt : float
        The step between lags [s].
    block_rows : int
        i: the Hankel matrix has i block rows and columns.
    orders : list of int
        Model orders n (each at most i l).

    Returns
    -------
    list of _OrderPoles
        The oscillatory poles (one of each conjugate pair) of each order.
    """
    ch = cov.shape[1]
    if len(cov) < 2 * block_rows:
        raise ValueError(f"{len(cov)} lags for {block_rows} block rows (needs {2 * block_rows})")
    u, s, _ = np.linalg.svd(_hankel(cov, block_rows), full_matrices=False)
    out = []
    for n in orders:
        obs = u[:, :n] * np.sqrt(s[:n])
        a = np.linalg.lstsq(obs[:-ch], obs[ch:], rcond=None)[0]
        mu, v = np.linalg.eig(a)
        keep = (mu.imag > 1e-12) & (np.abs(mu) > 0)
        lam = np.log(mu[keep].astype(complex)) / dt
        out.append(_OrderPoles(n, lam, obs[:ch] @ v[:, keep]))
    return out


@dataclass(frozen=True)
class Stabilisation:
    """
    The stabilisation criterion and the selection of physical poles.

    Attributes
    ----------
    frequency : float
        Largest relative frequency change from the next lower order [-].
    damping : float
        Largest relative damping change [-].
    mac : float
        Smallest MAC with the lower order's pole [-].
    max_damping : float
        Poles more damped than this are not considered [-].
    min_share : float
        A physical pole is stable at this fraction of the orders, at least 3 [-].
    """

    frequency: float = 0.01
    damping: float = 0.05
    mac: float = 0.98
    max_damping: float = 0.25
    min_share: float = 0.3


@dataclass(frozen=True)
class IdentifiedPole:
    """
    One physical pole, with its uncertainty.

    Frequency [Hz], damping ratio [-], their jackknife standard deviations (None: fewer
    than 4 groups), the shape in the channels (complex, scaled so the largest component
    is 1), the median model order and the number of orders it is stable at.
    """

    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float | None
    damping_std: float | None
    shape: NDArray[np.complex128]
    order: int
    stable_orders: int


def _modal(lam: NDArray[np.complex128]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    w = np.abs(lam)
    return w / (2 * np.pi), -lam.real / np.where(w > 0, w, 1.0)


def _stable(prev: _OrderPoles, cur: _OrderPoles, crit: Stabilisation) -> NDArray[np.bool_]:
    fc, zc = _modal(cur.eigenvalues)
    fp, zp = _modal(prev.eigenvalues)
    stable = np.zeros(len(fc), dtype=bool)
    if not len(fp):
        return stable
    for j in range(len(fc)):
        k = int(np.argmin(np.abs(fp - fc[j])))
        stable[j] = (abs(fp[k] - fc[j]) <= crit.frequency * fc[j]
                     and abs(zp[k] - zc[j]) <= crit.damping * abs(zc[j])
                     and mac(prev.shapes[:, k], cur.shapes[:, j]) >= crit.mac)
    return stable


def _scaled(cov: NDArray[np.float64], scale: NDArray[np.float64]) -> NDArray[np.float64]:
    return cov * scale[None, :, None] * scale[None, None, :]


def identify(acc: CovarianceAccumulator | list[_Sums], dt: float, *, block_rows: int = 40,
             max_order: int = 40, groups: int = 20, criterion: Stabilisation = Stabilisation(),
             channels: NDArray[np.bool_] | None = None, f_max: float | None = None
             ) -> list[IdentifiedPole]:
    """
    The physical poles of the accumulated covariances, with their uncertainty.

    Parameters
    ----------
    acc : CovarianceAccumulator or list of its groups
        With at least 2 ``block_rows`` lags; a list (:meth:`CovarianceAccumulator.groups`)
        is a snapshot that can be identified while the accumulator goes on.
    dt : float
        Sample step of the identification (the stream's step times the lag step) [s].
    block_rows, max_order : int
        Hankel block rows i; model orders 2, 4, ..., max_order (at most i l).
    groups : int
        Contiguous groups of segments for the delete-one-group jackknife.
    criterion : Stabilisation
    channels : (l,) bool array, optional
        Channels to use (default: those whose variance is not negligible, see Notes).
    f_max : float, optional
        Highest frequency considered [Hz] (default 0.9 x Nyquist of ``dt``).

    Returns
    -------
    list of IdentifiedPole, ascending in frequency.

    Notes
    -----
    Channels are scaled to unit variance.  A channel whose standard deviation is below
    :data:`SIGNIFICANT` of the largest channel of the same unit carries only rounding
    and second-order terms (e.g. vertical specific force under wind alone) and is left
    out.
    """
    parts = acc.groups(groups) if isinstance(acc, CovarianceAccumulator) else acc
    cov = _covariances(_total(parts))[:2 * block_rows]
    std = np.sqrt(np.maximum(np.diag(cov[0]), 0.0))
    if channels is None:
        channels = significant_channels(std)
    use = np.flatnonzero(channels & (std > 0))
    if not len(use):
        return []
    scale = 1.0 / std[use]
    sub = np.ix_(np.arange(len(cov)), use, use)
    orders = [n for n in range(2, max_order + 1, 2) if n <= block_rows * len(use)]
    poles = ssi_poles(_scaled(cov[sub], scale), dt, block_rows, orders)
    f_top = 0.9 / (2 * dt) if f_max is None else f_max
    stable_poles: list[tuple[int, float, float, NDArray[np.complex128]]] = []
    for prev, cur in zip(poles, poles[1:]):
        f, z = _modal(cur.eigenvalues)
        ok = _stable(prev, cur, criterion) & (z > 0) & (z < criterion.max_damping) & (
            f < f_top) & (f > 1.0 / (2 * block_rows * dt))
        stable_poles += [(cur.order, f[j], z[j], cur.shapes[:, j]) for j in np.flatnonzero(ok)]
    clusters: list[list[tuple[int, float, float, NDArray[np.complex128]]]] = []
    for p in sorted(stable_poles, key=lambda p: p[1]):
        for c in clusters:
            if abs(p[1] - c[0][1]) <= 0.02 * c[0][1] and mac(p[3], c[0][3]) > 0.9:
                c.append(p)
                break
        else:
            clusters.append([p])
    need = max(3, math.ceil(criterion.min_share * len(orders)))
    found = []
    for c in clusters:
        if len({p[0] for p in c}) < need:
            continue
        # one member per order (the nearest the cluster's median frequency); the
        # estimate is their mean, a smoother statistic than any one order's pole
        mid = float(np.median([p[1] for p in c]))
        members: dict[int, tuple[int, float, float, NDArray[np.complex128]]] = {}
        for p in sorted(c, key=lambda p: abs(p[1] - mid)):
            members.setdefault(p[0], p)
        chosen = [members[o] for o in sorted(members)][:ORDERS_AVERAGED]
        rep = chosen[len(chosen) // 2]
        shape = np.zeros(len(std), dtype=complex)
        shape[use] = rep[3] / scale
        shape /= shape[np.argmax(np.abs(shape))]
        fs, zs = _jackknife(parts, chosen, use, scale, dt, block_rows)
        found.append(IdentifiedPole(float(np.mean([p[1] for p in chosen])),
                                    float(np.mean([p[2] for p in chosen])), fs, zs, shape,
                                    rep[0], len(chosen)))
    return sorted(found, key=lambda p: p.frequency_hz)


def _track(poles: _OrderPoles, member: tuple[int, float, float, NDArray[np.complex128]]
           ) -> tuple[float, float] | None:
    """The pole of ``poles`` (same order) that continues ``member``, or None."""
    f, z = _modal(poles.eigenvalues)
    if not len(f):
        return None
    score = [abs(f[j] - member[1]) / member[1] - mac(poles.shapes[:, j], member[3])
             for j in range(len(f))]
    j = int(np.argmin(score))
    return (float(f[j]), float(z[j])) if abs(f[j] - member[1]) <= 0.1 * member[1] else None


def _jackknife(parts: list[_Sums], members: list[tuple[int, float, float,
                                                       NDArray[np.complex128]]],
               use: NDArray[np.intp], scale: NDArray[np.float64], dt: float, block_rows: int
               ) -> tuple[float | None, float | None]:
    """
    Delete-one-group jackknife standard deviations of a pole's frequency and damping.

    The statistic is the mean over the member orders of the tracked pole; None when
    there are fewer than 4 groups or a replicate loses the pole.
    """
    g = len(parts)
    if g < 4:
        return None, None
    total = _total(parts)
    lags = np.ix_(np.arange(2 * block_rows), use, use)
    values = []
    for p in parts:
        rest = _Sums(total.products - p.products, total.pairs - p.pairs, total.total - p.total,
                     total.samples - p.samples)
        cov = _scaled(_covariances(rest)[lags], scale)
        tracked = [_track(poles, m) for poles, m in
                   zip(ssi_poles(cov, dt, block_rows, [m[0] for m in members]), members)]
        if any(t is None for t in tracked):
            return None, None
        values.append(np.mean(np.array(tracked), axis=0))
    v = np.array(values)
    spread = np.sqrt((g - 1) / g * np.sum((v - v.mean(axis=0)) ** 2, axis=0))
    return float(spread[0]), float(spread[1])


@dataclass(frozen=True)
class ReferenceMode:
    """
    An exact complex mode seen by the sensors.

    frequency_hz and damping_ratio are :func:`~building_vibration.modal.complex_modes`'
    (the truth); ``shape`` is the mode's linearised channel response (complex, (6,));
    ``share`` is the largest fraction, over the channels, of a channel's response
    variance this mode gives under the configured excitation [-] (0: not excited).
    """

    frequency_hz: float
    damping_ratio: float
    shape: NDArray[np.complex128]
    share: float
    overdamped: bool


def reference_modes(model: StructuralModel, c: float, input_psd, f_max: float
                    ) -> list[ReferenceMode]:
    """
    The exact complex modes in sensor space and how much the excitation excites each.

    Parameters
    ----------
    model : StructuralModel
    c : float
        Tower height [m].
    input_psd : callable
        f [Hz] (nf,) -> one-sided input cross-spectra (nf, 6, 6) [SI^2/Hz] of the
        model's inputs (:func:`building_vibration.excitation.input_spectra`).
    f_max : float
        Upper end of the frequency range [Hz].
    """
    from building_vibration.modal import modal_analysis
    exact = modal_analysis(model).complex
    a, bc = model.state_space()
    lam_all, vec = np.linalg.eig(a)
    left = np.linalg.inv(vec)
    smat = sensor_matrix(c)
    f = np.concatenate([[0.0], np.geomspace(1e-3, f_max, 3000)])
    g_uu = input_psd(f)
    w = 2j * np.pi * f
    # Each eigenvalue's share of each channel's variance (cross terms between modes
    # left out: a measure of excitation, not a PSD).
    var = np.zeros((len(lam_all), 6))
    for r in range(len(lam_all)):
        v = vec[:, r]
        out = smat @ np.concatenate([v, (lam_all[r] * v)[6:]])
        force = left[r] @ bc
        p = np.einsum("i,kij,j->k", force, g_uu, force.conj()).real
        resp = p / np.abs(w - lam_all[r]) ** 2
        var[r] = np.abs(out) ** 2 * np.trapezoid(resp, f)
    total = var.sum(axis=0)
    units = np.array(CHANNEL_UNITS)
    # a channel the excitation does not reach (its variance rounding) shares nothing
    reached = np.array([total[i] > SIGNIFICANT ** 2 * total[units == units[i]].max()
                        for i in range(6)])
    share_of = np.divide(var, total, out=np.zeros_like(var), where=reached[None, :])
    modes = []
    for m in range(6):
        lam = exact.eigenvalues[m]
        shape = exact.shapes[:, m]
        out = smat @ np.concatenate([shape, lam * shape, lam ** 2 * shape])
        # the mode's eigenvalues: its conjugate pair, or its two real roots l1 l2 = w^2
        if exact.overdamped[m]:
            roots = [lam.real, (2 * np.pi * exact.frequencies_hz[m]) ** 2 / lam.real]
        else:
            roots = [lam, np.conj(lam)]
        near = sorted({int(np.argmin(np.abs(lam_all - r))) for r in roots})
        share = float(share_of[near].sum(axis=0).max()) if near else 0.0
        modes.append(ReferenceMode(float(exact.frequencies_hz[m]),
                                   float(exact.damping_ratios[m]), out, share,
                                   bool(exact.overdamped[m])))
    return modes


class ModeResult(TypedDict):
    """One exact mode against its identified pole (the ``modes/identified`` topic's rows)."""

    mode: int
    exact_frequency_hz: float
    exact_damping_ratio: float
    identified: bool
    reason: str | None          # why not identified (None when identified)
    frequency_hz: float | None
    frequency_std_hz: float | None
    damping_ratio: float | None
    damping_std: float | None
    mac: float | None           # against the exact mode's sensor-space shape
    shape: list[list[float]] | None   # [re, im] per channel of SENSOR_CHANNELS
    excitation_share: float


class Identification(TypedDict):
    """An identification update: the record behind it and a result per exact mode."""

    channels: list[str]
    record_s: float
    samples: int
    step_s: float
    poles: int                  # physical poles found (matched or not)
    modes: list[ModeResult]


#: the Hankel matrix's lags span at least this many periods of the slowest excited mode
HANKEL_PERIODS = 1.1
#: a mode needs this many decay times 1 / (zeta omega) in the record to be identified:
#: then sigma_zeta / zeta ~ 1 / sqrt(DECAY_TIMES) = 14 % (docs/identification.md)
DECAY_TIMES = 50.0
#: below this share of a channel's response variance a mode is not excited (numerically
#: zero: the excitation does not reach it)
NOT_EXCITED = 1e-9
#: below this share a mode is too little excited to be told from the others
TOO_WEAK = 1e-3


def _needed_s(ref: ReferenceMode) -> float:
    """Record length a mode needs: :data:`DECAY_TIMES` decay times 1 / (zeta omega) [s]."""
    return DECAY_TIMES / max(ref.damping_ratio * 2 * np.pi * ref.frequency_hz, 1e-300)


def _reason(ref: ReferenceMode, record_s: float, crit: Stabilisation) -> str:
    if ref.share < NOT_EXCITED:
        return "not excited by this excitation"
    needed = _needed_s(ref)
    if ref.damping_ratio < 1 and record_s < needed:
        return f"record too short: {record_s:.0f} s, needs {needed:.0f} s"
    if ref.overdamped or ref.damping_ratio >= crit.max_damping:
        return (f"too heavily damped: damping {ref.damping_ratio:.3f} >= "
                f"{crit.max_damping:g}")
    if ref.share < TOO_WEAK:
        return f"too little excited: {ref.share:.1e} of the sensor response"
    return "no stable pole near it"


def match(poles: list[IdentifiedPole], refs: list[ReferenceMode], record_s: float,
          channels: NDArray[np.bool_] | None = None,
          criterion: Stabilisation = Stabilisation()) -> list[ModeResult]:
    """
    Each exact mode against at most one identified pole (one-to-one).

    A pole is a candidate for a mode when its frequency is within 10 % and its MAC with
    the mode's sensor-space shape (in the channels used) is at least 0.8; among the
    candidates the assignment maximises the total MAC minus relative frequency error.
    A mode that is not excited (from the model) is never given a pole, and a mode whose
    record is shorter than :data:`DECAY_TIMES` decay times, or whose pole has no
    uncertainty (fewer than 4 groups), is reported as not identified (record too short)
    rather than with a number.
    """
    use = np.ones(6, dtype=bool) if channels is None else channels
    score = np.full((len(refs), len(poles)), -np.inf)
    macs = np.zeros((len(refs), len(poles)))
    for m, ref in enumerate(refs):
        if ref.share < NOT_EXCITED:
            continue
        for k, pole in enumerate(poles):
            macs[m, k] = mac(ref.shape[use], pole.shape[use])
            df = abs(pole.frequency_hz - ref.frequency_hz) / ref.frequency_hz
            if df <= 0.1 and macs[m, k] >= 0.8:
                score[m, k] = macs[m, k] - df
    assigned: dict[int, int] = {}
    if len(poles):
        finite = np.where(np.isfinite(score), score, -1e6)
        for m, k in zip(*assign(finite)):
            if np.isfinite(score[m, k]):
                assigned[int(m)] = int(k)
    out = []
    for m, ref in enumerate(refs):
        j: int | None = assigned.get(m)
        if j is not None and (record_s < _needed_s(ref) or poles[j].damping_std is None):
            j = None   # a pole from too short a record is not a result
        p = poles[j] if j is not None else None
        out.append(ModeResult(
            mode=m + 1, exact_frequency_hz=ref.frequency_hz,
            exact_damping_ratio=ref.damping_ratio, identified=p is not None,
            reason=None if p is not None else _reason(ref, record_s, criterion),
            frequency_hz=p.frequency_hz if p else None,
            frequency_std_hz=p.frequency_std_hz if p else None,
            damping_ratio=p.damping_ratio if p else None,
            damping_std=p.damping_std if p else None,
            mac=float(macs[m, j]) if j is not None else None,
            shape=[[float(x.real), float(x.imag)] for x in p.shape] if p else None,
            excitation_share=ref.share))
    return out


@dataclass
class OperationalModalAnalysis:
    """
    Live identification: sensor samples in, an :class:`Identification` per update.

    Parameters
    ----------
    refs : list of ReferenceMode
        The exact modes (:func:`reference_modes`).
    rate : float
        Sample rate of the channels [Hz].
    identification_rate : float
        The most the identification sees: the covariances are taken every
        ceil(rate / identification_rate) samples [Hz].
    block_rows : int
        The least Hankel block rows; more when the slowest excited mode needs them: the
        lags (2 i steps) span at least :data:`HANKEL_PERIODS` of its period (0.92 periods
        missed mode 1 in 3 of 3 records at 25 Hz; 1.15 found it at 20 Hz, measured).
    max_order, groups : int
        See :func:`identify`.
    segment_s : float
        Segment length for the uncertainty groups [s].
    """

    refs: list[ReferenceMode]
    rate: float
    identification_rate: float = 20.0
    block_rows: int = 40
    max_order: int = 40
    groups: int = 20
    segment_s: float = 30.0
    criterion: Stabilisation = Stabilisation()
    acc: CovarianceAccumulator = field(init=False)

    def __post_init__(self) -> None:
        self.lag_step = max(1, math.ceil(self.rate / self.identification_rate - 1e-9))
        slowest = min((r.frequency_hz for r in self.refs if r.share >= NOT_EXCITED),
                      default=0.0)
        if slowest > 0:
            self.block_rows = max(self.block_rows, math.ceil(
                HANKEL_PERIODS * self.rate / self.lag_step / (2 * slowest)))
        self.acc = CovarianceAccumulator(6, 2 * self.block_rows - 1, self.lag_step,
                                         max(1, round(self.segment_s * self.rate)))

    @property
    def step_s(self) -> float:
        """Sample step the identification sees [s]."""
        return self.lag_step / self.rate

    def add(self, samples: NDArray[np.float64]) -> None:
        """Consecutive channel samples (n, 6) (see :data:`SENSOR_CHANNELS`)."""
        self.acc.add(samples)

    def restart(self) -> None:
        """A gap in the record."""
        self.acc.restart()

    def snapshot(self) -> tuple[list[_Sums], int]:
        """The accumulated sums in groups, and the sample count: :meth:`update`'s input."""
        return self.acc.groups(self.groups), self.acc.samples

    def worthwhile(self, samples: int) -> bool:
        """
        Whether ``samples`` could identify any mode yet.

        False until the record is as long as the shortest that a reachable mode (excited,
        not too heavily damped) needs: before that an update only says "record too
        short", which :meth:`update` with ``solve=False`` gives without any work.
        """
        needed = [_needed_s(r) for r in self.refs if r.share >= NOT_EXCITED and
                  not r.overdamped and r.damping_ratio < self.criterion.max_damping]
        return bool(needed) and samples / self.rate >= min(needed)

    def update(self, snapshot: tuple[list[_Sums], int] | None = None, solve: bool = True
               ) -> Identification:
        """
        Identify from everything added so far, or from a :meth:`snapshot`.

        A snapshot may be identified in another thread while samples go on being added.
        Before 4 times the longest lag has been added nothing is identified; with
        ``solve=False`` no pole is sought (every mode gets its reason).
        """
        parts, samples = self.snapshot() if snapshot is None else snapshot
        record_s = samples / self.rate
        poles: list[IdentifiedPole] = []
        used = None
        enough = samples > 4 * (2 * self.block_rows) * self.lag_step
        # Lagged products exist only within runs of consecutive samples: a record broken
        # by many gaps has too few of them at the longest lag for the Hankel matrix.
        total = _total(parts) if parts else None
        paired = int(total.pairs[-1]) if total is not None else 0
        gapped = None
        if enough and paired < samples // 2:
            gapped = (f"too many gaps: {paired} of {samples} samples have a partner "
                      f"{(len(parts[0].pairs) - 1) * self.step_s:.3g} s earlier")
        if enough and solve and gapped is None:
            assert total is not None
            used = significant_channels(np.sqrt(np.maximum(
                np.diag(_covariances(total)[0]), 0.0)))
            try:
                poles = identify(parts, self.step_s, block_rows=self.block_rows,
                                 max_order=self.max_order, criterion=self.criterion,
                                 channels=used)
            except ValueError as exc:  # a jackknife group without every lag: gaps
                gapped = f"too many gaps: {exc}"
        modes = match(poles, self.refs, record_s, used, self.criterion)
        if not enough or gapped is not None:
            for m in modes:
                if m["reason"] != "not excited by this excitation":
                    m["reason"] = gapped or f"record too short: {record_s:.0f} s so far"
        return Identification(channels=list(SENSOR_CHANNELS), record_s=record_s,
                              samples=samples, step_s=self.step_s, poles=len(poles),
                              modes=modes)

    def settings(self) -> "OperationalModalAnalysis":
        """A copy without the accumulated data (small, picklable): for a worker process."""
        return replace(self)

    @classmethod
    def for_scenario(cls, model: StructuralModel, c: float, scenario, rate: float
                     ) -> "OperationalModalAnalysis":
        """The identification of a run of ``scenario`` (its stationary input spectra)."""
        from building_vibration.excitation import input_spectra
        refs = reference_modes(model, c, lambda f: input_spectra(scenario, f), rate / 2)
        return cls(refs, rate)


def update_from(settings: OperationalModalAnalysis, snapshot: tuple[list[_Sums], int]
                ) -> Identification:
    """:meth:`OperationalModalAnalysis.update` as a plain function (for a process pool)."""
    return settings.update(snapshot)


def identify_record(stamps_ns: NDArray[np.int64], channels: NDArray[np.float64],
                    model: StructuralModel, c: float, scenario) -> Identification:
    """
    Identify a whole record offline, as the monitor does live.

    Parameters
    ----------
    stamps_ns : (N,) int array
        Sample stamps [ns]; the rate is their median step, and a step that is not it is
        a gap (no covariance product spans it).
    channels : (N, 6) ndarray
        :data:`SENSOR_CHANNELS`.
    model, c, scenario
        The model, tower height [m] and excitation scenario of the exact modes.

    Raises
    ------
    ValueError
        For fewer than 2 samples or a rate outside 1-5000 Hz.
    """
    steps = np.diff(np.asarray(stamps_ns, dtype=np.int64))
    if len(steps) < 1:
        raise ValueError("fewer than 2 samples: nothing to identify")
    dt_ns = float(np.median(steps.astype(np.float64)))  # exact below 2^53 ns
    rate = 1e9 / dt_ns if dt_ns > 0 else math.inf
    if not 1.0 <= rate <= 5000.0:
        raise ValueError(f"sample rate {rate:g} Hz: allowed 1 to 5000 Hz")
    ident = OperationalModalAnalysis.for_scenario(model, c, replace(scenario, rate=rate),
                                                  rate)
    breaks = np.flatnonzero(np.abs(steps.astype(float) - dt_ns) > 0.5 * dt_ns) + 1
    for k, run in enumerate(np.split(np.asarray(channels, dtype=float), breaks)):
        if k:
            ident.restart()
        ident.add(run)
    return ident.update()
