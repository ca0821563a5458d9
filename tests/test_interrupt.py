"""Interrupted runs (SIGINT, SIGTERM): they stop between chunks of the step loop, keep the rows they
have, mark summary.json incomplete with the reason "interrupted", leave no temporary file, print
one line and exit 128 + the signal number, without a traceback (`vsvd_mj.interrupt`).

The command-line tests send the signal to a real `vsvd-mj` process: they wait for the command's
first line (printed, flushed, once the input is validated and the run begins), give the run a
moment to get into its step loop, and signal it. Wherever the signal lands, the outputs must be
consistent; the long scenarios make it land mid-run. The stop latency is printed, not asserted
(timings on a shared machine are noise; the bound asserted only tells "stopped" from "ran on").
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import pytest

import vsvd_mj
from vsvd_mj import interrupt

VSVD_MJ = Path(sys.executable).with_name("vsvd-mj")

LONG = """[scenario]
name = "long"
duration = {duration}
speed_kph = 60.0
[sim]
output_dt = 0.1
[steering]
type = "sine"
t0 = 0.5
amplitude = 0.02
frequency = 0.5
[variants.uncontrolled]
controllers = []
[variants.onoff]
controllers = ["onoff"]
"""
"""A long coasting sine steer (600 s simulated: tens of seconds of wall time), rows every 0.1 s."""


def _leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.name.startswith(".")
                  or p.name.endswith(".part") or ".tmp-" in p.name)


def _cli(args: list[str], cwd: Path, **kw) -> subprocess.Popen:
    cmd = [str(VSVD_MJ)] if VSVD_MJ.exists() else [sys.executable, "-m", "vsvd_mj.cli"]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.Popen([*cmd, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, **kw)


def _interrupt(proc: subprocess.Popen, sig: int, *, settle: float = 1.0, ready=None,
               line: str | None = None) -> tuple[str, str, float]:
    """Wait for the first line on stdout (and the line `line`, and `ready()`, if given), then `settle` s,
    then send `sig`; return (stdout, stderr, seconds from the signal to the exit)."""
    first = proc.stdout.readline()  # the command's "running" line, flushed when the run begins
    assert "running" in first, (first, proc.stderr.read() if proc.poll() is not None else "")
    while line is not None and first.splitlines()[-1].strip() != line:
        more = proc.stdout.readline()  # a variant's "  name ..." line, flushed as it starts
        assert more, "the command ended before the line " + repr(line)
        first += more
    if ready is not None:
        deadline = time.monotonic() + 60
        while not ready() and time.monotonic() < deadline:
            time.sleep(0.05)
    time.sleep(settle)
    assert proc.poll() is None, "the command ended before the signal"
    t0 = time.monotonic()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    waited = time.monotonic() - t0
    print(f"{Path(proc.args[1]).name if len(proc.args) > 1 else proc.args}: stopped {waited:.2f} s after the signal")
    return first + out, err, waited


def _one_line_no_traceback(err: str, sig: int) -> str:
    assert "Traceback" not in err, err
    lines = [s for s in err.splitlines() if s.strip() and "UserWarning" not in s and "warnings.warn" not in s
             and "Perhaps you already have a cluster" not in s and "Hosting the HTTP server" not in s]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"vsvd-mj: interrupted by {signal.Signals(sig).name}: "), lines[0]
    return lines[0]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_run_interrupted_keeps_its_rows_and_the_earlier_complete_files(tmp_path, sig):
    (tmp_path / "short.toml").write_text(LONG.format(duration=0.6))
    (tmp_path / "long.toml").write_text(LONG.format(duration=600.0))
    # an earlier complete run in the same folder
    r = subprocess.run([str(VSVD_MJ), "run", "short.toml", "--out", "out"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out"
    earlier = {p.name: p.read_bytes() for p in out.iterdir()}
    assert json.loads(earlier["summary.json"])["complete"] is True

    proc = _cli(["run", "long.toml", "--out", "out"], tmp_path)
    _, err, waited = _interrupt(proc, sig, line="uncontrolled ...", settle=0.5)
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    line = _one_line_no_traceback(err, sig)
    assert "summary.json: complete false, reason interrupted" in line, line
    assert waited < 10.0, f"{waited:.1f} s: it ran on instead of stopping"
    assert _leftovers(tmp_path) == []

    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["reason"] == "interrupted", summary
    assert summary["source"] == "long.toml"
    # the first variant stopped mid-run (or, had the signal come before its loop, at its start)
    first = summary["variants"]["uncontrolled"]
    assert first["complete"] is False and first["reason"] == "interrupted", first
    assert "interrupted at t = " in first["error"]
    assert 1 <= first["samples"] < 6001
    rows = (out / "uncontrolled.csv").read_text().splitlines()
    assert len(rows) == 1 + first["samples"]  # the partial CSV is whole: header and every row it had
    assert rows[-1].count(",") == rows[0].count(",")
    # the variant that never started: listed, and its earlier complete CSV left as it was
    assert summary["not_run"] == ["onoff"] and "onoff" not in summary["variants"]
    assert (out / "onoff.csv").read_bytes() == earlier["onoff.csv"]


def test_paper_interrupted_writes_the_rows_and_no_figures(tmp_path):
    proc = _cli(["paper", "--out", "out"], tmp_path)
    # at once when dyc starts: the compiled closed loop runs a variant in ~0.1-0.3 s
    _, err, _ = _interrupt(proc, signal.SIGINT, line="dyc ...", settle=0.0)
    assert proc.returncode == 130, err
    _one_line_no_traceback(err, signal.SIGINT)
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["reason"] == "interrupted"
    ran = summary["variants"]
    assert set(ran) | set(summary["not_run"]) == {"desired", "uncontrolled", "dyc", "onoff", "dyc_onoff"}
    assert {"desired", "uncontrolled", "dyc"} <= set(ran)
    for name, s in ran.items():
        assert len((out / f"{name}.csv").read_text().splitlines()) == 1 + s["samples"]
    assert not list(out.glob("*.png")) and not (out / "report.md").exists()
    assert _leftovers(tmp_path) == []


def test_rig_interrupted_keeps_the_finished_runs(tmp_path):
    # 0.5 Hz takes ~27 000 steps, 0.02 Hz ~680 000 (seconds of the rig's Python loop)
    proc = _cli(["rig", "--c", "2546", "--freq", "0.5,0.02", "--out", "out"], tmp_path)
    _, err, _ = _interrupt(proc, signal.SIGTERM, settle=1.0)
    assert proc.returncode == 143, err
    _one_line_no_traceback(err, signal.SIGTERM)
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["reason"] == "interrupted"
    assert summary["runs"] in (0, 1)
    rows = (out / "rig.csv").read_text().splitlines()
    assert rows[0].startswith("f_hz,c,") and len(rows) == 1 + summary["runs"]
    assert not (out / "rig.png").exists()
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("workers", [0, 2], ids=["in-process", "dask"])
def test_sweep_interrupted_writes_the_finished_cases(tmp_path, workers):
    (tmp_path / "long.toml").write_text(LONG.format(duration=600.0))
    (tmp_path / "sweep.toml").write_text(f'[sweep]\nscenario = "long.toml"\nvariants = ["uncontrolled"]\n'
                                         f'workers = {workers}\n[grid]\n"scenario.duration" = [0.6, 600.0, 600.0]\n')
    proc = _cli(["sweep", "sweep.toml", "--out", "out", "--keep-runs"], tmp_path)
    # ready once the first case is kept (results.parquet is written at once): its own files in
    # case_000/ are there earlier, before a dask worker's result reaches the client
    kept = tmp_path / "out" / "results.parquet"
    _, err, waited = _interrupt(proc, signal.SIGTERM, settle=0.5, ready=kept.exists)
    assert proc.returncode == 143, err
    line = _one_line_no_traceback(err, signal.SIGTERM)
    assert "1 of 3 case(s) finished" in line and "sweep.json: complete false" in line, line
    assert waited < 10.0
    out = tmp_path / "out"
    result = json.loads((out / "sweep.json").read_text())
    assert result["complete"] is False and result["reason"] == "interrupted"
    assert result["not_run"] == [1, 2]
    assert [r["case"] for r in result["rows"]] == [0]
    assert len((out / "sweep.csv").read_text().splitlines()) == 2
    assert _leftovers(tmp_path) == []


# --- the mechanism, in this process ------------------------------------------------------------------

def _signal_soon(sig: int, delay: float) -> threading.Timer:
    t = threading.Timer(delay, os.kill, (os.getpid(), sig))
    t.start()
    return t


def test_an_interrupted_run_is_a_bit_identical_prefix_of_the_whole_run():
    """The API raises Interrupted with the partial RunResult; its rows are the whole run's rows
    (chunking the compiled loop for the interrupt check changes no arithmetic)."""
    sc = vsvd_mj.parse_scenario(tomllib.loads(LONG.format(duration=60.0)), source="long.toml")
    sc = sc.with_variants(["uncontrolled"])
    whole = vsvd_mj.run(sc)["uncontrolled"]
    before = signal.getsignal(signal.SIGINT)  # Python's, or SIG_IGN if started in the background
    timers = []
    with pytest.raises(interrupt.Interrupted) as e:  # the signal 0.2 s into the variant's run
        vsvd_mj.run(sc, progress=lambda name: timers.append(_signal_soon(signal.SIGINT, 0.2)))
    timers[0].join()
    assert isinstance(e.value, KeyboardInterrupt) and e.value.exit_code == 130
    part = e.value.partial["uncontrolled"]
    assert not part.complete and part.reason == "interrupted"
    n = len(part.t)
    assert 1 <= n < len(whole.t)
    for k in whole.columns:
        assert part.columns[k].tobytes() == whole.columns[k][:n].tobytes(), k
    # the handlers are as before, and the flag is clear
    assert signal.getsignal(signal.SIGINT) == before
    assert interrupt.pending() == 0


def test_a_signal_after_the_last_check_is_raised_when_the_block_ends():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(interrupt.Interrupted) as e, interrupt.deferred():
        with interrupt.holding():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # the handler runs here: it only sets the flag
        assert interrupt.pending() == signal.SIGTERM
    assert e.value.exit_code == 143 and interrupt.pending() == 0
    assert signal.getsignal(signal.SIGTERM) == before


def test_a_signal_outside_a_step_loop_raises_at_once():
    """Set-up (imports, model compilation) has nothing to keep: it stops at once."""
    with pytest.raises(interrupt.Interrupted) as e, interrupt.deferred():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)
        pytest.fail("the signal did not stop the block")
    assert e.value.exit_code == 130 and interrupt.pending() == 0


def test_a_second_signal_raises_at_once():
    with pytest.raises(interrupt.Interrupted, match="a second signal"), interrupt.deferred(), interrupt.holding():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)
        pytest.fail("the second signal did not stop the block")



MU_SPLIT_ONE_VARIANT = """[scenario]
name = "mu_split_braking"
duration = 9.0
speed_kph = 100.0
mu_left = 1.0
mu_right = 0.3
[manoeuvre]
standard = "mu_split_braking"
brake_t0 = 1.0
brake_decel = 6.0
[variants.uncontrolled]
controllers = ["driver"]
"""


def test_interrupted_manoeuvres_keep_the_finished_ones_and_their_table(tmp_path):
    """`vsvd-mj manoeuvres` stopped after its first manoeuvre: that one's folder and the tables of
    what finished are written (saying where it stopped), the next one never starts."""
    from vsvd_mj.manoeuvres import runner

    folder = tmp_path / "scenarios"
    folder.mkdir()
    (folder / "mu_split_braking.toml").write_text(MU_SPLIT_ONE_VARIANT)
    (folder / "iso7401_step.toml").write_bytes((runner.ROOT / "scenarios" / "iso7401_step.toml").read_bytes())
    out = tmp_path / "out"

    def log(line):  # the first manoeuvre has finished: the signal arrives as its line is printed
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)
        pytest.fail("the signal did not stop run_all")

    with pytest.raises(interrupt.Interrupted) as e, interrupt.deferred():
        runner.run_all(out, only=["iso7401_step", "mu_split_braking"], folder=folder, log=log)
    assert e.value.exit_code == 130 and interrupt.pending() == 0
    # run_all keeps the order of runner.FILES: iso7401_step runs first
    assert "1 of 2 manoeuvre(s) finished" in str(e.value), str(e.value)
    kept = json.loads((out / "manoeuvres.json").read_text())
    assert [m["standard"] for m in kept] == ["iso7401_step"]
    assert json.loads((out / "iso7401_step" / "summary.json").read_text())["complete"] is True
    assert not (out / "mu_split_braking").exists()
    md = (out / "manoeuvres.md").read_text()
    assert "## " in md and "**Interrupted** between two manoeuvres" in md, md
    assert _leftovers(tmp_path) == []
