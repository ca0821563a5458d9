"""Wheel and ground: the per-step tire kernel for all four corners (compiled with numba).

For each wheel, from MuJoCo's current positions and velocities (after `mj_step1`):
1. Kinematics in the wheel's own frame on the road's tangent plane under the contact point
   (height z_r, unit normal n; the flat road z = 0, n = +z unless the scenario has a road:
   `vsvd_mj.road.contact`), all in `contact`: spin axis a (the wheel body's y axis), heading
   x_c = unit(a x n), y_c = n x x_c; the contact point P is the point of the wheel disc nearest
   the plane, at distance r = h / cos(gamma) from the centre, h the centre's height above the
   plane, inclination gamma = asin(a . n) (ISO-W: positive with the wheel top to the right). On
   the flat road every expression reduces exactly to its z = 0 form, so a flat-road run is
   bit-identical to one before roads existed. The contact point's velocity v_P = v_C +
   w_hub x (P - C), with w_hub the angular velocity of the non-spinning hub (knuckle or carrier),
   gives V_cx = v_P . x_c, V_cy = v_P . y_c;
   the spin rate Omega = (w_wheel - w_hub) . a is the wheel's spin relative to its hub (forward
   rolling positive), so V_sx = V_cx - Omega R_e is the slip of the tread at the patch.
2. Normal force from a radial spring and damper along n: Fz = max(0, k_t (R0 - r) - c_t v_C . n)
   (v_C . n: the centre's rate away from the road plane), zero when the wheel is off the road
   (r >= R0).
3. Slip through first-order transient (relaxation-length) states, integrated implicitly so any
   speed, standstill included, is stable at 1 ms: u' = -V_sx - |V_cx| u / sigma_k and
   v' = V_cy - |V_cx| v / sigma_a with V_sx = V_cx - Omega R_e, giving kappa = u / sigma_k and
   tan(alpha) = v / sigma_a (ISO-W; in steady state kappa = -V_sx/|V_cx|, tan alpha = V_cy/|V_cx|).
   Below the tire file's VXLOW a damping term (critical for the corner mass on the tread's
   stiffness, faded out with w = 0.5 (1 + cos(pi |V_cx| / VXLOW))) stops a standing car
   chattering, and the file's zero-slip offsets (conicity, ply-steer) are faded out with the
   same w, since they come from rolling: a parked car must not creep.
4. Magic Formula 5.2 combined slip (`vsvd_mj.tire.mf52`, its load's terms computed once per wheel:
   `mf52.load_terms`) gives Fx, Fy, Mz in the contact frame,
   the tire mirrored on the corners opposite its file's TYRESIDE (`CORNER_SIDE`);
   F = Fx x_c + Fy y_c + Fz n acts at P on the wheel body, Mz about n.
5. Rolling resistance: MF 5.2's My (`tire.mf52.rolling_resistance_moment`, QSY1-4, LMY) as the
   road's moment on the wheel about its spin axis, against the wheel's rolling, faded out below a
   rolling speed of VXLOW (a scenario's `[resistance] rolling = false` sets LMY = 0).
6. Brakes: in torque mode a torque F_b R (R = loaded radius) opposes the spin on the spin hinge,
   so the tire makes the force through slip (it is limited to half what would stop the spin in
   one step, so a locking brake holds the wheel rather than reversing it each step); in ideal
   mode F_b acts at P against the heading on the hub (knuckle or carrier), bypassing the tire,
   as the paper does.
Below VXLOW the tread deflections are bounded by their sliding values and the forces by the
peak friction, so a car braked to a stop neither creeps back nor grips beyond mu Fz.
The kernel writes the wheels' forces as generalized forces into `qfrc_applied` of the dofs each
wheel moves with (`add_force_at`: what MuJoCo would make of them in `xfrc_applied`, without its
dense Jacobians), the ideal brakes' into `xfrc_applied` of the hubs (zeroing both first), and one
row of outputs per corner.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .road.contact import road_contact
from .tire.mf52 import (
    LEFT,
    RIGHT,
    cornering_stiffness_at,
    load_terms,
    longitudinal_stiffness_at,
    mf52_forces_on_at,
    peak_mu,
    relaxation_lengths_at,
    rolling_radius,
    rolling_resistance_moment,
)

# Output columns of the kernel, one row per corner.
OUT_NAMES = ("fz", "fx", "fy", "mz", "kappa", "alpha", "gamma", "omega", "vcx", "vcy",
             "px", "py", "pz", "deflection", "re", "fwx", "fwy", "my")
"""Per corner: forces in the contact frame, slips, spin, contact velocities, contact point, tire
deflection, rolling radius, and (fwx, fwy) the horizontal road force on the car in world axes
(tire force plus an ideal brake force), whose sum over the corners over the total mass is the
acceleration of the car's centre of mass (less the air's forces), and my the rolling resistance
moment about the spin axis (ISO-W, negative against forward rolling), N m."""
FZ, FX, FY, MZ, KAPPA, ALPHA, GAMMA, OMEGA, VCX, VCY, PX, PY, PZ, DEFL, RE, FWX, FWY, MY = range(len(OUT_NAMES))
N_OUT = len(OUT_NAMES)
CORNER_SIDE = (LEFT, RIGHT, LEFT, RIGHT)
"""Side of each corner in the kernel's order (fl, fr, rl, rr: `control.CORNERS`): the tire on a
corner opposite its file's TYRESIDE is mirrored (`tire.mf52.mf52_forces_on`)."""
N_SLIP_STATE = 2  # u (longitudinal tread deflection, m), v (lateral), per corner

