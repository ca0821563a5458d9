"""Property tests (hypothesis): random valid scenarios stay physical and deterministic, random
garbage and random mutations of valid input files end in a parse or in `VsvdInputError`, never in
a traceback.

Profiles (registered here, chosen with the environment variable ``VSVD_HYPOTHESIS_PROFILE``):

    ci        (default) derandomized, so CI runs the same examples every time; ~25 s on 2 cores
    thorough  random, 15x the examples; ~5 min, for a bug hunt: VSVD_HYPOTHESIS_PROFILE=thorough pytest
              tests/test_properties.py

Physical bounds used, for one output sample of a car on a flat road with no drive torque:
- Fz >= 0 per tire (a tire can only push), and a tire with Fz = 0 makes no fx, fy.
- 0 <= sum Fz <= 3 m g. The sum is m (g + a_z) of the whole car's centre of mass; in 0.3-1 s from
  straight running on flat ground only the roll, pitch and heave transients of the suspension
  accelerate it vertically (observed within 0.3-1.5 m g); 3 g would take an impact (a drop of
  more than ~0.3 m, a tripped roll-over), which these scenarios cannot produce.
- The run's mean of sum Fz within 10 % of m g: its integral is m g T + m dv_z (of the centre of
  mass), and |dv_z| <= 0.3 m/s over T >= 0.3 s.
- Speed (of the sprung body's CG) never more than 0.2 m/s above the initial speed: nothing drives
  the car, and the sprung body's sway about the centre of mass is a few cm/s.
- |fx| <= 1.15 mu mu_x(Fz) Fz + 1 N and |fy| <= 1.15 mu mu_y(Fz) Fz + 1 N at |vx| >= 3 m/s, with
  mu_x, mu_y the tire file's pure-slip peak friction at that load: a gross check (a missing mu
  scaling would be 5x at mu = 0.2); camber thrust and the combined-slip terms push a component up
  to ~9 % past the zero-camber pure-slip peak. Below VXLOW the tire's low-speed damping is not
  bounded by friction (see test_edge_physics), hence the speed floor.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st

import vsvd_mj
from vsvd_mj.errors import VsvdInputError
from vsvd_mj.params import G, StrutParams, VehicleParams
from vsvd_mj.scenario import (
    DEFAULT_TIRE,
    MEMORY_BUDGET,
    MR_KEYS,
    ROOT,
    STRUT_MODELS,
    Variant,
    load_scenario,
    parse_scenario,
)
from vsvd_mj.steering import Ramp, Sine, Step
from vsvd_mj.tire import MagicFormula, read_tir

from .conftest import PAPER, scenario
from .golden.regenerate import single_threaded_blas

# --- profiles -----------------------------------------------------------------------------------------

_COMMON = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
           "print_blob": True}
settings.register_profile("vsvd-ci", max_examples=100, derandomize=True, **_COMMON)
settings.register_profile("vsvd-thorough", max_examples=1500, derandomize=False, **_COMMON)
_NAME = os.environ.get("VSVD_HYPOTHESIS_PROFILE", "ci").removeprefix("vsvd-")
if _NAME not in ("ci", "thorough"):
    raise ValueError(f"VSVD_HYPOTHESIS_PROFILE={_NAME!r}; allowed: ci, thorough")
PROFILE = settings.get_profile(f"vsvd-{_NAME}")


def examples(scale: float):
    """This module's profile with `scale` times its number of examples (parsing is cheaper than
    simulating, so those tests take more)."""
    return settings(PROFILE, max_examples=max(1, round(PROFILE.max_examples * scale)))


@pytest.fixture(autouse=True, scope="module")
def _blas_one_thread():
    with single_threaded_blas():
        yield


CORNERS = ("fl", "fr", "rl", "rr")
TIRE = MagicFormula.from_tir(DEFAULT_TIRE)
TIR_TEXT = DEFAULT_TIRE.read_text()
PAPER_TEXT = PAPER.read_text()
MASS = scenario().vehicle.mass
STEER_MAX = scenario().vehicle.steer_max

# --- random valid scenarios ---------------------------------------------------------------------------

angle = st.floats(-STEER_MAX, STEER_MAX, allow_nan=False)
t_start = st.floats(0.0, 0.3)
steering = st.one_of(
    st.builds(Step, t0=t_start, amplitude=angle, rise_time=st.one_of(st.just(0.0), st.floats(0.0, 0.3))),
    st.builds(lambda t0, a, rate: Ramp(t0=t0, amplitude=a, rate=math.copysign(rate, a)), t_start, angle,
              st.floats(0.1, 5.0)),
    st.builds(Sine, t0=t_start, amplitude=angle, frequency=st.floats(0.2, 5.0),
              cycles=st.one_of(st.just(0.0), st.floats(0.5, 3.0))),
)
mu = st.floats(0.2, 1.2)
road = st.one_of(mu.map(lambda m: (m, m)), st.tuples(mu, mu))
controllers = st.sampled_from([(), ("onoff",), ("dyc",), ("dyc", "onoff")])


@st.composite
def scenarios(draw):
    mu_left, mu_right = draw(road)
    return scenario(
        duration=draw(st.floats(0.3, 1.0)),
        speed=draw(st.one_of(st.just(0.0), st.floats(0.0, 50.0))),
        mu_left=mu_left, mu_right=mu_right,
        strut_model=draw(st.sampled_from(STRUT_MODELS)),
        brake_mode=draw(st.sampled_from(["torque", "ideal"])),
        steering=draw(steering),
        variants=(Variant(name="car", controllers=draw(controllers),
                          current=draw(st.one_of(st.just(0.0), st.floats(0.0, 2.0)))),),
    )


def _describe(sc) -> str:
    return (f"speed={sc.speed!r} mu={sc.mu} strut={sc.strut_model} brake={sc.brake_mode} duration={sc.duration!r} "
            f"steering={sc.steering!r} controllers={sc.variants[0].controllers} current={sc.variants[0].current!r}")


@examples(1.5)
@given(sc=scenarios())
def test_random_scenarios_stay_physical(sc):
    res = vsvd_mj.run(sc)["car"]
    where = _describe(sc)
    assert res.complete, f"{res.error}; {where}"
    c = res.columns
    for k, v in c.items():
        if k not in ("yaw_rate_ref", "dmz"):
            assert np.all(np.isfinite(v)), f"{k} not finite; {where}"
    fz = np.stack([c[f"fz_{k}"] for k in CORNERS])
    assert np.all(fz >= 0.0), f"negative Fz {fz.min()}; {where}"
    total = fz.sum(axis=0) / (MASS * G)
    assert total.min() >= 0.0 and total.max() <= 3.0, f"sum Fz / m g in [{total.min()}, {total.max()}]; {where}"
    assert abs(total.mean() - 1.0) <= 0.1, f"mean sum Fz / m g = {total.mean()}; {where}"
    speed = np.hypot(c["vx"], c["vy"])
    assert speed.max() <= sc.speed + 0.2, f"speed rose to {speed.max()} from {sc.speed}; {where}"
    fast = np.abs(c["vx"]) >= 3.0
    for k, m in zip(CORNERS, sc.mu, strict=True):
        f, fx, fy = c[f"fz_{k}"], c[f"fx_{k}"], c[f"fy_{k}"]
        off = f == 0.0
        assert np.all(fx[off] == 0.0) and np.all(fy[off] == 0.0), f"{k}: force without load; {where}"
        lim_x = 1.15 * TIRE.peak_mu_x(f, m) * f + 1.0
        lim_y = 1.15 * TIRE.peak_mu_y(f, m) * f + 1.0
        bad = fast & ((np.abs(fx) > lim_x) | (np.abs(fy) > lim_y))
        assert not bad.any(), (f"{k}: |fx|, |fy| = {np.abs(fx)[bad].max()}, {np.abs(fy)[bad].max()} past friction at "
                               f"t = {c['t'][bad][0]}; {where}")


@examples(0.5)
@given(sc=scenarios())
def test_same_scenario_twice_is_bit_identical(sc):
    a = vsvd_mj.run(sc)["car"]
    b = vsvd_mj.run(sc)["car"]
    assert a.complete == b.complete and a.error == b.error
    assert list(a.columns) == list(b.columns)
    for k in a.columns:
        assert a.columns[k].tobytes() == b.columns[k].tobytes(), f"{k} differs; {_describe(sc)}"
    assert a.poses["xpos"].tobytes() == b.poses["xpos"].tobytes()


# --- garbage and mutated input files ------------------------------------------------------------------

def _mutate_lines(text: str, ops: list[tuple[str, int, str]]) -> str:
    """Apply line-level mutations to a text file (indices taken modulo the current line count)."""
    lines = text.splitlines()
    for op, i, token in ops:
        if not lines:
            lines = [token]
            continue
        i %= len(lines)
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "insert":
            lines.insert(i, token)
        elif op == "value":  # replace what follows the first '=' of the line
            key, eq, _ = lines[i].partition("=")
            lines[i] = f"{key}{eq} {token}" if eq else token
        elif op == "truncate":
            cut = len(token) % (len(lines[i]) + 1)
            lines = [*lines[:i], lines[i][:cut]]
        elif op == "swap":
            j = (i + len(token) + 1) % len(lines)
            lines[i], lines[j] = lines[j], lines[i]
    return "\n".join(lines) + "\n"


_token = st.one_of(
    st.text(st.characters(codec="utf-8", exclude_categories=["Cs"]), max_size=20),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**30), 10**30).map(str),
    st.sampled_from(["", "=", "[", "]", "[[x]]", "'", '"', "{", "}", "$", "!", "nan", "inf", "-0", "1e999",
                     "1.0D-3", "true", "[1, 2", "'LEFT'", "[SCENARIO]", "[variants.x]", "controllers = [1]",
                     "{a = 1}", "1979-05-27", "\x00", "\ufeff", "é"]),
)
_line_op = st.tuples(st.sampled_from(["delete", "duplicate", "insert", "value", "truncate", "swap"]),
                     st.integers(0, 10_000), _token)
_line_ops = st.lists(_line_op, min_size=1, max_size=5)


def _byte_mutations(raw: bytes, edits: list[tuple[int, int]]) -> bytes:
    b = bytearray(raw)
    for pos, value in edits:
        if not b:
            b.append(value)
        elif value % 3 == 0:
            del b[pos % len(b)]
        elif value % 3 == 1:
            b.insert(pos % (len(b) + 1), value)
        else:
            b[pos % len(b)] = value
    return bytes(b)


_byte_edits = st.lists(st.tuples(st.integers(0, 1 << 20), st.integers(0, 255)), min_size=1, max_size=8)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("garbage")


def _write(folder: Path, name: str, data: bytes | str) -> Path:
    p = folder / name
    p.write_bytes(data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data)
    return p


def _short(sc):
    """The scenario cut to 50 ms and its first two variants, so a parsed mutation runs quickly."""
    import dataclasses

    return dataclasses.replace(sc, duration=min(sc.duration, 0.05), variants=sc.variants[:2])


def _load_and_maybe_run(path: Path) -> None:
    """load_scenario, then a short run of what parsed; only VsvdInputError may leave."""
    try:
        sc = load_scenario(path)
    except VsvdInputError as e:
        assert str(e).startswith(str(path)), f"the message does not name the file: {e}"
        event(f"refused: {e.key or 'file'}".split(".")[0])
        return
    _run_short(sc)


def _run_short(sc) -> None:
    try:
        res = vsvd_mj.run(_short(sc))
        event("parsed and ran" + ("" if res.complete else " (diverged)"))
    except VsvdInputError as e:
        event(f"parsed, refused at run: {e.key or 'file'}".split(".")[0])


@examples(5)
@given(raw=st.binary(max_size=2000))
def test_random_bytes_as_a_scenario_file(workdir, raw):
    _load_and_maybe_run(_write(workdir, "bytes.toml", raw))


@examples(5)
@given(edits=_byte_edits)
def test_byte_mutations_of_the_paper_scenario(workdir, edits):
    _load_and_maybe_run(_write(workdir, "bytes_paper.toml", _byte_mutations(PAPER_TEXT.encode(), edits)))


@examples(5)
@given(ops=_line_ops)
# found by the thorough profile: output_dt = 9223372036854775 s, whose stride of 9.2e18 steps overflowed
# an int64 in the step loop (now refused: at most the duration)
@example(ops=[("value", 177, "9223372036854775")])
def test_line_mutations_of_the_paper_scenario(workdir, ops):
    _load_and_maybe_run(_write(workdir, "lines_paper.toml", _mutate_lines(PAPER_TEXT, ops)))


_toml_value = st.recursive(  # what tomllib can return: no None, string keys, dates and times
    st.one_of(st.booleans(), st.integers(-(2**63), 2**63 - 1), st.floats(allow_nan=True), st.text(max_size=12),
              st.dates(), st.times(), st.datetimes(),
              st.sampled_from(["chain", "torque", "ideal", "step", "sine", "onoff", "dyc", "reference", "car",
                               "table"])),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=8,
)
_KNOWN_KEYS = ["duration", "speed_kph", "mu", "mu_left", "mu_right", "dt", "control_dt", "output_dt", "mass",
               "steer_max", "k1", "k2", "c_nominal", "node_mass", "model", "file", "type", "t0", "amplitude",
               "rise_time", "rate", "frequency", "cycles", "t", "delta", "mode", "controllers", "plant",
               "strut_model", "current", "options", "dwell", "deadband", "brake_max", "gain_error",
               "mr", "c_max", "i_max", "tau", "f_y0", "f_y_max", "c_pre", "vehicle", "tire", "variants",
               "road", "class", "gd_n0", "waviness", "seed", "length", "coherence", "height", "wavelength"]
_new_key = st.one_of(st.sampled_from(_KNOWN_KEYS), st.text(max_size=10))


def _paths(doc, prefix=()):
    """Every path into a nested dict/list document."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


