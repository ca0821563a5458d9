"""The four defects of a vehicle-dynamics review (issue 17), each as the physical test that would
have caught it: the 'equivalent' strut's memory of its switches, tire slip taken at the wheel
centre instead of the contact patch, unmirrored right-hand tires, and missing rolling resistance
and aerodynamic drag. Tolerances are stated at each assertion with their reason.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import vsvd_mj
from vsvd_mj.scenario import Variant
from vsvd_mj.sim import CarRun
from vsvd_mj.statics import static_corners
from vsvd_mj.steering import Table
from vsvd_mj.wheel import ALPHA, FY, FZ, GAMMA, KAPPA, VCY, add_force_at, dof_chains, tire_step

from .conftest import scenario
from .golden.regenerate import single_threaded_blas

CORNERS = ("fl", "fr", "rl", "rr")


@pytest.fixture(autouse=True, scope="module")
def _blas_one_thread():
    with single_threaded_blas():
        yield


# --- 1. the 'equivalent' strut returns to static equilibrium -------------------------------------

def _turn_and_straight(strut_model: str):
    """The review's case: steering 0 -> 0.03 rad over 0.3-0.5 s, held to 1.5 s, back to 0 by
    1.7 s, straight to 8 s at 80 km/h; the on/off controller switches the front dampers."""
    sc = scenario(duration=8.0, speed=80 / 3.6, strut_model=strut_model,
                  steering=Table(t=(0.0, 0.3, 0.5, 1.5, 1.7, 8.0), delta=(0.0, 0.0, 0.03, 0.03, 0.0, 0.0)),
                  variants=(Variant(name="onoff", controllers=("onoff",)),))
    res = vsvd_mj.run(sc)["onoff"]
    assert res.complete, res.error
    return sc, res.columns


def test_equivalent_strut_returns_to_static_equilibrium_after_a_turn():
    """Before the fix every k' switch stored its deflection for good: 6.3 s after the turn the
    body still rolled -1.07 deg and the normal forces were 2562 / 3290 / 2885 / 1988 N against
    the static 2926 / 2926 / 2437 / 2437 N. Now the attitude is the chain model's to 0.005 deg and
    each normal force is static within 0.5 % (what is left is the roll of the tires' own residual
    offsets and the drag's pitch, the same for both models), and the dampers made switches."""
    sc, c = _turn_and_straight("equivalent")
    _, chain = _turn_and_straight("chain")
    assert np.any(np.diff(c["current_fl"]) != 0.0)  # the controller did switch
    assert abs(np.degrees(c["roll"][-1] - chain["roll"][-1])) < 0.005
    assert abs(np.degrees(c["roll"][-1])) < 0.02
    fz0 = static_corners(sc.vehicle, sc.strut).tire
    for k, corner in enumerate(CORNERS):
        assert c[f"fz_{corner}"][-1] == pytest.approx(fz0[k], rel=5e-3), corner


# --- 2. slip at the contact patch --------------------------------------------------------------

def _one_tire_step(roll_rate: float):
    """The car at design ride height, straight at 80 km/h with its wheels rolling, the whole car
    given a rigid roll rate p about the ground line under its CG (the free joint's angular
    velocity p about x, its CG moving sideways at -p·h_cg); one tire step of dt = 1 ms."""
    sc = scenario(speed=80 / 3.6)
    run = CarRun(sc, sc.variants[0])
    m, d, idx = run.model, run.data, run.idx
    h = d.xpos[idx.chassis, 2]
    d.qvel[idx.free_dof + 1] = -roll_rate * h
    d.qvel[idx.free_dof + 3] = roll_rate
    mujoco.mj_forward(m, d)
    slip, out = np.zeros((4, 2)), np.zeros_like(run.tire_out)
    t = run.tire
    tire_step(t.params, t.unloaded_radius, t.vertical_stiffness, t.vertical_damping, t.vxlow, 1e-3,
              np.ones(4), d.xpos, d.xmat, d.xipos, d.cvel, d.subtree_com, m.body_rootid.astype(np.int64),
              idx.wheel_body, idx.hub_body, idx.spin_dof, m.body_inertia[idx.wheel_body, 1], np.zeros(4), True,
              d.xfrc_applied, d.qfrc_applied, slip, out, *run.road.kernel_arrays(), d.cdof, *run._tire_chains())
    return run, out


def test_pure_body_roll_makes_no_lateral_slip_or_force():
    """Rolling about the ground the patches do not move sideways, so p = 0.5 rad/s (the paper
    step's peak roll rate) must give no lateral slip velocity (|V_cy| < 1e-9 m/s against the
    p·R = 0.15 m/s the wheel centre has) and a lateral force equal to the tire's at zero slip
    angle for the same load, kappa and camber (to 1e-9 N). The centre's velocity made a
    spurious slip of p·R/V = 7 mrad once relaxed, some 300 N per tire."""
    run, out = _one_tire_step(0.5)
    assert np.all(np.abs(out[:, VCY]) < 1e-9)
    assert np.all(np.abs(out[:, ALPHA]) < 1e-12)
    for k, side in enumerate(("left", "right", "left", "right")):
        fy0 = run.tire.forces(out[k, FZ], out[k, KAPPA], 0.0, out[k, GAMMA], side=side)[1]
        assert out[k, FY] == pytest.approx(float(fy0), rel=0.0, abs=1e-9)


def test_tire_forces_as_generalized_forces_are_mujocos_own():
    """The tire kernel writes each wheel's force at its contact point and its couples straight into
    qfrc_applied over the wheel's dof chain (`wheel.add_force_at`); MuJoCo's `mj_applyFT` of the
    same force, point and couple on the wheel body gives the same generalized forces on every dof
    (to 1e-12 of their largest) and nothing on the dofs outside the chain, on a car in a turn
    (steered front wheels, body rolled)."""
    sc = scenario(speed=80 / 3.6)
    run = CarRun(sc, sc.variants[0])
    m, d, idx = run.model, run.data, run.idx
    d.qpos[idx.free_qpos + 3:idx.free_qpos + 7] = [np.cos(0.02), np.sin(0.02), 0.0, 0.0]  # rolled 0.04 rad
    d.qvel[idx.free_dof + 3:idx.free_dof + 6] = [0.3, -0.1, 0.25]
    d.ctrl[:] = 0.05
    d.qpos[m.jnt_qposadr[m.actuator_trnid[:, 0]]] = 0.05  # the steer joints at the servo's angle
    mujoco.mj_forward(m, d)
    chain, _ = dof_chains(m, idx.wheel_body)
    rng = np.random.default_rng(3)
    for k, b in enumerate(idx.wheel_body):
        p = d.xpos[b] + rng.normal(0.0, 0.2, 3)
        f, c = rng.normal(0.0, 3000.0, 3), rng.normal(0.0, 100.0, 3)
        ours = np.zeros(m.nv)
        o = p - d.subtree_com[m.body_rootid[b]]
        add_force_at(ours, d.cdof, chain[k], *o, *f, *c)
        theirs = np.zeros(m.nv)
        mujoco.mj_applyFT(m, d, f, c, p, b, theirs)
        assert np.max(np.abs(ours - theirs)) <= 1e-12 * np.max(np.abs(theirs))
        outside = np.setdiff1d(np.arange(m.nv), chain[k][chain[k] >= 0])
        assert np.all(ours[outside] == 0.0) and np.all(theirs[outside] == 0.0)


# --- 4. rolling resistance and aerodynamic drag --------------------------------------------------

def _coast(**kw):
    sc = scenario(speed=80 / 3.6, duration=1.5, **kw)
    c = CarRun(sc, sc.variants[0]).run().columns
    sel = (c["t"] > 0.3) & (c["t"] < 1.5)  # after the settling of the first steps
    decel = -np.polyfit(c["t"][sel], c["vx"][sel], 1)[0]
    return sc, c, decel, float(np.mean(c["vx"][sel]))


def _closed_form(sc, v, *, rolling=True, aero=True):
    """Coasting deceleration, m/s^2: the rolling resistance moments of MF 5.2 at the static loads,
    |My_i| = R0 Fz_i (QSY1 + QSY3 v/V_ref + QSY4 (v/V_ref)^4) (QSY2 = 0 in the file; MFeval's
    defaults as the file has no QSY*), each held by a road force |My_i| / r_i at the loaded
    radius r_i = R0 - Fz_i / C_z, plus the drag 1/2 rho Cd A v^2, over the car's mass and the
    four wheels' spin inertia reduced to the road, m + sum I_w / (r_i R_e,i)."""
    from vsvd_mj.sim import load_tire

    tire = load_tire(sc)
    c = tire.coefficients
    fz = static_corners(sc.vehicle, sc.strut).tire
    r = tire.unloaded_radius - fz / tire.vertical_stiffness
    re = tire.rolling_radius(fz, v / r)
    u = v / c["LONGVL"]
    my = tire.unloaded_radius * fz * (c["QSY1"] + c["QSY3"] * u + c["QSY4"] * u**4)
    force = (np.sum(my / r) if rolling else 0.0) + (sc.vehicle.aero_gains()[0] * v * v if aero else 0.0)
    m_eff = sc.vehicle.mass + np.sum(sc.vehicle.wheel_spin_inertia / (r * re))
    return force / m_eff


@pytest.mark.parametrize(("rolling", "aero"), [(True, True), (True, False), (False, True)])
def test_coasting_deceleration_at_80_kph_is_rolling_resistance_plus_drag(rolling, aero):
    """Coasting at 80 km/h, straight: the deceleration is the closed form's (`_closed_form`) to
    1 % (what is left: the tire's longitudinal slip compliance and the pitch that moves load
    between the axles). Both on: 0.246 m/s^2, about 5 km/h over the paper's 6 s; the review
    found 7e-5 m/s^2 with neither modelled."""
    sc, _, decel, v = _coast(rolling_resistance=rolling, aero=aero)
    assert decel == pytest.approx(_closed_form(sc, v, rolling=rolling, aero=aero), rel=0.01)


def test_resistance_off_is_the_idealised_car():
    """[resistance] rolling = false, aero = false: no resistance at all, the deceleration below
    1e-5 m/s^2 (the review's 7e-5 was the unmirrored tires' drift)."""
    _, _, decel, _ = _coast(rolling_resistance=False, aero=False)
    assert abs(decel) < 1e-5


def test_rolling_resistance_is_against_the_rolling_and_zero_at_rest():
    """The moment opposes the spin (negative about the spin axis rolling forward) and a parked
    car (no rolling) has none, so it does not creep (tests/test_edge_physics.py holds the car
    at rest to 1 mm/s)."""
    from vsvd_mj.wheel import MY
    _, out = _one_tire_step(0.0)
    assert np.all(out[:, MY] < 0.0)
    sc = scenario(speed=0.0)
    run = CarRun(sc, sc.variants[0])
    run.run()
    assert np.all(np.abs(run.tire_out[:, MY]) < 1e-9)  # N m, against about 9 N m rolling
