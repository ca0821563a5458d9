"""The controller protocol: what a controller under test sees (Measurement) and says (Command).

This module is the whole surface that ``controllers/`` may import. A controller is built once per
variant as ``factory(info, **options)`` (options from the scenario's TOML table), then called every
control period with a read-only Measurement and returns a Command. Corner order everywhere is
``fl, fr, rl, rr`` (the paper's tires 1-4); axes are ISO 8855 (x forward, y left, z up).

Plants other than the MuJoCo vehicle (the linear 2-DOF reference that gives the paper's "desired"
vehicle) follow the `Plant` protocol and are found by name the same way.

Packed forms. A Measurement and a Command also exist as flat float64 vectors (layouts below:
`M_*`, `C_*`), which the compiled loop fills and reads without allocating. A controller may offer
a compiled form besides ``update``: ``compiled() -> ControlKernel``, a C-callable kernel on the
packed vectors plus its packed state and parameters. When every controller of a variant offers
one, the testbed runs the whole closed loop in compiled code (`vsvd_mj.closed_loop`), calling each
kernel once per control period in the order the scenario lists them, exactly where ``update``
would be called; otherwise it calls ``update`` with a Measurement. A controller's ``update`` and
its kernel must be the same computation (the shipped ones call one compiled core from both), so
the two paths give bit-identical runs. A controller with only ``update`` works unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

CORNERS = ("fl", "fr", "rl", "rr")

# ---- packed layouts (one place; `vsvd_mj.closed_loop` and the controllers' kernels index them) ----

MEAS_SCALAR_FIELDS = ("t", "delta", "vx", "vy", "yaw_rate", "ay", "x", "y", "yaw")
MEAS_CORNER_FIELDS = ("fz", "fx", "fy", "omega", "damping", "current", "body_vz", "wheel_vz", "damper_velocity")
N_MEAS_SCALARS = len(MEAS_SCALAR_FIELDS)
M_T, M_DELTA, M_VX, M_VY, M_YAW_RATE, M_AY, M_X, M_Y, M_YAW = range(N_MEAS_SCALARS)
(M_FZ, M_FX, M_FY, M_OMEGA, M_DAMPING, M_CURRENT, M_BODY_VZ, M_WHEEL_VZ,
 M_DAMPER_VELOCITY) = (N_MEAS_SCALARS + 4 * k for k in range(len(MEAS_CORNER_FIELDS)))
"""Offsets in the packed Measurement: the scalars, then each per-corner field as 4 values (fl fr rl rr)."""
N_MEAS = N_MEAS_SCALARS + 4 * len(MEAS_CORNER_FIELDS)

COMMAND_CHANNELS = (("brake_force", 4, "sum"), ("current", 4, "max"), ("steer", 1, "first"),
                    ("drive_torque", 1, "sum"))
"""The command channels: name, size, and how the commands of several controllers merge (`merge`).
A channel of size 1 is a float in `Command`, an array otherwise."""
COMMAND_DIAGNOSTICS = ("yaw_rate_ref", "dmz")


def _command_layout() -> dict[str, tuple[int, int, int]]:
    # per channel a "set" flag first (0: no opinion), then every channel's values, then diagnostics
    n = len(COMMAND_CHANNELS)
    out, start = {}, n
    for k, (name, size, _) in enumerate(COMMAND_CHANNELS):
        out[name] = (k, start, size)
        start += size
    return out


COMMAND_LAYOUT = _command_layout()
"""name -> (flag offset, first value offset, size) in the packed Command."""
C_SET_BRAKE, C_BRAKE, _ = COMMAND_LAYOUT["brake_force"]
C_SET_CURRENT, C_CURRENT, _ = COMMAND_LAYOUT["current"]
C_SET_STEER, C_STEER, _ = COMMAND_LAYOUT["steer"]
C_SET_DRIVE, C_DRIVE, _ = COMMAND_LAYOUT["drive_torque"]
C_YAW_RATE_REF = max(start + size for _, start, size in COMMAND_LAYOUT.values())
C_DMZ = C_YAW_RATE_REF + 1
N_CMD = C_DMZ + 1


def no_command() -> np.ndarray:
    """A packed Command with no opinion on any channel (flags 0, values 0, diagnostics NaN)."""
    c = np.zeros(N_CMD)
    c[C_YAW_RATE_REF:] = np.nan
    return c


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, kw_only=True)
class VehicleInfo:
    """What a controller may know about the car, fixed for a run.

    Cornering stiffnesses come from the tire model at the static loads (per axle, both tires),
    so a controller never types them in again.
    """

    mass: float
    """Total vehicle mass, kg."""
    yaw_inertia: float
    """Yaw moment of inertia of the whole vehicle about its CG, kg m^2."""
    a: float
    """CG to front axle, m."""
    b: float
    """CG to rear axle, m."""
    track_front: float
    """Front track width, m."""
    track_rear: float
    """Rear track width, m."""
    cornering_stiffness_front: float
    """Front axle cornering stiffness (both tires, positive), N/rad."""
    cornering_stiffness_rear: float
    """Rear axle cornering stiffness (both tires, positive), N/rad."""
    wheel_radius: float
    """Loaded wheel radius used to turn brake force into brake torque, m."""
    static_fz: tuple[float, float, float, float]
    """Static normal force per corner fl, fr, rl, rr, N."""
    mu: float
    """Road adhesion coefficient of the scenario (scales the tire friction)."""
    dt_control: float
    """Control period, s."""
    current_max: float = 2.0
    """Largest MR-damper current a controller may command, A."""
    gravity: float = 9.81
    """Gravitational acceleration of the simulation, m/s^2 (for friction bounds such as mu g / v)."""
    steer_max: float = float("inf")
    """Largest road-wheel angle the steer joints reach, rad (inf: not known)."""
    drive_torque_max: float = float("inf")
    """Largest drive torque the driveline passes to the driven axle, N m (inf: not known)."""
    damper_law: tuple[float, float, float] | None = None
    """Eq. 15 of the MR dampers, c(I) = a0 + a1 I + a2 I^2: (a0 N s/m, a1 N s/(m A), a2 N s/(m A^2));
    None: the testbed's default damper (`vsvd_mj.strut.MRDamperParams`). See `current_for_damping`."""
    damper_lag: float | None = None
    """Time constant of the dampers' field lag, s (the testbed applies it to every command); None: default."""
    peak_mu_x: tuple[float, float] | None = None
    """The tire's peak longitudinal friction coefficient |D_x|/F_z (pure slip, zero camber) on this
    road, as the straight line in F_z the Magic Formula's is: (μ_x at F_z = 0, dμ_x/dF_z in 1/N),
    from the scenario's tire file times its road μ. None: not known. See `peak_friction`."""
    peak_mu_y: tuple[float, float] | None = None
    """The same for the peak lateral friction coefficient |D_y|/F_z: (μ_y at F_z = 0, dμ_y/dF_z in 1/N)."""

    def _mr(self):
        from .strut import MRDamperParams  # the one inverse of Eq. 15

        if self.damper_law is None:
            return MRDamperParams.fit(i_max=self.current_max)
        a0, a1, a2 = self.damper_law
        return MRDamperParams(a0=a0, a1=a1, a2=a2, i_max=self.current_max)

    @property
    def damping_range(self) -> tuple[float, float]:
        """(c(0), c(current_max)) of the MR dampers, N s/m: all a semi-active law can ask for."""
        mr = self._mr()
        return float(mr.a0), float(mr.c_max)

    def damping_for_current(self, i) -> np.ndarray:
        """Eq. 15: the steady damping (N s/m) of current i (A), i clipped to [0, current_max]."""
        return np.asarray(self._mr().damping(np.asarray(i, dtype=float)), dtype=float)

    def current_for_damping(self, c) -> np.ndarray:
        """The steady current (A) that gives damping c (N s/m), c clipped to `damping_range`."""
        return np.asarray(self._mr().current_for_damping(np.asarray(c, dtype=float)), dtype=float)

    @property
    def wheelbase(self) -> float:
        return self.a + self.b

    def peak_friction(self, fz) -> tuple[np.ndarray, np.ndarray]:
        """(μ_x, μ_y): the tire's peak friction coefficients at normal load fz (N, >= 0), on this road.

        Refuses (one line, `VsvdInputError`) when the plant did not give them (`peak_mu_x`/`peak_mu_y`).
        """
        if self.peak_mu_x is None or self.peak_mu_y is None:
            from .errors import VsvdInputError

            raise VsvdInputError("the vehicle information has no tire peak friction (peak_mu_x, peak_mu_y); "
                                 "allowed: a VehicleInfo built from a tire file (vsvd_mj.sim.vehicle_info)",
                                 key="info.peak_mu_x")
        f = np.maximum(np.asarray(fz, dtype=float), 0.0)
        (x0, x1), (y0, y1) = self.peak_mu_x, self.peak_mu_y
        return x0 + x1 * f, y0 + y1 * f


