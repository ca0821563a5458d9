"""The regime study, the paper's-regime scenario, the oversteer extension and the coordinated controller.

- a tiny study grid end to end on the Dask engine: parquet columns, one row per point and variant,
  and its metrics equal to the same numbers computed here, independently, from the runs' CSVs;
- the limit scenario's amplitude is what the stated criterion finds, and the uncontrolled car is
  near its limit there (bounds below); on/off raises the inside rear load all through 1-6 s;
- the coordinated controller against its goal on that scenario;
- the on/off oversteer options on the oversteer scenario;
- the coordinated controller's pure parts: friction ellipse, allocation, load shortfall, the
  surface inverted, the integral moment and its anti-windup, the share target it raises.
"""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

import vsvd_mj
from controllers.coordinated import (
    S_MI,
    CoordinatedController,
    allocate,
    braking_capacity,
    front_share,
    rear_load_shortfall,
    standing_error,
)
from controllers.fuzzy_dyc import lookup
from controllers.onoff import OnOffController, table2_currents
from controllers.situation import FL, FR, RL, RR, Situation
from tests.conftest import SHARED_TIR, make_info
from vsvd_mj.cli import main as cli_main
from vsvd_mj.control import Measurement
from vsvd_mj.errors import VsvdInputError
from vsvd_mj.scenario import ROOT
from vsvd_mj.study import StudyGrid, run_study
from vsvd_mj.study.limit import limit_amplitude
from vsvd_mj.study.metrics import COLUMNS, oversteer_rms

LIMIT = ROOT / "scenarios" / "paper_step_steer_limit.toml"
OVERSTEER = ROOT / "scenarios" / "oversteer_sine_steer.toml"
TINY = StudyGrid(amplitudes=(0.02, 0.05), speeds_kph=(80.0,), strut_models=("chain-yield",), brake_limits=(1000.0,))


# ---- the study end to end ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    r = run_study(out, grid=TINY, workers=2, keep_runs=True, limit_amplitude=0.055)
    return out, r


def test_tiny_study_writes_one_row_per_point_and_variant(tiny_study):
    import pyarrow.parquet as pq

    out, _r = tiny_study
    table = pq.read_table(out / "study.parquet")
    assert table.column_names == list(COLUMNS)
    variants = ("desired", "uncontrolled", "onoff", "dyc", "dyc_onoff", "coordinated", "coordinated_share_off",
                "coordinated_share_0.51", "coordinated_share_0.52", "coordinated_no_integral")
    keys = [(a, v) for a, v in zip(table["amplitude"].to_pylist(), table["variant"].to_pylist(), strict=True)]
    assert sorted(keys) == sorted((a, v) for a in TINY.amplitudes for v in variants)
    assert all(table["complete"].to_pylist())
    with open(out / "study.csv") as f:
        assert len(list(csv.DictReader(f))) == table.num_rows
    for name in ("fig_a_inside_rear_gain.png", "fig_b_yaw_error.png", "fig_c_final_speed.png", "fig_d_tradeoff.png",
                 "study.md"):
        assert (out / name).stat().st_size > 1000, name
    assert "Which regime" in (out / "study.md").read_text()


def _csv(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.reader(f))
    return {k: np.array([float(r[i]) for r in rows[1:]]) for i, k in enumerate(rows[0])}


def test_study_metrics_equal_those_computed_from_the_csvs(tiny_study):
    """Recompute every metric of the chain-yield 0.05 rad point from the CSVs of its runs, here."""
    out, r = tiny_study
    rows = {x["variant"]: x for x in r["rows"] if x["amplitude"] == 0.05}
    case = next(n for n, c in enumerate(r["cases"]) if c["amplitude"] == 0.05)
    d = out / "runs" / f"case_{case:03d}"
    desired = _csv(d / "desired.csv")
    unc = _csv(d / "uncontrolled.csv")
    for variant, file in (("uncontrolled", "uncontrolled"), ("onoff", "onoff"), ("dyc", "dyc@1000"),
                          ("coordinated", "coordinated@1000")):
        s = _csv(d / f"{file}.csv")
        t = s["t"]
        w = (t >= 1.0 - 1e-9) & (t <= 6.0 + 1e-9)
        row = rows[variant]
        wd = np.interp(t, desired["t"], desired["yaw_rate"])
        expect = {
            "peak_ay": np.max(np.abs(s["ay"])),
            "final_speed_kph": math.hypot(s["vx"][-1], s["vy"][-1]) * 3.6,
            "fz_rl_mean": np.mean(s["fz_rl"][w]),
            "fz_rl_min": np.min(s["fz_rl"]),
            "fz_rl_gain_mean": np.mean(s["fz_rl"][w] - unc["fz_rl"][w]),
            "rms_yaw_error_desired": np.sqrt(np.mean((s["yaw_rate"] - wd)[w] ** 2)),
            "max_sideslip": np.max(np.abs(np.arctan2(s["vy"], s["vx"]))),
            "max_brake": max(np.max(s[f"brake_{c}"]) for c in ("fl", "fr", "rl", "rr")),
        }
        if "yaw_rate_ref" in s:
            expect["rms_yaw_error_ref"] = np.sqrt(np.mean((s["yaw_rate"] - s["yaw_rate_ref"])[w] ** 2))
        else:
            assert math.isnan(row["rms_yaw_error_ref"])
        for k, v in expect.items():
            # the CSV keeps 10 significant digits: agreement to 1e-7 relative (1e-6 absolute near zero)
            assert row[k] == pytest.approx(v, rel=1e-7, abs=1e-6), (variant, k)
    assert rows["uncontrolled"]["fz_rl_gain_mean"] == 0.0


