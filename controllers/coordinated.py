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

1. **Yaw moment.** ΔM_z from the fuzzy DYC's surface on Δω_r and its rate (`FuzzyDYC`, same
   reference, same rule base). Its output scale comes from the yaw dynamics, not from the brake
   limit: a saturated output is the moment I_z·Δω/τ that takes out the largest error the fuzzy
   inputs resolve (Δω = 1/gain_error = 0.05 rad/s) in one yaw time constant τ = 0.1 s, about
   896 N m for the test car (the DYC's brake_max·track/2 is 690 N m at 1000 N but triples at
   3000 N, so its loop gain moves with the actuator limit).
2. **Brake allocation over the tires with longitudinal capacity.** The friction ellipse gives each
   tire's remaining braking capacity F_x,cap = μ_x·F_z·sqrt(1 − (F_y/(μ_y·F_z))²) from the measured
   F_z and F_y. In understeer the moment is put first on the inside rear tire (braking it also
   lowers the rear lateral force, which yaws the car the same way), then on the inside front; in
   oversteer on the outside front only (braking the outside rear would cost rear lateral force,
   i.e. more oversteer). The first tire gets at most brake_max, past its ellipse if need be (what
   it then loses in lateral force yaws the car the same way); the inside front at most
   min(brake_max, its capacity).
3. **Front damper current by feedback on the measured split of the lateral load transfer.**
   In a turn the outside tires gain what the inside ones lose; each axle's share of that transfer
   is set by its roll stiffness (paper Eq. 11-14), and the controller measures it directly from
   the four F_z: d_f = (F_z,out − F_z,in)/2 at the front, d_r at the rear, and the front share
   χ = d_f/(d_f + d_r). With the tire's peak friction falling linearly with load
   (μ(F_z) = μ_0 + μ'·F_z, μ' < 0), an axle's lateral capacity Σμ(F_z)F_z loses 2|μ'|d² to its
   transfer d, so the equal split χ = ½ maximises the two axles' total capacity, and moving a
   little transfer to the front (χ slightly above ½) costs total capacity only at second order,
   4|μ'|D²(χ − ½)², while it loads the inside rear tire at first order, D·(χ − χ_passive).
   What it does cost at first order is yaw balance: the front axle (the one at its limit in
   understeer) loses 4|μ'|d_f per newton moved, i.e. the understeer front stiffening is known
   for. So in understeer the front current integrates the share error toward a target just
   above ½ (``front_share``, 0.505: half a percent of the transfer; at the study's near-limit
   points it raises the inside rear's minimum by 7-9 N on `chain-yield` and `equivalent`, about
   what the larger yaw-dynamics gain of step 1 buys in tracking, at 3-4e-5 rad/s of RMS yaw-rate
   error per newton moved; `study.md` runs the family around it), and never beyond current_on.
   The feedback is on the measured share, not on a current, because how much load a current
   moves depends on the strut: `equivalent` moves it at once and holds it,
   `chain-yield` holds it below the damper's yield force, the viscous `chain` only delays it (it
   creeps back with τ = c/k2), so on `chain` the integrator ends up adding front damping, which
   acts in the roll transient. The integrator closes a share error of 0.1 over the whole current
   range in ``share_time`` (half a roll period, so it acts within the roll transient) and is
   released over one ``dwell`` when the situation leaves understeer. In oversteer the front is
   stiffened fully (current_on, held at least ``dwell``): moving load transfer to the front
   lowers the front axle's capacity against the rear's (less oversteer) and loads the outside
   front tire, the one that brakes. The rear is never stiffened: that moves load transfer to the
   rear, unloading the inside rear tire in understeer and adding oversteer in oversteer.
   A full switch is held for at least ``dwell``, one roll period: switching faster rings the
   body in roll, and each rebound unloads the inside rear tire.

Only the public protocol (`vsvd_mj.control`) is used: measured F_z and F_y per tire, yaw rate,
δ and v_x. The friction coefficients μ_x(F_z), μ_y(F_z) of the ellipse are the tire's peak at
each tire's measured load on this road, from the vehicle information (`VehicleInfo.peak_friction`:
the scenario's tire file times its road μ), so another tire file or road is honoured.
Signs ISO 8855; corners fl, fr, rl, rr.

