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
The report of a recorded run: PNG plots and a response summary.

:func:`write_report` reads a run (:func:`building_vibration.runlog.read_run`), and
writes into a new directory:

- ``time_histories.png``: roof (y2, phi2, roof acceleration) and foundation (y1, phi1)
  responses and the excitations (W, M_W, Uy) against time;
- ``psd.png``: each DOF's Welch PSD of the log against the exact analytic PSD as the
  estimator sees it, with the 99 % chi-square band (docs/recording.md);
- ``peaks.png``: the identified PSD peaks against the eigenfrequencies;
- ``summary.json``: RMS, peak and peak factor per DOF, the roof's peak and RMS
  acceleration in milli-g against the ISO 6897:1984 comfort curve.

Comfort criterion: ISO 6897:1984, curve 1 (general-purpose buildings): the RMS
horizontal acceleration in the worst 10 minutes of a storm with a 5-year return period
should stay below a_rms(f) = exp(-3.65 - 0.41 ln f) [m/s^2], 0.063 Hz <= f <= 1 Hz, f the
fundamental frequency.  A simulated record is one realisation of the configured wind,
not a 5-year storm: the comparison says how the configured wind rates, not whether the
building passes.  No ROS import; matplotlib with the Agg backend.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import scipy.stats

from building_vibration.bag import BagError
from building_vibration.config import Config
from building_vibration.excitation import build_scenario
from building_vibration.modal import modal_analysis
from building_vibration.monitor import exact_response_psd
from building_vibration.parameters import resolve
from building_vibration.psd import RunningWelch, identify_peaks
from building_vibration.runlog import RunRecord, read_run
from building_vibration.structure import DOF_NAMES, DOF_UNITS, assemble
from building_vibration.units import STANDARD_GRAVITY

__all__ = ["iso6897_limit", "response_summary", "report_figures", "write_report",
           "format_report"]

CONFIDENCE = 0.99
BAND_FACTOR = 2.0  # peaks and the band check up to this times the highest eigenfrequency
_MAX_POINTS = 20000  # points per plotted time history


def iso6897_limit(frequency_hz: float) -> float:
    """ISO 6897:1984 curve 1 RMS acceleration limit [m/s^2] at f (0.063-1 Hz, clipped)."""
    f = min(max(frequency_hz, 0.063), 1.0)
    return math.exp(-3.65 - 0.41 * math.log(f))