OMEGA_BRAKE_EPS = 0.5
"""Spin rate below which a brake torque is faded linearly to zero, rad/s: Coulomb friction on a
stopped wheel, regularised so the explicit torque does not chatter at 1 ms."""
SIGMA_MIN = 0.02
"""Smallest relaxation length used, m (a file's coefficients can give 0 at very low load)."""


@njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def point_velocity(cvel, subtree_com, rootid, body, x, y, z):
    """World velocity of the point (x, y, z) moving with `body`, m/s.

    cvel[body] is MuJoCo's com-based spatial velocity [ω, v]: v is the velocity of the body's
    material point at subtree_com[rootid[body]], so v_point = v + ω × (point − subtree_com).
    """
    rt = rootid[body]
    wx, wy, wz = cvel[body, 0], cvel[body, 1], cvel[body, 2]
    tx, ty, tz = _cross(wx, wy, wz, x - subtree_com[rt, 0], y - subtree_com[rt, 1], z - subtree_com[rt, 2])
    return cvel[body, 3] + tx, cvel[body, 4] + ty, cvel[body, 5] + tz


@njit(cache=True)
def _disc_contact(ax, ay, az, h, nx, ny, nz):
    """The wheel disc (spin axis a) against a plane of unit normal n, its centre h (m) above it.

    Returns sin(gamma) = a . n, cos(gamma), the distance r = h / cos(gamma) (m) from the centre to
    the disc's point nearest the plane, and that point's direction d = -(n - (n.a) a) / cos(gamma)
    (unit, in the wheel plane, pointing down).
    """
    sg = ax * nx + ay * ny + az * nz
    cosg = math.sqrt(max(1.0 - sg * sg, 1e-12))
    inv = 1.0 / cosg  # one division for four (round-off: issue 11)
    return sg, cosg, h * inv, -(nx - sg * ax) * inv, -(ny - sg * ay) * inv, -(nz - sg * az) * inv