def _edit(doc, path, op, key, value):
    """Set, delete or add at the node `path` of `doc` (in place)."""
    if not path:
        if op == "set" and isinstance(value, dict):
            return value
        if op == "add":
            doc[key] = value
        return doc
    parent = doc
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    if op == "set":
        parent[last] = value
    elif op == "delete":
        del parent[last]
    elif op == "add" and isinstance(parent[last], dict):
        parent[last][key] = value
    return doc


@examples(5)
@given(data=st.data())
def test_mutated_scenario_documents(data):
    """Edits of the parsed paper scenario (any key set to any TOML value, keys deleted or added)
    through the Python API, `parse_scenario`, and a short run of what parses."""
    doc = copy.deepcopy(tomllib.loads(PAPER_TEXT))
    for _ in range(data.draw(st.integers(1, 4), label="edits")):
        paths = list(_paths(doc))
        path = data.draw(st.sampled_from(paths), label="path")
        op = data.draw(st.sampled_from(["set", "delete", "add"]), label="op")
        key = data.draw(_new_key, label="key")
        value = data.draw(_toml_value, label="value")
        doc = _edit(doc, path, op, key, value)
    # a known bug, kept out so that this test can find others: test_bad_input.py::
    # test_steering_type_that_is_not_a_string_is_refused
    steer = doc.get("steering")
    assume(not (isinstance(steer, dict) and isinstance(steer.get("type"), list | dict)))
    try:
        sc = parse_scenario(doc, source="mutated.toml", base=ROOT / "scenarios")
    except VsvdInputError as e:
        assert str(e).startswith("mutated.toml"), f"the message does not name the source: {e}"
        event(f"refused: {e.key or 'file'}".split(".")[0])
        return
    _run_short(sc)