def test_study_refuses_a_bad_grid_before_running(tmp_path):
    with pytest.raises(VsvdInputError, match="amplitudes"):
        StudyGrid(amplitudes=(0.5,), speeds_kph=(80.0,), strut_models=("chain",), brake_limits=(1000.0,))
    with pytest.raises(VsvdInputError, match="strut_models"):
        StudyGrid(amplitudes=(0.05,), speeds_kph=(80.0,), strut_models=("steel",), brake_limits=(1000.0,))
    assert cli_main(["study", "--out", str(tmp_path), "--workers", "-1"]) == 2
    assert not (tmp_path / "study.parquet").exists()


# ---- the paper's regime: scenarios/paper_step_steer_limit.toml -------------------------------------

def test_limit_amplitude_is_what_the_criterion_finds():
    sc = vsvd_mj.load_scenario(LIMIT)
    found = limit_amplitude(ROOT / "scenarios" / "paper_step_steer.toml", tol=5e-4)
    assert abs(found - sc.steering.peak) <= 5e-4


@pytest.fixture(scope="module")
def limit_runs():
    return {m: vsvd_mj.run(LIMIT, strut_model=m) for m in ("chain-yield",)}


def _rms_desired(v, d):
    w = (v.t >= 1.0) & (v.t <= 6.0)
    return float(np.sqrt(np.mean((v["yaw_rate"] - np.interp(v.t, d.t, d["yaw_rate"]))[w] ** 2)))


def test_uncontrolled_car_is_near_its_limit_on_the_limit_scenario(limit_runs):
    """Near-limit, not sliding: 0.6-0.9 of μ_y·g (μ_y ≈ 0.9, the tire's peak) in peak |a_y|, a speed
    at 6 s of 60-78 km/h (coasting and scrubbing, not the paper's 0.1 rad slide to ~20 km/h), a
    sideslip below 0.1 rad, and the desired vehicle asking for no more than 1.2 g."""
    res = limit_runs["chain-yield"]
    u, d = res["uncontrolled"], res["desired"]
    g = 9.81
    assert 0.6 * 0.9 * g <= np.max(np.abs(u["ay"])) <= 0.9 * 0.9 * g
    assert 60.0 <= u["vx"][-1] * 3.6 <= 78.0
    assert np.max(np.abs(np.arctan2(u["vy"], u["vx"]))) < 0.1
    assert np.max(np.abs(d["ay"])) <= 1.2 * g


def test_onoff_raises_the_inside_rear_load_all_through_1_to_6_s_on_chain_yield(limit_runs):
    res = limit_runs["chain-yield"]
    u, o = res["uncontrolled"], res["onoff"]
    w = (u.t >= 1.0) & (u.t <= 6.0)
    gain = o["fz_rl"][w] - u["fz_rl"][w]
    assert np.min(gain) > 0.0
    assert np.mean(gain) > 500.0  # N: the paper's order of magnitude (Fig. 18: about +1200 N)


def test_coordinated_tracks_at_least_as_well_as_dyc_and_dyc_onoff(limit_runs):
    res = limit_runs["chain-yield"]
    d = res["desired"]
    best = min(_rms_desired(res["dyc"], d), _rms_desired(res["dyc_onoff"], d))
    assert _rms_desired(res["coordinated"], d) <= best


def test_coordinated_keeps_the_inside_rear_at_least_as_loaded_as_dyc(limit_runs):
    """The goal's load half on the limit scenario (chain-yield): the inside rear's minimum normal
    force no lower than dyc's (measured 316 against 287 N). The coordinated car turns as hard as
    dyc's (peak |a_y| within 1 %; 0.3 % harder), so the gain is the split of the load transfer,
    not a gentler turn."""
    res = limit_runs["chain-yield"]
    c, d = res["coordinated"], res["dyc"]
    assert np.min(c["fz_rl"]) >= np.min(d["fz_rl"])
    assert np.max(np.abs(c["ay"])) == pytest.approx(np.max(np.abs(d["ay"])), rel=0.01)