@dataclass(frozen=True, kw_only=True)
class Measurement:
    """One control period's view of the vehicle, read-only. Signs: ISO 8855.

    Per-corner arrays are shape (4,), order fl, fr, rl, rr.
    """

    t: float
    """Simulation time, s."""
    delta: float
    """Road-wheel steer angle of the front wheels, rad, left turn positive."""
    vx: float
    """Longitudinal velocity of the CG in the body heading frame, m/s."""
    vy: float
    """Lateral velocity of the CG in the body heading frame, m/s (left positive)."""
    yaw_rate: float
    """Yaw rate, rad/s, anticlockwise seen from above positive."""
    ay: float
    """Lateral acceleration of the CG in the heading frame, m/s^2 (left positive)."""
    fz: np.ndarray
    """Tire normal force, N (>= 0)."""
    fx: np.ndarray
    """Tire longitudinal force in the wheel frame, N (forward positive)."""
    fy: np.ndarray
    """Tire lateral force in the wheel frame, N (left positive)."""
    omega: np.ndarray
    """Wheel spin rate, rad/s (forward rolling positive)."""
    damping: np.ndarray
    """Effective MR-damper viscous coefficient, N s/m."""
    current: np.ndarray
    """Effective MR-damper current, A."""
    x: float = float("nan")
    """World x of the sprung body's CG, m (NaN where the plant does not say)."""
    y: float = float("nan")
    """World y of the sprung body's CG, m (left of the start heading positive)."""
    yaw: float = float("nan")
    """Heading (yaw angle) of the sprung body, rad, anticlockwise from world x positive, unwrapped
    over the run."""
    # ride (issue 15): vertical motion of the corners, for semi-active ride control
    body_vz: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    """Vertical velocity of the sprung body at each strut's axis (the wheel centre's x, y), m/s,
    world z, up positive. NaN where the plant does not give it."""
    wheel_vz: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    """Vertical velocity of each wheel centre, m/s, world z, up positive."""
    damper_velocity: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    """Stroke rate of each MR damper (the k2 pair of the VSVD chain), m/s, compression positive
    (its wheel side moving towards the body). The damper then pushes the body up with +c v and
    its wheel side down with c v: it can only resist v, never drive it (passivity)."""

    def __post_init__(self):
        for name in MEAS_CORNER_FIELDS:
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @classmethod
    def from_packed(cls, packed: np.ndarray) -> Measurement:
        """A Measurement over a packed vector (layout `M_*`), without copies: the per-corner arrays
        are read-only views of ``packed``, which the Measurement then owns (the caller must not
        write it again). The testbed's control loop builds every Measurement this way."""
        packed.setflags(write=False)
        m = object.__new__(cls)
        d = m.__dict__
        for name, value in zip(MEAS_SCALAR_FIELDS, packed[:N_MEAS_SCALARS].tolist(), strict=True):
            d[name] = value
        for k, name in enumerate(MEAS_CORNER_FIELDS):
            j = N_MEAS_SCALARS + 4 * k
            d[name] = packed[j:j + 4]
        d["_packed"] = packed
        return m

    def packed(self) -> np.ndarray:
        """The packed vector of this Measurement (layout `M_*`), read-only."""
        p = self.__dict__.get("_packed")
        if p is None:
            p = np.empty(N_MEAS)
            p[:N_MEAS_SCALARS] = [getattr(self, name) for name in MEAS_SCALAR_FIELDS]
            for k, name in enumerate(MEAS_CORNER_FIELDS):
                j = N_MEAS_SCALARS + 4 * k
                p[j:j + 4] = getattr(self, name)
            p.setflags(write=False)
            object.__setattr__(self, "_packed", p)
        return p


