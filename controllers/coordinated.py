"""Coordinated DYC + VSVD control: braking and damper currents chosen together (the paper's further
research, end of §5: "a combination of DYC and stiffness ratio control").

Why the two controllers of the paper fight when they are simply run side by side (``dyc`` with
``onoff``): in understeer Table 2 stiffens the front struts to keep the inside rear tire loaded
for the DYC's brake, but a stiffer front takes a larger share of the lateral load transfer
(paper Eq. 11-14), and the front axle's lateral capacity falls with it (the tire's load
sensitivity: the pair's summed peak force μ_y(F_z)·F_z is largest at equal loads). Understeer is
the front axle at its limit, so the stiffening adds to the understeer the brake must correct.
Meanwhile the DYC brakes a single tire, capped at brake_max, whatever that tire can carry.

This controller designs both from the same physics, every control period:

1. **Yaw moment: the fuzzy surface plus integral action.** ΔM_z = M_PD + M_I. M_PD is the fuzzy
   DYC's surface on Δω_r and its rate (`FuzzyDYC`, same reference, same rule base). Its output
   scale comes from the yaw dynamics, not from the brake limit: a saturated output is the moment
   I_z·Δω/τ that takes out the largest error the fuzzy inputs resolve (Δω = 1/gain_error =
   0.05 rad/s) in one yaw time constant τ = 0.1 s, about 896 N m for the test car (the DYC's
   brake_max·track/2 is 690 N m at 1000 N but triples at 3000 N, so its loop gain moves with the
   actuator limit). A steady turn needs a steady corrective moment, which a proportional surface
   can only hold with a standing error (K_p·Δω = M): about 0.006 rad/s at 80 km/h near the limit,
   a fifth of the RMS error against the desired vehicle. The integral M_I = −K_p/T_i ∫Δω_r dt
   supplies it at zero error, K_p being the surface's slope at the origin (moment per rad/s).
   T_i (``integral_time``, 2 s) is longer than the turn takes to build up: at the study's
   near-limit points the lateral acceleration peaks, and the inside rear's load is lowest, 1-2 s
   after the step (1 s at 60 km/h, 1.5 s at 80, 2 s at 100). So the integral moment, and the
   lateral acceleration it wins, come mostly after that minimum, on the steady turn it is for
   (README: how the study's goal count moves with T_i). Anti-windup: it integrates no further
   into a moment the brakes do not deliver (allocation limits), is clamped at the brakes'
   authority brake_max·(t_f + t_r)/2 and is released over one ``dwell`` on a straight (δ = 0).
   The reference is the DYC's bounded by μ·g/|v_x| (``bounded``, default on here; the paper's DYC
   is unbounded): in a steady turn a_y = v·r ≤ μ·g, so a yaw rate above the bound is one the road
   cannot give, and the brakes can only reach it by taking lateral force off the rear, i.e. by
   spinning the car, while the integral winds up against it. At the paper's own point (0.1 rad
   from 80 km/h) the unbounded controller ended at a sideslip of 0.74 rad against the uncontrolled
   car's 0.41; from 100 km/h it turned the car round (3.1 rad). Bounded, 0.43 and 0.65 rad.
   Among the study's near-limit points the bound acts only at the friction limit (100 km/h,
   0.04 rad). The DYC's deadband does not gate M_PD here: with the integral holding the moment
   near zero error, switching a rate-sensitive surface off and on at |Δω_r| = 0.002 rad/s made a
   limit cycle (brake spikes of 400 N at about 2.5 Hz on the limit scenario); the deadband only
   keeps Table 1 from declaring oversteer on a tiny error.
2. **Brake allocation over the tires with longitudinal capacity.** The friction ellipse gives each
   tire's remaining braking capacity F_x,cap = μ_x·F_z·sqrt(1 − (F_y/(μ_y·F_z))²) from the measured
   F_z and F_y. The side follows the sign of ΔM_z: a moment towards the turn (understeer) is put
   first on the inside rear tire (braking it also lowers the rear lateral force, which yaws the
   car the same way), then on the inside front; a moment out of the turn brakes the outside front
   only (braking the outside rear would cost rear lateral force, i.e. more oversteer), and only
   when Table 1 says oversteer (|Δω_r| past the deadband, the car yawing more than its
   reference): an integral moment that has slightly overshot is let go, not braked against. The
   first tire gets at most brake_max, past its ellipse if need be (what it then loses in lateral
   force yaws the car the same way); the inside front at most min(brake_max, its capacity).
3. **Front damper current by feedback on the measured split of the lateral load transfer.**
   In a turn the outside tires gain what the inside ones lose; each axle's share of that transfer
   is set by its roll stiffness (paper Eq. 11-14), and the controller measures it directly from
   the four F_z: d_f = (F_z,out − F_z,in)/2 at the front, d_r at the rear, and the front share
   χ = d_f/(d_f + d_r). With the tire's peak friction falling linearly with load
   (μ(F_z) = μ_0 + μ'·F_z, μ' < 0), an axle's lateral capacity Σμ(F_z)F_z loses 2|μ'|d² to its
   transfer d, so the equal split χ = ½ maximises the two axles' total capacity, and moving a
   little transfer to the front (χ slightly above ½) costs total capacity only at second order,
   4|μ'|D²(χ − ½)², while it loads the inside rear tire at first order. It still costs the front
   axle (the one at its limit in understeer) 4|μ'|d_f per newton moved: the understeer front
   stiffening is known for, which the integral moment of step 1 now takes out.
   - *Target.* While the car needs a moment towards the turn, the front current integrates the
     share error towards χ* = χ_b + (1 − χ_b)·f. χ_b (``front_share``, 0.505) is half a percent of
     the transfer above the equal split. f is the fraction of the lateral acceleration the
     integral moment added: it removed the standing error Δω_P, the error at which the fuzzy
     surface alone would ask for M_I (`standing_error`, the surface inverted), so it added v·Δω_P
     of a_y (f = v·Δω_P/|a_y|, at most 1). All lateral load transfer grows with a_y, so the front
     taking the fraction f of it keeps the rear's transfer, and the inside rear's load, where the
     turn without integral action left them: tracking is bought with load moved to the axle that
     can spare it, not with the inside rear's load. About 0.01 at the study's near-limit points
     (f ≈ 2 %), i.e. χ* ≈ 0.515.
   - *Loop.* The feedback is on the measured share, not on a current, because how much load a
     current moves depends on the strut: `equivalent` moves it at once and holds it,
     `chain-yield` holds it below the damper's yield force, the viscous `chain` only delays it (it
     creeps back with τ = c/k2), so on `chain` the integrator ends up adding front damping, which
     acts in the roll transient. The integrator works on ln(I + I_0), not on the current I: how
     much share a current moves falls roughly as 1/I, and the current a strut needs spans two
     decades. Measured about the study's near-limit points, the share moved per ampere is 0.9 on
     `equivalent` at 0.01 A (k'(c) is steepest at zero current, where c(I) rises fastest), 0.2 on
     `chain-yield` at 0.05 A (the yield force) and 0.01 on `chain` at 0.3 A; per e-fold of the
     current, I·dχ/dI, it is 0.009, 0.010 and 0.003 (`SHARE_SENSITIVITY`). A loop linear in I with
     one gain was 90 times faster on `equivalent` than on `chain`: near 10 Hz on the one, where the
     wheel-hop content of the measured loads (about 14 Hz) enters it, and too slow on the other to
     reach its target before the inside rear's minimum. In ln(I + I_0) the spread is three-fold.
     The gain 1/(SHARE_SENSITIVITY·``share_time``) closes the loop in ``share_time`` = 1/(2π·1.82
     Hz), i.e. at the body's roll frequency, on the strut that responds least (`chain`), so it acts
     within the roll transient there, and at about 6 Hz, below wheel hop, on the other two. I_0
     (0.0026 A for the default damper) is the current that adds a tenth of the zero-current
     damping (`CURRENT_RESOLUTION`): the loop's resolution at the bottom of the range. The current is
     released over one ``dwell`` (all of ln(I + I_0)'s range) when the car no longer needs an
     inward moment (a full release faster than one roll period rings the body in roll, and each
     rebound unloads the inside rear tire). While the transfer falls (the turn past its peak, the
     car slowing) the current is not raised: a strut stiffened by its damper takes a larger share
     of a *change* in transfer, so stiffening then takes the falling transfer off the front first
     and χ drops further. The loop's sign reverses, and on `chain-yield` it had wound the
     current up to 2 A by 6 s on the limit scenario; the inside rear's minimum is behind by then anyway.
   - *Oversteer* (Table 1, with the moment out of the turn): the front is stiffened fully
     (current_on), the switch held at least one ``dwell`` either way. Moving load transfer to the
     front lowers the front axle's capacity against the rear's (less oversteer) and loads the
     outside front tire, the one that brakes. A full switch faster than one roll period rings the
     body, and each rebound unloads the inside rear tire, so the switch is held, and whoever lowers
     the applied front current (the switch's release, the share loop) lowers it no faster than
     the release ramp (all of ln(I + I_0)'s range in one ``dwell``). A switch released at once
     cost the inside rear 17 N at the friction limit (`chain-yield`, 100 km/h, 0.04 rad: χ fell
     from 0.517 to 0.502 in 50 ms and the rebound left 249 N, against dyc's 261 N minimum); with
     the ramp the study's goal count went from 46 to 47 of 48. With a faster integral (T_i = 1.1
     s) the integral moment overshot at the friction limit, the switch fired and its release cost
     the inside rear 110 N (100 km/h, 0.04 rad on `equivalent`). On the steer-reversal scenario
     the bounded controller's oversteer measure is 0.043 rad/s on `chain-yield` (uncontrolled
     0.055; unbounded 0.057).
   The rear is never stiffened: that moves load transfer to the rear, unloading the inside rear
   tire in understeer and adding oversteer in oversteer.

Only the public protocol (`vsvd_mj.control`) is used: measured F_z and F_y per tire, yaw rate,
lateral acceleration, δ and v_x. The friction coefficients μ_x(F_z), μ_y(F_z) of the ellipse are the tire's peak at
each tire's measured load on this road, from the vehicle information (`VehicleInfo.peak_friction`:
the scenario's tire file times its road μ), so another tire file or road is honoured.
Signs ISO 8855; corners fl, fr, rl, rr.

One compiled core (`coordinated_core`, on the packed Measurement, state and parameters, calling
the fuzzy DYC's `dyc_core` for M_PD) is both ``update`` and the kernel of ``compiled()``, so the
Python and the compiled loop agree bit for bit; `braking_capacity` and `allocate` are its parts
for Python callers.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import carray, cfunc, njit

from vsvd_mj.control import (
    C_BRAKE,
    C_CURRENT,
    C_DMZ,
    C_SET_BRAKE,
    C_SET_CURRENT,
    M_AY,
    M_DELTA,
    M_FY,
    M_FZ,
    M_T,
    M_VX,
    N_CMD,
    N_MEAS,
    Command,
    ControlKernel,
    Measurement,
    VehicleInfo,
    kernel_signature,
    no_command,
)
from vsvd_mj.errors import VsvdInputError, check_range

from . import reject_unknown_options
from .fuzzy_dyc import P_GAIN_E as DYC_GAIN_E
from .fuzzy_dyc import P_SCALE as DYC_SCALE
from .fuzzy_dyc import S_ERROR, S_SITUATION, FuzzyDYC, FuzzyDYCOptions, dyc_core, lookup, packed_surface
from .situation import FL, FR, RL, RR, Situation

YAW_TIME_CONSTANT = 0.1
"""s: the time constant of the car's yaw mode at 80 km/h (poles about −8 and −10 /s, see `fuzzy_dyc`),
in which a saturated output should take out the largest error the fuzzy controller resolves."""

SHARE_SENSITIVITY = 0.003
"""I·dχ/dI: the front share moved per e-fold of the front current on the least responsive strut
(`chain`, about 0.3 A near the study's near-limit points; `equivalent` and `chain-yield` move about
0.01), measured. With ``share_time`` it sets the share loop's gain (module docstring, step 3)."""

