"""A quarter car in MuJoCo on a road, and its linear model: the ride check of one VSVD corner.

The MuJoCo model is one corner of the car: a quarter of the sprung body on a vertical slide joint,
the car's own strut chain under it (`vsvd_mj.mjcf.strut_chain`: k2 || c, the node, k1, the
carrier), the corner's whole unsprung mass in the carrier, gravity on and the springs preloaded so
it rests at q = 0. The tire is the car's radial spring and damper against the road under it,
Fz = max(0, k_t (R0 - (z_w - z_r)) - c_t (v_w - dz_r/dt)), with z_r the enveloped road height
(`vsvd_mj.road.contact.height_slope`, the tire kernel's lookup) at x = v t; the force goes on the
carrier through `xfrc_applied`, as the car's tire kernel does (explicitly, once per step). The
damper stays at a fixed c (the "chain" strut model at constant current), or a `control` callback
sets it every control period from the corner's vertical velocities (the `Measurement` fields
body_vz, wheel_vz, damper_velocity: a semi-active law on one corner), and the damper follows the
command with its first-order lag (on c, which is the lag of Eq. 15's field level: c is affine in
it).

`linear_transmissibility` is the closed form of the same system: three masses (body m_s, node
m_n, wheel m_u), springs and dampers between them and the road, solved for the steady response to
z_r = Z e^(i w t): |Z_s / Z| (the body's transmissibility). With m_n -> 0 it is the two-mass
quarter car with the chain's k'(w), c'(w) of Eq. 4-5 as its suspension.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .mjcf import strut_chain
from .params import G
from .road.contact import height_slope


def quarter_car_xml(*, m_s: float, m_u: float, k1: float, k2: float, c: float, node_mass: float, dt: float) -> str:
    """MJCF of the quarter car (module docstring): body `qc_body` on slide `qc_z`, chain `qc`."""
    w_body = m_s * G
    chain = strut_chain("qc", k1=k1, k2=k2, c=c, node_mass=node_mass, pos=(0.0, 0.0, -0.3), preload_k2=w_body,
                        preload_k1=w_body + node_mass * G, carrier_mass=m_u, inner="", indent="      ")
    return f"""<mujoco model="vsvd_quarter_car">
  <option timestep="{dt:.12g}" integrator="Euler" gravity="0 0 {-G:.12g}">
    <flag contact="disable" autoreset="disable"/>
  </option>
  <worldbody>
    <body name="qc_body" pos="0 0 0.6">
      <joint name="qc_z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{m_s:.12g}" diaginertia="1 1 1"/>
{chain}    </body>
  </worldbody>
</mujoco>
"""


def run_on_road(road_p: np.ndarray, road_h: np.ndarray, *, speed: float, duration: float, m_s: float, m_u: float,
                k1: float, k2: float, c: float, node_mass: float, kt: float, ct: float, dt: float = 1e-3,
                control=None, control_dt: float = 0.005, lag: float = 0.0) -> dict:
    """Drive the quarter car over the road at `speed` (m/s) for `duration` (s); per-step series.

    control: None (c fixed) or a callable (t, body_vz, wheel_vz, damper_velocity) -> commanded c
    (N s/m), called every `control_dt` (s, a multiple of dt) with the velocities in m/s (world z, up
    positive; the damper's stroke rate compression positive); lag: the damper's time constant, s.
    Returns t, z_s (body displacement from rest, m), z_u (wheel), z_r (road under the tire), fz (N),
    a_s (the body's mean acceleration over each step, m/s^2) and c (the damping in force, N s/m).
    """
    m = mujoco.MjModel.from_xml_string(quarter_car_xml(m_s=m_s, m_u=m_u, k1=k1, k2=k2, c=c, node_mass=node_mass,
                                                       dt=dt))
    d = mujoco.MjData(m)
    jb = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "qc_z")
    j2 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "k2_qc")
    j1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "k1_qc")
    carrier = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "carrier_qc")
    qa = [int(m.jnt_qposadr[j]) for j in (jb, j2, j1)]
    va = [int(m.jnt_dofadr[j]) for j in (jb, j2, j1)]
    f_static = (m_s + node_mass + m_u) * G
    defl0 = f_static / kt  # tire deflection at rest: z_w - z_r = R0 - defl0 at q = 0
    n = round(duration / dt)
    every = max(1, round(control_dt / dt))
    decay = math.exp(-dt / lag) if lag > 0.0 else 0.0
    c_eff = c_cmd = c
    out = {k: np.empty(n) for k in ("t", "z_s", "z_u", "z_r", "fz", "a_s", "c")}
    for i in range(n):
        t = i * dt
        zs = d.qpos[qa[0]]
        zu = zs + d.qpos[qa[1]] + d.qpos[qa[2]]  # wheel = body + both strut joints (all along z)
        vs = d.qvel[va[0]]
        vu = vs + d.qvel[va[1]] + d.qvel[va[2]]
        if control is not None:
            if i % every == 0:
                # the k2 joint's rate is the stroke rate, compression positive (the node rising)
                c_cmd = float(control(t, vs, vu, d.qvel[va[1]]))
            c_eff = c_cmd + (c_eff - c_cmd) * decay
            m.dof_damping[va[1]] = c_eff
        zr, sx, _ = height_slope(road_p, road_h, speed * t, 0.0)
        vr = sx * speed  # the road's rise under the moving tire, as the kernel's v . n has it
        fz = max(0.0, kt * (defl0 - (zu - zr)) - ct * (vu - vr))
        d.xfrc_applied[carrier, 2] = fz
        mujoco.mj_step(m, d)
        out["t"][i], out["z_s"][i], out["z_u"][i], out["z_r"][i], out["fz"][i] = t, zs, zu, zr, fz
        out["a_s"][i], out["c"][i] = (d.qvel[va[0]] - vs) / dt, c_eff
    return out


def linear_response(omega, *, m_s, m_u, k1, k2, c, node_mass, kt, ct) -> np.ndarray:
    """Complex steady response (Z_s, Z_n, Z_u) / Z_r of the linear quarter car, shape (n, 3), at omega (rad/s)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    out = np.empty((omega.size, 3), dtype=complex)
    for j, w in enumerate(omega):
        s = 1j * w
        # coordinates: body z_s, node z_n, wheel z_u; road z_r = 1
        a = np.array([
            [m_s * s * s + c * s + k2, -(c * s + k2), 0.0],
            [-(c * s + k2), node_mass * s * s + c * s + k2 + k1, -k1],
            [0.0, -k1, m_u * s * s + k1 + kt + ct * s],
        ], dtype=complex)
        out[j] = np.linalg.solve(a, np.array([0.0, 0.0, kt + ct * s], dtype=complex))
    return out


def linear_transmissibility(omega, **corner) -> np.ndarray:
    """|Z_s / Z_r| of the linear quarter car with the VSVD chain (module docstring), at omega (rad/s)."""
    return np.abs(linear_response(omega, **corner)[:, 0])


def steady_amplitude(t: np.ndarray, x: np.ndarray, omega: float) -> float:
    """Amplitude of the omega-component of x(t) by least squares (sin, cos, constant), same units as x."""
    a = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    sol, *_ = np.linalg.lstsq(a, x, rcond=None)
    return float(math.hypot(sol[0], sol[1]))