@dataclass(frozen=True, kw_only=True)
class Command:
    """What a controller asks for; ``None`` means "no opinion" on that channel.

    When a variant runs several controllers their commands are merged with `merge`: brakes add,
    currents take the larger request, drive torques add, the steering angle and the diagnostics
    are the first that is set (in the variant's controller order: a driver listed first steers).
    """

    brake_force: np.ndarray | None = None
    """Braking force per corner, N (>= 0), acting against the wheel's rolling direction."""
    current: np.ndarray | None = None
    """MR-damper current per corner, A, limited by the testbed to [0, current_max]."""
    yaw_rate_ref: float = float("nan")
    """Reference (desired) yaw rate the controller used, rad/s (diagnostic)."""
    dmz: float = float("nan")
    """Corrective yaw moment the controller asked for, N m (diagnostic)."""
    extra: dict[str, float] = field(default_factory=dict)
    """Further named diagnostics (not in the CSV contract, and not kept by the compiled loop)."""
    steer: float | None = None
    """Road-wheel angle of the front wheels, rad, left turn positive, held until the next control
    instant; it replaces the scenario's steering profile for that period (limited by the testbed
    to the steer joints' range). None: the profile steers."""
    drive_torque: float | None = None
    """Drive torque asked of the driven (rear) axle, N m, both wheels together; the driveline
    (`vsvd_mj.driveline`) limits it to [0, min(torque max, power max / carrier speed)] and splits
    it equally (open differential). None or 0: no drive (the car coasts)."""

    @classmethod
    def from_packed(cls, packed: np.ndarray, extra: dict[str, float] | None = None) -> Command:
        """The Command of a packed vector (layout `C_*`; a channel whose flag is 0 is None)."""
        ch = {}
        for name, (flag, start, size) in COMMAND_LAYOUT.items():
            if packed[flag] == 0.0:
                ch[name] = None
            else:
                ch[name] = float(packed[start]) if size == 1 else packed[start:start + size].copy()
        return cls(**ch, yaw_rate_ref=float(packed[C_YAW_RATE_REF]), dmz=float(packed[C_DMZ]),
                   extra={} if extra is None else extra)

    def pack(self, out: np.ndarray | None = None) -> np.ndarray:
        """This Command as a packed vector (layout `C_*`), into ``out`` if given."""
        out = no_command() if out is None else out
        for name, (flag, start, size) in COMMAND_LAYOUT.items():
            value = getattr(self, name)
            if value is None:
                out[flag] = 0.0
                out[start:start + size] = 0.0
            else:
                out[flag] = 1.0
                out[start:start + size] = np.broadcast_to(np.asarray(value, float), (size,))
        out[C_YAW_RATE_REF] = self.yaw_rate_ref
        out[C_DMZ] = self.dmz
        return out