CURRENT_RESOLUTION = 0.1
"""The share loop integrates ln(I + I_0), I_0 the current that adds this fraction of the
zero-current damping a0 (0.0026 A for the default damper, about CURRENT_RESOLUTION·a0/a1 of Eq. 15)."""

_TIME_EPS = 1e-9
"""s: absorbs the rounding of control instants in the dwell test."""

CORNERING_TRANSFER = 0.1
"""Lateral load transfer d_f + d_r, as a fraction of the mean static tire load, below which the
front share χ is not measured (a straight or a gentle turn: χ would divide by almost nothing)."""



@dataclass(frozen=True, kw_only=True)
class CoordinatedOptions:
    """Options of `CoordinatedController` (SI units)."""

    brake_max: float = 1000.0
    """Largest brake force on any one tire, N (the paper's limit, per tire)."""
    current_on: float = 2.0
    """Largest front damper current, A (oversteer; the ceiling of the share feedback)."""
    current_off: float = 0.0
    """Damper current of a soft axle, A (the rear always; the front when nothing asks for more)."""
    front_share: float = 0.505
    """Base χ_b of the target front share of the lateral load transfer in understeer, -: half a
    percent above the equal split ½ that maximises the axles' total lateral capacity; the target
    adds the share of the transfer the integral moment brings (module docstring, step 3). 0: the
    front is never stiffened."""
    share_time: float = 0.087
    """Time constant of the share loop on the least responsive strut, s (its gain is
    1/(SHARE_SENSITIVITY·share_time) in ln(I + I_0) per unit share error): 1/(2π·1.82 Hz), the body's
    roll frequency, so the feedback acts within the roll transient (module docstring, step 3)."""
    dwell: float = 0.55
    """Minimum time the oversteer switch is held, and the time the understeer current (and, on a
    straight, the integral moment) takes to be released from its full range, s: one period of the
    body's roll mode (1.82 Hz), so that a release does not ring the body and unload the inside rear
    tire on the rebound."""
    deadband: float = 0.002
    """|Δω_r| below which Table 1 declares neither oversteer nor understeer, rad/s (the DYC's); it
    does not gate the moment (module docstring, step 1)."""
    integral_time: float = 2.0
    """Integral time T_i of the yaw moment, s: longer than the 1-2 s a near-limit turn takes to
    build up (module docstring, step 1); inf: no integral action (the fuzzy surface alone, and the
    target front share stays χ_b)."""

    def __post_init__(self):
        for name, lo in (("brake_max", 0.0), ("current_on", 0.0), ("current_off", 0.0), ("front_share", 0.0),
                         ("share_time", 0.0), ("dwell", 0.0), ("deadband", 0.0)):
            v = check_range(getattr(self, name), lo, 1.0 if name == "front_share" else None, key=name,
                            lo_open=name in ("share_time",))
            if not math.isfinite(v):
                raise VsvdInputError(f"{getattr(self, name)!r} is not finite", key=name)
            object.__setattr__(self, name, v)
        object.__setattr__(self, "integral_time", check_range(self.integral_time, 0.0, math.inf, lo_open=True,
                                                              key="integral_time", unit="s"))


