"""The compiled inner loop: whole runs of physics steps without returning to Python.

`advance` executes the per-step phases (steer, strut, `mj_step1`, tires, `mj_step2`) for a
chunk of steps (up to the next control or output instant) entirely in compiled code. It calls
MuJoCo's C functions `mj_step1` / `mj_step2` through their addresses in the very `libmujoco`
the Python bindings loaded, on the same `mjModel` / `mjData` (their `_address`), so nothing is
copied: the Python bindings and the kernel see the same memory. Measured on this 2-core machine:
a Python loop of `mj_step1`, the tire kernel and `mj_step2` costs ~13 us a step against ~4.4 us
for bare `mj_step`; this loop ~5 us.

Caveat: a MuJoCo *error* (not a warning) raised inside a chunk cannot unwind through compiled
code. MuJoCo raises errors for malformed models, which `compile_car` has already refused, not
for diverging states (those are warnings, caught after each chunk by the divergence check).
"""

from __future__ import annotations

import ctypes
import os
from functools import cache

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .driveline import apply_drive
from .road.contact import height_slope
from .strut import (
    P_A0,
    P_A1,
    P_A2,
    P_IMAX,
    S_DAMPING,
    S_FORCE,
    S_KNOW,
    S_QREL,
    S_REF,
    S_REFNOW,
    S_STIFFNESS,
    S_VREL,
    mr_damping,
    strut_update,
)
from .strut import new_scratch as _strut_scratch
from .wheel import ALPHA, FWX, FWY, FX, FY, FZ, KAPPA, MZ, OMEGA, PX, PY, PZ, point_velocity, tire_step

