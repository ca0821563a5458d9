"""The compiled closed loop: controllers' kernels and the physics chunks, without Python between them.

`CarRun` (`vsvd_mj.sim`) has two ways to run a controlled variant, and they give bit-identical
results (tests/test_closed_loop.py):

- the Python path, for any controller with ``update(m: Measurement) -> Command``: per control
  period `measure_packed` fills a fresh packed Measurement, every controller's ``update`` sees it
  (as a `Measurement` of read-only views, no copies), their Commands are packed and
  `apply_commands` merges them into the brakes and damper currents, then `loop.advance` runs the
  physics to the next control instant;
- the compiled path, when every controller offers ``compiled()`` (a `ControlKernel`):
  `closed_loop` does the same sequence in compiled code, calling each kernel through its address,
  for a chunk of control periods at a time.

Both share `measure_packed` and `apply_commands`, so what a controller sees and what its command
does are one piece of code. `closed_loop` calls `loop.advance` unchanged, with its arguments as
one tuple (``advance(f1, f2, m, d, i, n, *tail)``), so this module does not repeat advance's signature.

A chunk returns early when the physics stops (advance's status) or when MuJoCo has issued a
warning (``warned[0]``, set by the warning callback `CarRun` installs): the Python side then
checks for divergence after the same control period as the Python path does.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .control import (
    C_BRAKE,
    C_CURRENT,
    C_DMZ,
    C_DRIVE,
    C_SET_BRAKE,
    C_SET_CURRENT,
    C_SET_DRIVE,
    C_SET_STEER,
    C_STEER,
    C_YAW_RATE_REF,
    M_AY,
    M_BODY_VZ,
    M_CURRENT,
    M_DAMPER_VELOCITY,
    M_DAMPING,
    M_DELTA,
    M_FX,
    M_FY,
    M_FZ,
    M_OMEGA,
    M_T,
    M_VX,
    M_VY,
    M_WHEEL_VZ,
    M_X,
    M_Y,
    M_YAW,
    M_YAW_RATE,
)
from .driveline import drive_split
from .loop import advance, body_state, corner_vertical
from .strut import P_A0, P_A1, P_A2, P_IMAX, mr_damping
from .wheel import FX, FY, FZ, OMEGA

K_ADDR, K_MEAS, K_STATE, K_NSTATE, K_PARAMS, K_NPARAMS, K_CMD = range(7)
"""Columns of the kernel table: kernel address, then the pointers and lengths it is called with."""
N_KCOL = 7
_DBL_MAX = np.finfo(np.float64).max


@intrinsic
def _call_kernel(typingctx, fn, meas, state, n_state, params, n_params, cmd):
    """Call ``void kernel(double*, double*, intptr_t, double*, intptr_t, double*)`` at address ``fn``."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        fa, pm, ps, ns, pp, npar, pc = args
        dp = ir.DoubleType().as_pointer()
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.VoidType(), [dp, dp, i64, dp, i64, dp])
        fptr = builder.inttoptr(fa, fnty.as_pointer())
        builder.call(fptr, [builder.inttoptr(pm, dp), builder.inttoptr(ps, dp), ns, builder.inttoptr(pp, dp), npar,
                            builder.inttoptr(pc, dp)])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def measure_packed(meas, t, delta, qpos, qvel, out, mass, xmat, chassis, qa, da, sp, i_eff, body, vert):
    """The controllers' view of the car now into the packed Measurement ``meas`` (layout `M_*`).

    ``body`` is a scratch vector of 10 (`loop.body_state`), or of 11 whose last element carries
    the heading from one call to the next so that ``meas[M_YAW]`` is unwrapped over the run (with
    10 it is the heading in (-pi, pi]); damping is c(I_eff) of Eq. 15.
    ``vert`` = (xpos, wheel bodies, k2 dofs, k1 dofs, a (3, 4) scratch) for the corners' vertical
    velocities (`loop.corner_vertical`: body_vz, wheel_vz, damper_velocity).
    """
    body_state(qpos, qvel, out, mass, xmat, chassis, qa, da, body)
    yaw = body[5]
    if body.shape[0] > 10:
        # a heading change of more than pi in one control period would be a spin far beyond
        # anything the car survives, so the nearest turn is the right one
        prev = body[10]
        yaw = prev + (yaw - prev + np.pi) % (2 * np.pi) - np.pi
        body[10] = yaw
    meas[M_X] = body[0]
    meas[M_Y] = body[1]
    meas[M_YAW] = yaw
    meas[M_T] = t
    meas[M_DELTA] = delta
    meas[M_VX] = body[6]
    meas[M_VY] = body[7]
    meas[M_YAW_RATE] = body[8]
    meas[M_AY] = body[9]
    for k in range(4):
        meas[M_FZ + k] = out[k, FZ]
        meas[M_FX + k] = out[k, FX]
        meas[M_FY + k] = out[k, FY]
        meas[M_OMEGA + k] = out[k, OMEGA]
        meas[M_DAMPING + k] = mr_damping(i_eff[k], sp[P_A0], sp[P_A1], sp[P_A2], sp[P_IMAX])
        meas[M_CURRENT + k] = i_eff[k]
    xpos, wheel_body, k2_dof, k1_dof, v = vert
    corner_vertical(qvel, xmat, xpos, chassis, da, wheel_body, k2_dof, k1_dof, v)
    for k in range(4):
        meas[M_BODY_VZ + k] = v[0, k]
        meas[M_WHEEL_VZ + k] = v[1, k]
        meas[M_DAMPER_VELOCITY + k] = v[2, k]


