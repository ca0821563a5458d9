"""The semi-active "hook" law shared by `skyhook` and `groundhook` (see those modules).

Per corner, with v the hooked velocity (the body's, the wheel's, the strut node's or a mix: world z,
up positive) and v_d the damper's stroke rate (compression positive; the damper pushes the body up
and its lower end down with c v_d), the ideal hook force -c_hook v can be given by the damper only
when it would be resisting its own stroke, i.e. when s v v_d > 0 with s = -1 for the skyhook
(body) and +1 for the groundhook (wheel, node):

    continuous:  s v v_d > 0:  c = c_hook |v| / |v_d|, clipped to [c(current_off), c(I_max)]
                 otherwise:    c = c(current_off)
    on/off:      s v v_d > 0:  I = current_on, otherwise I = current_off

The damper's real limits come from the testbed: c lies in [c(0), c(I_max)] (`VehicleInfo.
damping_range`), the current is `VehicleInfo.current_for_damping(c)` (the inverse of Eq. 15),
the damper follows each command with its field lag (`VehicleInfo.damper_lag`, 5.3 ms by default)
and a command is held for a control period (5 ms at the default 200 Hz: 150 samples a period of
the body's ~1.3 Hz heave, 14 of the ~14 Hz wheel hop; lag and hold together delay the force by
about 8 ms, 40 deg of phase at the wheel hop and 4 deg at the heave). The force stays passive by
construction: the law only ever picks a damping coefficient within the damper's range.

On a VSVD strut the damper is not between body and wheel: it is the pair k2 || c in series with
k1, and a large c locks the pair, so the corner stiffens towards k1 (Eq. 4-5 of the paper). The
law uses the damper's own stroke rate, so the force it asks for is the damper's own force; what
the corner transmits then also depends on k1. By Eq. 4-5 the corner's equivalent damping at a
frequency w is largest, k1^2 / (2 (k1 + k2) w), at c = (k1 + k2) / w; beyond that c only stiffens
the corner. For the paper's strut at the ~14 Hz wheel hop that is c = 4630 N s/m, giving
c' = 1830 N s/m against 1545 N s/m at the nominal 2546 N s/m: a groundhook has almost no damping
to add at the wheel hop, and every c above that costs stiffness (k' 115 kN/m at 2546 N s/m,
242 kN/m at 6000). Hence the default cap `damping_max` = DAMPING_CAP x c(0) (5092 N s/m for the
paper's damper), near that optimum; the full range stays available as an option.

What any law can do on this strut. This was measured on a linear quarter car of one front corner
(class C at 80 km/h, seeds 1-3), with the damper's lag and the 200 Hz hold:

- The passive car runs at the damper's floor, c(0). So a semi-active law can only add damping. It
  can never take damping away, which Karnopp's skyhook does when its sign test fails.
- With a massless node, the strut's force is k1 x1 whatever c is. The damper sets only the rate,
  dF/dt = k1 (v_wheel - v_body) - k1 (F - k2 x2) / c.
  - A clipped-optimal law on that rate (c(0) or c_high by the sign of (F - F_ideal) v_d, for the
    sky or the ground ideal) raised both metrics: the tire load by 0 to 175 % and W_k by 18 to
    250 %, for c_high from 2 c(0) to c(I_max).
  - Variable-stiffness switching (locked while the stroke, or the tire's deflection, grows or
    while it shrinks) raised W_k by 10 to 250 %. Its best variant lowered the tire load by 5 %,
    at +10 % W_k.
- W_k weights 4-8 Hz, and there every c above c(0) stiffens the corner. Every constant c above
  c(0) raises W_k: +5 % at 3000 N s/m. 1500 random bang-bang laws did no better than +0.24 %. Each
  chose c(0) or c_high by the sign of a linear mix of v_body, v_wheel, v_d, the strut force and both
  springs' deflections. The best hook on a linear mix of velocities gave -0.2 %.
- So one corner alone cannot lower its W_k. On the car, skyhook does lower it, through pitch and
  roll: by 1-2 % over 10 s and 0.2 % over 20 s. The tire load is another matter
  (`controllers.groundhook`).

Defaults: gain = c(0) (the passive coefficient moved to the sky or the ground: Karnopp's
comparison; the groundhook's "extended" point takes 2 c(0)), damping_max = DAMPING_CAP x c(0),
mode "continuous".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vsvd_mj.control import Command, Measurement, VehicleInfo
from vsvd_mj.errors import VsvdInputError, check_range

from . import reject_unknown_options

MODES = ("continuous", "onoff")
DAMPING_CAP = 2.0
"""Default largest damping of the continuous law, as a multiple of c(0) (module docstring)."""
V_EPS = 1e-4
"""Stroke rate below which |v| / |v_d| is not formed, m/s: the damper then takes c(I_max) when the
sign test allows it (so small a stroke needs the largest coefficient for any force)."""


@dataclass(frozen=True, kw_only=True)
class HookOptions:
    """Options of the skyhook and groundhook controllers."""

    mode: str = "continuous"
    """"continuous" (the damping coefficient that gives the ideal force) or "onoff"."""
    gain: float | None = None
    """c_sky or c_gnd, N s/m; None: c(0), the damper's zero-current coefficient."""
    current_on: float | None = None
    """Current of the on state in "onoff" mode, A; None: info.current_max."""
    current_off: float = 0.0
    """Current of the off state, and the floor of "continuous", A."""
    damping_max: float | None = None
    """Largest damping "continuous" may ask for, N s/m; None: DAMPING_CAP x c(0), at most c(I_max)."""
    point: str | None = None
    """The hooked point (the controller's `POINTS`); None: its first, the default."""
    sky_weight: float | None = None
    """Share of the body's velocity in an "extended" hook (groundhook only), 0 to 1; None: the
    controller's default."""

    def __post_init__(self):
        if self.mode not in MODES:
            raise VsvdInputError(f"{self.mode!r} is not one of {list(MODES)}", key="mode")
        if self.sky_weight is not None:
            check_range(self.sky_weight, 0.0, 1.0, key="sky_weight", unit="(share of the body's velocity)")
        if self.gain is not None:
            g = check_range(self.gain, 0.0, None, key="gain", unit="N s/m")
            if not math.isfinite(g):
                raise VsvdInputError(f"{self.gain!r} is not finite", key="gain")