@njit(cache=True)
def _capacity(fz, fy, mu_x, mu_y):
    # one tire: μ_x F_z sqrt(1 − (F_y/(μ_y F_z))²), 0 unloaded or laterally saturated
    if fz <= 0.0:
        return 0.0
    use = abs(fy) / (mu_y * fz)
    return mu_x * fz * math.sqrt(min(max(1.0 - use * use, 0.0), 1.0))


def braking_capacity(fz, fy, mu_x, mu_y) -> np.ndarray:
    """Remaining braking force per tire inside the friction ellipse, N (>= 0).

    F_x,cap = μ_x·F_z·sqrt(1 − (F_y/(μ_y·F_z))²), zero for an unloaded or laterally saturated tire;
    μ_x, μ_y per tire (arrays, e.g. `VehicleInfo.peak_friction` at the measured loads) or one value.
    """
    fz = np.asarray(fz, float)
    fy, mx, my = (np.broadcast_to(np.asarray(x, float), fz.shape) for x in (fy, mu_x, mu_y))
    return np.array([_capacity(float(a), float(b), float(c), float(d))
                     for a, b, c, d in zip(fz.ravel(), fy.ravel(), mx.ravel(), my.ravel(), strict=True)]
                    ).reshape(fz.shape)


@njit(cache=True)
def _front_share(delta, fz_fl, fz_fr, fz_rl, fz_rr):
    s = 1.0 if delta > 0.0 else -1.0
    d_f = 0.5 * s * (fz_fr - fz_fl)
    d_r = 0.5 * s * (fz_rr - fz_rl)
    total = d_f + d_r
    return (d_f / total if total > 0.0 else math.nan), total