@pytest.fixture(scope="module")
def integral_runs():
    """The limit scenario (chain-yield) with the coordinated controller with and without its integral."""
    import dataclasses

    sc = vsvd_mj.load_scenario(LIMIT)
    v = sc.variant("coordinated")
    off = dataclasses.replace(v, name="no_integral",
                              options={"coordinated": {**v.options.get("coordinated", {}), "integral_time": math.inf}})
    sc = dataclasses.replace(sc, variants=(v, off))
    return vsvd_mj.run(sc, strut_model="chain-yield")


def test_the_integral_moment_removes_the_standing_error_of_the_steady_turn(integral_runs):
    """A proportional surface holds a steady corrective moment only with a standing error; integral
    action removes it. Over 3-6 s (the quasi-steady turn) the mean yaw-rate error against the
    controller's own reference is -0.0041 rad/s without the integral (the surface alone) and under a
    third of that with it (measured -0.0004)."""
    def mean_error(r):
        w = (r.t >= 3.0) & (r.t <= 6.0)
        return float(np.mean(r["yaw_rate"][w] - r["yaw_rate_ref"][w]))

    with_i, without = mean_error(integral_runs["coordinated"]), mean_error(integral_runs["no_integral"])
    assert without < -0.002  # the standing error exists: the car turns less than its reference
    assert abs(with_i) < abs(without) / 3.0


def test_the_bounded_reference_keeps_the_coordinated_car_from_spinning_at_the_papers_point():
    """The paper's 0.1 rad step from 100 km/h asks for a yaw rate no road gives (a_y = v·r > μ g).
    Chasing it, the inside-rear brake takes lateral force off the rear and turns the car round
    (unbounded reference: sideslip past 1.5 rad, measured 3.1); with the reference bounded by
    μ g / v (the coordinated default) the car slides less than the uncontrolled one (0.65 against
    0.79 rad) and tracks the desired vehicle better (RMS 0.53 against 0.67 rad/s)."""
    import dataclasses

    from vsvd_mj.study.grid import BASE_SCENARIO

    sc = vsvd_mj.load_scenario(BASE_SCENARIO)
    sc = dataclasses.replace(sc, speed=100.0 / 3.6, variants=(
        sc.variant("desired"), sc.variant("uncontrolled"),
        dataclasses.replace(sc.variant("dyc"), name="coordinated", controllers=("coordinated",), options={}),
        dataclasses.replace(sc.variant("dyc"), name="unbounded", controllers=("coordinated",),
                            options={"coordinated": {"bounded": False}})))
    res = vsvd_mj.run(sc)

    def beta(r):
        return float(np.max(np.abs(np.arctan2(r["vy"], r["vx"]))))

    assert beta(res["unbounded"]) > 1.5
    assert beta(res["coordinated"]) < beta(res["uncontrolled"])
    assert _rms_desired(res["coordinated"], res["desired"]) < _rms_desired(res["unbounded"], res["desired"])


def test_coordinated_meets_the_goal_where_the_viscous_strut_lets_the_share_creep_back():
    """The study's near-limit point that the share loop linear in the current missed by most (`chain`,
    80 km/h, 0.04 rad, 1000 N: 15 N short of dyc's inside-rear minimum): on `chain` a moved share
    creeps back, and the current that holds it (about 0.3 A and up) is thirty times what `equivalent`
    needs, which the loop in ln(I + I_0) reaches within the turn. Goal: RMS error against the desired
    vehicle no larger than the better of dyc and dyc_onoff, inside-rear minimum no lower than dyc's
    (measured 0.0242 against 0.0290 rad/s, 678 against 674 N)."""
    from vsvd_mj.scenario import parse_scenario, read_toml
    from vsvd_mj.study.grid import BASE_SCENARIO, case_document

    doc = case_document(read_toml(BASE_SCENARIO), {"amplitude": 0.04, "speed_kph": 80.0, "strut_model": "chain"},
                        (1000.0,))
    doc["variants"] = {k: doc["variants"][k] for k in ("desired", "dyc@1000", "dyc_onoff@1000", "coordinated@1000")}
    res = vsvd_mj.run(parse_scenario(doc, source=str(BASE_SCENARIO), base=BASE_SCENARIO.parent))
    d = res["desired"]
    best = min(_rms_desired(res["dyc@1000"], d), _rms_desired(res["dyc_onoff@1000"], d))
    assert _rms_desired(res["coordinated@1000"], d) <= best
    assert np.min(res["coordinated@1000"]["fz_rl"]) >= np.min(res["dyc@1000"]["fz_rl"])


