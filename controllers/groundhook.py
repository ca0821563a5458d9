"""Groundhook control of the MR dampers for the tire load (Valášek et al. 1997).

Valášek, M., Novák, M., Šika, Z. & Vaculín, O. (1997), "Extended ground-hook - new concept of
semi-active control of truck's suspension", Veh. Syst. Dyn. 27(5-6):289-303. The classical ideal is
a damper c_gnd from each wheel to the road's inertial frame, F_wheel = -c_gnd v_wheel, which damps
the wheel hop and so the tire's load fluctuation. Valášek's *extended* ground-hook, the law that
paper derives for the tire load, adds a sky-hook term to it and weights the two for the tire load
of the vehicle at hand. The semi-active version of each gives the ideal force whenever the damper
can (`controllers.hook`: continuous, or on/off between two currents).

Three hooked points (option `point`), each a velocity v that the damper resists when v v_d > 0:

- "wheel": v = v_wheel, Valášek's classical groundhook.
- "node": v = v_node = v_body + v_d, the damper's own lower end. On a VSVD strut (body -> k2 || c ->
  node -> k1 -> wheel) the damper never touches the wheel; it acts on the node, and the force reaches
  the wheel through k1.
- "extended" (the default): v = (1 - w) v_node - w v_body, w = `sky_weight` (default 0.75), with the
  gain c_hook = EXTENDED_GAIN x c(0) (at most the damping cap, 2 c(0)). This is the extended
  ground-hook on the damper's own ends. Note that w = 0.5 gives v = v_d / 2, a constant damper.

Why the extended law is the default for this strut. This was measured on the quarter car (one
front corner, class C at 80 km/h, seeds 1-3; a linear model with a massless node, and
`vsvd_mj.quarter_car` in MuJoCo) and on the car (`tests/test_controllers_hook.py`).

- By Eq. 4-5 a VSVD corner's damping at the ~14 Hz wheel hop can hardly rise with c, while its
  stiffness doubles (`controllers.hook`). So the wheel hop, which a ground term works on, is the
  part of the tire load that the damper cannot reach.
- On this road most of the tire-load fluctuation comes from the body's motion. On the quarter car
  the body's m_s a_s alone has 654 N of the 736 N r.m.s.
- Hooks on the ground side do not lower the tire load:
  - The wheel hook at its defaults raises it, by 1-3 % (linear) and 3-4.6 % (MuJoCo) on the
    quarter car and by 1.5-2.8 % on the car. The best wheel hook over gains and caps changes it
    by -0.1 to +0.3 %.
  - The node hook at its defaults raises it by 1.3-1.6 %. At best (gain 1000 N s/m, no cap) it
    lowers it by 0.7-1.5 %, which is about what the best constant current gives (0.005 A: -0.3
    to -1.2 % on the car).
- What does lower it is weight on the body's velocity:
  - The best hook on any linear mix of the body's, the node's and the wheel's velocities lowers
    the tire load by 5.1 % on average.
  - The default (w = 0.75, 2 c(0)) lowers it by 3.8-4.6 % (linear) and 5.8-6.2 % (MuJoCo), and
    pure skyhook at 2 c(0) (w = 1) by 4.0-5.0 % (linear). So the ground term adds nothing here;
    w = 0.75 keeps one at no cost.
  - A clipped-optimal law from a full-state LQR for the tire load gets 6-7 %, but it needs the
    road height, which a car does not have.
- On the car the default lowers the mean dynamic tire load by 2.3-3.4 % over 10 s (seeds 1-3) and
  by 2.2 % over the shipped 20 s. Skyhook gives 1.6-2.4 % and 5.1 %. The best constant current
  gives at most 1.2 %.
"""

from __future__ import annotations

import numpy as np

from vsvd_mj.control import Measurement

from .hook import HookController

EXTENDED_GAIN = 2.0
"""Default gain of the "extended" hook, as a multiple of c(0), chosen on the quarter car for the
tire load (with w = 0.75 and the default cap 2 c(0): within 0.8 points of the best velocity hook
found there; a gain of c(0) gives 2.3 points less)."""


class Groundhook(HookController):
    """``Groundhook(info, *, point="extended", sky_weight=None, mode="continuous", gain=None,
    current_on=None, current_off=0.0, damping_max=None)``: per corner, the hooked velocity of
    `point` (module docstring) with sign +1 (`controllers.hook`). Diagnostic
    ``groundhook_active``.
    """

    name = "groundhook"
    sign = 1.0  # the damper pushes its lower end down with c v_d: it resists v when v v_d > 0
    POINTS = ("extended", "node", "wheel")
    SKY_WEIGHT = 0.75

    def default_gain(self) -> float:
        return EXTENDED_GAIN if self.point == "extended" else 1.0

    def hooked(self, m: Measurement) -> np.ndarray:
        if self.point == "wheel":
            return m.wheel_vz
        # the node between k2 || c and k1 moves at the body's velocity plus the damper's stroke rate
        # (compression positive: the node moving towards the body)
        body = np.asarray(m.body_vz, dtype=float)
        node = body + np.asarray(m.damper_velocity, dtype=float)
        if self.point == "node":
            return node
        w = self.sky_weight
        return (1.0 - w) * node - w * body