# --- every numeric setting, bounded by what it means ----------------------------------------------

NUMERIC_KEYS = [
    *(("scenario", k) for k in ("duration", "speed_kph", "mu", "mu_left", "mu_right")),
    *(("sim", k) for k in ("dt", "control_dt", "output_dt")),
    *(("vehicle", f.name) for f in dataclasses.fields(VehicleParams)),
    *(("strut", f.name) for f in dataclasses.fields(StrutParams)),
    *(("mr", k) for k in MR_KEYS),
    *(("steering", k) for k in ("t0", "amplitude", "rise_time")),
    ("variants.onoff", "current"),
    *(("variants.onoff.options.onoff", k) for k in ("deadband", "dwell", "current_on", "current_off")),
    *(("variants.dyc.options.dyc", k) for k in ("gain_error", "gain_rate", "moment_scale", "brake_max", "deadband",
                                                 "rate_filter_tau", "grid_subdivisions")),
    *(("variants.desired.options.reference", k) for k in ("v_min",)),
    # shared [options.<controller>] (issue 13), and the path-following driver's options on a variant
    # of its own (`_set` makes it: [variants.driven] controllers = ["driver"])
    *(("options.onoff", k) for k in ("deadband", "dwell")),
    *(("options.dyc", k) for k in ("brake_max", "moment_scale")),
    *(("variants.driven.options.driver", k) for k in ("gain", "preview_time", "lookahead_min", "ff_lead",
                                                      "steer_rate_max", "speed_kph", "speed_rate", "speed_max_kph",
                                                      "speed_gain", "speed_integral", "throttle_off_x", "brake_t0",
                                                      "brake_decel", "circle_radius")),
    # the [road] table (issue 15), per road type: `_set` writes [road] type = the table's suffix (and
    # class = "C" for iso8608, which needs a class or a level)
    *(("road.iso8608", k) for k in ("gd_n0", "waviness", "seed", "length", "start", "fade", "dx", "patch_length",
                                    "track_width")),
    *(("road.bump", k) for k in ("height", "length", "start")),
    *(("road.sine", k) for k in ("amplitude", "wavelength", "start", "length", "phase_right", "fade")),
]
"""(table, key) of every number a scenario file may hold (the controllers' and the plant's options too)."""
_extreme = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**63), 2**63 - 1),
    st.integers(-(10**400), 10**400),  # TOML integers are unbounded
    st.floats(-1e4, 1e4),
    st.sampled_from([0, 0.0, -0.0, 5e-324, 1e-300, 1e-9, 1e-5, 0.001, 0.5, 1.0, 2.0, 3600.0, 3600.5, 1e6, 1e300,
                     9223372036855000.0, 9223372036854775, 2**63 - 1, -1.0]),
)