# ---- oversteer -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def oversteer_runs():
    return {m: vsvd_mj.run(OVERSTEER, strut_model=m, variants=["desired", "uncontrolled", "onoff", "os_rear",
                                                               "os_front"])
            for m in ("chain-yield", "equivalent")}


def test_the_uncontrolled_car_oversteers_on_the_oversteer_scenario(oversteer_runs):
    res = oversteer_runs["chain-yield"]
    u = res["uncontrolled"]
    assert oversteer_rms(u, res["desired"]) > 0.03  # rad/s of yaw beyond the desired vehicle's
    # half a second after the wheel is straight again (2.5 s) it still yaws, the desired vehicle hardly
    i = np.searchsorted(u.t, 3.0)
    r_d = np.interp(u.t[i], res["desired"].t, res["desired"]["yaw_rate"])
    assert abs(u["yaw_rate"][i]) > 0.04 and abs(u["yaw_rate"][i]) > 5 * abs(r_d)


@pytest.mark.parametrize("model", ["chain-yield", "equivalent"])
def test_front_stiffening_lowers_the_oversteer(oversteer_runs, model):
    """Table 2's front stiffening, held from the first half of the cycle through the reversal, lowers
    the uncontrolled car's oversteer measure by more than half (by about 90 %, README)."""
    res = oversteer_runs[model]
    d = res["desired"]
    assert oversteer_rms(res["onoff"], d) < 0.5 * oversteer_rms(res["uncontrolled"], d)


def test_rear_stiffening_in_oversteer_raises_it_on_equivalent(oversteer_runs):
    """Load sensitivity: more load transfer at the rear axle lowers its lateral capacity, so stiffening
    the rear in oversteer adds to the oversteer, and the front (the oversteer option that helps)
    lowers it; about ±5 % on `equivalent`, whose stiffness follows the current at once."""
    res = oversteer_runs["equivalent"]
    d = res["desired"]
    assert oversteer_rms(res["os_rear"], d) > oversteer_rms(res["uncontrolled"], d) > oversteer_rms(res["os_front"], d)


def test_onoff_axle_options():
    us, os_ = Situation.UNDERSTEER, Situation.OVERSTEER
    np.testing.assert_array_equal(table2_currents(us, 2.0, 0.0), [2, 2, 0, 0])
    np.testing.assert_array_equal(table2_currents(os_, 2.0, 0.0), [0, 0, 0, 0])
    np.testing.assert_array_equal(table2_currents(os_, 2.0, 0.0, oversteer_axle="rear"), [0, 0, 2, 2])
    np.testing.assert_array_equal(table2_currents(us, 2.0, 0.5, understeer_axle="none"), [0.5] * 4)
    with pytest.raises(VsvdInputError, match="oversteer_axle"):
        OnOffController(make_info(), oversteer_axle="back")


@pytest.mark.parametrize(("us_axle", "os_axle", "us_cur", "os_cur"), [
    ("front", "none", [2, 2, 0, 0], [0, 0, 0, 0]),   # Table 2
    ("front", "rear", [2, 2, 0, 0], [0, 0, 2, 2]),
    ("none", "front", [0, 0, 0, 0], [2, 2, 0, 0]),
])
def test_onoff_controller_stiffens_the_axle_of_the_situation(us_axle, os_axle, us_cur, os_cur):
    """The controller (its compiled core) in a held understeer, then a held oversteer, left turn."""
    vx, dt = 20.0, 0.01
    c = OnOffController(make_info(dt_control=dt), understeer_axle=us_axle, oversteer_axle=os_axle, dwell=0.0)

    def step(t, yaw_rate):
        z = np.zeros(4)
        m = Measurement(t=t, delta=0.02, vx=vx, vy=0.0, yaw_rate=yaw_rate, ay=vx * yaw_rate, fz=np.full(4, 2700.0),
                        fx=z, fy=z, omega=np.full(4, vx / 0.3), damping=z, current=z)
        return c.update(m).current

    cur = [step(k * dt, 0.0) for k in range(100)][-1]  # yaws not at all: understeer
    np.testing.assert_array_equal(cur, us_cur)
    cur = [step(1.0 + k * dt, 1.0) for k in range(100)][-1]  # yaws far more than desired: oversteer
    np.testing.assert_array_equal(cur, os_cur)


# ---- the coordinated controller's parts -------------------------------------------------------------