@njit(cache=True)
def _finite_or_clamped(x):
    # numpy's nan_to_num: NaN -> 0, +-inf -> +-largest finite
    if x != x:
        return 0.0
    if x > _DBL_MAX:
        return _DBL_MAX
    if x < -_DBL_MAX:
        return -_DBL_MAX
    return x


@njit(cache=True)
def apply_commands(cmds, brake, i_cmd, i_max, diag, chan):
    """Merge the packed Commands ``cmds`` (one row per controller, in order) and apply them.

    `control.merge`'s rules: brake forces add, currents take the larger request (NaN wins, as
    np.maximum), drive torques add, the steering angle is the first controller's that set one,
    each diagnostic is the first controller's that is not NaN. A channel no controller set keeps
    its last value. Brakes are then limited to >= 0 N and currents to [0, i_max] A, NaN read as 0
    (the commanded current is the damper's input; the lag is the strut's). Writes ``diag`` =
    (yaw_rate_ref, dmz) and ``chan`` = (steer set, steer, drive set, drive torque) for
    `apply_channels`.
    """
    n = cmds.shape[0]
    yaw_ref = np.nan
    dmz = np.nan
    chan[0] = 0.0
    chan[2] = 0.0
    chan[3] = 0.0
    for k in range(n):
        if chan[0] == 0.0 and cmds[k, C_SET_STEER] != 0.0:
            chan[0] = 1.0
            chan[1] = cmds[k, C_STEER]
        if cmds[k, C_SET_DRIVE] != 0.0:
            chan[3] = cmds[k, C_DRIVE] + (chan[3] if chan[2] != 0.0 else 0.0)
            chan[2] = 1.0
        if yaw_ref != yaw_ref:
            yaw_ref = cmds[k, C_YAW_RATE_REF]
        if dmz != dmz:
            dmz = cmds[k, C_DMZ]
    # wheel by wheel, on scalars (no work array: the loop allocates nothing), the controllers
    # taken in the same order as above, so the sums and maxima are the same bits
    for j in range(4):
        set_b = False
        set_c = False
        acc_b = 0.0
        acc_c = 0.0
        for k in range(n):
            if cmds[k, C_SET_BRAKE] != 0.0:
                acc_b = cmds[k, C_BRAKE + j] + (acc_b if set_b else 0.0)
                set_b = True
            if cmds[k, C_SET_CURRENT] != 0.0:
                c = cmds[k, C_CURRENT + j]
                if set_c:
                    acc_c = acc_c if (acc_c >= c or acc_c != acc_c) else c
                else:
                    acc_c = c
                set_c = True
        if set_b:
            b = _finite_or_clamped(acc_b)
            brake[j] = b if b >= 0.0 else 0.0
        if set_c:
            c = _finite_or_clamped(acc_c)
            c = c if c > 0.0 else 0.0
            i_cmd[j] = c if c < i_max else i_max
    diag[0] = yaw_ref
    diag[1] = dmz


@njit(cache=True)
def apply_channels(chan, delta, i, n, drive, omega, limits):
    """The steering and drive channels of a merged command (``chan`` of `apply_commands`).

    Steering: the angle (NaN read as 0, limited to +-limits[0] rad) replaces the profile's for
    steps i .. i + n, the row at the next control instant included (it records what was applied).
    Drive: the driveline (`driveline.drive_split`, limits[1] N m, limits[2] W, from the rear
    wheels' spin ``omega``) into ``drive``, per wheel; kept until a controller sets it again.
    """
    if chan[0] != 0.0:
        s = _finite_or_clamped(chan[1])
        s = min(max(s, -limits[0]), limits[0])
        for j in range(i, min(i + n + 1, delta.shape[0])):
            delta[j] = s
    if chan[2] != 0.0:
        drive_split(_finite_or_clamped(chan[3]), omega[2], omega[3], limits[1], limits[2], drive)


@njit(cache=True, _nrt=False)
def closed_loop(i0, n, n_ctrl, dt, kernels, meas, cmds, blank, brake, i_cmd, i_max, diag, warned, chan, limits,
                drive, qpos, qvel, out, mass, xmat, chassis, qa, da, sp, i_eff, body, vert, f1, f2, m_addr,
                d_addr, tail):
    """Steps i0 .. at most i0 + n - 1 of a controlled run, in whole control periods.

    Each period: `measure_packed`, every kernel (row of ``kernels``, layout `K_*`) on a fresh
    `control.no_command` row of ``cmds`` (``blank``), `apply_commands`, then ``advance(f1, f2, m_addr,
    d_addr, i, n_ctrl, *tail)`` (``tail[0]`` is the steering angle per step). Returns the steps done; fewer
    than asked when advance's status stopped the run or MuJoCo warned (``warned[0] != 0``).
    """
    delta = tail[0]
    i = i0
    end = i0 + n
    while i < end:
        measure_packed(meas, i * dt, delta[i], qpos, qvel, out, mass, xmat, chassis, qa, da, sp, i_eff, body, vert)
        for k in range(kernels.shape[0]):
            for c in range(blank.shape[0]):  # element by element: a row assignment may copy through a temporary
                cmds[k, c] = blank[c]
            _call_kernel(kernels[k, K_ADDR], kernels[k, K_MEAS], kernels[k, K_STATE], kernels[k, K_NSTATE],
                         kernels[k, K_PARAMS], kernels[k, K_NPARAMS], kernels[k, K_CMD])
        apply_commands(cmds, brake, i_cmd, i_max, diag, chan)
        m = min(n_ctrl, end - i)
        apply_channels(chan, delta, i, m, drive, meas[M_OMEGA:M_OMEGA + 4], limits)
        done = advance(f1, f2, m_addr, d_addr, i, m, *tail)
        i += done
        if done < m or warned[0] != 0:
            break
    return i - i0