@njit(cache=True, fastmath={"contract", "arcp"})
def contact(xpos, xmat, cvel, subtree_com, rootid, wheel, hub, road_p, road_h):
    """The contact point of one wheel on the road and its velocity: the one place of both.

    The road's tangent plane (height, normal n) comes from `vsvd_mj.road.contact.road_contact`,
    first under the wheel centre, then under the contact point that plane gives; on the flat road
    (road_h of shape (2, 0)) it is z = 0, n = +z. Spin axis a = the wheel body's y axis, heading
    x_c = unit(a × n), lateral y_c = n × x_c, inclination gamma = asin(a·n) (ISO-W: positive with
    the wheel top to the right). The contact point P is the point of the wheel disc nearest the
    plane, r = h / cos(gamma) from the centre C (h its height above the plane).
    Velocities: v_C of the centre, and v_P = v_C + ω_hub × (P − C) of the contact point carried
    by the hub (knuckle or carrier), whose ω has no spin: the patch does not move with the
    spinning tread, and in body roll p about the ground the centre swings sideways at −p·h
    while the patch does not (MF-Tyre's and Chrono's contact-point velocity).
    Returns (P, x_c, y_c, n, a, gamma, r, v_C·n, v_P) flattened, m, rad, m/s (v_C·n: the centre's
    rate away from the road plane, i.e. the tire's radial deflection rate, negated, at gamma = 0).
    """
    cx, cy, cz = xpos[wheel, 0], xpos[wheel, 1], xpos[wheel, 2]
    # spin axis: body y axis in world (column 1 of the row-major 3x3 xmat)
    ax, ay, az = xmat[wheel, 1], xmat[wheel, 4], xmat[wheel, 7]
    h, nx, ny, nz = cz, 0.0, 0.0, 1.0  # flat road: the centre's height above it, its normal
    if road_h.shape[1] > 0:
        zr, nx, ny, nz = road_contact(road_p, road_h, cx, cy)
        _, _, r, dx, dy, _ = _disc_contact(ax, ay, az, (cz - zr) * nz, nx, ny, nz)
        qx, qy = cx + r * dx, cy + r * dy
        zr, nx, ny, nz = road_contact(road_p, road_h, qx, qy)
        h = (cx - qx) * nx + (cy - qy) * ny + (cz - zr) * nz
    sg, _, r, dx, dy, dz = _disc_contact(ax, ay, az, h, nx, ny, nz)
    gamma = math.asin(min(max(sg, -1.0), 1.0))
    hx, hy, hz = _cross(ax, ay, az, nx, ny, nz)
    inv_hn = 1.0 / math.sqrt(hx * hx + hy * hy + hz * hz)
    hx *= inv_hn
    hy *= inv_hn
    hz *= inv_hn
    lx, ly, lz = _cross(nx, ny, nz, hx, hy, hz)
    px, py, pz = cx + r * dx, cy + r * dy, cz + r * dz
    vcx_, vcy_, vcz_ = point_velocity(cvel, subtree_com, rootid, hub, cx, cy, cz)
    vn = vcx_ * nx + vcy_ * ny + vcz_ * nz
    vpx, vpy, vpz = point_velocity(cvel, subtree_com, rootid, hub, px, py, pz)
    return px, py, pz, hx, hy, hz, lx, ly, lz, nx, ny, nz, ax, ay, az, gamma, r, vn, vpx, vpy, vpz


def dof_chains(model, bodies) -> tuple[np.ndarray, np.ndarray]:
    """Per body, the dofs it moves with (its own and every ancestor's, MuJoCo's ``dof_parentid``
    chain from its last dof: the columns where its Jacobian is not zero), padded with -1, shape
    (len(bodies), longest); and the dofs of all chains together, sorted, once each."""
    chains = []
    for b in bodies:
        while b > 0 and model.body_dofnum[b] == 0:
            b = model.body_parentid[b]
        c = []
        j = model.body_dofadr[b] + model.body_dofnum[b] - 1 if b > 0 else -1
        while j >= 0:
            c.append(int(j))
            j = model.dof_parentid[j]
        chains.append(c)
    out = np.full((len(chains), max(len(c) for c in chains)), -1, dtype=np.int64)
    for i, c in enumerate(chains):
        out[i, :len(c)] = c
    return out, np.array(sorted({j for c in chains for j in c}), dtype=np.int64)


@njit(cache=True)
def add_force_at(qfrc, cdof, chain, ox, oy, oz, fx, fy, fz, cx, cy, cz):
    """Add to ``qfrc`` the generalized force of a force F (N, world axes) acting at the point
    o + subtree_com[root] of a body and a couple C (N m), over the body's dof ``chain``
    (`dof_chains`): for each dof j, cdof_j's linear part . F + its angular part . (o x F + C).
    This is MuJoCo's `mj_applyFT` (`mj_jac`'s columns, J_p = cdof_lin + cdof_ang x o) on the
    chain's dofs only, where mj_applyFT forms the dense 3 x nv Jacobians and mj_step does that
    for every body whose xfrc_applied is not zero (0.36 us a step for four wheels here, against
    about 0.05 us this way). After mj_step1 (cdof, subtree_com current)."""
    tx = oy * fz - oz * fy + cx
    ty = oz * fx - ox * fz + cy
    tz = ox * fy - oy * fx + cz
    for c in range(chain.shape[0]):
        j = chain[c]
        if j < 0:
            break
        qfrc[j] += (cdof[j, 3] * fx + cdof[j, 4] * fy + cdof[j, 5] * fz
                    + cdof[j, 0] * tx + cdof[j, 1] * ty + cdof[j, 2] * tz)


