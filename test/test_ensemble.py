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

"""Ensembles: engines agree, peak theory, exceedance, a killed worker, resuming."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from building_vibration import ensemble as E
from building_vibration.cli import main
from building_vibration.config import load_config

REPO = Path(__file__).resolve().parents[1]
RATE = 20.0  # Hz: the peaks of the sway mode (0.29 Hz) need no more, and it is cheap


def small(samples=6, duration=120.0, **kw):
    return E.EnsembleSpec(load_config(), samples=samples, seed=7, duration=duration,
                          rate=RATE, **kw)


def test_the_table_is_the_same_serial_on_2_processes_and_on_a_dask_localcluster():
    pytest.importorskip("dask.distributed")
    spec = small(samples=3, vary=(("wind.mean_speed", (20.0, 35.0)),),
                 sample=(("soil.E_d", E.Distribution("lognormal", (3e8, 0.3))),))
    serial = E.run_ensemble(spec, engine="serial")
    assert [r["id"] for r in serial] == list(range(6))
    assert [r["wind.mean_speed"] for r in serial] == [20.0] * 3 + [35.0] * 3
    # the same Latin-hypercube draws at every grid point, three strata of (0, 1)
    draws = [r["soil.E_d"] for r in serial]
    assert draws[:3] == draws[3:] and len(set(draws)) == 3
    environ = dict(os.environ)
    assert E.run_ensemble(spec, engine="processes", workers=2, batch_size=1) == serial
    assert E.run_ensemble(spec, engine="dask", workers=2, batch_size=2) == serial
    # neither engine leaves its workers' settings in this process's environment (dask's
    # MALLOC_TRIM_THRESHOLD_ there made every later worker 1.8x slower, measured)
    assert dict(os.environ) == environ
    # a realisation alone gives its row again (its seed is its spawn key)
    assert E.run_realisation(spec, spec.realisations()[4]) == serial[4]
    # a stronger wind gives larger peaks (each of the three pairs shares its soil draw)
    for k in range(3):
        assert serial[3 + k]["y2_peak_m"] > serial[k]["y2_peak_m"]


def test_a_streamed_realisation_keeps_the_statistics_of_its_whole_record():
    from building_vibration.structure import reaction_model
    spec = small(samples=2, duration=2000.0)   # 40,000 samples: three blocks
    r = spec.realisations()[1]
    row = E.run_realisation(spec, r)
    _, u, y, params = E._record(spec, r)
    whole = E.statistics(y[:, :6], y[:, 12:18], reaction_model(params).forces(
        y[:, :6], y[:, 6:12], u[:, :6]), params.c)
    for key, value in whole.items():
        if math.isnan(value):   # the vertical DOFs: not moved by the wind
            assert math.isnan(row[key]) and key[0] == "z", key
        else:
            assert row[key] == pytest.approx(value, rel=1e-12), key
    assert row["y2_peak_m"] == pytest.approx(np.abs(y[:, 4]).max(), rel=1e-12)


def test_recorded_motions_scale_the_response_by_their_intensity(tmp_path):
    # a linear model at rest under a record alone: every peak scales with the record
    args = ["ensemble", "--samples", "1", "--duration", "30", "--serial",
            "--set", "excitation.wind=false", "--records",
            str(REPO / "config" / "records" / "*.AT2"),
            "--vary", "ground_motion.record_scale=0.5,2", "--output", str(tmp_path / "r")]
    assert main(args) == 0
    with (tmp_path / "r" / "table.csv").open() as fh:
        half, double = list(csv.DictReader(fh))
    assert half["ground_motion.record"].endswith("synthetic_pulse.AT2")
    for key in ("y2_peak_m", "roof_accel_peak_m_s2", "base_shear_peak_N"):
        assert float(double[key]) == pytest.approx(4 * float(half[key]), rel=1e-9), key
    assert float(half["y2_peak_m"]) > 0


def test_an_existing_dask_cluster_runs_the_same_table():
    distributed = pytest.importorskip("dask.distributed")
    spec = small(samples=3, duration=60.0)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        rows = E.run_ensemble(spec, engine="dask", scheduler=cluster.scheduler_address)
    assert rows == E.run_ensemble(spec, engine="serial")


def test_seeds_are_the_seedsequence_spawn_children():
    spec = small(samples=4)
    children = np.random.SeedSequence(7).spawn(4)
    for r, child in zip(spec.realisations(), children):
        a = E.realisation_rng(spec, r).random(3)
        assert np.array_equal(a, np.random.default_rng(child).random(3))


def test_the_mean_peak_factor_of_y2_agrees_with_gaussian_peak_theory():
    from building_vibration.excitation import build_scenario
    from building_vibration.monitor import exact_response_psd
    from building_vibration.parameters import resolve
    from building_vibration.structure import assemble
    duration = 600.0
    spec = small(samples=60, duration=duration)
    rows = E.run_ensemble(spec, engine="processes", workers=2)
    pf = np.array([r["y2_peak_factor"] for r in rows])
    se = pf.std(ddof=1) / math.sqrt(len(pf))
    config = load_config()
    params = resolve(config)
    scenario = replace(build_scenario(config, params), rate=RATE)
    f = np.linspace(0.0, RATE / 2, 100001)
    g = exact_response_psd(assemble(params), scenario, f)[:, 4]
    m0, m1, m2 = (np.trapezoid(f ** k * g, f) for k in range(3))
    vanmarcke = E.gaussian_peak_factor(m0, m1, m2, duration)
    davenport = E.gaussian_peak_factor(m0, m1, m2, duration, "davenport")
    # Davenport counts every crossing; a broad-band y2 (bandwidth 0.6) has clumped ones
    assert vanmarcke < davenport
    assert abs(pf.mean() - vanmarcke) < 3 * se, (pf.mean(), vanmarcke, se)
    assert abs(pf.mean() - davenport) < 3 * se, (pf.mean(), davenport, se)
    # and the spread of the peak factor is the Gumbel one, pi / sqrt(6) / sqrt(2 ln nu T)
    x = math.sqrt(2 * math.log(2 * math.sqrt(m2 / m0) * duration))
    assert pf.std(ddof=1) == pytest.approx(math.pi / math.sqrt(6) / x, rel=0.35)


def test_exceedance_probabilities_match_an_independent_count():
    rows = [{"id": i, **{k: 0.0 for k in E.STATISTICS}} for i in range(40)]
    rng = np.random.default_rng(3)
    values = rng.gumbel(2.0, 0.5, size=40)
    for r, v in zip(rows, values):
        r["roof_accel_peak_milli_g"] = float(v)
    summary = E.summarise(rows, [("roof_accel_peak_milli_g", 2.5)])
    (e,) = summary["exceedance"]
    k = sum(1 for v in values if v > 2.5)
    assert e["exceeded"] == k and e["of"] == 40 and e["probability"] == k / 40
    # Wilson score interval by hand
    z, p, n = 1.959963984540054, k / 40, 40
    mid = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert e["ci95"] == pytest.approx([mid - half, mid + half], rel=1e-9)
    stats = summary["statistics"]["roof_accel_peak_milli_g"]
    assert stats["mean"] == pytest.approx(values.mean())
    assert stats["quantiles"]["0.5"] == pytest.approx(np.median(values))
    # 40 Gumbel draws: the fit finds the scale within its sampling error
    assert stats["gumbel"]["scale"] == pytest.approx(0.5, rel=0.35)


def spawned_workers(psutil):
    """
    This process's spawned worker children that are alive.

    A killed worker stays a zombie until reaped, and asking it for its command line
    raises (seen once in a full-suite run).
    """
    alive = []
    for p in psutil.Process().children(recursive=True):
        try:
            if "spawn_main" in " ".join(p.cmdline()):
                alive.append(p)
        except psutil.Error:
            continue
    return alive


def test_a_killed_worker_loses_no_realisation():
    pytest.importorskip("dask.distributed")
    psutil = pytest.importorskip("psutil")
    spec = small(samples=8)
    killed = []

    def kill_one(_n):
        if killed:
            return
        # the LocalCluster's nannies run here; each starts its worker as a spawned child
        workers = spawned_workers(psutil)
        if workers:
            workers[-1].kill()
            killed.append(workers[-1].pid)

    rows = E.run_ensemble(spec, engine="dask", workers=2, batch_size=1, progress=kill_one)
    assert killed
    assert rows == E.run_ensemble(spec, engine="serial")


def test_a_killed_local_worker_is_one_clear_error_and_the_run_resumes(tmp_path):
    psutil = pytest.importorskip("psutil")
    spec = small(samples=8)
    partial = tmp_path / "partial.jsonl"

    def kill_one(_n):
        workers = spawned_workers(psutil)
        if workers:
            workers[-1].kill()

    with pytest.raises(E.EnsembleError, match="a worker process died .* the same command "
                                              "resumes"):
        E.run_ensemble(spec, engine="processes", workers=2, batch_size=1, partial=partial,
                       progress=kill_one)
    assert E.run_ensemble(spec, engine="processes", workers=2, partial=partial) == \
        E.run_ensemble(spec, engine="serial")


def test_an_interrupted_ensemble_resumes_to_the_same_table(tmp_path):
    args = ["ensemble", "--samples", "12", "--duration", "120", "--rate", str(RATE),
            "--seed", "4", "--serial", "--batch-size", "1"]
    out = tmp_path / "ens"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "building_vibration", *args,
                             "--output", str(out)], env=env, stderr=subprocess.PIPE,
                            text=True)
    partial = out / "partial.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not partial.exists() or
                                            len(partial.read_text().splitlines()) < 4):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "realisations are in" in err and "the same command resumes" in err
    assert "Traceback" not in err
    done = len(partial.read_text().splitlines()) - 1
    assert 3 <= done < 12
    assert main([*args, "--output", str(out)]) == 0
    assert not partial.exists()
    assert main([*args, "--output", str(tmp_path / "whole")]) == 0
    assert (out / "table.csv").read_text() == (tmp_path / "whole" / "table.csv").read_text()
    import pyarrow.parquet as pq
    table = pq.read_table(out / "table.parquet").to_pylist()
    with (out / "table.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["id"] for r in table] == list(range(12))
    assert [float(r["y2_peak_m"]) for r in rows] == [r["y2_peak_m"] for r in table]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["realisations"] == 12
    import matplotlib.image
    for png in ("histograms.png", "exceedance.png"):
        image = matplotlib.image.imread(out / png)
        assert image.shape[0] > 300 and image[..., :3].std() > 0.05, png  # not blank
    # a finished ensemble is never overwritten; another ensemble's partial is refused
    assert main([*args, "--output", str(out)]) == 2


def test_a_row_cut_by_the_interruption_is_run_again(tmp_path):
    spec = small(samples=4, duration=20.0)
    partial = tmp_path / "partial.jsonl"
    full = E.run_ensemble(spec, engine="serial", partial=partial)
    lines = partial.read_text().splitlines()   # the fingerprint, then rows 0..3
    partial.write_text("\n".join(lines[:3]) + "\n" + lines[3][:40])   # row 2 cut short
    ran = []
    assert E.run_ensemble(spec, engine="serial", partial=partial,
                          progress=ran.append) == full
    assert ran == [2, 1, 1]   # two kept, then the two others run again (a batch each)
    assert E.run_ensemble(spec, engine="serial", partial=partial) == full
    with pytest.raises(E.EnsembleError, match="a partial result of another ensemble"):
        E.run_ensemble(replace(spec, seed=8), engine="serial", partial=partial)


def test_only_re_runs_one_realisation_with_its_record(tmp_path, capsys):
    from building_vibration.runlog import read_run
    args = ["ensemble", "--samples", "3", "--duration", "60", "--rate", str(RATE), "--seed",
            "2", "--serial"]
    assert main([*args, "--output", str(tmp_path / "all")]) == 0
    capsys.readouterr()
    assert main([*args, "--output", str(tmp_path / "one"), "--only", "1"]) == 0
    row = json.loads(capsys.readouterr().out.split("written:")[0])
    with (tmp_path / "all" / "table.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert row["y2_peak_m"] == float(table[1]["y2_peak_m"])
    run = read_run(tmp_path / "one" / "realisation_1.mcap")
    assert np.abs(run.state[:, 4]).max() == pytest.approx(row["y2_peak_m"], rel=1e-12)


@pytest.mark.parametrize("extra, message", [
    (["--vary", "wind.nope=1,2"], "--vary wind.nope=1"),
    (["--vary", "wind.mean_speed=20,1e308"], "--vary wind.mean_speed=1e+308"),
    (["--sample", "soil.E_d=lognormal(1, 2, 3)"], "lognormal takes 2 numbers, got 3"),
    (["--sample", "soil.E_d=weibull(1, 2)"], "unknown distribution 'weibull'"),
    (["--sample", "soil.E_d=normal(1, -2)"], "needs std > 0"),
    (["--threshold", "nope=1"], "--threshold nope: not a statistic"),
    (["--samples", "0"], "--samples 0: allowed 1 to 10000000"),
    (["--duration", "1e308"], "--duration 1e+308: allowed 1 to 86400 s"),
    (["--records", "/nonexistent/*.AT2"], "matches no file"),
    (["--only", "99"], "--only 99: allowed 0 to"),
    (["--rate", "5000", "--set", "wind.load_kernel_duration=3600"],
     "wind.load_kernel_duration = 3600 s at 5000 Hz needs about"),
    (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9: cannot connect"),
])
def test_bad_ensemble_input_is_one_line_and_exit_2(tmp_path, capsys, extra, message):
    if "--scheduler" in extra:
        pytest.importorskip("dask.distributed")
    args = ["ensemble", "--samples", "2", "--duration", "10", "--rate", "20",
            "--output", str(tmp_path / "e")]
    argv = args + extra if "--samples" not in extra else args[:1] + extra + args[3:]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "e" / "table.csv").exists()