def front_share(delta: float, fz) -> tuple[float, float]:
    """(χ, D): the front axle's share of the lateral load transfer and the transfer D = d_f + d_r, N.

    d = (F_z,outside − F_z,inside)/2 per axle, the inside being the side the car turns to (δ > 0:
    left). χ is NaN where D <= 0 (no transfer towards the outside).
    """
    fz = np.asarray(fz, float)
    chi, total = _front_share(float(delta), float(fz[FL]), float(fz[FR]), float(fz[RL]), float(fz[RR]))
    return float(chi), float(total)


@njit(cache=True)
def _allocate_into(out, dmz, situation, delta, capacity, track_front, track_rear, brake_max):
    # US: inside rear first (to brake_max, past its ellipse), then the inside front within its
    # capacity; OS: the outside front only; nothing where braking would yaw the car against ΔM_z
    for k in range(4):
        out[k] = 0.0
    if situation == 0 or delta == 0.0 or dmz == 0.0:
        return
    left_turn = delta > 0.0
    if situation == 1:
        first, second = (RL, FL) if left_turn else (RR, FR)
    else:
        first, second = (FR, -1) if left_turn else (FL, -1)
    if (dmz > 0.0) != (first == FL or first == RL):  # braking a left tire yaws the car anticlockwise
        return
    need = abs(dmz)
    lever = 0.5 * (track_front if first < 2 else track_rear)
    # the assigned tire may brake past its ellipse: what it then loses in lateral force yaws the
    # car the same way as its braking (rear in US, front in OS); the second may not
    out[first] = max(min(need / lever, brake_max), 0.0)
    need -= out[first] * lever
    if second >= 0 and need > 0.0:
        out[second] = max(min(need / (0.5 * track_front), brake_max, capacity[second]), 0.0)


