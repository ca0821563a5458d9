"""Skyhook and groundhook: the semi-active law's signs and limits, and what it does on a class C
road at 80 km/h, on the paper's VSVD car (against passive at the nominal current and against the
best constant current) and on a lightly damped conventional corner."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import vsvd_mj
from controllers.groundhook import Groundhook
from controllers.hook import DAMPING_CAP
from controllers.skyhook import Skyhook
from vsvd_mj.control import CORNERS, Measurement
from vsvd_mj.errors import VsvdInputError
from vsvd_mj.params import StrutParams
from vsvd_mj.ride import metrics
from vsvd_mj.road import RoadSpec, build_road
from vsvd_mj.scenario import Variant
from vsvd_mj.strut import MRDamperParams, equivalent

from .conftest import make_info, scenario


def _meas(body_vz, wheel_vz, damper_velocity):
    z = np.zeros(4)
    return Measurement(t=0.0, delta=0.0, vx=20.0, vy=0.0, yaw_rate=0.0, ay=0.0, fz=z + 3000, fx=z, fy=z, omega=z,
                       damping=z, current=z, body_vz=np.asarray(body_vz, float), wheel_vz=np.asarray(wheel_vz, float),
                       damper_velocity=np.asarray(damper_velocity, float))


def test_skyhook_acts_only_when_the_damper_resists_and_within_its_range():
    """Body rising (v_b > 0) while the damper extends (v_d < 0): the damper pulls the body down, so
    skyhook asks c = c_sky |v_b|/|v_d| (clipped to [c(0), cap]); with v_b v_d > 0 it asks the floor."""
    info = make_info(dt_control=0.005)
    mr = MRDamperParams()
    sky = Skyhook(info, gain=3000.0)
    cmd = sky.update(_meas([0.1, 0.3, 0.1, -0.2], [0, 0, 0, 0], [-0.2, -0.1, 0.2, -0.1]))
    c = mr.damping(cmd.current)
    assert c[0] == pytest.approx(mr.a0)  # 1500 N s/m asked: below the floor c(0)
    assert c[1] == pytest.approx(min(9000.0, DAMPING_CAP * mr.a0), rel=1e-6)  # 9000 asked, capped
    assert c[2] == pytest.approx(mr.a0) and c[3] == pytest.approx(mr.a0)  # v_b v_d > 0: cannot
    assert Skyhook(info, gain=3000.0, damping_max=20000.0).update(
        _meas([0.3] * 4, [0] * 4, [-0.1] * 4)).current == pytest.approx(mr.current_for_damping(9000.0))
    onoff = Skyhook(info, mode="onoff", current_on=1.5).update(_meas([0.1, 0.1, -0.1, 0.0], [0] * 4,
                                                                     [-0.1, 0.1, 0.1, 0.1]))
    np.testing.assert_array_equal(onoff.current, [1.5, 0.0, 1.5, 0.0])


def test_groundhook_acts_when_the_damper_pushes_against_the_wheel():
    """Wheel rising (v_w > 0) while the damper compresses (v_d > 0): the damper pushes the wheel
    down, so groundhook engages; v_w v_d < 0 leaves the floor."""
    info = make_info(dt_control=0.005)
    g = Groundhook(info, mode="onoff", point="wheel").update(
        _meas([0] * 4, [0.2, 0.2, -0.2, -0.2], [0.1, -0.1, -0.1, 0.1]))
    np.testing.assert_array_equal(g.current, [info.current_max, 0.0, info.current_max, 0.0])


def test_hook_commands_stay_in_the_dampers_range_for_any_motion():
    rng = np.random.default_rng(0)
    info = make_info(dt_control=0.005)
    for ctrl in (Skyhook(info), Groundhook(info), Skyhook(info, gain=1e6, damping_max=1e5),
                 Groundhook(info, mode="onoff")):
        for _ in range(200):
            v = rng.normal(0, 0.5, (3, 4)) * rng.choice([0.0, 1e-6, 1.0], (3, 4))
            cur = ctrl.update(_meas(*v)).current
            assert np.all(np.isfinite(cur)) and np.all(cur >= 0.0) and np.all(cur <= info.current_max)
    nan = Skyhook(info).update(_meas([np.nan] * 4, [np.nan] * 4, [np.nan] * 4)).current
    np.testing.assert_array_equal(nan, 0.0)  # a plant without vertical states: passive


@pytest.mark.parametrize(("opts", "key"), [({"mode": "always"}, "mode"), ({"gain": -1.0}, "gain"),
                                           ({"damping_max": 10.0}, "damping_max"), ({"current_on": 3.0}, "current_on"),
                                           ({"gian": 1.0}, "gian"), ({"point": "wheel"}, "point"),
                                           ({"sky_weight": 0.5}, "sky_weight")])
def test_bad_hook_options_are_refused(opts, key):
    with pytest.raises(VsvdInputError) as e:
        Skyhook(make_info(), **opts)
    assert e.value.key == key


@pytest.mark.parametrize(("opts", "key"), [({"point": "sky"}, "point"), ({"sky_weight": 1.5}, "sky_weight"),
                                           ({"point": "wheel", "sky_weight": 0.5}, "sky_weight")])
def test_bad_groundhook_options_are_refused(opts, key):
    with pytest.raises(VsvdInputError) as e:
        Groundhook(make_info(), **opts)
    assert e.value.key == key


def test_groundhook_points_hook_the_wheel_the_node_or_the_extended_mix():
    """wheel: v_wheel; node: v_body + v_d (the damper's lower end); extended: (1 - w) v_node - w v_body
    with w = 0.75 and gain 2 c(0) by default. With w = 0.5 the mix is v_d / 2, so the law is a
    constant damper at c_hook / 2 (clipped to the damper's range)."""
    info = make_info(dt_control=0.005)
    mr = MRDamperParams()
    m = _meas([0.1, -0.2, 0.3, 0.0], [0.4, 0.1, -0.2, 0.05], [0.05, 0.3, -0.1, 0.2])
    b, w_, d = m.body_vz, m.wheel_vz, m.damper_velocity
    np.testing.assert_array_equal(Groundhook(info, point="wheel").hooked(m), w_)
    np.testing.assert_array_equal(Groundhook(info, point="node").hooked(m), b + d)
    ext = Groundhook(info)
    assert ext.point == "extended" and ext.sky_weight == 0.75 and ext.gain == pytest.approx(2 * mr.a0)
    np.testing.assert_allclose(ext.hooked(m), 0.25 * (b + d) - 0.75 * b, rtol=1e-15)
    half = Groundhook(info, sky_weight=0.5, gain=8000.0)
    c = mr.damping(half.update(m).current)
    np.testing.assert_allclose(c, min(4000.0, DAMPING_CAP * mr.a0), rtol=1e-9)


def _ride(strut=None, mr=None, sky=None, gnd=None, extra=()):
    """passive, skyhook, groundhook (+ `extra` variants) on class C at 80 km/h for 10 s; their ride
    metrics, with "dlc" the mean over the corners of the dynamic tire load (N)."""
    kw = {"strut": strut} if strut is not None else {}
    if mr is not None:
        kw["mr"] = mr
    sc = scenario(duration=10.0, speed=80 / 3.6, control_dt=0.005,
                  road=RoadSpec(type="iso8608", road_class="C", seed=1, length=300.0),
                  variants=(Variant(name="passive"),
                            Variant(name="skyhook", controllers=("skyhook",), options={"skyhook": sky or {}}),
                            Variant(name="groundhook", controllers=("groundhook",), options={"groundhook": gnd or {}}),
                            *extra),
                  **kw)
    res = vsvd_mj.run(sc)
    out = {}
    for name, r in res.variants.items():
        assert r.complete
        m = metrics(r.columns, r.static_fz)
        m["dlc"] = float(np.mean([m[f"dynamic_tire_load_rms_{k}"] for k in CORNERS]))
        out[name] = m
    return out


BEST_CONSTANT = 0.005
"""The constant current with the lowest mean dynamic tire load on this road, A: of 0, 0.005, 0.01,
0.025, 0.05, 0.1, 0.3 and 1 A measured (seed 1, 10 s), 0.005 A (c = 3033 N s/m) gave -1.2 %, 0.01 A
-0.8 %, and every current above raised it. For W_k the best constant is 0 A, the passive car: every
current raises it (+2.5 % at 0.005 A)."""


@pytest.fixture(scope="module")
def paper_car():
    return _ride(extra=(Variant(name="constant", current=BEST_CONSTANT),
                        Variant(name="groundhook_wheel", controllers=("groundhook",),
                                options={"groundhook": {"point": "wheel"}})))


def test_skyhook_lowers_weighted_body_acceleration_on_the_vsvd_car(paper_car):
    """Paper car (VSVD struts, 0 A passive = c(0) = 2546 N s/m), class C, 80 km/h, 10 s. The
    classical skyhook at its defaults lowers the W_k-weighted body acceleration by more than 1 %
    (measured 2.1 %; 0.8 and 1.4 % on seeds 2 and 3, 0.2 % over the shipped 20 s). No constant
    current can do that: the best constant for W_k is the passive car itself, and the best constant
    for the tire load raises W_k by 2.5 %. Skyhook lowers the unweighted acceleration by more than 4 %
    (measured 6.8 %) and the mean tire load too (2.4 %). Why the gain is small: `controllers.hook`
    (one corner alone cannot lower its W_k; the quarter car's best law gave 0.2 %)."""
    p, s, c = paper_car["passive"], paper_car["skyhook"], paper_car["constant"]
    assert s["az_rms_wk"] < 0.99 * p["az_rms_wk"]
    assert c["az_rms_wk"] > p["az_rms_wk"]
    assert s["az_rms"] < 0.96 * p["az_rms"]
    assert s["dlc"] < p["dlc"]


def test_groundhook_lowers_the_tire_load_on_the_vsvd_car(paper_car):
    """The groundhook at its defaults (Valášek's extended ground-hook on the damper's ends,
    `controllers.groundhook`) lowers the mean dynamic tire load by more than 1.5 % against passive
    (measured 3.4 %; 2.3 % on seeds 2 and 3, 2.3 % over the shipped 20 s). It also beats the best
    constant current by more than 1 % (measured 2.2 %; that constant gives -1.2 %). The W_k it
    leaves within 1 % (measured -2.2 %)."""
    p, g, c = paper_car["passive"], paper_car["groundhook"], paper_car["constant"]
    assert g["dlc"] < 0.985 * p["dlc"]
    assert c["dlc"] < p["dlc"]
    assert g["dlc"] < 0.99 * c["dlc"]
    assert g["az_rms_wk"] < 1.01 * p["az_rms_wk"]


def test_the_classical_groundhook_has_no_damping_to_add_at_the_wheel_hop_of_a_vsvd_corner(paper_car):
    """Why the classical, wheel-hooked groundhook raises the VSVD car's tire load (by more than 1 %;
    measured 2.3 %, and 2.8 and 1.5 % on seeds 2 and 3). By Eq. 4-5 the corner's equivalent damping
    at the ~14 Hz wheel hop is at most k1^2/(2 (k1 + k2) w), reached at c = (k1 + k2)/w. For the
    paper's strut that is within 20 % of what c(0) already gives, while the stiffness k' doubles
    between c(0) and 2.4 c(0)."""
    st = StrutParams()
    w = 2 * np.pi * 14.0
    k_nom, c_nom = equivalent(st.k1, st.k2, st.c_nominal, w)
    c_best = (st.k1 + st.k2) / w
    _, c_top = equivalent(st.k1, st.k2, c_best, w)
    assert c_top == pytest.approx(st.k1**2 / (2 * (st.k1 + st.k2) * w), rel=1e-12)
    assert c_top < 1.2 * c_nom
    assert equivalent(st.k1, st.k2, 6000.0, w)[0] > 2.0 * k_nom
    assert paper_car["groundhook_wheel"]["dlc"] > 1.01 * paper_car["passive"]["dlc"]


def test_hooks_do_their_jobs_on_a_lightly_damped_conventional_corner():
    """A corner a groundhook can work on: k1 stiff (3e6 N/m: the chain nearly a plain spring-damper
    strut, node 2 kg to keep its mode resolved at 1 ms) and c(0) = 800 N s/m (the wheel hop
    underdamped). Both classical laws (the groundhook on the wheel) use c_hook = 3000 N s/m, up to
    5000 N s/m. The groundhook lowers the mean dynamic tire load by more than 5 % (measured 10 %);
    the skyhook lowers the weighted body acceleration by more than 15 % (measured 34 %)."""
    strut = StrutParams(k1=3.0e6, node_mass=2.0, c_nominal=800.0)
    opts = {"gain": 3000.0, "damping_max": 5000.0}
    r = _ride(strut=strut, mr=MRDamperParams.fit(a0=800.0), sky=opts, gnd={**opts, "point": "wheel"})
    p = r["passive"]
    assert r["groundhook"]["dlc"] < 0.95 * p["dlc"]
    assert r["skyhook"]["az_rms_wk"] < 0.85 * p["az_rms_wk"]


def test_one_vsvd_corner_cannot_lower_its_wk_but_a_hook_lowers_its_tire_load():
    """The front corner alone (`vsvd_mj.quarter_car`: the car's chain in MuJoCo, its tire's radial
    spring, the damper's 5.3 ms lag), class C at 80 km/h, seeds 1 and 2, 10 s after 2 s of settling,
    driven by the shipped controllers at 200 Hz. Every constant c above c(0) raises W_k (measured
    +5 and +11 % at 0.005 and 0.01 A), and skyhook leaves it within 1 % (measured +0.0 %): one
    corner cannot lower its W_k (`controllers.hook`). Its tire load can fall: the default groundhook
    lowers it by more than 3 % (measured 5.8 and 6.2 %) and more than the best constant current by 2
    points (measured 4.3 and 4.4 points), and skyhook by more than 3 % (measured 4.4 and 4.5 %). The
    classical wheel hook raises it (measured +3.7 and +3.0 %)."""
    from vsvd_mj.quarter_car import run_on_road
    from vsvd_mj.ride import weighted

    from .test_ride import _corner

    kw, mr, info = _corner(), MRDamperParams(), make_info(dt_control=0.005)

    def law(ctrl):
        return lambda t, vs, vu, vd: float(mr.damping(ctrl.update(_meas([vs] * 4, [vu] * 4, [vd] * 4)).current[0]))

    for seed in (1, 2):
        road = build_road(RoadSpec(type="iso8608", road_class="C", seed=seed, length=300.0), patch_length=0.18,
                          track_width=1.4)
        cases = {"passive": (kw["c"], None), "0.005 A": (float(mr.damping(0.005)), None),
                 "0.01 A": (float(mr.damping(0.01)), None), "skyhook": (kw["c"], law(Skyhook(info))),
                 "groundhook": (kw["c"], law(Groundhook(info))),
                 "groundhook_wheel": (kw["c"], law(Groundhook(info, point="wheel")))}
        r = {}
        for name, (c, ctl) in cases.items():
            out = run_on_road(*road.kernel_arrays(), speed=80 / 3.6, duration=12.0, control=ctl, lag=mr.tau,
                              **{**kw, "c": c})
            sel = out["t"] >= 2.0
            r[name] = (float(np.std(out["fz"][sel])), float(np.sqrt(np.mean(weighted(out["a_s"], 1e-3)[sel] ** 2))))
        (dlc0, wk0) = r["passive"]
        assert r["0.005 A"][1] > 1.03 * wk0 and r["0.01 A"][1] > 1.06 * wk0, seed
        assert abs(r["skyhook"][1] / wk0 - 1.0) < 0.01, seed
        best_constant = min(r["0.005 A"][0], r["0.01 A"][0], dlc0)
        assert r["groundhook"][0] < 0.97 * dlc0 and r["groundhook"][0] < best_constant - 0.02 * dlc0, seed
        assert r["skyhook"][0] < 0.97 * dlc0, seed
        assert r["groundhook_wheel"][0] > 1.01 * dlc0, seed


def test_scenario_variants_reach_the_hooks():
    sc = vsvd_mj.load_scenario(vsvd_mj.scenario.ROOT / "scenarios" / "iso8608_class_c.toml")
    assert {v.name for v in sc.variants} >= {"passive", "skyhook", "groundhook"}
    assert sc.road.type == "iso8608" and sc.road.road_class == "C" and sc.road.seed == 1
    assert dataclasses.replace(sc, duration=1.0).duration == 1.0