def test_braking_capacity_is_the_friction_ellipse():
    fz = np.array([4000.0, 4000.0, 0.0, 2000.0])
    fy = np.array([0.0, 0.88 * 4000.0, 500.0, 0.6 * 0.88 * 2000.0])
    cap = braking_capacity(fz, fy, 1.04, 0.88)
    np.testing.assert_allclose(cap, [1.04 * 4000.0, 0.0, 0.0, 1.04 * 2000.0 * 0.8], rtol=1e-12)
    # on the ellipse: (Fx/μx Fz)² + (Fy/μy Fz)² = 1
    assert (cap[3] / (1.04 * 2000.0)) ** 2 + (fy[3] / (0.88 * 2000.0)) ** 2 == pytest.approx(1.0)


def test_allocation_rear_first_then_front_within_capacity():
    cap = np.array([300.0, 5000.0, 50.0, 5000.0])
    t = 1.4
    # US, left turn, ΔM_z > 0: inside rear to brake_max past its ellipse, then inside front to its capacity
    b = allocate(1200.0, Situation.UNDERSTEER, 0.05, cap, track_front=t, track_rear=t, brake_max=1000.0)
    assert b[RL] == 1000.0 and b[FL] == 300.0 and b[FR] == 0.0 and b[RR] == 0.0
    # a moment one tire can give goes to that tire alone
    b = allocate(0.7 * 200.0, Situation.UNDERSTEER, 0.05, cap, track_front=t, track_rear=t, brake_max=1000.0)
    np.testing.assert_allclose(b, [0.0, 0.0, 200.0, 0.0])
    # OS, left turn: outside front only; a moment of the wrong sign brakes nothing
    b = allocate(-700.0, Situation.OVERSTEER, 0.05, cap, track_front=t, track_rear=t, brake_max=1000.0)
    np.testing.assert_allclose(b, [0.0, 1000.0, 0.0, 0.0])
    assert not allocate(700.0, Situation.OVERSTEER, 0.05, cap, track_front=t, track_rear=t, brake_max=1000.0).any()
    # right turn, US: the inside is the right side
    b = allocate(-1200.0, Situation.UNDERSTEER, -0.05, cap, track_front=t, track_rear=t, brake_max=1000.0)
    assert b[RR] == 1000.0 and b[FR] > 0.0 and b[FL] == b[RL] == 0.0


def test_rear_load_shortfall_from_the_ellipse():
    # needs sqrt((Fb/μx)² + (Fy/μy)²) of normal load
    assert rear_load_shortfall(1040.0, 1000.0, 0.0, 1.04, 0.88) == pytest.approx(0.0, abs=1e-9)
    assert rear_load_shortfall(0.0, 1000.0, 880.0, 1.04, 0.88) == pytest.approx(0.0, abs=1e-9)
    assert rear_load_shortfall(624.0, 500.0, 704.0, 1.04, 0.88) == pytest.approx(1000.0 - 500.0)


def test_front_share_of_the_lateral_load_transfer():
    # left turn: the outside is the right side; d_f = (5000 − 1000)/2, d_r = (4500 − 500)/2
    chi, total = front_share(0.05, [1000.0, 5000.0, 500.0, 4500.0])
    assert total == pytest.approx(4000.0) and chi == pytest.approx(0.5)
    chi, total = front_share(0.05, [500.0, 5500.0, 1500.0, 3500.0])  # the front carries 2500 of 3500
    assert chi == pytest.approx(2500.0 / 3500.0)
    chi, total = front_share(-0.05, [5000.0, 1000.0, 4500.0, 500.0])  # a right turn mirrors it
    assert chi == pytest.approx(0.5) and total == pytest.approx(4000.0)
    assert math.isnan(front_share(0.05, [3000.0] * 4)[0])


def _peak_info(**over):
    # a straight-line tire peak: μ_x = 1.1 − 2.0e-5·F_z, μ_y = 0.94 − 1.6e-5·F_z (the shipped tire's order)
    return make_info(dt_control=0.005, peak_mu_x=(1.1, -2.0e-5), peak_mu_y=(0.94, -1.6e-5), **over)


def _understeer(t, fz, fy=(0.0, 0.0, 0.0, 0.0), delta=0.05, vx=22.0, ay=0.0, yaw_rate=0.0):
    z = np.zeros(4)
    return Measurement(t=t, delta=delta, vx=vx, vy=0.0, yaw_rate=yaw_rate, ay=ay, fz=np.asarray(fz, float),
                       fx=z, fy=np.asarray(fy, float), omega=np.full(4, vx / 0.3), damping=z, current=z)