def _segment(n: int, requested: int | None) -> int:
    if requested is not None:
        if requested > n:
            raise BagError(f"--segment-length {requested} is longer than the record "
                           f"({n} samples)")
        return requested
    # about five segments at least (ten with the 50 % overlap), at most 4096 samples
    return int(max(16, min(4096, 2 ** math.floor(math.log2(max(n // 5, 16))))))


def response_summary(record: RunRecord, config: Config, segment_length: int | None = None
                     ) -> dict:
    """RMS, peaks, peak factors, PSDs and the comfort check of a decoded run."""
    if record.state is None or len(record.state) < 32:
        raise BagError("the log has no /state topic with at least 32 samples to report on")
    params = resolve(config)
    model = assemble(params)
    modal = modal_analysis(model)
    scenario = build_scenario(config, params)
    q = record.state[:, :6]
    acc = record.state[:, 12:18]
    mean = q.mean(axis=0)
    std = q.std(axis=0)
    rms = np.sqrt(np.mean(q ** 2, axis=0))
    peak = np.abs(q).max(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(std > 0, np.abs(q - mean).max(axis=0) / std, np.nan)
    roof = acc[:, 4] + 0.5 * params.c * acc[:, 5]  # y2'' + c/2 phi2'' [m/s^2]
    roof_rms = float(np.sqrt(np.mean(roof ** 2)))
    roof_peak = float(np.abs(roof).max())
    f1 = float(modal.frequencies_hz[0])
    limit = iso6897_limit(f1)
    welch = RunningWelch(record.rate, 6, segment_length=_segment(len(q), segment_length))
    welch.add(q)
    f = welch.frequency_hz
    estimate = welch.estimate()
    expected = welch.expected(lambda x: exact_response_psd(model, scenario, x))
    dof = welch.degrees_of_freedom
    lo = scipy.stats.chi2.ppf((1 - CONFIDENCE) / 2, dof) / dof
    hi = scipy.stats.chi2.ppf((1 + CONFIDENCE) / 2, dof) / dof
    # The band of the modes: up to twice the highest eigenfrequency.  Above it the
    # response PSD falls by many decades and its small wiggles would pass for peaks.
    top = min(len(f) - 1, int(np.searchsorted(f, BAND_FACTOR * modal.frequencies_hz.max())))
    peaks = [identify_peaks(f[:top + 1], estimate[:top + 1, i], count=3, f_min=f[1]).tolist()
             for i in range(6)]
    inside = []
    for i in range(6):
        e, g = expected[3:top, i], estimate[3:top, i]
        ok = e > 0
        inside.append(float(np.mean((g[ok] >= lo * e[ok]) & (g[ok] <= hi * e[ok])))
                      if ok.any() else None)  # None: a DOF the excitation does not move
    return {
        "samples": int(len(q)), "rate_hz": record.rate,
        "duration_s": float(len(q) / record.rate),
        "dof": {d: {"unit": u, "rms": float(rms[i]), "peak": float(peak[i]),
                    # None where the DOF does not move (no NaN in the JSON)
                    "peak_factor": float(factor[i]) if std[i] > 0 else None,
                    "fraction_in_99_band": inside[i],
                    "identified_hz": peaks[i]}
                for i, (d, u) in enumerate(zip(DOF_NAMES, DOF_UNITS))},
        "roof_acceleration": {
            "rms_milli_g": 1e3 * roof_rms / STANDARD_GRAVITY,
            "peak_milli_g": 1e3 * roof_peak / STANDARD_GRAVITY,
            "criterion": "ISO 6897:1984 curve 1 (general-purpose buildings), RMS of the "
                         "worst 10 min of a 5-year return period storm",
            "fundamental_hz": f1,
            "limit_rms_milli_g": 1e3 * limit / STANDARD_GRAVITY,
            "within_limit": bool(roof_rms <= limit)},
        "eigenfrequencies_hz": modal.frequencies_hz.tolist(),
        "identification": _identification(record, model, params.c, scenario),
        "damping_ratios": modal.damping_ratios.tolist(),
        "welch": {"segment_length": welch.segment_length, "segments": welch.segments,
                  "degrees_of_freedom": dof, "band": [lo, hi],
                  "checked_up_to_hz": float(f[top])},
        "problems": record.problems,
        "_arrays": {"f": f, "estimate": estimate, "expected": expected, "roof": roof},
    }


def _decimate(t: np.ndarray, x: np.ndarray):
    step = max(1, len(t) // _MAX_POINTS)
    return t[::step], x[::step]


def report_figures(record: RunRecord, summary: dict) -> dict:
    """The report's matplotlib figures by file name (Agg backend, not shown)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arrays = summary["_arrays"]
    figs = {}
    t, state = record.state_t, record.state
    if state is None or t is None:
        raise ValueError("the log has no state to plot")
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    series = [
        (axes[0], [(state[:, 4], "y2 tower sway at s2 [m]"),
                   (state[:, 1], "y1 foundation sway [m]")], "displacement [m]"),
        (axes[1], [(state[:, 5], "phi2 tower rocking [rad]"),
                   (state[:, 2], "phi1 foundation rocking [rad]")], "rotation [rad]"),
        (axes[2], [(1e3 * arrays["roof"] / STANDARD_GRAVITY,
                    "roof acceleration y2'' + c/2 phi2'' [milli-g]")], "acceleration [milli-g]"),
    ]
    for ax, lines, label in series:
        for values, name in lines:
            ax.plot(*_decimate(t, values), lw=0.6, label=name)
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    ax = axes[3]
    if record.excitation is not None:
        te = record.t
        w = record.excitation
        ax.plot(*_decimate(te, w[:, 4] / 1e6), lw=0.6, label="W [MN]")
        ax.plot(*_decimate(te, w[:, 5] / 1e9), lw=0.6, label="M_W [GN m]")
        ax2 = ax.twinx()
        ax2.plot(*_decimate(te, w[:, 2]), lw=0.6, color="C3", label="Uy ground [m]")
        ax2.set_ylabel("ground displacement Uy [m]")
        ax.legend(loc="upper left", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no /excitation topic in the log", ha="center",
                transform=ax.transAxes)
    ax.set_ylabel("wind load [MN, GN m]")
    ax.set_xlabel("time from the first sample [s]")
    fig.suptitle("Response and excitation time histories")
    fig.tight_layout()
    figs["time_histories.png"] = fig

    f, g, e = arrays["f"], arrays["estimate"], arrays["expected"]
    lo, hi = summary["welch"]["band"]
    fig, axes = plt.subplots(3, 2, figsize=(11, 10))
    for i, (ax, name, unit) in enumerate(zip(axes.ravel(), DOF_NAMES, DOF_UNITS)):
        sel = slice(1, None)
        if np.any(g[sel, i] > 0):
            ax.loglog(f[sel], g[sel, i], lw=0.8, label="Welch PSD of the log")
        if np.any(e[sel, i] > 0):
            ax.loglog(f[sel], e[sel, i], "k", lw=0.8, label="exact (as Welch sees it)")
            ax.fill_between(f[sel], lo * e[sel, i], hi * e[sel, i], color="0.7", alpha=0.5,
                            label=f"{CONFIDENCE:.0%} chi-square band")
        for fn in summary["eigenfrequencies_hz"]:
            ax.axvline(fn, color="C2", lw=0.5, ls=":")
        share = summary["dof"][name]["fraction_in_99_band"]
        ax.set_title(f"{name}: {share:.0%} of bins in band" if share is not None else
                     f"{name}: not excited", fontsize=9)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(f"PSD [{unit}^2/Hz]")
        ax.grid(True, which="both", alpha=0.2)
    if axes[0, 1].get_legend_handles_labels()[0]:
        axes[0, 1].legend(fontsize=7)
    fig.suptitle(f"One-sided PSDs, {summary['welch']['segments']} segments of "
                 f"{summary['welch']['segment_length']} samples (dotted: eigenfrequencies)")
    fig.tight_layout()
    figs["psd.png"] = fig

    fig, ax = plt.subplots(figsize=(9, 4.5))
    modes = summary["eigenfrequencies_hz"]
    ax.vlines(modes, 0, 1, colors="C2", label="eigenfrequencies (modal analysis)")
    for k, (name, d) in enumerate(summary["dof"].items()):
        if d["identified_hz"]:
            ax.plot(d["identified_hz"], np.full(len(d["identified_hz"]), 0.15 + 0.13 * k),
                    "o", label=f"PSD peaks of {name}")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("channel (marker height)")
    ax.set_ylim(0, 1)
    ax.set_xlim(0, max(modes) * 1.2)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title("Identified peaks against the eigenfrequencies")
    fig.tight_layout()
    figs["peaks.png"] = fig
    return figs


def _identification(record: RunRecord, model, c: float, scenario):
    """The modes identified from the run's IMUs (None when the log has no IMUs)."""
    from building_vibration.oma import identify_record
    from building_vibration.runlog import imu_channels
    try:
        stamps, channels = imu_channels(record)
        return identify_record(stamps, channels, model, c, scenario)
    except (BagError, ValueError):
        return None


def format_report(summary: dict, out_dir: str) -> str:
    """The printed table of a report."""
    lines = [f"report of {summary['samples']} samples ({summary['duration_s']:g} s at "
             f"{summary['rate_hz']:g} Hz) in {out_dir}",
             f"DOF   unit   RMS          peak         peak factor  in 99% band  PSD peaks [Hz] "
             f"(bins up to {summary['welch']['checked_up_to_hz']:.3g} Hz)"]
    for name, d in summary["dof"].items():
        peaks = ", ".join(f"{p:.3f}" for p in d["identified_hz"]) or "-"
        factor = (f"{d['peak_factor']:11.2f}" if d["peak_factor"] is not None
                  else f"{'-':>11}")
        band = (f"{d['fraction_in_99_band']:10.0%}" if d["fraction_in_99_band"] is not None
                else f"{'-':>10}")
        lines.append(f"{name:<5} {d['unit']:<5} {d['rms']:12.4e} {d['peak']:12.4e} "
                     f"{factor}  {band}   {peaks}")
    roof = summary["roof_acceleration"]
    lines.append(f"roof acceleration: RMS {roof['rms_milli_g']:.3f} milli-g, peak "
                 f"{roof['peak_milli_g']:.3f} milli-g; {roof['criterion']} at "
                 f"{roof['fundamental_hz']:.3f} Hz: {roof['limit_rms_milli_g']:.2f} milli-g "
                 f"RMS ({'within' if roof['within_limit'] else 'EXCEEDED'})")
    from building_vibration.runner import identification_lines
    if summary.get("identification") is not None:
        lines += identification_lines(summary["identification"])
    else:
        lines.append("modal identification: not possible (the log has no /roof/imu and "
                     "/foundation/imu)")
    for problem in summary["problems"]:
        lines.append(f"note: {problem}")
    return "\n".join(lines)


def write_report(source: str | os.PathLike, out_dir: str | os.PathLike, config: Config, *,
                 segment_length: int | None = None) -> str:
    """
    Write the plots and summary.json of a recorded run into ``out_dir`` (new or empty).

    Returns the printed table.

    Raises
    ------
    BagError
        For an unreadable log, one without /state, or an output that holds files.
    """
    out = Path(out_dir)
    if out.exists() and any(out.iterdir()):
        raise BagError(f"report directory {out} is not empty; give a new --output")
    from tqdm import tqdm

    from building_vibration.bag import scan_bag
    total = sum(t.message_count for t in scan_bag(source).topics.values())
    with tqdm(total=total, desc="reading log", unit=" msg", disable=None, leave=False) as bar:
        record = read_run(source, progress=bar.update)
    summary = response_summary(record, config, segment_length)
    figs = report_figures(record, summary)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib.pyplot as plt
    for name, fig in figs.items():
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
    public = {k: v for k, v in summary.items() if not k.startswith("_")}
    (out / "summary.json").write_text(json.dumps(public, indent=1, allow_nan=False))
    return format_report(public, str(out))
