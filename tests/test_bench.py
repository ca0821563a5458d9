"""`vsvd-mj bench`: the JSON carries the keys the issue lists, and a missing peer is one line, exit 2.

Timings are not asserted (they depend on the machine); only that they are there and finite.
"""

from __future__ import annotations

import functools
import json
import math

from vsvd_mj import bench

_PHASES = bench.phases


def test_json_has_every_key(tmp_path, monkeypatch):
    # the fresh-process part is left out here (it is the slow one); its keys are checked by name
    path = tmp_path / "bench.json"
    assert bench.main(repeats=1, json_path=str(path), cold=False) == 0
    r = json.loads(path.read_text())
    assert math.isfinite(r["bare_step_us"]) and r["bare_step_us"] > 0
    for name in bench.VARIANTS:
        assert r["loop_step_us"][name] > 0
        lo, hi = r["ratio_range"][name]
        assert lo <= r["ratio"][name] <= hi
        assert r["loop_step_cpu_us"][name] > 0 and math.isfinite(r["ratio_cpu"][name])
        assert r["ratio_of_minima"][name] > 0
    assert r["paper_run_s"] > 0 and len(r["load_average"]) == 2
    assert set(r["met"]) == {"uncontrolled_ratio", "dyc_onoff_ratio"}


def test_a_missing_peer_is_one_line_and_exit_2(monkeypatch, capsys):
    monkeypatch.setattr(bench, "peer_available", lambda: False)
    assert bench.main(repeats=1, peer_name="commonroad", cold=False) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install -e '.[peers]'" in err[0]


def test_phases_json_has_every_phase(tmp_path, monkeypatch):
    """`vsvd-mj bench --phases --json`: every phase of the step with finite times, minimum <= median."""
    monkeypatch.setattr(bench, "phases", functools.partial(_PHASES, repeats=2))  # two repeats: keys, not timings
    path = tmp_path / "phases.json"
    assert bench.main(json_path=str(path), phases_only=True) == 0
    r = json.loads(path.read_text())
    names = list(r["phases"])
    assert names[0].startswith("mj_step from Python") and any(n.startswith("whole compiled step") for n in names)
    assert any("Magic Formula" in n for n in names) and any(n.startswith("struts") for n in names)
    for v in r["phases"].values():
        assert math.isfinite(v["min_us"]) and 0 < v["min_us"] <= v["median_us"]
    assert r["repeats"] == 2 and r["calls"] == bench.PHASE_CALLS