# The columns `record_row` writes, in order: the body, then per corner (fl, fr, rl, rr) each of
# CORNER_FIELDS, then RIDE_FIELDS, then the controllers' diagnostics. One place for the layout;
# `sim` names them.
BODY_FIELDS = ("t", "x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "yaw_rate", "ay", "delta")
CORNER_FIELDS = ("fz", "fx", "fy", "alpha", "kappa", "omega", "damping", "current", "brake",
                 "mz", "px", "py", "pz", "strut_k2", "strut_k1")
RIDE_FIELDS = ("vz", "roll_rate", "pitch_rate")
"""The sprung body's vertical velocity (world z, up positive, m/s, of its CG) and its roll and pitch
rates (body x and y components of its angular velocity, rad/s; ISO 8855: roll right side down
positive, pitch nose down positive) for the ride metrics (`vsvd_mj.ride`)."""
DIAG_FIELDS = ("yaw_rate_ref", "dmz")
N_BODY, N_CORNER = len(BODY_FIELDS), len(CORNER_FIELDS)
N_RIDE = N_BODY + 4 * N_CORNER
"""Index of the first ride field in a row."""
N_ROW = N_RIDE + len(RIDE_FIELDS) + len(DIAG_FIELDS)
_TIRE_OUT = (FZ, FX, FY, ALPHA, KAPPA, OMEGA)  # the first six corner fields come from the kernel
# status codes of `advance`
OK, NOT_FINITE, WHEEL_UNDER_ROAD, ROLLED_OVER = 0, 1, 2, 3
ROLL_LIMIT = 1.0
"""Body roll beyond which a run stops as rolled over, rad (57 deg): past it the car is on its side,
which a model with tire forces only and no body-ground contact cannot go on from."""


def row_columns() -> list[str]:
    """Names of the columns of a recorded row, in `record_row`'s order."""
    cols = list(BODY_FIELDS)
    for c in ("fl", "fr", "rl", "rr"):
        cols += [f"{q}_{c}" for q in CORNER_FIELDS]
    return cols + list(RIDE_FIELDS) + list(DIAG_FIELDS)


@intrinsic
def _call_model_data(typingctx, fn_addr, m_addr, d_addr):
    """Call a C function `void f(const mjModel*, mjData*)` given its address and the pointers."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        fa, ma, da = args
        voidptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [voidptr, voidptr])
        fptr = builder.inttoptr(fa, fnty.as_pointer())
        builder.call(fptr, [builder.inttoptr(ma, voidptr), builder.inttoptr(da, voidptr)])
        return context.get_dummy_value()

    return sig, codegen


@cache
def step_functions() -> tuple[int, int]:
    """Addresses of `mj_step1` and `mj_step2` in the libmujoco the bindings use."""
    folder = os.path.dirname(mujoco.__file__)
    names = [n for n in os.listdir(folder) if n.startswith("libmujoco.so")]
    if not names:
        raise RuntimeError(f"libmujoco not found beside the mujoco package in {folder}")
    lib = ctypes.CDLL(os.path.join(folder, sorted(names)[-1]))
    return (ctypes.cast(lib.mj_step1, ctypes.c_void_p).value, ctypes.cast(lib.mj_step2, ctypes.c_void_p).value)


@njit(cache=True)
def _strut_phase(kind, sp, i_eff, i_cmd, regime, qvel, qpos, jnt_stiffness, qpos_spring, dof_damping,
                 qfrc_applied, k2_jnt, k2_dof, k2_qpos, dt, scratch):
    """Gather the k2 joints' state, run the strut model, scatter its writes into MuJoCo."""
    n = k2_dof.shape[0]
    s = scratch  # rows S_* of strut_update, indexed in place (row views would cost their refcounts)
    for j in range(n):
        s[S_VREL, j] = qvel[k2_dof[j]]
        s[S_QREL, j] = qpos[k2_qpos[j]]
        s[S_KNOW, j] = jnt_stiffness[k2_jnt[j]]
        s[S_REFNOW, j] = qpos_spring[k2_qpos[j]]
    strut_update(kind, sp, i_eff, i_cmd, regime, s, dt)
    for j in range(n):
        dof_damping[k2_dof[j]] = s[S_DAMPING, j]
        qfrc_applied[k2_dof[j]] = s[S_FORCE, j]  # only the strut writes the k2 dofs: set, not add
        jnt_stiffness[k2_jnt[j]] = s[S_STIFFNESS, j]
        qpos_spring[k2_qpos[j]] = s[S_REF, j]


N_AERO = 5
"""Layout of the aero gains `aero_step` takes: [1/2 rho Cd A, 1/2 rho C_Lf A, 1/2 rho C_Lr A, a, b]."""


def aero_gains(vehicle, on: bool = True) -> np.ndarray:
    """The packed aero gains of a car (`VehicleParams.aero_gains`, then the CG-to-axle
    distances), zero when the scenario turns the air's forces off."""
    k = vehicle.aero_gains() if on else (0.0, 0.0, 0.0)
    return np.array([*k, vehicle.a, vehicle.b], dtype=np.float64)


@njit(cache=True)
def aero_step(aero, chassis, xipos, xmat, cvel, subtree_com, rootid, xfrc_applied):
    """The air's forces on the sprung body for one step, written to xfrc_applied[chassis] (set).

    Still air; v the horizontal velocity of the body's CG, |v| its speed. Drag
    F_d = -(1/2 rho Cd A)|v| v at the CG (the centre of pressure taken at CG height: no pitching
    moment of its own); lifts F_Lf = (1/2 rho C_Lf A)|v|^2 and F_Lr up (world +z) at the front and
    rear axle on the body's x axis through the CG, so their moment pitches the body. After
    mj_step1 (cvel, xipos current); allocation-free.
    """
    cx, cy, cz = xipos[chassis, 0], xipos[chassis, 1], xipos[chassis, 2]
    vx, vy, _ = point_velocity(cvel, subtree_com, rootid, chassis, cx, cy, cz)
    v2 = vx * vx + vy * vy
    v = np.sqrt(v2)
    f = xfrc_applied[chassis]
    f[0] = -aero[0] * v * vx
    f[1] = -aero[0] * v * vy
    lf = aero[1] * v2
    lr = aero[2] * v2
    f[2] = lf + lr
    # moments of the lifts about the CG: r x (0, 0, F) with r = ±(a, b) along the body's x axis
    ex, ey = xmat[chassis, 0], xmat[chassis, 3]
    d = aero[3] * lf - aero[4] * lr  # front lift x a - rear lift x b
    f[3] = ey * d
    f[4] = -ex * d
    f[5] = 0.0


@njit(cache=True)
def body_state(qpos, qvel, tire_out, mass, xmat, chassis, qa, da, out):
    """(x, y, z, roll, pitch, yaw, vx, vy, yaw_rate, ay) of the car into out[0:10].

    Position, angles and velocities are the sprung body's (CG): angles from the free joint's
    quaternion (ZYX: yaw, pitch, roll); vx, vy in the heading frame (rotated by yaw only); yaw
    rate = world z component of the angular velocity. ay is the lateral (heading-frame)
    acceleration of the whole car's centre of mass: the road forces' sum over the total mass
    (MuJoCo's qacc of the body carries the strut nodes' single-step jolts, up to 20 g at a yield
    transition, which no accelerometer on the CG would show as such).
    """
    w, x, y, z = qpos[qa + 3], qpos[qa + 4], qpos[qa + 5], qpos[qa + 6]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(min(1.0, max(-1.0, 2 * (w * y - z * x))))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    R = xmat[chassis]
    yaw_rate = R[6] * qvel[da + 3] + R[7] * qvel[da + 4] + R[8] * qvel[da + 5]
    c, s = np.cos(yaw), np.sin(yaw)
    out[0], out[1], out[2] = qpos[qa], qpos[qa + 1], qpos[qa + 2]
    out[3], out[4], out[5] = roll, pitch, yaw
    out[6] = c * qvel[da] + s * qvel[da + 1]
    out[7] = -s * qvel[da] + c * qvel[da + 1]
    out[8] = yaw_rate
    fx = 0.0
    fy = 0.0
    for k in range(4):
        fx += tire_out[k, FWX]
        fy += tire_out[k, FWY]
    out[9] = (-s * fx + c * fy) / mass


@njit(cache=True)
def corner_vertical(qvel, xmat, xpos, chassis, da, wheel_body, k2_dof, k1_dof, out):
    """Per corner: out[0] the sprung body's vertical velocity on the strut axis (its rigid-body
    velocity at the wheel centre's point, v + w x r), out[1] the wheel centre's (that plus both
    strut joints' rates along the body's z axis), out[2] the damper's stroke rate (the k2 joint's
    rate: compression positive), m/s, world z up positive (`control.Measurement`'s fields)."""
    R = xmat[chassis]
    lx, ly, lz = qvel[da + 3], qvel[da + 4], qvel[da + 5]  # the free joint's angular velocity, body axes
    wx = R[0] * lx + R[1] * ly + R[2] * lz
    wy = R[3] * lx + R[4] * ly + R[5] * lz
    for k in range(4):
        b = wheel_body[k]
        rx, ry = xpos[b, 0] - xpos[chassis, 0], xpos[b, 1] - xpos[chassis, 1]
        vb = qvel[da + 2] + wx * ry - wy * rx
        v2 = qvel[k2_dof[k]]
        out[0, k] = vb
        out[1, k] = vb + (v2 + qvel[k1_dof[k]]) * R[8]
        out[2, k] = v2


@njit(cache=True)
def record_row(row, t, delta, qpos, qvel, mass, xmat, chassis, qa, da, out, brake, i_eff, sp, k2_qpos, k1_qpos,
               diag):
    """One output row (layout: `row_columns`)."""
    row[0] = t
    body_state(qpos, qvel, out, mass, xmat, chassis, qa, da, row[1:11])
    row[11] = delta
    for k in range(4):
        b = N_BODY + k * N_CORNER
        for j in range(6):
            row[b + j] = out[k, _TIRE_OUT[j]]
        row[b + 6] = mr_damping(i_eff[k], sp[P_A0], sp[P_A1], sp[P_A2], sp[P_IMAX])
        row[b + 7] = i_eff[k]
        row[b + 8] = brake[k]
        row[b + 9] = out[k, MZ]
        row[b + 10] = out[k, PX]
        row[b + 11] = out[k, PY]
        row[b + 12] = out[k, PZ]
        row[b + 13] = qpos[k2_qpos[k]]
        row[b + 14] = qpos[k1_qpos[k]]
    row[N_RIDE] = qvel[da + 2]  # free joint: linear velocity in world axes
    row[N_RIDE + 1] = qvel[da + 3]  # angular velocity in the body's own axes
    row[N_RIDE + 2] = qvel[da + 4]
    row[N_ROW - 2] = diag[0]
    row[N_ROW - 1] = diag[1]


@njit(cache=True)
def _finite(a):
    """Whether every entry of the 1-d array a is finite (indexed: no view of it is made)."""
    for j in range(a.shape[0]):
        if not np.isfinite(a[j]):
            return False
    return True


@njit(cache=True, _nrt=False)
def advance(f1, f2, m_addr, d_addr, i0, n, delta, ctrl, steer_act,
            p, r0, kt, ct, vxlow, dt, mu, xpos, xmat, xipos, cvel, subtree_com, rootid,
            wheel_body, hub_body, spin_dof, spin_inertia, brake_force, brake_torque_mode, xfrc_applied, qfrc_applied,
            slip, out, road_p, road_h, cdof, tire_chain, tire_dofs,
            aero, chassis_body,
            kind, sp, i_eff, i_cmd, regime, qvel, qpos, jnt_stiffness, qpos_spring, dof_damping,
            k2_jnt, k2_dof, k2_qpos, scratch,
            n_out, rows, xpos_rec, xquat_rec, xquat, mass, chassis, qa, da, k1_qpos, diag, status, drive_torque):
    """Steps i0 .. i0 + n - 1 of a run (phases steer, strut, step1, tires, air, step2), recording a row
    after every `n_out`-th step and checking the state there.

    Returns the number of steps done; `status[0]` is OK, or NOT_FINITE / ROLLED_OVER (status[1]
    the roll in micro-radians) / WHEEL_UNDER_ROAD (status[1] the corner) when a check failed: the
    run stops after that row. `drive_torque` (4,) N m per wheel (`vsvd_mj.driveline`) is added to
    the spin dofs after the tire kernel (which zeroes them and adds the brakes); zeros are skipped.
    """
    for i in range(i0, i0 + n):
        for a in range(steer_act.shape[0]):
            ctrl[steer_act[a]] = delta[i]
        # the struts first: mj_step1 computes the damping force from dof_damping and mj_step2
        # integrates it implicitly with dof_damping, so both must see the same value (a switch
        # from c_pre to c between them multiplies the node's velocity by about -1e4)
        _strut_phase(kind, sp, i_eff, i_cmd, regime, qvel, qpos, jnt_stiffness, qpos_spring, dof_damping,
                     qfrc_applied, k2_jnt, k2_dof, k2_qpos, dt, scratch)
        _call_model_data(f1, m_addr, d_addr)
        tire_step(p, r0, kt, ct, vxlow, dt, mu, xpos, xmat, xipos, cvel, subtree_com, rootid,
                  wheel_body, hub_body, spin_dof, spin_inertia, brake_force, brake_torque_mode, xfrc_applied,
                  qfrc_applied, slip, out, road_p, road_h, cdof, tire_chain, tire_dofs)
        if aero[0] != 0.0 or aero[1] != 0.0 or aero[2] != 0.0:
            # air off (`aero_gains(on=False)`): nothing to write, xfrc_applied of the body stays zero
            aero_step(aero, chassis_body, xipos, xmat, cvel, subtree_com, rootid, xfrc_applied)
        apply_drive(qfrc_applied, spin_dof, drive_torque)
        _call_model_data(f2, m_addr, d_addr)
        if (i + 1) % n_out == 0:
            r = (i + 1) // n_out
            record_row(rows[r], (i + 1) * dt, delta[i + 1], qpos, qvel, mass, xmat, chassis, qa, da, out, brake_force,
                       i_eff, sp, k2_qpos, k1_qpos, diag)
            # element by element: a whole-array assignment may copy through a temporary array
            for b in range(xpos.shape[0]):
                for c in range(3):
                    xpos_rec[r, b, c] = xpos[b, c]
                for c in range(4):
                    xquat_rec[r, b, c] = xquat[b, c]
            if not (_finite(qpos) and _finite(qvel) and _finite(rows[r, :N_ROW - 2])):  # diagnostics may be NaN
                status[0] = NOT_FINITE
                return i + 1 - i0
            if abs(rows[r, 4]) > ROLL_LIMIT:
                status[0] = ROLLED_OVER
                status[1] = int(rows[r, 4] * 1e6)  # micro-radians: the status array is integer
                return i + 1 - i0
            for k in range(4):
                # its lowest point more than a radius under the road
                if xpos[wheel_body[k], 2] < height_slope(road_p, road_h, xpos[wheel_body[k], 0],
                                                         xpos[wheel_body[k], 1])[0]:
                    status[0] = WHEEL_UNDER_ROAD
                    status[1] = k
                    return i + 1 - i0
    return n


def new_scratch(n: int = 4) -> np.ndarray:
    return _strut_scratch(n)
