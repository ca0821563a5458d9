"""Parameter sweeps: the cases (grid, sample), validation before any task, results, resume, interrupts.

The cluster tests are in test_sweep_cluster.py.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import vsvd_mj
from vsvd_mj.cli import main as cli_main
from vsvd_mj.errors import VsvdInputError
from vsvd_mj.output import summarise
from vsvd_mj.sweep import SweepInterrupted, load_sweep, run_sweep
from vsvd_mj.sweep.plot import plot
from vsvd_mj.sweep.results import FZ_COLUMNS, METRICS

BASE = """
[scenario]
duration = {duration}
speed_kph = 60.0
[steering]
type = "step"
t0 = 0.1
amplitude = 0.02
[variants.uncontrolled]
controllers = []
[variants.onoff]
controllers = ["onoff"]
"""


def _files(tmp_path, body: str, sweep: str = 'scenario = "base.toml"\nworkers = 0\n', duration: float = 0.4):
    (tmp_path / "base.toml").write_text(BASE.format(duration=duration))
    s = tmp_path / "sweep.toml"
    s.write_text(f"[sweep]\n{sweep}\n{body}")
    return s


def _alone(spec) -> dict:
    """Every case run by itself, in this process, with the plain API: {(case, variant): summary}."""
    return {(c.number, name): summarise(v) for c in spec.cases for name, v in vsvd_mj.run(c.scenario).items()}


def assert_rows_are_single_runs(rows, spec):
    alone = _alone(spec)
    assert [(r["case"], r["variant"]) for r in rows] == list(alone)  # every case once, in order
    for r in rows:
        s = alone[(r["case"], r["variant"])]
        assert {k: r[k] for k in spec.keys} == spec.cases[r["case"]].values
        assert [r[m] for m in METRICS] == [s.get(m) for m in METRICS]  # bit for bit
        assert [r[f] for f in FZ_COLUMNS] == [s[f"fz_{f[3:6]}"][f[-2:]] for f in FZ_COLUMNS]
        assert r["t_end"] == s["t_end"] and r["error"] == s.get("error")


def test_cases_are_the_grid_product_in_order(tmp_path):
    s = _files(tmp_path, '[grid]\n"scenario.speed_kph" = [40.0, 70.0]\n"strut.model" = ["chain", "equivalent"]\n')
    spec = load_sweep(s)
    assert [(c.values["scenario.speed_kph"], c.values["strut.model"]) for c in spec.cases] == [
        (40.0, "chain"), (40.0, "equivalent"), (70.0, "chain"), (70.0, "equivalent")]
    assert spec.cases[3].scenario.speed == pytest.approx(70 / 3.6)
    assert spec.cases[3].scenario.strut_model == "equivalent"
    assert len({c.key for c in spec.cases}) == 4


def test_serial_sweep_rows_equal_single_runs(tmp_path):
    s = _files(tmp_path, '[grid]\n"steering.amplitude" = [0.01, 0.03]\n')
    run = run_sweep(s, tmp_path / "out")
    assert_rows_are_single_runs(run.rows, run.spec)
    with open(tmp_path / "out" / "sweep.csv") as f:
        csv_rows = list(csv.DictReader(f))
    assert len(csv_rows) == 4 and float(csv_rows[3]["peak_ay"]) == pytest.approx(run.rows[3]["peak_ay"], rel=1e-9)
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["complete"] is True


def test_parquet_has_typed_columns_and_every_row(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    s = _files(tmp_path, '[grid]\n"scenario.speed_kph" = [40.0, 70]\n"strut.model" = ["chain", "equivalent"]\n'
                         '"variants.onoff.current" = [0.5]\n')
    run = run_sweep(s, tmp_path / "out")
    t = pq.read_table(tmp_path / "out" / "results.parquet")
    types = {f.name: str(f.type) for f in t.schema}
    assert types["scenario.speed_kph"] == "double" and types["strut.model"] == "string"
    assert types["complete"] == "bool" and types["peak_ay"] == "double" and types["case"] == "int64"
    assert t.num_rows == 8 and t.column("variant").to_pylist() == ["uncontrolled", "onoff"] * 4
    assert t.drop_columns(["case_key"]).to_pylist() == [{k: v for k, v in r.items() if k != "case_key"}
                                                        for r in run.rows]


ROLLOVER = """
[scenario]
duration = 3.0
speed_kph = 108.0
[steering]
type = "sine"
t0 = 0.2
amplitude = 0.5
frequency = 0.5
cycles = 1.0
"""


def test_a_diverged_case_is_a_row_not_a_stop(tmp_path, capsys):
    # the rollover of test_sim: a 0.5 rad sine at 108 km/h rolls the car over on mu = 1.2 (its
    # static stability factor is 1.13), not on mu = 0.3
    s = _files(tmp_path, '[grid]\n"scenario.mu" = [1.2, 0.3]\n')
    (tmp_path / "base.toml").write_text(ROLLOVER)
    run = run_sweep(s, tmp_path / "out")
    assert [(r["case"], r["complete"]) for r in run.rows] == [(0, False), (1, True)]
    assert "rolled over" in run.rows[0]["error"] and run.rows[1]["error"] is None
    assert run.rows[0]["final_x"] is not None  # the rows up to the rollover still give their summary
    assert 1.0 < run.rows[0]["t_end"] < 3.0 and run.rows[1]["t_end"] == pytest.approx(3.0)
    assert cli_main(["sweep", str(s), "--out", str(tmp_path / "out")]) == 3  # resumed: nothing run, still 3
    assert "case 0 variant uncontrolled: variant 'uncontrolled' diverged" in capsys.readouterr().err


def test_a_bad_tire_file_is_refused_before_any_task(tmp_path):
    (tmp_path / "bad.tir").write_text("[MODEL]\nFITTYP = 5\n")
    s = _files(tmp_path, '[grid]\n"tire.file" = ["bad.tir"]\n')
    with pytest.raises(VsvdInputError, match=r"bad\.tir"):
        run_sweep(s, tmp_path / "out")
    assert not (tmp_path / "out" / "results.parquet").exists()


@pytest.mark.parametrize(("body", "sweep", "match"), [
    ('[grid]\n"steering.amplitude" = [0.01, 5.0]\n', None, r"sweep case 1.*steer"),
    ('[grid]\n"scenario.sped_kph" = [40.0]\n', None, r"did you mean 'speed_kph'"),
    ('[grid]\n"nosuch.key" = [1]\n', None, r"table one of"),
    ('[grid]\n"scenario.speed_kph" = []\n', None, r"non-empty list"),
    ('[grid]\n"scenario.speed_kph" = ["fast"]\n', None, r"'fast' is not a number"),
    ('[grid]\n"variants.nosuch.current" = [1.0]\n', None, r"variants the sweep runs \['uncontrolled', 'onoff'\]"),
    ('[grid]\n"variants.onoff.options.onoff.nosuch" = [1.0]\n', None, r"nosuch: unknown option of the on/off"),
    ('[grid]\n"variants.onoff.current" = [1.0]\n', 'scenario = "base.toml"\nvariants = ["uncontrolled"]\n',
     r"variants the sweep runs \['uncontrolled'\]"),
    ('[grid]\n"scenario.speed_kph" = [40.0]\n', 'scenario = "base.toml"\nworkers = -1\n', r"sweep\.workers"),
    ('[grid]\n"scenario.speed_kph" = [40.0, 50.0]\n[sample]\nn = 60000\n"strut.k1" = [1e5, 4e5]\n', None,
     r"grid: the grid and the sample make 120000 cases \(2 x 60000\); allowed at most 100000"),
    ('[grid]\n"scenario.speed_kph" = [40.0]\n', 'scenario = "base.toml"\nwrkers = 1\n', r"did you mean 'workers'"),
    ('[grid]\n"scenario.speed_kph" = [40.0]\n', 'scenario = "missing.toml"\n', r"missing\.toml: no such file"),
    ('[grid]\n"scenario.speed_kph" = [40.0]\n', 'scenario = "base.toml"\nscheduler = "nowhere"\n',
     r"sweep\.scheduler: 'nowhere' is not a scheduler address"),
    ('[sample]\nn = 4\n"scenario.sped_kph" = [40.0, 90.0]\n', None, r"did you mean 'speed_kph'"),
    ('[sample]\nn = 4\n"scenario.speed_kph" = ["slow", "fast"]\n', None, r"'slow' is not a number"),
    ('[sample]\nn = 4\n"strut.model" = [1.0, 2.0, 3.0]\n', None, r"not a range of two finite numbers"),
    ('[sample]\nn = 4\n"scenario.speed_kph" = [90.0, 40.0]\n', None, r"is empty"),
    ('[sample]\nn = 4\n"scenario.speed_kph" = [40.0, 400.0]\n', None, r"the end 400 of the range"),
    ('[sample]\nn = 4\nmethod = "halton"\n"scenario.speed_kph" = [40.0, 90.0]\n', None, r"'halton' is not one of"),
    ('[sample]\n"scenario.speed_kph" = [40.0, 90.0]\n', None, r"sample\.n: missing"),
    ('[sample]\nn = 0\n"scenario.speed_kph" = [40.0, 90.0]\n', None, r"sample\.n: 0 is out of range"),
    ('[sample]\nn = 4\nsed = 3\n"scenario.speed_kph" = [40.0, 90.0]\n', None, r"did you mean 'seed'"),
    ('[grid]\n"scenario.speed_kph" = [40.0]\n[sample]\nn = 2\n"scenario.speed_kph" = [40.0, 90.0]\n', None,
     r"both in \[grid\] and in \[sample\]"),
])
def test_bad_sweeps_are_refused_before_any_task(tmp_path, monkeypatch, body, sweep, match):
    s = _files(tmp_path, body, sweep) if sweep else _files(tmp_path, body)
    from vsvd_mj.sweep import engine

    def no_task(*a, **k):
        raise AssertionError("a task started")

    monkeypatch.setattr(engine, "run_case", no_task)
    with pytest.raises(VsvdInputError, match=match):
        run_sweep(s, tmp_path / "out")
    assert not (tmp_path / "out" / "results.parquet").exists()


SAMPLE = """[sample]
method = "{method}"
n = {n}
seed = {seed}
"scenario.speed_kph" = [50.0, 100.0]
"strut.k1" = {{range = [5e4, 5e5], scale = "log"}}
"strut.model" = ["chain", "chain-yield", "equivalent"]
"variants.onoff.current" = {{choices = [0.0, 1.0]}}
"""


@pytest.mark.parametrize("method", ["random", "lhs", "sobol"])
def test_sampling_same_seed_same_cases_within_bounds(tmp_path, method):
    def cases(seed, n=32, where="a"):
        d = tmp_path / where
        d.mkdir(exist_ok=True)
        return load_sweep(_files(d, SAMPLE.format(method=method, n=n, seed=seed))).cases

    a, b, c = cases(3), cases(3, where="b"), cases(4)
    assert [x.values for x in a] == [x.values for x in b]
    assert [x.key for x in a] == [x.key for x in b]  # where the files are is not part of a case
    assert [x.values for x in a] != [x.values for x in c]
    v = np.array([x.values["scenario.speed_kph"] for x in a])
    k1 = np.array([x.values["strut.k1"] for x in a])
    assert np.all((v >= 50.0) & (v <= 100.0)) and np.all((k1 >= 5e4) & (k1 <= 5e5))
    assert {x.values["strut.model"] for x in a} == {"chain", "chain-yield", "equivalent"}
    assert {x.values["variants.onoff.current"] for x in a} == {0.0, 1.0}
    # the scenario is the sampled one: speed in m/s, k1 and the onoff variant's current set
    assert a[5].scenario.speed == pytest.approx(a[5].values["scenario.speed_kph"] / 3.6)
    assert a[5].scenario.strut.k1 == a[5].values["strut.k1"]
    assert a[5].scenario.variant("onoff").current == a[5].values["variants.onoff.current"]
    if method != "random":  # stratified: each half of the (log) range holds half the points
        assert np.sum(v < 75.0) == 16 and np.sum(np.log(k1) < np.log(np.sqrt(5e4 * 5e5))) == 16


def test_grid_crossed_with_sample(tmp_path):
    s = _files(tmp_path, '[grid]\n"strut.model" = ["chain", "equivalent"]\n'
                         '[sample]\nn = 4\n"scenario.speed_kph" = [50.0, 100.0]\n')
    spec = load_sweep(s)
    assert [c.values["strut.model"] for c in spec.cases] == ["chain"] * 4 + ["equivalent"] * 4
    speeds = [c.values["scenario.speed_kph"] for c in spec.cases]
    assert speeds[:4] == speeds[4:] and len(set(speeds)) == 4
    assert spec.keys == ("strut.model", "scenario.speed_kph")
    assert spec.notes == ()  # 4 is a power of 2


def test_interrupted_sweep_resumes_with_only_the_missing_cases(tmp_path):
    s = _files(tmp_path, '[grid]\n"scenario.speed_kph" = [50.0, 60.0, 70.0, 80.0]\n'
                         '"steering.amplitude" = [0.01, 0.03]\n', duration=0.3)
    out = tmp_path / "out"
    seen = []

    def stop_after_three(r):
        seen.append(r.index)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as e:
        run_sweep(s, out, on_result=stop_after_three)
    assert e.value.exit_code == 130 and e.value.run.computed == 3
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["complete"] is False and doc["reason"] == "interrupted" and doc["cases_done"] == 3
    assert doc["not_run"] == [n for n in range(8) if n not in seen]
    assert len(list(csv.DictReader(open(out / "sweep.csv")))) == 6
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left
    computed, settings = [], []

    def check_settings(engine, to_run, reused):  # the LocalCluster's workers got the engine's quieter settings
        settings.append(engine.client.run(_dask_settings))

    run = run_sweep(s, out, workers=2, on_result=lambda r: computed.append(r.index),  # on a LocalCluster now
                    on_start=check_settings)
    assert run.reused == 3 and run.computed == 5 and sorted(computed) == [3, 4, 5, 6, 7]
    assert len(settings[0]) == 2 and all(v == _engine().LOCAL_CONFIG for v in settings[0].values()), settings
    assert_rows_are_single_runs(run.rows, run.spec)
    again = run_sweep(s, out)
    assert again.computed == 0 and again.reused == 8 and again.rows == run.rows


def _engine():
    from vsvd_mj.sweep import engine

    return engine


def _dask_settings() -> dict:
    """On a worker: the values of the settings the engine gives a LocalCluster."""
    import dask

    return {k: dask.config.get(k) for k in _engine().LOCAL_CONFIG}


def test_a_changed_sweep_into_the_same_folder_is_refused_or_restarted(tmp_path, capsys):
    s = _files(tmp_path, '[grid]\n"steering.amplitude" = [0.01]\n')
    out = tmp_path / "out"
    assert cli_main(["sweep", str(s), "--out", str(out), "--no-progress"]) == 0
    # how it runs is not what it computes: more workers resume the same sweep
    s.write_text(s.read_text().replace("workers = 0", "workers = 3"))
    assert cli_main(["sweep", str(s), "--out", str(out), "--workers", "0"]) == 0
    assert "0 computed, 1 already" in capsys.readouterr().out
    s.write_text(s.read_text().replace("[0.01]", "[0.01, 0.02]"))
    assert cli_main(["sweep", str(s), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "different sweep" in err[0] and "--restart" in err[0]
    assert cli_main(["sweep", str(s), "--out", str(out), "--restart", "--workers", "0"]) == 0
    assert "2 computed, 0 already" in capsys.readouterr().out


def test_kept_runs_are_the_cases_csvs(tmp_path):
    s = _files(tmp_path, '[grid]\n"steering.amplitude" = [0.01]\n')
    run_sweep(s, tmp_path / "out", keep_runs=True)
    d = np.genfromtxt(tmp_path / "out" / "case_000" / "onoff.csv", delimiter=",", names=True)
    assert d["t"][-1] == pytest.approx(0.4)


def test_plot_draws_a_metric_against_a_swept_key(tmp_path):
    s = _files(tmp_path, '[grid]\n"scenario.speed_kph" = [50.0, 70.0]\n"strut.model" = ["chain", "equivalent"]\n',
               duration=0.3)
    out = tmp_path / "out"
    assert cli_main(["sweep", str(s), "--out", str(out), "--plot", "--metric", "final_speed"]) == 0
    png = out / "sweep_final_speed_vs_scenario.speed_kph.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli_main(["sweep", "--plot", str(out), "--x", "strut.model"]) == 2  # not numeric
    with pytest.raises(VsvdInputError, match=r"'peak_a' is not a metric.*did you mean 'peak_ay'"):
        plot(out, metric="peak_a")
    assert plot(out) == out / "sweep_peak_ay_vs_scenario.speed_kph.png"


def test_sigterm_keeps_the_finished_cases_and_a_rerun_computes_the_rest(tmp_path):
    s = _files(tmp_path, '[grid]\n"scenario.speed_kph" = [50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0]\n'
                         '"steering.amplitude" = [0.01, 0.03]\n', duration=2.0)
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "vsvd_mj.cli", "sweep", str(s), "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / "results.parquet").exists() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 143, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "interrupted by SIGTERM: " in err and "case(s) finished" in err, err
    doc = json.loads((out / "sweep.json").read_text())
    kept = doc["cases_done"]
    assert doc["reason"] == "interrupted" and 1 <= kept < 16 and len(doc["not_run"]) == 16 - kept
    assert not [f for f in os.listdir(out) if f.startswith(".")]
    run = run_sweep(s, out)
    assert run.reused == kept and run.computed == 16 - kept and len(run.rows) == 32


def test_a_worker_builds_the_car_and_reads_the_tire_once(tmp_path):
    # what a worker keeps between cases: the compiled MJCF (each run gets its own copy, so a
    # damper's state in dof_damping stays its own) and the tire built from the shipped coefficients
    from vsvd_mj import model
    from vsvd_mj.sim import CarRun
    from vsvd_mj.sweep import engine

    s = _files(tmp_path, '[grid]\n"steering.amplitude" = [0.01, 0.02, 0.03]\n'
                         '"strut.model" = ["chain", "equivalent"]\n', duration=0.1)
    spec = load_sweep(s)
    model._compiled.cache_clear()
    engine._TIRES.clear()
    results = engine.run_cases(spec.scenarios, workers=0)
    assert all(r.complete for r in results)
    assert model._compiled.cache_info().misses == 1  # 6 cases x 2 variants, one compile
    assert len(engine._TIRES) == 1
    xml = CarRun(spec.scenarios[0], spec.scenarios[0].variants[0]).xml
    a, _ = model.compile_car(xml)
    b, _ = model.compile_car(xml)
    a.dof_damping[:] = 0.0
    assert a is not b and b.dof_damping.any()


def test_progress_bar_counts_and_stays_off_without_a_terminal():
    import io

    from vsvd_mj.sweep.progress import Progress

    quiet = io.StringIO()
    p = Progress(3, stream=quiet)  # a StringIO is not a terminal: nothing drawn
    p.update()
    p.update(failed=True)
    p.close()
    assert quiet.getvalue() == "" and p.done == 2 and p.failed == 1
    assert p.line().startswith("[################........] 2/3 cases  1 failed")
    shown = io.StringIO()
    p = Progress(2, stream=shown, enabled=True)
    p.update()
    p.update()
    p.close()
    assert shown.getvalue().count("\r") >= 1 and "2/2 cases  0 failed" in shown.getvalue()
    assert shown.getvalue().endswith("\n")


def test_a_case_the_cluster_lost_gets_no_row_and_is_computed_next_time(tmp_path):
    from vsvd_mj.sweep.engine import CaseResult, summaries
    from vsvd_mj.sweep.results import ResultStore

    s = _files(tmp_path, '[grid]\n"steering.amplitude" = [0.01, 0.02]\n', duration=0.1)
    spec = load_sweep(s)
    store = ResultStore(tmp_path, spec)
    store.add(CaseResult(index=0, complete=True, value=summaries(vsvd_mj.run(spec.cases[0].scenario))))
    store.add(CaseResult(index=1, complete=False, error="KilledWorker: ...", lost=True))
    store.finish(lost=[1])
    assert store.missing() == [1] and [r["case"] for r in store.rows()] == [0, 0]
    assert json.loads((tmp_path / "sweep.json").read_text())["lost"] == [1]
    run = run_sweep(s, tmp_path)
    assert run.reused == 1 and run.computed == 1 and [r["case"] for r in run.rows] == [0, 0, 1, 1]


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="no /proc: wake-ups are counted on Linux only")
def test_bench_counts_a_sleep_as_a_wake_up():
    from vsvd_mj.sweep.bench import _wakeups

    before = _wakeups()
    for _ in range(3):
        time.sleep(0.005)  # each sleep gives the core away: a voluntary context switch
    assert _wakeups() >= before + 3