def allocate(dmz: float, situation: Situation, delta: float, capacity: np.ndarray, *, track_front: float,
             track_rear: float, brake_max: float) -> np.ndarray:
    """Brake force per corner (N, fl fr rl rr) realising as much of ΔM_z (N m) as the tires can.

    US: inside rear first, then inside front; OS: outside front. A tire on the side whose braking
    yaws the car against ΔM_z is never used. The first tire at most brake_max, the second at most
    min(brake_max, its capacity).
    """
    out = np.zeros(4)
    _allocate_into(out, float(dmz), int(situation), float(delta), np.asarray(capacity, float),
                   float(track_front), float(track_rear), float(brake_max))
    return out


@njit(cache=True)
def rear_load_shortfall(f_brake: float, fz: float, fy: float, mu_x: float, mu_y: float) -> float:
    """How much normal load, N, the inside rear tire lacks to make ``f_brake`` beside its ``fy``.

    Inside the ellipse (F_b/(μ_x F_z))² + (F_y/(μ_y F_z))² ≤ 1, i.e. F_z ≥ sqrt((F_b/μ_x)² + (F_y/μ_y)²).
    """
    return math.hypot(f_brake / mu_x, fy / mu_y) - max(fz, 0.0)


@njit(cache=True)
def _standing_error(dyc_params, moment):
    # |Δω_r| (rad/s) at which the surface alone, at zero rate, gives |moment|: its error column inverted
    # piecewise linearly on the negative side (a negative error asks for a positive moment)
    e_axis, r_axis, values = packed_surface(dyc_params)
    ne, nr = e_axis.shape[0], r_axis.shape[0]
    j = 0
    while j < nr - 1 and r_axis[j] < 0.0:
        j += 1
    u = abs(moment) / dyc_params[DYC_SCALE]
    i = 0
    while i < ne - 1 and e_axis[i + 1] < 0.0:
        i += 1  # e_axis[i + 1] is the last knot below zero, e_axis[i + 2] zero or above
    k = i + 1 if e_axis[i + 1] < 0.0 else i
    # walk from zero outwards: knot k + 1 (>= 0) towards 0 (the universe's edge)
    e_prev, u_prev = 0.0, 0.0
    for m in range(k, -1, -1):
        e_m, u_m = e_axis[m], values[m * nr + j]
        if u_m >= u:
            w = (u - u_prev) / (u_m - u_prev) if u_m > u_prev else 0.0
            return abs(e_prev + w * (e_m - e_prev)) / dyc_params[DYC_GAIN_E]
        e_prev, u_prev = e_m, u_m
    return abs(e_axis[0]) / dyc_params[DYC_GAIN_E]  # saturated: the universe's edge


def standing_error(dyc: FuzzyDYC, moment: float) -> float:
    """The yaw-rate error, rad/s, at which the DYC's surface alone (zero error rate) asks for
    ``moment`` (N m, either sign): the standing error an integral moment of that size removes."""
    return float(_standing_error(dyc.params, float(moment)))


# packed state: the controller's own, then the fuzzy DYC's; parameters likewise (the DYC's last: their
# length depends on its control surface)
S_FRONT, S_MI, S_CHI, S_TARGET, S_SHORTFALL, S_SITUATION_C, S_ERROR_C, S_OS_ON, S_SINCE, S_TRANSFER, S_CAP = range(11)
# S_CAP..S_CAP + 3: the four tires' braking capacities, N; S_APPLIED: the front current applied last period, A
S_APPLIED = 14
N_OWN_STATE = 15
(P_BRAKE_MAX, P_ON, P_OFF, P_SHARE, P_SHARE_GAIN, P_RELEASE, P_MIN_TRANSFER, P_TRACK_F, P_TRACK_R,
 P_MUX0, P_MUX1, P_MUY0, P_MUY1, P_DT, P_KP, P_KI, P_MI_MAX, P_MI_RELEASE, P_DWELL, P_I0) = range(20)
N_OWN_PARAMS = 20