def _set(doc: dict, table: str, key: str, value) -> None:
    if table.startswith("variants.driven."):
        doc["variants"].setdefault("driven", {})["controllers"] = ["driver"]
    if table.startswith("road."):
        kind = table.removeprefix("road.")
        road = doc.setdefault("road", {})
        if road.get("type") != kind:
            road.clear()
            road.update({"type": kind, **({"class": "C"} if kind == "iso8608" else {})})
        road[key] = value
        return
    t = doc
    for part in table.split("."):
        t = t.setdefault(part, {})
    t[key] = value


@examples(1)
@given(changes=st.lists(st.tuples(st.sampled_from(NUMERIC_KEYS), _extreme), min_size=1, max_size=3))
@example(changes=[(("sim", "output_dt"), 9223372036855000.0)])  # the issue's: one row, or an int64 overflow
@example(changes=[(("sim", "control_dt"), 9223372036855000.0)])  # the issue's: the controller never ran
@example(changes=[(("scenario", "duration"), 3600.0), (("sim", "output_dt"), 0.001)])  # 7 GiB of rows
@example(changes=[(("variants.dyc.options.dyc", "grid_subdivisions"), 2**63 - 1)])
# found by the thorough profile: the reference plant's own options ([variants.desired.options.reference])
# were refused as "not among this variant's controllers", so v_min and bounded could not be set
@example(changes=[(("variants.desired.options.reference", "v_min"), 0.0)])
@example(changes=[(("variants.desired.options.reference", "v_min"), 2.0)])
# found by the thorough profile: a 9 m CG height passed the vehicle's own inertia check, but with the
# strut nodes carved out the sprung body broke the triangle inequality and MuJoCo refused the MJCF
@example(changes=[(("vehicle", "cg_height_sprung"), 9.0)])
# found by the thorough profile: a 400-digit integer option made float() raise OverflowError in check_range
@example(changes=[(("variants.desired.options.reference", "v_min"), 10**400)])
# found by the ci and thorough profiles: i_max² overflowed; the default damper's c_max below c_nominal
# was refused without naming the file
@example(changes=[(("mr", "i_max"), 1.3407807929942597e154)])
@example(changes=[(("strut", "c_nominal"), 100000.0)])
@example(changes=[(("vehicle", "cg_height_sprung"), 1.3407807929942597e154)])  # NaN inertias: name the CG height
# found by the thorough profile: a subnormal k1 overflowed the MJCF spring reference and was refused at run
# time as "omega0: 0.0 is out of range", naming neither the file nor the key
@example(changes=[(("strut", "k1"), 5e-324)])
# found by the ci profile once the [road] keys were drawn: a 400-digit road length made float() raise
# OverflowError in the road reader
@example(changes=[(("road.iso8608", "length"), 10**400)])
def test_every_numeric_setting_is_refused_or_runs_as_it_says(changes):
    """Any number in any numeric key of the paper scenario is refused with a line naming the file and
    the key (or saying what is allowed), or gives a scenario whose every controller runs after t = 0,
    whose output has a row after the start, and whose time series fit `MEMORY_BUDGET`; what parses
    runs (shortened) to its end or to a stated divergence."""
    doc = tomllib.loads(PAPER_TEXT)
    for (table, key), value in changes:
        _set(doc, table, key, value)
    try:
        sc = parse_scenario(doc, source="numbers.toml", base=ROOT / "scenarios")
    except VsvdInputError as e:
        msg = str(e)
        assert msg.startswith("numbers.toml: "), msg
        assert any(key in msg for (_, key), _ in changes) or "allowed" in msg, msg
        event("refused at parse")
        return
    assert 0 < sc.control_dt < sc.duration or sc.control_dt == sc.duration
    assert sc.output_dt <= sc.duration and sc.steps(sc.duration) // sc.steps(sc.output_dt) >= 1
    assert sc.memory_needed() <= MEMORY_BUDGET
    _run_short(sc)