def merge(commands: list[Command]) -> Command:
    """Merge the commands of several controllers acting on one vehicle (see `Command`)."""
    brake = None
    current = None
    yaw_ref = float("nan")
    dmz = float("nan")
    extra: dict[str, float] = {}
    steer = None
    drive = None
    for c in commands:
        if steer is None and c.steer is not None:
            steer = float(c.steer)
        if c.drive_torque is not None:
            drive = float(c.drive_torque) + (0.0 if drive is None else drive)
        if c.brake_force is not None:
            # two requests near the float limit sum to inf, which the loop clamps to the largest
            # float like any other infinite request (closed_loop.apply_commands): no warning needed
            with np.errstate(over="ignore"):
                brake = np.asarray(c.brake_force, float) + (0.0 if brake is None else brake)
        if c.current is not None:
            cur = np.asarray(c.current, float)
            current = cur if current is None else np.maximum(current, cur)
        if yaw_ref != yaw_ref:
            yaw_ref = c.yaw_rate_ref
        if dmz != dmz:
            dmz = c.dmz
        for k, v in c.extra.items():
            extra.setdefault(k, v)
    return Command(brake_force=brake, current=current, yaw_rate_ref=yaw_ref, dmz=dmz, extra=extra, steer=steer,
                   drive_torque=drive)