@njit(cache=True)
def _move_current(current, step, i0, lo, hi):
    # the current moved by ``step`` in ln(I + I_0) (module docstring, step 3), within [lo, hi] A
    return min(max(math.exp(math.log(current + i0) + step) - i0, lo), hi)


@njit(cache=True)
def coordinated_core(meas, state, params, cmd):
    """One control period of `CoordinatedController` on packed vectors (module docstring, steps 1-3)."""
    dyc_state = state[N_OWN_STATE:]
    dyc_core(meas, dyc_state, params[N_OWN_PARAMS:], cmd)  # M_PD, ω_rd, Δω_r; its brake is replaced
    situation = int(dyc_state[S_SITUATION])  # Table 1, with the deadband
    delta, e = meas[M_DELTA], dyc_state[S_ERROR]
    turn = 1.0 if delta > 0.0 else -1.0  # the sign of a moment towards the turn
    # step 1: the surface plus the integral moment
    dmz = cmd[C_DMZ] + state[S_MI]
    # step 2: the side from the moment's sign; outward only for a car that truly oversteers
    side = 0
    if delta != 0.0 and dmz != 0.0:
        side = 1 if dmz * turn > 0.0 else 2
        if side == 2 and situation != 2:
            side = 0
    cap = state[S_CAP:S_CAP + 4]  # a view: nothing is allocated per step
    for k in range(4):
        fz = max(meas[M_FZ + k], 0.0)
        cap[k] = _capacity(meas[M_FZ + k], meas[M_FY + k], params[P_MUX0] + params[P_MUX1] * fz,
                           params[P_MUY0] + params[P_MUY1] * fz)
    _allocate_into(cmd[C_BRAKE:C_BRAKE + 4], dmz, side, delta, cap, params[P_TRACK_F],
                   params[P_TRACK_R], params[P_BRAKE_MAX])
    cmd[C_SET_BRAKE] = 1.0
    cmd[C_DMZ] = dmz
    # the integral moment: released on a straight; else integrated, but not further into a moment the
    # brakes do not deliver (a left tire's brake yaws the car anticlockwise, ISO 8855)
    if delta == 0.0:
        step = params[P_MI_RELEASE] * params[P_DT]
        state[S_MI] = max(state[S_MI] - step, 0.0) if state[S_MI] > 0.0 else min(state[S_MI] + step, 0.0)
    else:
        got = 0.5 * params[P_TRACK_F] * (cmd[C_BRAKE + FL] - cmd[C_BRAKE + FR]) \
            + 0.5 * params[P_TRACK_R] * (cmd[C_BRAKE + RL] - cmd[C_BRAKE + RR])
        rate = -params[P_KI] * e
        if not (abs(got) < abs(dmz) - 1e-9 and rate * dmz > 0.0):
            state[S_MI] = min(max(state[S_MI] + rate * params[P_DT], -params[P_MI_MAX]), params[P_MI_MAX])
    # step 3: the front share, fed back while the car needs a moment towards the turn
    chi, transfer, shortfall, target = math.nan, 0.0, 0.0, math.nan
    if side == 1:
        rear = RL if delta > 0.0 else RR
        # the brake force this tire is asked for before its capacity limits it (a diagnostic)
        asked = min(abs(dmz) / (0.5 * params[P_TRACK_R]), params[P_BRAKE_MAX])
        fz_rear = max(meas[M_FZ + rear], 0.0)
        shortfall = rear_load_shortfall(asked, meas[M_FZ + rear], meas[M_FY + rear],
                                        params[P_MUX0] + params[P_MUX1] * fz_rear,
                                        params[P_MUY0] + params[P_MUY1] * fz_rear)
        chi, transfer = _front_share(delta, meas[M_FZ + FL], meas[M_FZ + FR], meas[M_FZ + RL], meas[M_FZ + RR])
    if transfer > params[P_MIN_TRANSFER]:
        target = params[P_SHARE]
        if target > 0.0:
            # the fraction of a_y the integral moment added: v·Δω_P, Δω_P the standing error it removed
            ay = abs(meas[M_AY])
            added = abs(meas[M_VX]) * _standing_error(params[N_OWN_PARAMS:], max(state[S_MI] * turn, 0.0))
            f = min(added / ay, 1.0) if ay > 0.0 else 0.0
            target += (1.0 - target) * f
        # while the transfer falls the current is not raised: a stiffer strut takes a larger share of
        # a change in transfer, so it would take the falling transfer off the front (module docstring)
        if transfer >= state[S_TRANSFER] or target < chi:
            state[S_FRONT] = _move_current(state[S_FRONT], params[P_SHARE_GAIN] * (target - chi) * params[P_DT],
                                           params[P_I0], params[P_OFF], params[P_ON])
    else:  # released over one dwell, so that the body does not ring in roll
        state[S_FRONT] = _move_current(state[S_FRONT], -params[P_RELEASE] * params[P_DT], params[P_I0],
                                       params[P_OFF], params[P_ON])
    # oversteer (Table 1, and the moment out of the turn): the front fully stiff, the switch held at
    # least one dwell either way
    want_os = 1.0 if (situation == 2 and side == 2) else 0.0
    t = meas[M_T]
    if want_os != state[S_OS_ON] and t - state[S_SINCE] >= params[P_DWELL] - _TIME_EPS:
        state[S_OS_ON] = want_os
        state[S_SINCE] = t
    front = params[P_ON] if state[S_OS_ON] != 0.0 else state[S_FRONT]
    # whoever lowers it (the oversteer switch's release, the share loop), the applied current falls no
    # faster than the release ramp: a faster fall rings the body in roll (module docstring, step 3)
    if front < state[S_APPLIED]:
        front = max(front, _move_current(state[S_APPLIED], -params[P_RELEASE] * params[P_DT], params[P_I0],
                                         params[P_OFF], params[P_ON]))
    state[S_APPLIED] = front
    cmd[C_SET_CURRENT] = 1.0
    cmd[C_CURRENT] = front
    cmd[C_CURRENT + 1] = front
    cmd[C_CURRENT + 2] = params[P_OFF]
    cmd[C_CURRENT + 3] = params[P_OFF]
    state[S_CHI] = chi
    state[S_TARGET] = target
    state[S_TRANSFER] = transfer
    state[S_SHORTFALL] = shortfall
    state[S_SITUATION_C] = situation
    state[S_ERROR_C] = e