One compiled core (`coordinated_core`, on the packed Measurement, state and parameters, calling
the fuzzy DYC's `dyc_core` for ΔM_z) is both ``update`` and the kernel of ``compiled()``, so the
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
    M_DELTA,
    M_FY,
    M_FZ,
    M_T,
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
from .fuzzy_dyc import S_ERROR, S_SITUATION, FuzzyDYC, FuzzyDYCOptions, dyc_core
from .situation import FL, FR, RL, RR, Situation

YAW_TIME_CONSTANT = 0.1
"""s: the time constant of the car's yaw mode at 80 km/h (poles about −8 and −10 /s, see `fuzzy_dyc`),
in which a saturated output should take out the largest error the fuzzy controller resolves."""

SHARE_ERROR_SPAN = 0.1
"""The front-share error (a tenth of the lateral load transfer) that drives the front current over
its whole range in ``share_time`` (the integrator's gain is current_on/(SHARE_ERROR_SPAN·share_time))."""

CORNERING_TRANSFER = 0.1
"""Lateral load transfer d_f + d_r, as a fraction of the mean static tire load, below which the
front share χ is not measured (a straight or a gentle turn: χ would divide by almost nothing)."""

_TIME_EPS = 1e-9
"""s: absorbs the rounding of control instants in the dwell test."""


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
    """Target front share χ* of the lateral load transfer in understeer, -: half a percent above the
    equal split ½ that maximises the axles' total lateral capacity (module docstring, step 3)."""
    share_time: float = 0.275
    """Time, s, in which a share error of SHARE_ERROR_SPAN drives the front current over its whole
    range: half a roll period (1.82 Hz), so the feedback acts within the roll transient."""
    dwell: float = 0.55
    """Minimum time a full switch (oversteer) is held, and the time the understeer current takes to
    be released, s: one period of the body's roll mode (1.82 Hz), so that a release does not ring
    the body and unload the inside rear tire on the rebound."""
    deadband: float = 0.002
    """|Δω_r| below which nothing acts, rad/s (the DYC's)."""

    def __post_init__(self):
        for name, lo in (("brake_max", 0.0), ("current_on", 0.0), ("current_off", 0.0), ("front_share", 0.0),
                         ("share_time", 0.0), ("dwell", 0.0), ("deadband", 0.0)):
            v = check_range(getattr(self, name), lo, 1.0 if name == "front_share" else None, key=name,
                            lo_open=name in ("share_time",))
            if not math.isfinite(v):
                raise VsvdInputError(f"{getattr(self, name)!r} is not finite", key=name)
            object.__setattr__(self, name, v)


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


# packed state: the controller's own, then the fuzzy DYC's; parameters likewise (the DYC's last: their
# length depends on its control surface)
S_FRONT, S_OS_ON, S_SINCE, S_CHI, S_SHORTFALL, S_SITUATION_C, S_ERROR_C = range(7)
N_OWN_STATE = 7
(P_BRAKE_MAX, P_ON, P_OFF, P_SHARE, P_SHARE_GAIN, P_RELEASE, P_MIN_TRANSFER, P_DWELL, P_TRACK_F, P_TRACK_R,
 P_MUX0, P_MUX1, P_MUY0, P_MUY1, P_DT) = range(15)
N_OWN_PARAMS = 15


@njit(cache=True)
def coordinated_core(meas, state, params, cmd):
    """One control period of `CoordinatedController` on packed vectors (module docstring, steps 1-3)."""
    dyc_state = state[N_OWN_STATE:]
    dyc_core(meas, dyc_state, params[N_OWN_PARAMS:], cmd)  # ΔM_z, ω_rd, Δω_r; its brake is replaced
    situation = int(dyc_state[S_SITUATION])
    delta, t = meas[M_DELTA], meas[M_T]
    cap = np.empty(4)
    mux = np.empty(4)
    muy = np.empty(4)
    for k in range(4):
        fz = max(meas[M_FZ + k], 0.0)
        mux[k] = params[P_MUX0] + params[P_MUX1] * fz
        muy[k] = params[P_MUY0] + params[P_MUY1] * fz
        cap[k] = _capacity(meas[M_FZ + k], meas[M_FY + k], mux[k], muy[k])
    _allocate_into(cmd[C_BRAKE:C_BRAKE + 4], cmd[C_DMZ], situation, delta, cap, params[P_TRACK_F],
                   params[P_TRACK_R], params[P_BRAKE_MAX])
    cmd[C_SET_BRAKE] = 1.0
    # oversteer: the front fully stiff, the switch held at least one dwell either way
    want_os = 1.0 if situation == 2 else 0.0
    if want_os != state[S_OS_ON] and t - state[S_SINCE] >= params[P_DWELL] - _TIME_EPS:
        state[S_OS_ON] = want_os
        state[S_SINCE] = t
    chi, transfer, shortfall = math.nan, 0.0, 0.0
    if situation == 1:
        rear = RL if delta > 0.0 else RR
        # the brake force this tire is asked for before its capacity limits it (a diagnostic)
        asked = min(abs(cmd[C_DMZ]) / (0.5 * params[P_TRACK_R]), params[P_BRAKE_MAX])
        shortfall = rear_load_shortfall(asked, meas[M_FZ + rear], meas[M_FY + rear], mux[rear], muy[rear])
        chi, transfer = _front_share(delta, meas[M_FZ + FL], meas[M_FZ + FR], meas[M_FZ + RL], meas[M_FZ + RR])
    if transfer > params[P_MIN_TRANSFER]:  # understeer in a turn: integrate the share error
        state[S_FRONT] = min(max(state[S_FRONT] + params[P_SHARE_GAIN] * (params[P_SHARE] - chi) * params[P_DT],
                                 params[P_OFF]), params[P_ON])
    else:  # released over one dwell, so that the body does not ring in roll
        state[S_FRONT] = max(state[S_FRONT] - params[P_RELEASE] * params[P_DT], params[P_OFF])
    front = params[P_ON] if state[S_OS_ON] != 0.0 else state[S_FRONT]
    cmd[C_SET_CURRENT] = 1.0
    cmd[C_CURRENT] = front
    cmd[C_CURRENT + 1] = front
    cmd[C_CURRENT + 2] = params[P_OFF]
    cmd[C_CURRENT + 3] = params[P_OFF]
    state[S_CHI] = chi
    state[S_SHORTFALL] = shortfall
    state[S_SITUATION_C] = situation
    state[S_ERROR_C] = dyc_state[S_ERROR]


def _kernel_py(meas, state, n_state, params, n_params, cmd):
    coordinated_core(carray(meas, N_MEAS), carray(state, n_state), carray(params, n_params), carray(cmd, N_CMD))


@functools.cache
def _kernel():
    # compiled (or loaded from numba's cache) on first use, not on import
    return cfunc(kernel_signature(), cache=True)(_kernel_py)


class CoordinatedController:
    """Fuzzy yaw moment, brakes allocated over the tires' friction ellipses, front dampers by the
    measured load-transfer split.

    ``CoordinatedController(info, *, brake_max=1000, current_on=2, current_off=0, front_share=0.505,
    share_time=0.275, dwell=0.55, deadband=0.002, **dyc_options)``: the remaining options go to the
    fuzzy DYC that gives ΔM_z (gains, rule base; see `FuzzyDYC`). ``info`` must carry the tire's
    peak friction (`VehicleInfo.peak_friction`). Returns Command(brake_force, current, yaw_rate_ref,
    dmz) with the extra diagnostics ``situation``, ``front_current`` (A), ``front_share`` (χ, NaN when
    not measured) and ``rear_shortfall`` (N).
    """

    _D = CoordinatedOptions

    def __init__(self, info: VehicleInfo, *, brake_max: float = _D.brake_max, current_on: float = _D.current_on,
                 current_off: float = _D.current_off, front_share: float = _D.front_share,
                 share_time: float = _D.share_time, dwell: float = _D.dwell, deadband: float = _D.deadband,
                 **dyc_options):
        own = set(CoordinatedOptions.__dataclass_fields__)
        dyc_allowed = {"gain_error", "gain_rate", "moment_scale", "rate_filter_tau", "bounded",
                       "grid_subdivisions", "universes", "sets", "rules"}
        reject_unknown_options({k: v for k, v in dyc_options.items() if k not in dyc_allowed},
                               sorted(own | dyc_allowed), owner="the coordinated controller")
        self.info = info
        self.options = CoordinatedOptions(brake_max=brake_max, current_on=current_on, current_off=current_off,
                                          front_share=front_share, share_time=share_time, dwell=dwell,
                                          deadband=deadband)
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
        self.dyc = FuzzyDYC(info, brake_max=o.brake_max, deadband=o.deadband, **dyc_options)
        share_gain = (o.current_on - o.current_off) / (SHARE_ERROR_SPAN * o.share_time)  # A/s per unit χ
        release = (o.current_on - o.current_off) / o.dwell if o.dwell > 0.0 else math.inf  # A/s
        (mux0, mux1), (muy0, muy1) = info.peak_mu_x, info.peak_mu_y
        own = [o.brake_max, o.current_on, o.current_off, o.front_share, share_gain, release,
               CORNERING_TRANSFER * float(np.mean(info.static_fz)), o.dwell, info.track_front, info.track_rear,
               mux0, mux1, muy0, muy1, float(info.dt_control)]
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

    def reset(self) -> None:
        """Soft dampers held since for ever; the DYC's reference and filter back to the start."""
        self.dyc.reset()
        self.state[:N_OWN_STATE] = 0.0
        self.state[S_FRONT] = self.options.current_off
        self.state[S_SINCE] = -math.inf
        self.state[S_CHI] = math.nan

    def update(self, m: Measurement) -> Command:
        cmd = no_command()
        coordinated_core(m.packed(), self.state, self.params, cmd)
        st = self.state
        return Command.from_packed(cmd, extra={"situation": float(st[S_SITUATION_C]),
                                               "front_current": float(cmd[C_CURRENT]),
                                               "front_share": float(st[S_CHI]),
                                               "rear_shortfall": float(st[S_SHORTFALL]),
                                               "yaw_rate_error": float(st[S_ERROR_C])})

    def compiled(self) -> ControlKernel:
        """The compiled form: `coordinated_core` on this controller's state and parameters."""
        k = _kernel()
        return ControlKernel(address=k.address, state=self.state, params=self.params, owner=k)