def test_standing_error_inverts_the_fuzzy_surface():
    """`standing_error(M)` is the |Δω_r| at which the surface alone (zero rate) asks for M: fed back
    through the surface it gives M again (to rounding), it is odd-symmetric in M, zero at zero, grows
    with M, and saturates at the error universe's edge 1/gain_error beyond the surface's largest moment."""
    c = CoordinatedController(_peak_info())
    scale, gain = c.dyc.options.moment_scale, c.dyc.options.gain_error
    moments = [1.0, 10.0, 100.0, 300.0, 600.0, 0.999 * scale]
    errors = [standing_error(c.dyc, m) for m in moments]
    for m, e in zip(moments, errors, strict=True):
        assert scale * float(lookup(c.dyc.surface, -gain * e, 0.0)) == pytest.approx(m, rel=1e-9)
        assert standing_error(c.dyc, -m) == e
    assert standing_error(c.dyc, 0.0) == 0.0
    assert all(b > a for a, b in itertools.pairwise(errors))
    assert standing_error(c.dyc, 2.0 * scale) == pytest.approx(1.0 / gain)


def test_integral_moment_grows_with_the_error_until_the_brakes_stop_delivering():
    """Held understeer (left turn, the car not yawing): M_I grows by K_p/T_i·|Δω_r| per second, K_p the
    surface's slope at the origin, until ΔM_z = M_PD + M_I asks for more than both inside brakes at
    brake_max give (1000 N on 0.69 m levers, 1380 N m); then it stops (conditional integration).
    With integral_time inf it stays 0, and on a straight (δ = 0) it is released over one dwell."""
    info = _peak_info()
    fz = [3000.0, 3000.0, 2400.0, 2400.0]
    c = CoordinatedController(info)
    mi, err = [], []
    for k in range(400):
        cmd = c.update(_understeer(k * 0.005, fz))
        mi.append(c.integral_moment)
        err.append(cmd.extra["yaw_rate_error"])
    mi, err = np.array(mi), np.array(err)
    ki = c.kp / c.options.integral_time
    assert c.kp == pytest.approx(c.dyc.options.moment_scale * c.dyc.options.gain_error * 1.25, rel=0.01)
    np.testing.assert_allclose(np.diff(mi[:21]), -ki * err[1:21] * 0.005, rtol=1e-9)
    authority = 1000.0 * 0.5 * (1.38 + 1.38)
    assert mi[-1] == mi[-50] < authority  # stopped, short of its clamp
    # where it stopped, ΔM_z asks for more than the two inside brakes at brake_max deliver
    assert cmd.dmz > authority and cmd.brake_force[RL] == cmd.brake_force[FL] == 1000.0
    # released over one dwell (0.55 s for the clamp mi_max = authority) on a straight
    before = c.integral_moment
    c.update(_understeer(2.0, fz, delta=0.0))
    assert before - c.integral_moment == pytest.approx(authority / c.options.dwell * 0.005, rel=1e-12)
    off = CoordinatedController(info, integral_time=math.inf)
    for k in range(100):
        off.update(_understeer(k * 0.005, fz))
    assert off.integral_moment == 0.0


def test_share_target_adds_the_lateral_acceleration_the_integral_moment_won():
    """χ* = χ_b + (1 − χ_b)·min(v·Δω_P/|a_y|, 1), Δω_P = standing_error(M_I): the front takes the
    fraction of the lateral load transfer that the integral's extra lateral acceleration brings."""
    info = _peak_info()
    fz = [1500.0, 4500.0, 500.0, 4500.0]  # a turn: d_f = 1500, d_r = 2000
    c = CoordinatedController(info)
    c.state[S_MI] = 300.0
    cmd = c.update(_understeer(0.0, fz, ay=6.0, vx=22.0))
    f = min(22.0 * standing_error(c.dyc, c.integral_moment) / 6.0, 1.0)
    assert 0.0 < f < 1.0
    assert cmd.extra["share_target"] == pytest.approx(0.505 + 0.495 * f, rel=1e-12)
    off = CoordinatedController(info, integral_time=math.inf)
    cmds = [off.update(_understeer(k * 0.005, fz, ay=6.0)) for k in range(10)]  # the reference builds up
    assert cmds[-1].extra["share_target"] == 0.505


