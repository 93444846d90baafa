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
The excitation of the model: wind and ground motion as one stream of input vectors.

:func:`build_scenario` turns the validated ``excitation``, ``wind`` and
``ground_motion`` sections (and the tower's geometry) into an :class:`Scenario`;
:class:`Excitation` streams ``u = [Uz, Uz', Uy, Uy', W, M_W]`` (docs/model.md) block by
block, and :func:`input_spectra` gives the exact one-sided cross-spectral matrix of u
that the response spectra need.  Ground components and the wind are independent.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from building_vibration.accelerogram import RecordedMotion, read_record
from building_vibration.fields import (
    Config,
    ConfigError,
    Field,
    Section,
    between,
    flag,
    optional,
)
from building_vibration.ground import (
    GROUND_MOTION_FIELDS,
    KT_HIGHPASS_DAMPING,
    KT_HIGHPASS_RATIO,
    SOIL_PRESETS,
    Envelope,
    FilterParameters,
    GroundMotionFilter,
    output_psd,
    unit_acceleration_variance,
)
from building_vibration.parameters import PhysicalParameters
from building_vibration.wind import WindLoad, WindParameters
from building_vibration.wind_loads import (
    FIELD_HEIGHTS,
    ConvergedWindLoad,
    field_heights,
    load_spectra,
    wind_load,
)

__all__ = ["Scenario", "build_scenario", "Excitation", "input_spectra", "EXCITATION_FIELDS",
           "GroundSource", "ExcitationSection", "SEED_MAX"]

#: the ``excitation`` section of a configuration (the only home of its defaults)
EXCITATION_FIELDS: dict[str, Field] = {
    "wind": flag("stream the turbulent wind force W and moment M_W", True),
    "earthquake": flag("stream the earthquake ground motion Uz, Uy", False),
    "rate": optional("frequency", "sample rate of the excitation stream",
                     between(1.0, 5000.0), 200.0),
}


@dataclass(frozen=True)
class ExcitationSection(Section):
    """The validated ``excitation`` section (SI; keys: ``EXCITATION_FIELDS``)."""

    wind: bool
    earthquake: bool
    rate: float


@dataclass(frozen=True)
class Scenario:
    """
    Everything that defines the excitation.

    Attributes
    ----------
    rate : float
        Sample rate [Hz].
    wind : WindParameters or None
        None when the wind is off.
    horizontal, vertical : FilterParameters or None
        Stochastic ground-motion filters (None when the earthquake is off or a record
        is used).
    envelope : Envelope
    record : str or None
        Path of a recorded accelerogram used instead of the stochastic model.
    record_component : str
    record_scale : float
    model : str
        Ground-motion model name.
    """

    rate: float
    wind: WindParameters | None
    horizontal: FilterParameters | None
    vertical: FilterParameters | None
    envelope: Envelope
    record: str | None = None
    record_component: str = "horizontal"
    record_scale: float = 1.0
    model: str = "clough_penzien"

    def as_dict(self) -> dict:
        """Every resolved value (SI) for reports such as ``model --json``."""
        out: dict = {"rate_hz": self.rate, "ground_motion_model": self.model,
                     "envelope": dataclasses.asdict(self.envelope), "record": self.record,
                     "record_component": self.record_component,
                     "record_scale": self.record_scale}
        out["wind"] = None if self.wind is None else {
            **dataclasses.asdict(self.wind), "coherence": "davenport_exponential",
            "z_m": self.wind.z.tolist(),
            "mean_speed_at_z_m_per_s": self.wind.mean_profile(self.wind.z).tolist()}
        for name in ("horizontal", "vertical"):
            f = getattr(self, name)
            out[f"ground_{name}"] = None if f is None else dataclasses.asdict(f)
        return out


def _filters(gm: Mapping[str, Any]) -> tuple[FilterParameters, FilterParameters]:
    wg, zg, wf, zf = SOIL_PRESETS[gm["soil"]]
    wg = gm["omega_g"] if gm["omega_g"] is not None else wg
    zg = gm["zeta_g"] if gm["zeta_g"] is not None else zg
    if gm["model"] == "kanai_tajimi":
        for key in ("omega_f", "zeta_f"):
            if gm[key] is not None:
                raise ConfigError(f"ground_motion.{key} is given but ground_motion.model = "
                                  f"'kanai_tajimi' fixes its high-pass at {KT_HIGHPASS_RATIO}"
                                  f" omega_g; use model: clough_penzien to set it")
        wf, zf = KT_HIGHPASS_RATIO * wg, KT_HIGHPASS_DAMPING
    else:
        wf = gm["omega_f"] if gm["omega_f"] is not None else wf
        zf = gm["zeta_f"] if gm["zeta_f"] is not None else zf
    if wf >= wg:
        raise ConfigError(f"ground_motion.omega_f = {wf} rad/s must be below omega_g = {wg} "
                          f"rad/s (the high-pass removes the lowest frequencies)")
    shape = FilterParameters(wg, zg, wf, zf, 1.0)
    if gm["s0"] is not None:
        s0 = gm["s0"]
    else:
        sigma = gm["pga"] / gm["peak_factor"]
        s0 = sigma ** 2 / unit_acceleration_variance(shape)
    horizontal = dataclasses.replace(shape, s0=s0)
    vertical = dataclasses.replace(shape, s0=s0 * gm["vertical_ratio"] ** 2)
    return horizontal, vertical


def _envelope(gm: Mapping[str, Any]) -> Envelope:
    env = Envelope(kind=gm["envelope"], start=gm["start"], rise=gm["rise"],
                   plateau_end=gm["plateau_end"], decay=gm["decay"], sh_b=gm["sh_b"],
                   sh_c=gm["sh_c"])
    if env.kind == "jennings_housner_tsai" and not env.rise < env.plateau_end:
        raise ConfigError(f"ground_motion envelope times out of order: rise = {env.rise} s "
                          f"must be before plateau_end = {env.plateau_end} s")
    return env


def build_scenario(config: Config, params: PhysicalParameters) -> Scenario:
    """
    Resolve the excitation sections of a validated configuration.

    Raises
    ------
    ConfigError
        For inconsistent choices (envelope times out of order, a high-pass above the
        ground frequency, a record file that cannot be read).
    """
    exc, w, gm = config["excitation"], config["wind"], config["ground_motion"]
    wind = None
    if exc["wind"]:
        # the wind section's keys are WindParameters' fields (wind.WIND_FIELDS)
        wind = WindParameters(**w, width=params.a, height=params.c)
        if wind.roughness_length >= wind.height:
            raise ConfigError(f"wind.roughness_length = {wind.roughness_length} m must be "
                              f"below the tower height {wind.height} m")
        if wind.heights == 0:  # automatic: only the field (quadratic term) uses strips;
            # without it the 20 of the paper's example are what as_dict reports
            wind = dataclasses.replace(wind, heights=field_heights(wind, exc["rate"])
                                       if wind.include_quadratic else FIELD_HEIGHTS[1])
    horizontal = vertical = None
    envelope = _envelope(gm)
    record = None
    if gm["record"] is not None and not exc["earthquake"]:
        raise ConfigError(f"ground_motion.record = {gm['record']} is set but "
                          f"excitation.earthquake is false, so nothing would be streamed: "
                          f"set excitation.earthquake=true (or remove the record)")
    default_ratio = GROUND_MOTION_FIELDS["vertical_ratio"].default
    if gm["record"] is not None and gm["vertical_ratio"] != default_ratio:
        raise ConfigError(f"ground_motion.vertical_ratio = {gm['vertical_ratio']} applies to "
                          f"the stochastic motion only; a record drives one component "
                          f"(ground_motion.record_component = {gm['record_component']}): "
                          f"remove vertical_ratio, or drop the record")
    if exc["earthquake"]:
        if gm["record"] is not None:
            record = str(Path(gm["record"]).expanduser())
            read_record(record)  # refuse a bad file now, not mid-stream
        else:
            horizontal, vertical = _filters(gm)
    return Scenario(rate=exc["rate"], wind=wind, horizontal=horizontal, vertical=vertical,
                    envelope=envelope, record=record, record_component=gm["record_component"],
                    record_scale=gm["record_scale"], model=gm["model"])


#: the largest seed of a run's random generator (seeds are 0 to SEED_MAX)
SEED_MAX = 2 ** 62


class GroundSource(Protocol):
    """
    One component of the ground motion, streamed in blocks.

    Implemented by :class:`building_vibration.ground.GroundMotionFilter` (stochastic)
    and :class:`building_vibration.accelerogram.RecordedMotion` (a record).
    """

    def next_block(self, n: int) -> NDArray[np.float64]:
        """The next n samples of [U, U', U''] (n, 3) [m, m/s, m/s^2]."""
        ...

    def trigger(self) -> None:
        """Start the shaking now (a record from its beginning)."""
        ...

    def silence(self, *, at_rest: bool = False) -> None:
        """Stop feeding the motion (a filter decays by itself, or rests at once)."""
        ...


class Excitation:
    """
    Stream of input vectors u = [Uz, Uz', Uy, Uy', W, M_W] [m, m/s, m, m/s, N, N m].

    Parameters
    ----------
    scenario : Scenario
    rng : numpy.random.Generator
        The only source of randomness.  Each component draws from its own child
        generator (spawned in a fixed order), so the output does not depend on the
        block sizes requested.
    earthquake_active : bool
        Whether the ground motion starts active (see :meth:`set_earthquake`).
    """

    def __init__(self, scenario: Scenario, rng: np.random.Generator,
                 earthquake_active: bool = True) -> None:
        self.scenario = scenario
        self.rate = scenario.rate  # checked where it entered (the schema)
        wind_rng, h_rng, v_rng, self._spare_rng = rng.spawn(4)
        self.wind = None if scenario.wind is None else wind_load(scenario.wind, self.rate,
                                                                wind_rng)
        self._ground: dict[str, GroundSource] = {}
        if scenario.record is not None:
            self._ground[scenario.record_component] = RecordedMotion(
                read_record(scenario.record), self.rate, start=scenario.envelope.start,
                scale=scenario.record_scale)
        else:
            for name, f, r in (("horizontal", scenario.horizontal, h_rng),
                               ("vertical", scenario.vertical, v_rng)):
                if f is not None:
                    self._ground[name] = GroundMotionFilter(f, scenario.envelope, self.rate, r)
        # (the load faded in, samples done, total)
        self._fade: tuple[ConvergedWindLoad | WindLoad, int, int] | None = None
        if not earthquake_active:
            for source in self._ground.values():
                source.silence(at_rest=True)
        self.last_ground_acceleration = np.zeros((0, 2))

    @property
    def has_ground_motion(self) -> bool:
        """Whether the scenario defines a ground motion (stochastic or recorded)."""
        return bool(self._ground)

    def set_earthquake(self, active: bool) -> None:
        """
        Switch the ground motion on or off from the next sample.

        On: a stochastic motion's envelope starts now (a stationary one builds up from
        the current state); a record starts again from its beginning (after its
        configured start delay).  Off: a stochastic motion stops being fed and decays
        to rest by itself; a record stops at once.
        """
        for source in self._ground.values():
            if active:
                source.trigger()
            else:
                source.silence()

    def ground_block(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The next n ground samples: ([Uz, Uz', Uy, Uy'] (n, 4), [Uz'', Uy''] (n, 2))."""
        u = np.zeros((n, 4))
        acc = np.zeros((n, 2))
        for name, col in (("vertical", 0), ("horizontal", 2)):
            source = self._ground.get(name)
            if source is not None:
                motion = source.next_block(n)
                u[:, col:col + 2] = motion[:, :2]
                acc[:, col // 2] = motion[:, 2]
        return u, acc

    def wind_block(self, n: int) -> NDArray[np.float64]:
        """The next n samples of [W, M_W] (n, 2); zeros when the wind is off."""
        if self.wind is None:
            return np.zeros((n, 2))
        out = self.wind.next_block(n)
        if self._fade is not None:
            new, done, total = self._fade
            # Power-preserving cross-fade of two independent fields: cos^2 + sin^2 = 1.
            theta = 0.5 * np.pi * np.clip((done + np.arange(n) + 1) / total, 0.0, 1.0)
            out = np.cos(theta)[:, None] * out + np.sin(theta)[:, None] * new.next_block(n)
            done += n
            if done >= total:
                self.wind, self._fade = new, None
            else:
                self._fade = (new, done, total)
        return out

    def change_wind(self, params: WindParameters, fade_duration: float = 10.0) -> None:
        """
        Change the wind parameters live (e.g. the mean speed).

        A new field with the new parameters is built and cross-faded in over
        ``fade_duration`` seconds with weights cos and sin, which keeps the variance
        of two independent fields (no dip).  Building it takes as long as a wind set-up.
        """
        new = wind_load(params, self.rate, self._spare_rng.spawn(1)[0])
        if self.wind is None:
            self.wind = new
            return
        if self._fade is not None:
            # A change during a fade: the field being faded in becomes the one faded out
            # (its weight jumps from sin to cos of the fade angle: a small, brief step).
            self.wind = self._fade[0]
        self._fade = (new, 0, max(1, int(round(fade_duration * self.rate))))

    def next_block(self, n: int) -> NDArray[np.float64]:
        """
        Return the next n input vectors, shape (n, 6).

        The ground accelerations [Uz'', Uy''] of the same samples are kept in
        :attr:`last_ground_acceleration` (n, 2) for virtual sensors and checks.
        """
        n = int(n)
        if n < 0:
            raise ValueError(f"block size must be >= 0, got {n}")
        u = np.zeros((n, 6))
        u[:, :4], self.last_ground_acceleration = self.ground_block(n)
        u[:, 4:] = self.wind_block(n)
        return u


def input_spectra(scenario: Scenario, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
    """
    Exact one-sided cross-spectral matrix of u per Hz, shape (nf, 6, 6).

    The stationary spectra: an envelope is ignored (the filter's stationary spectrum is
    used) and a recorded motion, which has none, contributes zero.  With S_xy = E[X Y*]
    and U' = i Omega U:
    G_{U U'} = -i Omega G_UU, G_{U' U} = i Omega G_UU, G_{U' U'} = Omega^2 G_UU.
    """
    n = np.asarray(frequency_hz, float)
    omega = 2 * np.pi * n
    g = np.zeros((len(n), 6, 6), dtype=complex)
    for f, col in ((scenario.vertical, 0), (scenario.horizontal, 2)):
        if f is None:
            continue
        gu = output_psd(f, n, 0)
        g[:, col, col] = gu
        g[:, col, col + 1] = -1j * omega * gu
        g[:, col + 1, col] = 1j * omega * gu
        g[:, col + 1, col + 1] = omega ** 2 * gu
    if scenario.wind is not None:
        g[:, 4:, 4:] = load_spectra(scenario.wind, n)  # converged (wind_loads)
    return g
