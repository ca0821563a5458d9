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
   i.e. more oversteer). Each tire gets at most min(brake_max, its capacity).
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
   above ½ (``front_share``, 0.505: half a percent of the transfer, 10-25 N at the inside rear
   at the study's near-limit loads, about what the larger yaw-dynamics gain of step 1 buys in
   tracking, measured at about 2.6e-5 rad/s of RMS yaw-rate error per newton moved), and never
   beyond current_on. The feedback is on the measured share, not on a current, because how much
   load a current moves depends on the strut: `equivalent` moves it at once and holds it,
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vsvd_mj.control import Command, Measurement, VehicleInfo
from vsvd_mj.errors import VsvdInputError, check_range

from . import reject_unknown_options
from .fuzzy_dyc import FuzzyDYC, FuzzyDYCOptions
from .situation import FL, FR, RL, RR, Situation, classify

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


def braking_capacity(fz, fy, mu_x, mu_y) -> np.ndarray:
    """Remaining braking force per tire inside the friction ellipse, N (>= 0).

    F_x,cap = μ_x·F_z·sqrt(1 − (F_y/(μ_y·F_z))²), zero for an unloaded or laterally saturated tire;
    μ_x, μ_y per tire (arrays, e.g. `VehicleInfo.peak_friction` at the measured loads) or one value.
    """
    fz = np.maximum(np.asarray(fz, float), 0.0)
    fy = np.asarray(fy, float)
    mu_x = np.broadcast_to(np.asarray(mu_x, float), fz.shape)
    mu_y = np.broadcast_to(np.asarray(mu_y, float), fz.shape)
    use = np.divide(np.abs(fy), mu_y * fz, out=np.ones_like(fz), where=fz > 0.0)
    return mu_x * fz * np.sqrt(np.clip(1.0 - use * use, 0.0, 1.0))


def front_share(delta: float, fz) -> tuple[float, float]:
    """(χ, D): the front axle's share of the lateral load transfer and the transfer D = d_f + d_r, N.

    d = (F_z,outside − F_z,inside)/2 per axle, the inside being the side the car turns to (δ > 0:
    left). χ is NaN where D <= 0 (no transfer towards the outside).
    """
    s = 1.0 if delta > 0.0 else -1.0
    fz = np.asarray(fz, float)
    d_f = 0.5 * s * (fz[FR] - fz[FL])
    d_r = 0.5 * s * (fz[RR] - fz[RL])
    total = d_f + d_r
    return (float(d_f / total) if total > 0.0 else math.nan), float(total)

def allocate(dmz: float, situation: Situation, delta: float, capacity: np.ndarray, *, track_front: float,
             track_rear: float, brake_max: float) -> np.ndarray:
    """Brake force per corner (N, fl fr rl rr) realising as much of ΔM_z (N m) as the tires can.

    US: inside rear first, then inside front; OS: outside front. A tire on the side whose braking
    yaws the car against ΔM_z is never used. Each tire at most min(brake_max, capacity).
    """
    out = np.zeros(4)
    if situation is Situation.NEUTRAL or delta == 0.0 or dmz == 0.0:
        return out
    left_turn = delta > 0.0
    if situation is Situation.UNDERSTEER:
        order = (RL, FL) if left_turn else (RR, FR)
    else:
        order = (FR,) if left_turn else (FL,)
    left_side = order[0] in (FL, RL)
    if (dmz > 0.0) != left_side:  # braking a left tire yaws the car anticlockwise (M_z > 0)
        return out
    need = abs(dmz)
    for k, corner in enumerate(order):
        lever = 0.5 * (track_front if corner in (FL, FR) else track_rear)
        # the assigned tire (first) may brake past its ellipse: what it then loses in lateral force
        # yaws the car the same way as its braking (rear in US, front in OS); the second may not
        cap = brake_max if k == 0 else float(capacity[corner])
        f = min(need / lever, brake_max, cap)
        out[corner] = max(f, 0.0)
        need -= out[corner] * lever
        if need <= 0.0:
            break
    return out


def rear_load_shortfall(f_brake: float, fz: float, fy: float, mu_x: float, mu_y: float) -> float:
    """How much normal load, N, the inside rear tire lacks to make ``f_brake`` beside its ``fy``.

    Inside the ellipse (F_b/(μ_x F_z))² + (F_y/(μ_y F_z))² ≤ 1, i.e. F_z ≥ sqrt((F_b/μ_x)² + (F_y/μ_y)²).
    """
    return math.hypot(f_brake / mu_x, fy / mu_y) - max(fz, 0.0)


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
        self._share_gain = (o.current_on - o.current_off) / (SHARE_ERROR_SPAN * o.share_time)  # A/s per unit χ
        self._release_rate = (o.current_on - o.current_off) / o.dwell if o.dwell > 0.0 else math.inf  # A/s
        self._min_transfer = CORNERING_TRANSFER * float(np.mean(info.static_fz))
        self.reset()

    def reset(self) -> None:
        """Soft dampers held since for ever; the DYC's reference and filter back to the start."""
        self.dyc.reset()
        self.front_current = self.options.current_off
        self.oversteer_on = False
        self._since = -math.inf

    def update(self, m: Measurement) -> Command:
        o = self.options
        dt = self.info.dt_control
        c = self.dyc.update(m)  # ΔM_z, ω_rd, Δω_r (its brake command is replaced below)
        e = c.extra["yaw_rate_error"]
        situation = classify(m.delta, e, o.deadband)
        mu_x, mu_y = self.info.peak_friction(m.fz)  # per tire, at its measured load
        cap = braking_capacity(m.fz, m.fy, mu_x, mu_y)
        brake = allocate(c.dmz, situation, m.delta, cap, track_front=self.info.track_front,
                         track_rear=self.info.track_rear, brake_max=o.brake_max)
        shortfall = 0.0
        chi = math.nan
        # oversteer: the front fully stiff, the switch held at least one dwell either way
        want_os = situation is Situation.OVERSTEER
        if want_os != self.oversteer_on and m.t - self._since >= o.dwell - _TIME_EPS:
            self.oversteer_on = want_os
            self._since = m.t
        transfer = 0.0
        if situation is Situation.UNDERSTEER:
            rear = RL if m.delta > 0.0 else RR
            # the brake force this tire is asked for before its capacity limits it (a diagnostic)
            asked = min(abs(c.dmz) / (0.5 * self.info.track_rear), o.brake_max)
            shortfall = rear_load_shortfall(asked, float(m.fz[rear]), float(m.fy[rear]), float(mu_x[rear]),
                                            float(mu_y[rear]))
            chi, transfer = front_share(m.delta, m.fz)
        if transfer > self._min_transfer:  # understeer in a turn: integrate the share error
            self.front_current = min(max(self.front_current + self._share_gain * (o.front_share - chi) * dt,
                                         o.current_off), o.current_on)
        else:  # released over one dwell, so that the body does not ring in roll
            self.front_current = max(self.front_current - self._release_rate * dt, o.current_off)
        front = o.current_on if self.oversteer_on else self.front_current
        current = np.array([front, front, o.current_off, o.current_off])
        return Command(brake_force=brake, current=current, yaw_rate_ref=c.yaw_rate_ref, dmz=c.dmz,
                       extra={"situation": float(situation), "front_current": float(front), "front_share": chi,
                              "rear_shortfall": shortfall, "yaw_rate_error": e})