def surface_gain(dyc: FuzzyDYC) -> float:
    """K_p, N m per rad/s: the moment the DYC's surface gives per unit yaw-rate error at the origin
    (zero rate), from its first grid cells either side of zero (exact for the bilinear table)."""
    axis = dyc.surface.error_axis
    h = float(np.min(np.abs(axis[axis != 0.0])))
    slope = (float(lookup(dyc.surface, -h, 0.0)) - float(lookup(dyc.surface, h, 0.0))) / (2.0 * h)
    return dyc.options.moment_scale * dyc.options.gain_error * slope


def _kernel_py(meas, state, n_state, params, n_params, cmd):
    coordinated_core(carray(meas, N_MEAS), carray(state, n_state), carray(params, n_params), carray(cmd, N_CMD))


@functools.cache
def _kernel():
    # compiled (or loaded from numba's cache) on first use, not on import
    return cfunc(kernel_signature(), cache=True)(_kernel_py)


class CoordinatedController:
    """Fuzzy yaw moment with integral action, brakes allocated over the tires' friction ellipses,
    front dampers by the measured load-transfer split.

    ``CoordinatedController(info, *, brake_max=1000, current_on=2, current_off=0, front_share=0.505,
    share_time=0.087, dwell=0.55, deadband=0.002, integral_time=2.0, **dyc_options)``: the remaining
    options go to the fuzzy DYC whose surface gives M_PD (gains, rule base; see `FuzzyDYC`). ``info``
    must carry the tire's peak friction (`VehicleInfo.peak_friction`). Returns Command(brake_force,
    current, yaw_rate_ref, dmz = M_PD + M_I) with the extra diagnostics ``situation`` (Table 1),
    ``front_current`` (A), ``front_share`` (χ, NaN when not measured), ``share_target`` (χ*, NaN
    when not fed back), ``integral_moment`` (M_I, N m), ``rear_shortfall`` (N) and ``yaw_rate_error``.
    """

    _D = CoordinatedOptions

    def __init__(self, info: VehicleInfo, *, brake_max: float = _D.brake_max, current_on: float = _D.current_on,
                 current_off: float = _D.current_off, front_share: float = _D.front_share,
                 share_time: float = _D.share_time, dwell: float = _D.dwell, deadband: float = _D.deadband,
                 integral_time: float = _D.integral_time, **dyc_options):
        own = set(CoordinatedOptions.__dataclass_fields__)
        dyc_allowed = {"gain_error", "gain_rate", "moment_scale", "rate_filter_tau", "bounded",
                       "grid_subdivisions", "universes", "sets", "rules"}
        reject_unknown_options({k: v for k, v in dyc_options.items() if k not in dyc_allowed},
                               sorted(own | dyc_allowed), owner="the coordinated controller")
        self.info = info
        self.options = CoordinatedOptions(brake_max=brake_max, current_on=current_on, current_off=current_off,
                                          front_share=front_share, share_time=share_time, dwell=dwell,
                                          deadband=deadband, integral_time=integral_time)
        o = self.options
        for name in ("current_on", "current_off"):
            check_range(getattr(o, name), 0.0, float(info.current_max), key=name, unit="A (0 to info.current_max)")
        if o.current_off > o.current_on:
            raise VsvdInputError(f"{o.current_off!r} is above current_on ({o.current_on!r}); allowed "
                                 "current_off <= current_on", key="current_off")
        info.peak_friction(0.0)  # refuses, in one line, a VehicleInfo without the tire's friction
        # the moment that takes out the error universe's edge (1/gain_error) in one yaw time constant:
        # a gain set by the yaw dynamics, so that the brake limit stays an actuator limit, not a gain
        gain_error = float(dyc_options.get("gain_error", FuzzyDYCOptions.gain_error))
        dyc_options.setdefault("moment_scale", info.yaw_inertia / (gain_error * YAW_TIME_CONSTANT))
        # the reference bounded by μ g / v (module docstring, step 1)
        dyc_options.setdefault("bounded", True)
        self.dyc = FuzzyDYC(info, brake_max=o.brake_max, deadband=o.deadband, **dyc_options)
        c0 = info.damping_range[0]
        i0 = float(info.current_for_damping((1.0 + CURRENT_RESOLUTION) * c0))  # A
        share_gain = 1.0 / (SHARE_SENSITIVITY * o.share_time)  # ln(I + I_0) per s per unit χ error
        span = math.log((o.current_on + i0) / (o.current_off + i0))  # the current's range in ln(I + I_0)
        release = span / o.dwell if o.dwell > 0.0 else math.inf  # per s
        (mux0, mux1), (muy0, muy1) = info.peak_mu_x, info.peak_mu_y
        self.kp = surface_gain(self.dyc)
        ki = self.kp / o.integral_time  # 0 for integral_time = inf
        mi_max = o.brake_max * 0.5 * (info.track_front + info.track_rear)  # N m: both inside brakes at brake_max
        mi_release = mi_max / o.dwell if o.dwell > 0.0 else math.inf  # N m/s
        own = [o.brake_max, o.current_on, o.current_off, o.front_share, share_gain, release,
               CORNERING_TRANSFER * float(np.mean(info.static_fz)), info.track_front, info.track_rear,
               mux0, mux1, muy0, muy1, float(info.dt_control), self.kp, ki, mi_max, mi_release, o.dwell, i0]
        self.params = np.concatenate([np.asarray(own, float), self.dyc.params])
        self.params.setflags(write=False)
        # one state vector: the DYC's is its tail, so both views move together
        self.state = np.zeros(N_OWN_STATE + self.dyc.state.size)
        self.state[N_OWN_STATE:] = self.dyc.state
        self.dyc.state = self.state[N_OWN_STATE:]
        self.dyc.reference.state = self.dyc.state[:self.dyc.reference.state.size]
        self.reset()

    @property
    def front_current(self) -> float:
        """The understeer front current the share feedback holds, A."""
        return float(self.state[S_FRONT])

    @property
    def integral_moment(self) -> float:
        """The integral part M_I of the yaw moment, N m (ISO 8855: positive anticlockwise)."""
        return float(self.state[S_MI])

    def reset(self) -> None:
        """Soft dampers held since for ever, no integral moment; the DYC's reference and filter back to
        the start."""
        self.dyc.reset()
        self.state[:N_OWN_STATE] = 0.0
        self.state[S_FRONT] = self.options.current_off
        self.state[S_APPLIED] = self.options.current_off
        self.state[S_CHI] = math.nan
        self.state[S_TARGET] = math.nan
        self.state[S_SINCE] = -math.inf

    def update(self, m: Measurement) -> Command:
        cmd = no_command()
        coordinated_core(m.packed(), self.state, self.params, cmd)
        st = self.state
        return Command.from_packed(cmd, extra={"situation": float(st[S_SITUATION_C]),
                                               "front_current": float(cmd[C_CURRENT]),
                                               "front_share": float(st[S_CHI]),
                                               "share_target": float(st[S_TARGET]),
                                               "integral_moment": float(st[S_MI]),
                                               "rear_shortfall": float(st[S_SHORTFALL]),
                                               "yaw_rate_error": float(st[S_ERROR_C])})

    def compiled(self) -> ControlKernel:
        """The compiled form: `coordinated_core` on this controller's state and parameters."""
        k = _kernel()
        return ControlKernel(address=k.address, state=self.state, params=self.params, owner=k)