@njit(cache=True, fastmath={"contract", "arcp"})
def tire_step(p, r0, kt, ct, vxlow, dt, mu, xpos, xmat, xipos, cvel, subtree_com, rootid,
              wheel_body, hub_body, spin_dof, spin_inertia, brake_force, brake_torque_mode,
              xfrc_applied, qfrc_applied, state, out, road_p, road_h, cdof, chain, tire_dofs):
    """One step of the four tires: see the module docstring. Arrays are MuJoCo's own views;
    road_p, road_h the road's `vsvd_mj.road.Road.kernel_arrays` (h of shape (2, 0): flat);
    cdof MuJoCo's data.cdof; chain the wheels' dof chains and tire_dofs the dofs of
    qfrc_applied the tires own (`dof_chains`, without the struts' k2 dofs: the strut phase sets
    those each step before mj_step1, and the tires add to them)."""
    for k in range(4):
        xfrc_applied[wheel_body[k], :] = 0.0
        xfrc_applied[hub_body[k], :] = 0.0
    for j in range(tire_dofs.shape[0]):
        qfrc_applied[tire_dofs[j]] = 0.0
    for k in range(4):
        b = wheel_body[k]
        hb = hub_body[k]
        (px, py, pz, hx, hy, hz, lx, ly, lz, nx, ny, nz, ax, ay, az, gamma, r, vn, vpx, vpy, vpz) = contact(
            xpos, xmat, cvel, subtree_com, rootid, b, hb, road_p, road_h)
        vcx = vpx * hx + vpy * hy + vpz * hz
        vcy = vpx * lx + vpy * ly + vpz * lz
        # spin relative to the hub (what rolls on the road; the hub's own pitch rate is in v_P)
        omega = (cvel[b, 0] - cvel[hb, 0]) * ax + (cvel[b, 1] - cvel[hb, 1]) * ay + (cvel[b, 2] - cvel[hb, 2]) * az

        defl = r0 - r
        fz = 0.0
        if defl > 0.0:
            fz = max(0.0, kt * defl - ct * vn)
        re = rolling_radius(p, fz, omega)
        vsx = vcx - omega * re
        avx = abs(vcx)
        # the load's terms once per wheel (the relaxation lengths', the forces', the stiffnesses'):
        # the lengths take the load floored at 1 N, the rest the load itself, the same above 1 N
        lt1 = load_terms(p, max(fz, 1.0))
        lt = lt1
        if 0.0 < fz < 1.0:
            lt = load_terms(p, fz)
        s_k, s_a = relaxation_lengths_at(p, lt1)
        s_k = max(s_k, SIGMA_MIN)
        s_a = max(s_a, SIGMA_MIN)
        u = state[k, 0]
        v = state[k, 1]
        if fz > 0.0:
            u = (u - vsx * dt) / (1.0 + avx * dt / s_k)
            v = (v + vcy * dt) / (1.0 + avx * dt / s_a)
            if avx < vxlow:
                # near standstill the tread's deflection relaxes only by sliding: bound it by
                # the deflection at which it slides (peak friction over the tread stiffness K/sigma)
                # so a wheel locked to a stop does not keep a sliding slip that pushes the car back
                mux, muy = peak_mu(p, fz, mu[k])
                u_max = mux * fz * s_k / max(longitudinal_stiffness_at(lt), 1.0)
                v_max = muy * fz * s_a / max(abs(cornering_stiffness_at(p, lt)), 1.0)
                u = min(max(u, -u_max), u_max)
                v = min(max(v, -v_max), v_max)
        else:
            # airborne: the tread relaxes back (no road to hold it)
            u = u / (1.0 + dt * max(avx, 1.0) / s_k)
            v = v / (1.0 + dt * max(avx, 1.0) / s_a)
        state[k, 0] = u
        state[k, 1] = v
        kappa = u / s_k
        tan_alpha = v / s_a
        alpha = math.atan(tan_alpha)

        fx = 0.0
        fy = 0.0
        mz = 0.0
        if fz > 0.0:
            fx, fy, mz = mf52_forces_on_at(p, CORNER_SIDE[k], lt, kappa, alpha, gamma, mu[k], tan_alpha)
            if avx < vxlow:
                w = 0.5 * (1.0 + math.cos(math.pi * avx / vxlow))
                # the file's offsets at zero slip (conicity, ply-steer, rolling effects) need a
                # rolling tire: fade them out towards standstill, or a parked car creeps sideways
                fx0, fy0, mz0 = mf52_forces_on_at(p, CORNER_SIDE[k], lt, 0.0, 0.0, gamma, mu[k], 0.0)
                fx -= w * fx0
                fy -= w * fy0
                mz -= w * mz0
                m_c = fz / 9.81
                cxs = longitudinal_stiffness_at(lt) / s_k
                cys = abs(cornering_stiffness_at(p, lt)) / s_a
                fx -= w * 2.0 * math.sqrt(cxs * m_c) * vsx
                fy -= w * 2.0 * math.sqrt(cys * m_c) * vcy
                # the damping must not make the tire grip beyond its friction
                mux, muy = peak_mu(p, fz, mu[k])
                fx = min(max(fx, -mux * fz), mux * fz)
                fy = min(max(fy, -muy * fz), muy * fz)

        # rolling resistance: the road's moment about the spin axis, opposing the rolling (the
        # wheel's spin relative to its hub), faded linearly to zero below the rolling speed
        # Omega R_e = VXLOW (at least OMEGA_BRAKE_EPS R_e) so a parked car does not creep and a
        # stopped wheel does not chatter; a locked wheel does not roll, so it has none
        m_y = 0.0
        if fz > 0.0:
            v_fade = max(vxlow, OMEGA_BRAKE_EPS * re)
            m_y = rolling_resistance_moment(p, fz, fx, vcx) * max(-1.0, min(1.0, omega * re / v_fade))

        fwx = fx * hx + fy * lx + fz * nx
        fwy = fx * hy + fy * ly + fz * ny
        fwz = fx * hz + fy * lz + fz * nz
        # the force at P on the wheel body, the couples Mz about the road normal and My about the
        # spin axis, as generalized forces of the wheel's dofs
        rt = rootid[b]
        add_force_at(qfrc_applied, cdof, chain[k], px - subtree_com[rt, 0], py - subtree_com[rt, 1],
                     pz - subtree_com[rt, 2], fwx, fwy, fwz,
                     m_y * ax + mz * nx, m_y * ay + mz * ny, mz * nz + m_y * az)

        out[k, FWX] = fwx
        out[k, FWY] = fwy
        fb = brake_force[k]
        if fb > 0.0:
            if brake_torque_mode:
                # dry friction on the disc, applied explicitly: never more than half the torque
                # that would stop the wheel's spin within this step, or a strong brake reverses
                # the wheel every step instead of holding it
                t_max = fb * max(r, 0.0)
                t_stop = 0.5 * spin_inertia[k] * abs(omega) / dt if dt > 0.0 else t_max
                s = max(-1.0, min(1.0, omega / OMEGA_BRAKE_EPS))
                qfrc_applied[spin_dof[k]] -= min(t_max * abs(s), t_stop) * (1.0 if omega > 0.0 else -1.0)
            else:
                s = max(-1.0, min(1.0, vcx / OMEGA_BRAKE_EPS))
                bx, by, bz = -fb * s * hx, -fb * s * hy, -fb * s * hz
                rx, ry, rz = px - xipos[hb, 0], py - xipos[hb, 1], pz - xipos[hb, 2]
                mx, my, mzw = _cross(rx, ry, rz, bx, by, bz)
                xfrc_applied[hb, 0] += bx
                xfrc_applied[hb, 1] += by
                xfrc_applied[hb, 2] += bz
                out[k, FWX] += bx
                out[k, FWY] += by
                xfrc_applied[hb, 3] += mx
                xfrc_applied[hb, 4] += my
                xfrc_applied[hb, 5] += mzw

        o = out[k]
        o[FZ] = fz
        o[FX] = fx
        o[FY] = fy
        o[MZ] = mz
        o[KAPPA] = kappa
        o[ALPHA] = alpha
        o[GAMMA] = gamma
        o[OMEGA] = omega
        o[VCX] = vcx
        o[VCY] = vcy
        o[PX] = px
        o[PY] = py
        o[PZ] = pz
        o[DEFL] = defl
        o[RE] = re
        o[MY] = m_y


def new_state() -> tuple[np.ndarray, np.ndarray]:
    """Fresh (slip state, output) arrays for `tire_step`."""
    return np.zeros((4, N_SLIP_STATE)), np.zeros((4, N_OUT))
