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
The files of an ensemble: the table (Parquet and CSV), summary.json and the plots.

Every file is written under a temporary name and moved into place when complete.
``table.parquet`` needs pyarrow (``pip install 'building_vibration[ensemble]'``);
without it the CSV is written and the summary says so.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from building_vibration.ensemble import STATISTICS

__all__ = ["write_outputs", "format_summary", "PLOTTED"]

#: the statistics drawn (histogram and exceedance curve each)
PLOTTED = ("y2_peak_m", "roof_accel_peak_milli_g", "base_shear_peak_N",
           "soil_moment_peak_N_m")


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.partial-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _columns(rows: list[dict[str, Any]]) -> list[str]:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    inputs = [k for k in keys if k != "id" and k not in STATISTICS]
    return ["id", *inputs, *STATISTICS]


def write_table(rows: list[dict[str, Any]], out: Path) -> list[str]:
    """table.csv and (with pyarrow) table.parquet; returns the files written."""
    columns = _columns(rows)

    def write_csv(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(columns)
            for r in rows:
                w.writerow(["" if r.get(c) is None else
                            (repr(r[c]) if isinstance(r[c], float) else r[c])
                            for c in columns])

    _atomic(out / "table.csv", write_csv)
    written = ["table.csv"]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    _atomic(out / "table.parquet", lambda tmp: pq.write_table(table, tmp))
    return written + ["table.parquet"]


def write_plots(rows: list[dict[str, Any]], summary: dict[str, Any], out: Path) -> list[str]:
    """Histograms with the Gumbel fit, and exceedance curves, of :data:`PLOTTED`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import scipy.stats
    fig_h, axes_h = plt.subplots(2, 2, figsize=(10, 7))
    fig_e, axes_e = plt.subplots(2, 2, figsize=(10, 7))
    for name, ah, ae in zip(PLOTTED, axes_h.ravel(), axes_e.ravel()):
        x = np.sort(np.array([r[name] for r in rows], dtype=float))
        x = x[np.isfinite(x)]
        if not len(x):
            continue
        ah.hist(x, bins=max(5, min(50, int(math.sqrt(len(x))))), density=True, alpha=0.6,
                label=f"{len(x)} realisations")
        fit = (summary["statistics"].get(name) or {}).get("gumbel")
        if fit:
            grid = np.linspace(x[0], x[-1], 200)
            ah.plot(grid, scipy.stats.gumbel_r.pdf(grid, fit["location"], fit["scale"]),
                    "C1", label="Gumbel fit")
        ah.set_xlabel(STATISTICS[name])
        ah.set_ylabel("probability density")
        ah.legend(fontsize=8)
        exceed = 1.0 - np.arange(len(x)) / len(x)
        ae.semilogy(x, exceed, "C0.", ms=3, label="ensemble")
        if fit:
            ae.semilogy(x, scipy.stats.gumbel_r.sf(x, fit["location"], fit["scale"]), "C1",
                        label="Gumbel fit")
        ae.set_xlabel(STATISTICS[name])
        ae.set_ylabel("exceedance probability")
        ae.legend(fontsize=8)
    files = []
    for fig, name in ((fig_h, "histograms.png"), (fig_e, "exceedance.png")):
        fig.tight_layout()
        _atomic(out / name, lambda tmp, fig=fig: fig.savefig(tmp, dpi=80, format="png"))
        plt.close(fig)
        files.append(name)
    return files


def write_outputs(rows: list[dict[str, Any]], summary: dict[str, Any], out: Path) -> list[str]:
    """All the files of a finished ensemble in ``out`` (a directory that exists)."""
    files = write_table(rows, out)
    if "table.parquet" not in files:
        summary = {**summary, "note": "table.parquet not written: pyarrow is not installed"}
    _atomic(out / "summary.json", lambda tmp: tmp.write_text(
        json.dumps(summary, indent=1, allow_nan=False) + "\n"))
    return files + ["summary.json"] + write_plots(rows, summary, out)


def format_summary(summary: dict[str, Any]) -> str:
    """The printed summary: the main peaks and the exceedance probabilities."""
    lines = [f"{summary['realisations']} realisations"]
    lines.append(f"{'statistic':<26} {'mean':>12} {'std':>12} {'5 %':>12} {'50 %':>12} "
                 f"{'95 %':>12}")
    for name in ("y2_peak_m", "y2_peak_factor", "roof_accel_peak_milli_g",
                 "roof_accel_rms_m_s2", "base_shear_peak_N", "soil_moment_peak_N_m"):
        s = summary["statistics"].get(name)
        if s is None:
            continue
        q = s["quantiles"]
        lines.append(f"{name:<26} {s['mean']:12.4g} {s['std']:12.4g} {q['0.05']:12.4g} "
                     f"{q['0.5']:12.4g} {q['0.95']:12.4g}")
    for e in summary["exceedance"]:
        lo, hi = e["ci95"] or (math.nan, math.nan)
        lines.append(f"P({e['statistic']} > {e['threshold']:g}) = {e['exceeded']}/{e['of']} "
                     f"= {e['probability']:.4g} (95 % Wilson interval {lo:.4g} to {hi:.4g})")
    return "\n".join(lines)