class HookController:
    """The hook law on all four MR dampers; subclasses name the hooked velocity and its sign."""

    name = "hook"
    sign = -1.0
    POINTS: tuple[str, ...] = ()
    """The points this law can hook, its default first; `hooked` gives each one's velocity."""
    SKY_WEIGHT = 0.0
    """Default `sky_weight` of an "extended" hook."""

    def hooked(self, m: Measurement) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def default_gain(self) -> float:
        """Default gain as a multiple of c(0): 1, Karnopp's comparison (the passive coefficient
        moved to the hooked point)."""
        return 1.0

    def __init__(self, info: VehicleInfo, *, mode: str = "continuous", gain: float | None = None,
                 current_on: float | None = None, current_off: float = 0.0, damping_max: float | None = None,
                 point: str | None = None, sky_weight: float | None = None, **unknown):
        reject_unknown_options(unknown, HookOptions.__dataclass_fields__.keys(), owner=f"the {self.name} controller")
        self.options = HookOptions(mode=mode, gain=gain, current_on=current_on, current_off=current_off,
                                   damping_max=damping_max, point=point, sky_weight=sky_weight)
        if point is not None and point not in self.POINTS:
            raise VsvdInputError(f"{point!r} is not one of {list(self.POINTS)}", key="point")
        self.point = self.POINTS[0] if point is None else point
        if sky_weight is not None and self.point != "extended":
            raise VsvdInputError(f"sky_weight applies to point = 'extended' only, not {self.point!r}",
                                 key="sky_weight")
        self.sky_weight = self.SKY_WEIGHT if sky_weight is None else float(sky_weight)
        self.info = info
        i_max = float(info.current_max)
        self.current_on = check_range(i_max if current_on is None else current_on, 0.0, i_max, key="current_on",
                                      unit="A (0 to info.current_max)")
        self.current_off = check_range(current_off, 0.0, i_max, key="current_off", unit="A (0 to info.current_max)")
        c0, c_top = (float(x) for x in info.damping_range)
        self.gain = self.default_gain() * c0 if gain is None else float(gain)
        self.c_floor = float(info.damping_for_current(self.current_off))
        self.c_max = min(DAMPING_CAP * c0, c_top) if damping_max is None else \
            check_range(damping_max, self.c_floor, c_top, key="damping_max", unit="N s/m (c(current_off) to c(I_max))")

    def update(self, m: Measurement) -> Command:
        v = np.asarray(self.hooked(m), dtype=float)
        vd = np.asarray(m.damper_velocity, dtype=float)
        can = np.isfinite(v) & np.isfinite(vd) & (self.sign * v * vd > 0.0)
        if self.options.mode == "onoff":
            current = np.where(can, self.current_on, self.current_off)
        else:
            big = np.abs(vd) > V_EPS
            ratio = np.abs(v) / np.where(big, np.abs(vd), 1.0)
            c_ideal = np.where(big, self.gain * ratio, self.c_max)
            c = np.where(can, np.clip(c_ideal, self.c_floor, self.c_max), self.c_floor)
            current = np.maximum(self.info.current_for_damping(c), self.current_off)
        return Command(current=current, extra={f"{self.name}_active": float(np.mean(can))})