def _tir_and_maybe_run(path: Path, run: bool) -> None:
    """read_tir and MagicFormula.from_tir, forces over a grid, and (run=True) a 50 ms drive on it;
    only VsvdInputError may leave. A run may diverge (a file's coefficients can be non-physical
    within their ranges); it must say so in its result, not raise."""
    try:
        read_tir(path)
        tire = MagicFormula.from_tir(path)
    except VsvdInputError as e:
        assert str(e).startswith(str(path)), f"the message does not name the file: {e}"
        event("refused")
        return
    event("parsed")
    fz, kappa, alpha = np.meshgrid([0.0, 500.0, 4000.0, 12000.0], [-1.0, -0.05, 0.0, 0.1], [-0.5, 0.0, 0.05])
    with np.errstate(all="ignore"):
        tire.forces(fz.ravel(), kappa.ravel(), alpha.ravel())
    if run:
        try:
            res = vsvd_mj.run(scenario(duration=0.05, speed=20.0, tire_file=path,
                                       steering=Step(t0=0.0, amplitude=0.05)))["uncontrolled"]
            event("ran" + ("" if res.complete else " (diverged)"))
        except VsvdInputError:
            event("refused at run")


@examples(5)
@given(raw=st.binary(max_size=2000))
def test_random_bytes_as_a_tir_file(workdir, raw):
    _tir_and_maybe_run(_write(workdir, "bytes.tir", raw), run=False)