def test_an_outward_moment_brakes_only_a_car_that_truly_oversteers():
    """An outward ΔM_z (here a held integral moment) inside the deadband brakes nothing: the integral
    overshot, it is let go. Past the deadband with the car yawing more than its reference (Table 1
    oversteer) it brakes the outside front, and the front dampers switch to current_on (the rear
    stays soft), held for at least one dwell after the oversteer ends, then released along the ramp:
    ln(I + I_0) falls at its whole range per dwell, so the current is off one dwell later."""
    info = _peak_info()
    fz = [3000.0, 3000.0, 2400.0, 2400.0]
    c = CoordinatedController(info)
    c.state[S_MI] = -400.0  # out of a left turn
    cmd = c.update(_understeer(0.0, fz, delta=1e-4))  # reference ~0: |Δω_r| within the deadband
    assert abs(cmd.extra["yaw_rate_error"]) < 0.002
    assert not np.any(cmd.brake_force)
    assert not np.any(cmd.current)
    cmd = c.update(_understeer(0.005, fz, delta=0.02, yaw_rate=0.2))  # far more yaw than the reference
    assert cmd.extra["situation"] == float(Situation.OVERSTEER)
    assert cmd.brake_force[FR] > 0.0 and cmd.brake_force[FL] == cmd.brake_force[RL] == cmd.brake_force[RR] == 0.0
    np.testing.assert_array_equal(cmd.current, [2.0, 2.0, 0.0, 0.0])
    # the car back inside the deadband (no yaw, a tiny steer): the switch holds one dwell, then lets go
    held = [c.update(_understeer(0.005 * k, fz, delta=1e-4)).current[FL] for k in range(2, 400)]
    first = held.index(next(x for x in held if x < 2.0))
    t_off = 0.005 * (2 + first)
    assert t_off == pytest.approx(0.005 + 0.55, abs=0.006)
    i0 = float(info.current_for_damping(1.1 * info.damping_range[0]))
    ramp = np.log(np.array(held[first - 1:]) + i0)
    steps = np.diff(ramp)[: int(0.55 / 0.005) - 1]
    np.testing.assert_allclose(steps, -math.log(2.0 / i0 + 1.0) / 0.55 * 0.005, rtol=1e-9)
    end = 0.005 * (2 + held.index(0.0))
    assert end == pytest.approx(t_off + 0.55, abs=0.011)


def test_coordinated_front_current_integrates_the_share_error():
    """Held understeer, left turn: with the front carrying less than the target share, ln(I + I_0) of the
    front current rises at 1/(SHARE_SENSITIVITY·share_time) per unit share error, I_0 the current that
    adds a tenth of the zero-current damping, up to current_on; with more, it stays soft."""
    from controllers.coordinated import SHARE_SENSITIVITY

    info = _peak_info()
    c = CoordinatedController(info, front_share=0.55, share_time=0.5)
    low = [1500.0, 4500.0, 500.0, 4500.0]  # d_f = 1500, d_r = 2000: χ = 0.4286
    cur = np.array([float(c.update(_understeer(k * 0.005, low)).current[FL]) for k in range(120)])
    i0 = float(info.current_for_damping(1.1 * info.damping_range[0]))
    assert float(info.damping_for_current(i0)) == pytest.approx(1.1 * info.damping_range[0], rel=1e-9)
    rate = (0.55 - 1500.0 / 3500.0) / (SHARE_SENSITIVITY * 0.5)  # per s, in ln(I + I_0)
    # once the reference has built up past the deadband (the first sample or so), it grows at that rate
    np.testing.assert_allclose(np.diff(np.log(cur[5:15] + i0)), rate * 0.005, rtol=1e-9)
    assert cur[-1] == 2.0  # reached, and held at, current_on
    c.reset()
    high = [500.0, 5500.0, 1500.0, 3500.0]  # χ = 0.714 > 0.55
    assert all(c.update(_understeer(k * 0.005, high)).current[FL] == 0.0 for k in range(40))
    # the rear is never stiffened
    assert not c.update(_understeer(1.0, low)).current[2:].any()


def test_coordinated_front_current_is_not_raised_while_the_transfer_falls():
    """Past the turn's peak a damper-stiffened strut takes a larger share of the falling transfer,
    so the loop's sign reverses: with the share below its target and the transfer falling, the
    front current holds; with the transfer rising again it climbs."""
    c = CoordinatedController(_peak_info(), front_share=0.45, share_time=5.0)  # slow: no saturation in 0.2 s

    def loads(d):  # χ = 0.4 at a transfer d_f + d_r = d
        return [3000.0 - 0.4 * d, 3000.0 + 0.4 * d, 2400.0 - 0.6 * d, 2400.0 + 0.6 * d]

    cur = [float(c.update(_understeer(k * 0.005, loads(2000.0 + 10.0 * k))).current[FL]) for k in range(40)]
    assert cur[-1] > cur[-10] > 0.0  # rising transfer: the share error drives the current up
    falling = [float(c.update(_understeer((40 + k) * 0.005, loads(2385.0 - 10.0 * k))).current[FL])
               for k in range(1, 30)]
    assert all(x == cur[-1] for x in falling)
    assert float(c.update(_understeer(0.5, loads(2200.0))).current[FL]) > cur[-1]  # rising again


