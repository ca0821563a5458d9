"""Bad input is refused with one clear line, exit status 2 and no traceback; outputs are never
half-written.

Every case goes through the command line (`vsvd-mj run FILE --out DIR` in a subprocess) and through
the Python API (`vsvd_mj.run(FILE)`), which must raise `vsvd_mj.VsvdInputError` with the very text
the command line prints after "vsvd-mj: error: ". The message must name the file and the key and,
where a range applies, the allowed range. `vsvd-mj --debug run ...` shows the traceback instead.
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

import vsvd_mj
from vsvd_mj import output
from vsvd_mj.scenario import DEFAULT_TIRE, Scenario

from .conftest import PAPER

PAPER_TEXT = PAPER.read_text()
TIR_TEXT = DEFAULT_TIRE.read_text()
VSVD_MJ = Path(sys.executable).with_name("vsvd-mj")
MAX_DT = Scenario().max_dt()


def _replace(old: str, new: str, text: str = PAPER_TEXT) -> str:
    assert text.count(old) == 1, f"{old!r} is not exactly once in the file"
    return text.replace(old, new)


def _tir_replace(key: str, line: str) -> str:
    lines = TIR_TEXT.splitlines()
    hits = [i for i, s in enumerate(lines) if s.split("=")[0].strip() == key]
    assert len(hits) == 1, key
    lines[hits[0]] = line
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Case:
    scenario: str | bytes | None
    """Contents of bad.toml (None: no such file)."""
    expect: tuple[str, ...]
    """Substrings the one-line message must contain (besides the file name)."""
    files: dict[str, str | bytes] = field(default_factory=dict)
    """Further files beside the scenario (a TIR file)."""
    names: str = "bad.toml"
    """The file the message must name."""


TIRED = '\n[tire]\nfile = "{}"\n'
STEP = 'type = "step"\nt0 = 0.5\namplitude = 0.1\nrise_time = 0.0     # the paper\'s step: no rise time'
CASES = {
    "unknown key": Case(_replace("duration = 6.0", "duraton = 6.0"),
                        ("scenario.duraton", "unknown key 'duraton'", "did you mean 'duration'?")),
    "unknown table": Case(PAPER_TEXT + "\n[vehicel]\nmass = 1000.0\n", ("vehicel", "did you mean 'vehicle'?")),
    "unknown vehicle field": Case(PAPER_TEXT + "\n[vehicle]\nmas = 1000.0\n", ("vehicle.mas", "did you mean 'mass'?")),
    "wrong type": Case(_replace("duration = 6.0", 'duration = "six"'), ("scenario.duration", "'six' is not a number")),
    "wrong type of a list": Case(_replace('controllers = []    # nominal', 'controllers = "onoff" # nominal'),
                                 ("variants.uncontrolled.controllers", "is a str, expected a list")),
    "missing duration": Case(_replace("duration = 6.0\n", ""), ("scenario.duration", "missing required key")),
    "negative mass": Case(PAPER_TEXT + "\n[vehicle]\nmass = -1000.0\n", ("vehicle.mass", "-1000.0", "allowed (0, inf")),
    "mu = 0": Case(_replace("mu = 1.0", "mu = 0.0"), ("scenario.mu", "0.0", "allowed (0, 2]")),
    "mu_left < 0": Case(_replace("mu = 1.0", "mu_left = -0.5\nmu_right = 1.0"),
                        ("scenario.mu_left", "-0.5", "allowed (0, 2]")),
    "mu and mu_left": Case(_replace("mu = 1.0", "mu = 1.0\nmu_left = 0.5"), ("scenario.mu", "either mu or mu_left")),
    "steer beyond the joint range": Case(_replace("amplitude = 0.1", "amplitude = 0.7"),
                                         ("steering", "0.7 rad", "allowed [0, 0.6] rad", "vehicle.steer_max")),
    "dt above what the strut chain holds": Case(_replace("dt = 0.001 ", "dt = 0.002 "),
                                                ("sim.dt", "0.002", f"allowed [1e-05, {MAX_DT:g}] s")),
    "control_dt not a multiple of dt": Case(_replace("control_dt = 0.005", "control_dt = 0.0055"),
                                            ("sim.control_dt", "0.0055", "integer multiple of sim.dt = 0.001")),
    "output_dt not a multiple of dt": Case(_replace("output_dt = 0.01 ", "output_dt = 0.0125 "),
                                           ("sim.output_dt", "0.0125", "integer multiple of sim.dt")),
    "MR damper lag < 0": Case(PAPER_TEXT + "\n[mr]\ntau = -1.0\n", ("mr.tau", "-1.0", "allowed [0, inf")),
    "current above the MR damper's i_max": Case(PAPER_TEXT + "\n[mr]\ni_max = 1.0\n[variants.x]\ncurrent = 1.5\n",
                                                ("variants.x.current", "1.5", "allowed [0, 1] A")),
    "unknown strut model": Case(_replace('model = "chain" ', 'model = "chian" '),
                                ("strut.model", "'chian'", "did you mean 'chain'?")),
    "unknown controller": Case(_replace('controllers = ["onoff"]', 'controllers = ["onof"]'),
                               ("variants.onoff.controllers", "'onof'", "did you mean 'onoff'?")),
    "not TOML": Case("this is [not toml", ("is not valid TOML", "line 1")),
    "not UTF-8": Case(b"\xff\xfe[scenario]\nduration = 1.0\n", ("is not UTF-8",)),
    "missing file": Case(None, ("no such file",)),
    "garbage TIR text": Case(PAPER_TEXT + TIRED.format("garbage.tir"), ("line 1",),
                             files={"garbage.tir": "this is not a tyre file\nat all\n"}, names="garbage.tir"),
    "garbage TIR bytes": Case(PAPER_TEXT + TIRED.format("garbage.tir"), ("binary data",),
                              files={"garbage.tir": bytes(np.random.default_rng(7).integers(0, 256, 3000,
                                                                                            dtype=np.uint8))},
                              names="garbage.tir"),
    "TIR value out of range": Case(PAPER_TEXT + TIRED.format("soft.tir"),
                                   ("VERTICAL_STIFFNESS", "-5.0", "allowed (0, inf", "N/m"),
                                   files={"soft.tir": _tir_replace("VERTICAL_STIFFNESS", "VERTICAL_STIFFNESS = -5")},
                                   names="soft.tir"),
    # settings bounded by what they mean (issue: a controller that never ran, an int64 stride)
    "control_dt beyond the duration": Case(_replace("control_dt = 0.005", "control_dt = 9223372036855000.0"),
                                           ("sim.control_dt", "9223372036855000.0", "allowed [0.001, 6] s",
                                            "at most scenario.duration")),
    "output_dt beyond the duration": Case(_replace("output_dt = 0.01 ", "output_dt = 9223372036855000.0 "),
                                          ("sim.output_dt", "allowed [0.001, 6] s")),
    "time series beyond the memory budget": Case(
        _replace("duration = 6.0", "duration = 3600.0").replace("output_dt = 0.01 ", "output_dt = 0.001 "),
        ("scenario.duration/sim.output_dt", "GiB", "allowed at most 2 GiB")),
    "a duration integer beyond any float": Case(_replace("duration = 6.0", "duration = 1" + "0" * 400),
                                                ("scenario.duration", "is not a finite number")),
    "a strut node no step resolves": Case(_replace('model = "chain" ', 'node_mass = 1e-6\nmodel = "chain" '),
                                          ("strut.k1/strut.k2/strut.node_mass", "allowed up to 150000 rad/s")),
    "an on/off deadband that never acts": Case(PAPER_TEXT + "\n[variants.onoff.options.onoff]\ndeadband = 5.0\n",
                                               ("variants.onoff.options.onoff", "deadband", "allowed [0, 1) rad/s")),
    "a reference plant option out of range": Case(PAPER_TEXT + "\n[variants.desired.options.reference]\nv_min = -1.0\n",
                                                  ("variants.desired.options.reference", "v_min", "-1.0",
                                                   "allowed (0, inf) m/s")),
    "a DYC that may not brake": Case(PAPER_TEXT + "\n[variants.dyc.options.dyc]\nbrake_max = 0.0\n",
                                     ("variants.dyc.options.dyc", "brake_max", "allowed (0, ")),
    "a DYC surface too big to build": Case(PAPER_TEXT + "\n[variants.dyc.options.dyc]\ngrid_subdivisions = 100\n",
                                           ("grid_subdivisions", "points; allowed at most 40000")),
    "steering table not increasing": Case(_replace(STEP, 'type = "table"\nt = [0.0, 2.0, 1.0]\ndelta = [0, 0.1, 0.1]'),
                                          ("steering.t", "t is not increasing at index 2")),
    "steering table lengths differ": Case(_replace(STEP, 'type = "table"\nt = [0.0, 1.0, 2.0]\ndelta = [0.0, 0.1]'),
                                          ("t and delta have lengths 3 and 2",)),
    # keys that came with the manoeuvres (issue 13), bounded the same way
    "a driver circle bigger than 10 km": Case(
        PAPER_TEXT + '\n[variants.driven]\ncontrollers = ["driver"]\n[variants.driven.options.driver]\n'
                     'circle_radius = 1e7\n', ("circle_radius", "10000000.0", "allowed [1, 10000] m")),
    "a shared option out of range": Case(PAPER_TEXT + "\n[options.onoff]\ndeadband = 5.0\n",
                                         ("deadband", "allowed [0, 1) rad/s")),
    "shared options no variant uses": Case(PAPER_TEXT + "\n[options.dcy]\nbrake_max = 500.0\n",
                                           ("options.dcy", "no variant uses", "did you mean 'dyc'")),
    "a sweep of NaN angles": Case(_replace(STEP, 'type = "sweep"\nf0 = 1e-300\nf1 = 1e300'),
                                  ("steering.f1/steering.f0", "allowed (1, 1e+06]")),
    "a spring too soft to hold the car": Case(_replace('model = "chain" ', 'k1 = 5e-324\nmodel = "chain" '),
                                              ("strut.k1/strut.k2", "static sag", "allowed at most 0.5 m")),
    "TIR file missing": Case(PAPER_TEXT + TIRED.format("missing.tir"), ("no such tyre property file",),
                             names="missing.tir"),
}


@dataclass
class Outcome:
    returncode: int
    stdout: str
    stderr: str
    out_dir: Path


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    cmd = [str(VSVD_MJ)] if VSVD_MJ.exists() else [sys.executable, "-m", "vsvd_mj.cli"]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([*cmd, *args], cwd=cwd, capture_output=True, text=True, timeout=120, env=env)


def _prepare(folder: Path, case: Case) -> None:
    folder.mkdir(parents=True)
    if case.scenario is not None:
        data = case.scenario.encode() if isinstance(case.scenario, str) else case.scenario
        (folder / "bad.toml").write_bytes(data)
    for name, content in case.files.items():
        (folder / name).write_bytes(content.encode() if isinstance(content, str) else content)


@pytest.fixture(scope="module")
def cli_outcomes(tmp_path_factory) -> dict[str, Outcome]:
    """Every case through the command line, a few at a time (each is mostly interpreter start-up)."""
    root = tmp_path_factory.mktemp("bad_input")
    folders = {}
    for i, (name, case) in enumerate(CASES.items()):
        folders[name] = root / f"case{i:02d}"
        _prepare(folders[name], case)

    def one(name):
        r = _cli(["run", "bad.toml", "--out", "out"], folders[name])
        return name, Outcome(r.returncode, r.stdout, r.stderr, folders[name] / "out")

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(pool.map(one, CASES))


@pytest.mark.parametrize("name", list(CASES))
def test_cli_refuses_bad_input_with_one_line_and_exit_2(name, cli_outcomes):
    case, r = CASES[name], cli_outcomes[name]
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout
    lines = [s for s in r.stderr.splitlines() if s.strip()]
    assert len(lines) == 1, r.stderr
    assert r.stdout == "", r.stdout  # nothing said to have begun: options are checked before the run says so
    (line,) = lines
    assert line.startswith(f"vsvd-mj: error: {case.names}: "), line
    for text in case.expect:
        assert text in line, f"{text!r} not in {line!r}"
    assert not list(r.out_dir.glob("*.csv")) and not (r.out_dir / "summary.json").exists()


@pytest.mark.parametrize("name", list(CASES))
def test_python_api_raises_the_same_vsvd_input_error(name, cli_outcomes, tmp_path, monkeypatch):
    case = CASES[name]
    _prepare(tmp_path / "case", case)
    monkeypatch.chdir(tmp_path / "case")
    with pytest.raises(vsvd_mj.VsvdInputError) as e:
        vsvd_mj.run("bad.toml")
    assert isinstance(e.value, ValueError)  # VsvdInputError is a ValueError too
    assert cli_outcomes[name].stderr.strip() == f"vsvd-mj: error: {e.value}"


def test_cli_refuses_an_output_folder_that_is_a_file(tmp_path):
    (tmp_path / "s.toml").write_text("[scenario]\nduration = 0.05\n")
    (tmp_path / "taken").write_text("not a folder")
    r = _cli(["run", "s.toml", "--out", "taken"], tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.startswith("vsvd-mj: error: taken: --out: cannot create the output folder"), r.stderr
    assert (tmp_path / "taken").read_text() == "not a folder"


@pytest.mark.parametrize("args", [["--debug", "run", "bad.toml", "--out", "out"],
                                  ["run", "--debug", "bad.toml", "--out", "out"]], ids=["before", "after"])
def test_debug_shows_the_traceback(tmp_path, args):
    (tmp_path / "bad.toml").write_text(CASES["unknown key"].scenario)
    r = _cli(args, tmp_path)
    assert r.returncode != 0
    assert "Traceback (most recent call last)" in r.stderr
    assert "VsvdInputError: bad.toml: scenario.duraton: unknown key 'duraton'" in r.stderr


@pytest.mark.parametrize(("args", "expect"), [
    (["rig", "--freq", "0.0001", "--out", "o"], "rig: --freq: 0.0001 Hz at c = 2546 N s/m needs"),
    (["rig", "--c", "1e-3", "--out", "o"], "no frequency fits at c = 0.001 N s/m"),
    (["rig", "--k1", "inf", "--out", "o"], "rig: --k1: inf is out of range; allowed (0, inf) N/m"),
    (["bench", "--repeats", "0"], "--repeats: 0 is out of range; allowed a whole number in [1, 100]"),
    (["bench", "--cold-repeats", "1000"], "--cold-repeats: 1000 is out of range; allowed a whole number in [1, 20]"),
    (["sweep", str(PAPER.with_name("sweep_speed_strut.toml")), "--out", "o", "--workers", "-1"],
     "--workers: -1 is out of range; allowed a whole number in [0, 64]"),
    (["tune", "dyc", "--scenario", str(PAPER), "--out", "o", "--generations", "100000"],
     "--generations: 100000 is out of range; allowed a whole number in [1, 10000]"),
    (["tune", "dyc", "--scenario", str(PAPER), "--out", "o", "--seed", str(2**32)],
     "--seed: 4294967296 is out of range; allowed a whole number in [0, 4294967294]"),
    (["tune", "dyc", "--scenario", str(PAPER), "--out", "o", "--sigma", "1e300"], "--sigma: 1e+300 is out of range"),
    (["tune", "dyc", "--scenario", str(PAPER), "--out", "o", "--amplitude", "0.05,1.2"],
     "amplitude: (0.05, 1.2) is out of range; allowed low <= high within [0, 0.6] rad"),
    (["tune", "policy", "--scenario", str(PAPER), "--out", "o", "--brake-max", "1e9"],
     "brake_max: 1000000000.0 is out of range; allowed [0, "),
], ids=["rig-freq", "rig-c", "rig-k1", "bench-repeats", "bench-cold-repeats", "sweep-workers", "tune-generations",
        "tune-seed", "tune-sigma", "tune-amplitude", "tune-brake-max"])
def test_cli_arguments_out_of_range_exit_2_with_one_line(tmp_path, args, expect):
    r = _cli(args, tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip() == r.stderr.strip().splitlines()[0] and expect in r.stderr, r.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_a_grid_of_too_many_cases_is_refused_before_any_is_built(tmp_path):
    from vsvd_mj.sweep import MAX_CASES, load_sweep

    (tmp_path / "s.toml").write_text("[scenario]\nduration = 0.1\n")
    axis = ", ".join(str(60.0 + i) for i in range(20))
    (tmp_path / "sw.toml").write_text('[sweep]\nscenario = "s.toml"\n[grid]\n' + "".join(
        f'"{k}" = [{axis}]\n' for k in ("scenario.speed_kph", "scenario.mu", "strut.k1", "strut.k2")))
    with pytest.raises(vsvd_mj.VsvdInputError, match=rf"grid: the grid makes 160000 cases \(20 x 20 x 20 x 20\); "
                                                      rf"allowed at most {MAX_CASES}"):
        load_sweep(tmp_path / "sw.toml")


def test_the_memory_estimate_counts_the_bodies_the_car_has(paper):
    from vsvd_mj.scenario import CAR_BODIES
    from vsvd_mj.sim import CarRun

    assert CarRun(paper, paper.variant("uncontrolled")).model.nbody == CAR_BODIES


# --- bugs found here, fixed since ------------------------------------------------------------------

def test_steering_type_that_is_not_a_string_is_refused(tmp_path, monkeypatch):
    (tmp_path / "bad.toml").write_text(_replace('type = "step"', 'type = ["step"]'))
    r = _cli(["run", "bad.toml", "--out", "out"], tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "steering.type" in r.stderr
    monkeypatch.chdir(tmp_path)
    with pytest.raises(vsvd_mj.VsvdInputError):
        vsvd_mj.load_scenario("bad.toml")


def test_mu_out_of_range_names_the_key_in_the_file():
    with pytest.raises(vsvd_mj.VsvdInputError) as e:
        vsvd_mj.parse_scenario({"scenario": {"duration": 1.0, "mu": 0.0}}, source="s.toml")
    assert "scenario.mu:" in str(e.value), str(e.value)


# --- nothing half-written ------------------------------------------------------------------------

def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".part") or p.name.startswith("."))


SHORT = """[scenario]
duration = 0.1
[variants.uncontrolled]
controllers = []
[variants.onoff]
controllers = ["onoff"]
[variants.desired]
plant = "reference"
"""


def test_a_run_leaves_exactly_its_outputs(tmp_path):
    (tmp_path / "s.toml").write_text(SHORT)
    r = _cli(["run", "s.toml", "--out", "out"], tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["desired.csv", "onoff.csv", "summary.json", "uncontrolled.csv"]
    assert _leftovers(out) == []
    res = vsvd_mj.run(tmp_path / "s.toml")
    (tmp_path / "api").mkdir()
    res.write(tmp_path / "api")
    assert _leftovers(tmp_path / "api") == []
    for name in ("uncontrolled.csv", "onoff.csv", "desired.csv"):  # the CLI and the API write the same bytes
        assert (tmp_path / "api" / name).read_bytes() == (out / name).read_bytes(), name


def test_python_write_creates_the_output_folder(tmp_path):
    res = vsvd_mj.run(vsvd_mj.parse_scenario(tomllib.loads("[scenario]\nduration = 0.05\n"), source="s.toml"))
    res.write(tmp_path / "runs" / "api")
    assert sorted(p.name for p in (tmp_path / "runs" / "api").iterdir()) == ["summary.json", "uncontrolled.csv"]


def test_outputs_are_created_with_the_umask(tmp_path):
    """Not owner-only (mkstemp's 0600) but the usual permissions (was a bug, fixed in 40e000f)."""
    (tmp_path / "s.toml").write_text("[scenario]\nduration = 0.05\n")
    r = _cli(["run", "s.toml", "--out", "out"], tmp_path)
    assert r.returncode == 0, r.stderr
    umask = os.umask(0)
    os.umask(umask)
    for p in (tmp_path / "out").iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask, (p.name, oct(p.stat().st_mode))


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()], ids=["error", "interrupt"])
def test_atomic_path_leaves_nothing_when_the_block_fails(tmp_path, exc):
    target = tmp_path / "result.csv"
    with pytest.raises(type(exc)), output.atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp != target
        tmp.write_text("t,x\n0,0\n0.01,")  # half a file
        raise exc
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_atomic_path_keeps_the_previous_file_when_the_block_fails(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text('{"complete": true}\n')
    with pytest.raises(OSError), output.atomic_path(target) as tmp:
        tmp.write_text('{"compl')
        raise OSError("interrupted")
    assert target.read_text() == '{"complete": true}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_atomic_path_replaces_the_file_only_when_complete(tmp_path):
    target = tmp_path / "a.csv"
    target.write_text("old\n")
    with output.atomic_path(target) as tmp:
        tmp.write_text("new\n")
        assert target.read_text() == "old\n"  # not visible until the block ends
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]


def test_a_failed_write_leaves_no_summary(tmp_path, monkeypatch):
    """The CSVs go first and summary.json last, so a write that fails midway leaves complete CSVs,
    no partial one, and no summary.json to make the folder look finished."""
    res = vsvd_mj.run(vsvd_mj.parse_scenario(tomllib.loads(SHORT), source="s.toml"))
    real = output.format_csv
    calls = []

    def failing(r):
        calls.append(r.name)
        if len(calls) == 2:
            raise OSError("no space left on device")
        return real(r)

    monkeypatch.setattr(output, "format_csv", failing)
    with pytest.raises(OSError):
        res.write(tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [f"{calls[0]}.csv"], names
    text = (tmp_path / names[0]).read_text().splitlines()
    assert len(text) == 1 + len(res[calls[0]].t)