@examples(5)
@given(edits=_byte_edits)
def test_byte_mutations_of_the_tir_file(workdir, edits):
    _tir_and_maybe_run(_write(workdir, "bytes_mut.tir", _byte_mutations(TIR_TEXT.encode(), edits)), run=False)


@examples(2)
@given(ops=_line_ops)
def test_line_mutations_of_the_tir_file_through_a_run(workdir, ops):
    _tir_and_maybe_run(_write(workdir, "lines_mut.tir", _mutate_lines(TIR_TEXT, ops)), run=True)


# --- the same through the command line ----------------------------------------------------------------

VSVD_MJ = Path(sys.executable).with_name("vsvd-mj")


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    cmd = [str(VSVD_MJ)] if VSVD_MJ.exists() else [sys.executable, "-m", "vsvd_mj.cli"]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([*cmd, *args], cwd=cwd, capture_output=True, text=True, timeout=120, env=env)


def _refused(path: Path) -> bool:
    try:
        load_scenario(path)
        return False
    except VsvdInputError:
        return True


@settings(PROFILE, max_examples=3)
@given(edits=_byte_edits, ops=_line_ops)
def test_cli_exits_2_without_traceback_on_a_mutated_scenario(tmp_path_factory, edits, ops):
    folder = tmp_path_factory.mktemp("cli")
    path = _write(folder, "mutated.toml", _byte_mutations(_mutate_lines(PAPER_TEXT, ops).encode(), edits))
    assume(_refused(path))
    r = _cli("run", path.name, "--out", "out", cwd=folder)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout
    assert r.stderr.startswith("vsvd-mj: error: mutated.toml"), r.stderr


@settings(PROFILE, max_examples=2)
@given(raw=st.binary(min_size=1, max_size=500))
def test_cli_exits_2_without_traceback_on_a_garbage_tir_file(tmp_path_factory, raw):
    folder = tmp_path_factory.mktemp("cli_tir")
    tir = _write(folder, "garbage.tir", raw)
    try:
        MagicFormula.from_tir(tir)
        assume(False)
    except VsvdInputError:
        pass
    _write(folder, "s.toml", PAPER_TEXT + '\n[tire]\nfile = "garbage.tir"\n')
    r = _cli("run", "s.toml", "--out", "out", cwd=folder)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr
    assert "garbage.tir" in r.stderr, r.stderr