def test_coordinated_uses_the_tire_friction_it_is_given():
    """The second tire (inside front) brakes to its ellipse capacity μ_x(F_z)·F_z, with μ_x from the
    vehicle information: halve the line (a road of μ 0.5) and the capacity halves."""
    fz = [300.0, 5000.0, 400.0, 4800.0]
    for scale in (1.0, 0.5):
        info = make_info(dt_control=0.005, peak_mu_x=(1.1 * scale, -2.0e-5 * scale),
                         peak_mu_y=(0.94 * scale, -1.6e-5 * scale))
        c = CoordinatedController(info, moment_scale=5000.0)  # asks for more than the inside rear gives
        b = [c.update(_understeer(k * 0.005, fz)).brake_force for k in range(5)][-1]  # past the first, neutral sample
        assert b[RL] == 1000.0
        assert b[FL] == pytest.approx(scale * (1.1 - 2.0e-5 * 300.0) * 300.0, rel=1e-12)
    with pytest.raises(VsvdInputError, match="peak friction"):
        CoordinatedController(make_info(dt_control=0.005))


def test_vehicle_info_peak_friction_follows_the_tire_file_and_the_road():
    """`VehicleInfo.peak_friction` is the loaded tire's |D|/F_z at any load, times the road's μ: the
    shipped tire, the same on a μ 0.5 road, and another file (the MF 5.2 sample of tests/data)."""
    import dataclasses

    from vsvd_mj.sim import load_tire, vehicle_info

    base = vsvd_mj.load_scenario(LIMIT)
    loads = np.array([0.0, 300.0, 2500.0, 4000.0, 6000.0])
    for sc in (base, dataclasses.replace(base, mu_left=0.5, mu_right=0.5),
               dataclasses.replace(base, tire_file=SHARED_TIR)):
        tire = load_tire(sc)
        mu_x, mu_y = vehicle_info(sc, tire).peak_friction(loads)
        np.testing.assert_allclose(mu_x, tire.peak_mu_x(loads, min(sc.mu)), rtol=1e-12)
        np.testing.assert_allclose(mu_y, tire.peak_mu_y(loads, min(sc.mu)), rtol=1e-12)
    half = vehicle_info(dataclasses.replace(base, mu_left=0.5, mu_right=0.5), load_tire(base)).peak_friction(2500.0)
    full = vehicle_info(base, load_tire(base)).peak_friction(2500.0)
    assert half[0] == pytest.approx(0.5 * full[0]) and half[1] == pytest.approx(0.5 * full[1])
    other = load_tire(dataclasses.replace(base, tire_file=SHARED_TIR))
    assert other.peak_mu_y(4000.0) != pytest.approx(load_tire(base).peak_mu_y(4000.0), rel=1e-3)


@pytest.mark.parametrize("path", [LIMIT, OVERSTEER])
def test_coordinated_compiled_and_python_paths_are_bit_identical(path):
    """`coordinated_core` is both update() and the kernel: the same run either way, the controller
    ending in the same state; the share feedback, the integral moment and (steer reversal) the
    outside-front brake all act within the 3 s compared."""
    import dataclasses

    from vsvd_mj.sim import CarRun, build_controllers, load_tire, vehicle_info

    sc = vsvd_mj.api.with_strut_model(dataclasses.replace(vsvd_mj.load_scenario(path), duration=3.0), "chain-yield")
    tire = load_tire(sc)
    info = vehicle_info(sc, tire)
    v = sc.variant("coordinated")
    out = []
    for compiled in (True, False):
        ctrls = build_controllers(sc, v, info)
        run = CarRun(sc, v, tire=tire, info=info, controllers=ctrls)
        assert run.kernels() is not None  # the controller offers its kernel
        out.append((run.run(compiled=compiled), ctrls[0]))
    (fast, c_fast), (slow, c_slow) = out
    assert fast.complete and slow.complete and list(fast.columns) == list(slow.columns)
    for k in fast.columns:
        assert np.array_equal(fast[k], slow[k], equal_nan=True), k
    assert np.array_equal(c_fast.state, c_slow.state, equal_nan=True)
    assert np.max(fast["current_fl"]) > 0.0 and np.max(fast["brake_rl"] + fast["brake_fr"]) > 0.0


def test_coordinated_is_registered_and_refuses_unknown_options():
    from vsvd_mj import registry

    assert registry.resolve(registry.CONTROLLERS, "coordinated") is CoordinatedController
    with pytest.raises(VsvdInputError, match="did you mean"):
        CoordinatedController(_peak_info(), brake_maxx=1.0)
    assert FL == 0 and FR == 1


def test_paper_report_gives_both_yaw_error_measures(limit_runs):
    from vsvd_mj.paper import report

    text = report(limit_runs["chain-yield"], "chain-yield")
    assert "coordinated: vs the desired vehicle / vs its own reference" in text
    assert "within ±0.015" in text


def test_paper_refuses_a_scenario_without_the_uncontrolled_car(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text('[scenario]\nduration = 1.0\n[steering]\namplitude = 0.02\n[variants.dyc]\ncontrollers = ["dyc"]\n')
    assert cli_main(["paper", "--scenario", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "uncontrolled" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
