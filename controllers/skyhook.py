"""Skyhook control of the MR dampers (Karnopp, Crosby & Harwood 1974).

Karnopp, D., Crosby, M. J. & Harwood, R. A. (1974), "Vibration control using semi-active force
generators", J. Eng. Ind. 96(2):619-626: the ideal is a damper c_sky from the body to an inertial
"sky", F_body = -c_sky v_body at each corner; the semi-active version gives it whenever the damper
can (`controllers.hook`: continuous, or on/off between two currents).

On the paper's VSVD car this classical law is kept as it is. On class C at 80 km/h it lowers the
W_k-weighted body acceleration by 0.8-2.1 % over 10 s (seeds 1-3). That is below every constant
current: the best constant for W_k is the passive 0 A. It also lowers the mean dynamic tire load,
by 1.6-2.4 % over 10 s and 5 % over 20 s. Its defaults (gain c(0), cap 2 c(0)) gave the lowest W_k
of a grid of gains 0.5-2 c(0) and caps 1.5-3 c(0) (mean over seeds 1-3: -1.4 %; the next best
-1.2 %). `controllers.hook` says why no law does much better on this strut.
"""

from __future__ import annotations

import numpy as np

from vsvd_mj.control import Measurement

from .hook import HookController


class Skyhook(HookController):
    """``Skyhook(info, *, mode="continuous", gain=None, current_on=None, current_off=0.0,
    damping_max=None)``: per corner, the body's vertical velocity on the strut axis hooked with
    sign -1 (`controllers.hook`, which gives the defaults). Returns Command(current) and the
    diagnostic ``skyhook_active`` (share of corners where the damper could give the sky force).
    """

    name = "skyhook"
    sign = -1.0  # the damper pushes the body up with c v_d: it resists v_body when v_body v_d < 0
    POINTS = ("body",)

    def hooked(self, m: Measurement) -> np.ndarray:
        return m.body_vz