@runtime_checkable
class Controller(Protocol):
    """A controller under test. Built as ``factory(info: VehicleInfo, **options)``.

    Optionally it also has ``compiled(self) -> ControlKernel`` (module docstring).
    """

    def update(self, m: Measurement) -> Command: ...


KERNEL_C_SIGNATURE = ("void kernel(const double *meas, double *state, intptr_t n_state, "
                      "const double *params, intptr_t n_params, double *cmd)")
"""The C signature of a controller kernel. ``meas`` holds N_MEAS values (layout `M_*`), ``cmd``
N_CMD (layout `C_*`), handed over as `no_command()` each call; ``state`` is the controller's own,
kept between calls, ``params`` read-only."""


def kernel_signature():
    """The numba signature of a controller kernel (`KERNEL_C_SIGNATURE`), for ``numba.cfunc``.

    A kernel is written as::

        @numba.njit(cache=True)
        def core(meas, state, params, cmd): ...      # float64 1-d arrays; update() calls it too

        @numba.cfunc(kernel_signature(), cache=True)
        def kernel(meas, state, n_state, params, n_params, cmd):
            core(numba.carray(meas, N_MEAS), numba.carray(state, n_state),
                 numba.carray(params, n_params), numba.carray(cmd, N_CMD))
    """
    from numba import types

    p = types.CPointer(types.float64)
    return types.void(p, p, types.intp, p, types.intp, p)


@dataclass(frozen=True, kw_only=True)
class ControlKernel:
    """A controller's compiled form: a kernel (`KERNEL_C_SIGNATURE`) and the arrays it works on.

    The arrays must stay alive and C-contiguous float64 for the run; ``state`` is the same array
    the controller's ``update`` works on, so either path leaves the controller in the same state.
    """

    address: int
    """Address of the C-callable kernel (``numba.cfunc(...).address``)."""
    state: np.ndarray
    """The controller's packed state, updated in place by every call."""
    params: np.ndarray
    """The controller's packed parameters, read-only."""
    owner: object = None
    """Whatever must stay alive for ``address`` to stay valid (the cfunc object)."""

    def __post_init__(self):
        for name in ("state", "params"):
            a = getattr(self, name)
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 1
                    and a.flags.c_contiguous and a.size > 0):
                raise TypeError(f"ControlKernel.{name} must be a non-empty C-contiguous 1-d float64 array")
        if not self.state.flags.writeable:
            raise TypeError("ControlKernel.state must be writeable")
        if not isinstance(self.address, int) or self.address == 0:
            raise TypeError("ControlKernel.address must be the non-zero address of a kernel")


@runtime_checkable
class Plant(Protocol):
    """A vehicle model other than the MuJoCo car, run on the same steering input.

    Built as ``factory(info: VehicleInfo, **options)``; ``run`` returns named time series with at
    least the CSV body columns (t, x, y, z, roll, pitch, yaw, vx, vy, yaw_rate, ay, delta).
    """

    def run(self, t: np.ndarray, delta: np.ndarray, vx0: float) -> dict[str, np.ndarray]: ...
