"""Magic Formula 5.2 (and 6.1 / 6.2) steady-state tire forces as numba kernels on one packed
coefficient array. MF 6.x files (FITTYP 61, 62) run the same kernels with their pressure and
camber terms: `MF6_NOTE` lists what differs.

The equations are MF-Tyre 5.2 / PAC2002 (Pacejka, *Tire and Vehicle Dynamics*, ch. 4.3, and the
MF-Tyre 5.2 equation manual) in the form MFeval evaluates FITTYP 6/21 files with: the same
singularity guards (eps = 1e-6 in the B denominators), curvature factors clipped at E <= 1,
alpha used directly (no alpha* = tan alpha), the equivalent slip angles
alpha_eq = atan(sqrt(tan^2 alpha + (Kxk/Kya)^2 kappa^2)) sgn(alpha), s from Fy/Fz0, and the MF 5.2
aligning moment Mz = -t (Fy - SVyk) + Mzr + s Fx. Camber enters as in MF 5.2 through
gamma_x = gamma LGAX, gamma_y = gamma LGAY, gamma_z = gamma LGAZ. PKY4 (the "2" of
sin(2 atan(...)) in Kya, an MF 6 coefficient) is read with default 2, as MFeval does.

Sign convention: ISO-W (TYDEX W), the axes TIR files are fitted in (MFeval, Chrono Pac02):
x forward in the wheel plane, y to the wheel's left, z up; forces and Mz act on the tire at the
contact point. Inputs:

    kappa = -V_sx / |V_cx|,  V_sx = V_cx - Omega R_e     (kappa > 0 driving, -1 locked wheel)
    tan(alpha) = V_cy / |V_cx|                            (alpha > 0: contact point moving left;
                                                           MFeval: V_sy = tan(alpha) |V_cx| = V_cy)
    gamma: inclination, positive for a rotation about +x (wheel top leaning to its right)

with V_cx, V_cy the contact-centre velocity in the wheel frame, Omega the spin rate and R_e the
effective rolling radius. A file's PKY1 < 0 then gives Fy < 0 (to the right) for alpha > 0: a
wheel sliding to its left is pushed back to its right. kappa > 0 gives Fx > 0 and, through the
positive pneumatic trail, alpha > 0 gives Mz > 0 (the tire turns toward its velocity).
The kernel is for forward rolling (V_cx > 0); at low speed and standstill the caller's transient
slip model decides what kappa and alpha are.

Input handling (MFeval's limit checks, which are its default): Fz <= 0 gives exactly zero
forces; Fz is clipped to FZMAX for the forces, stiffnesses and relaxation lengths (not for the
rolling radius); kappa, alpha and gamma are clipped to [KPUMIN, KPUMAX], [ALPMIN, ALPMAX] and
[CAMMIN, CAMMAX]. No FZMIN floor is applied (MFeval raises Fz to FZMIN inside its Mz only).

`mu_scale` multiplies LMUX and LMUY (the road's adhesion relative to the one the file was fitted
on, e.g. 0.3 for ice); through LMUY it also scales Dr and steepens Bt, Br (MF scaling rules).

Tire side: TIR files are fitted on one side (TYRESIDE, default 'LEFT'); `mf52_forces_on`
mirrors a tire mounted on the other side (MFeval's and MF-Tyre's convention, see it for the
equations); `mf52_forces` is the tire as fitted.

The scalar kernels (`mf52_forces`, `mf52_forces_on`, `cornering_stiffness`, `longitudinal_stiffness`,
`relaxation_lengths`, `rolling_radius`, `peak_mu`) are `@njit(cache=True)`, nopython,
allocation-free, scalars in and a float or tuple out, and take the coefficient array from
`pack_params` (layout `PARAM_NAMES`, index `P.<NAME>`), so the vehicle step kernel can call them
from its own compiled code. The `*_loop` functions map them over 1-d arrays for `MagicFormula`.
`error_model="numpy"`: a zero divisor gives inf/nan, never a Python exception, in compiled code.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from enum import IntEnum

import numpy as np
from numba import njit

__all__ = [
    "LEFT",
    "N_PARAMS",
    "PARAM_NAMES",
    "RIGHT",
    "SIDE",
    "P",
    "cornering_stiffness",
    "cornering_stiffness_at",
    "load_terms",
    "longitudinal_stiffness",
    "longitudinal_stiffness_at",
    "mf52_forces",
    "mf52_forces_at",
    "mf52_forces_on",
    "mf52_forces_on_at",
    "pack_params",
    "param_index",
    "peak_mu",
    "relaxation_lengths",
    "relaxation_lengths_at",
    "rolling_radius",
]

PARAM_NAMES: tuple[str, ...] = (
    # dimensions, vertical, ranges, structural
    "FNOMIN", "UNLOADED_RADIUS", "WIDTH", "LONGVL", "VXLOW",
    "VERTICAL_STIFFNESS", "VERTICAL_DAMPING", "BREFF", "DREFF", "FREFF", "Q_RE0", "Q_V1",
    "FZMAX", "KPUMIN", "KPUMAX", "ALPMIN", "ALPMAX", "CAMMIN", "CAMMAX",
    "LONGITUDINAL_STIFFNESS", "LATERAL_STIFFNESS", "PCFX1", "PCFX2", "PCFY1", "PCFY2",
    # scaling factors
    "LFZO", "LCX", "LMUX", "LEX", "LKX", "LHX", "LVX", "LGAX", "LCY", "LMUY", "LEY", "LKY",
    "LHY", "LVY", "LGAY", "LTR", "LRES", "LGAZ", "LXAL", "LYKA", "LVYKA", "LS", "LSGKP", "LSGAL",
    # longitudinal
    "PCX1", "PDX1", "PDX2", "PDX3", "PEX1", "PEX2", "PEX3", "PEX4", "PKX1", "PKX2", "PKX3",
    "PHX1", "PHX2", "PVX1", "PVX2", "RBX1", "RBX2", "RCX1", "REX1", "REX2", "RHX1",
    "PTX1", "PTX2", "PTX3",
    # lateral
    "PCY1", "PDY1", "PDY2", "PDY3", "PEY1", "PEY2", "PEY3", "PEY4", "PKY1", "PKY2", "PKY3",
    "PKY4", "PHY1", "PHY2", "PHY3", "PVY1", "PVY2", "PVY3", "PVY4", "RBY1", "RBY2", "RBY3",
    "RCY1", "REY1", "REY2", "RHY1", "RHY2", "RVY1", "RVY2", "RVY3", "RVY4", "RVY5", "RVY6",
    "PTY1", "PTY2",
    # aligning
    "QBZ1", "QBZ2", "QBZ3", "QBZ4", "QBZ5", "QBZ9", "QBZ10", "QCZ1", "QDZ1", "QDZ2", "QDZ3",
    "QDZ4", "QDZ6", "QDZ7", "QDZ8", "QDZ9", "QEZ1", "QEZ2", "QEZ3", "QEZ4", "QEZ5",
    "QHZ1", "QHZ2", "QHZ3", "QHZ4", "SSZ1", "SSZ2", "SSZ3", "SSZ4",
    # rolling resistance
    "QSY1", "QSY2", "QSY3", "QSY4", "LMY",
    # MF 6.1 / 6.2 (FITTYP 61, 62; `MF6_NOTE`): version, pressure, camber and the extra terms
    "FITTYP", "INFLPRES", "NOMPRES", "PFZ1", "PCFX3", "PCFY3", "LKYC", "LKZC",
    "PPX1", "PPX2", "PPX3", "PPX4", "PPY1", "PPY2", "PPY3", "PPY4", "PPY5", "PPZ1", "PPZ2",
    "PEY5", "PKY5", "PKY6", "PKY7", "RBX3", "RBY4", "QDZ10", "QDZ11", "QSY7", "QSY8",
)
"""Layout of the packed coefficient array: entry i holds the TIR coefficient PARAM_NAMES[i]."""

P = IntEnum("P", PARAM_NAMES, start=0)
"""Index of each coefficient in the packed array (`p[P.PKY1]`); numba folds these to constants."""

SIDE = len(PARAM_NAMES)
"""Index of the file's TYRESIDE in the packed array, after the coefficients: +1 'LEFT', -1 'RIGHT'."""
N_PARAMS = len(PARAM_NAMES) + 1
LEFT, RIGHT = 1.0, -1.0
"""Side codes: of a file (p[SIDE]) and of the corner a tire is evaluated on (`mf52_forces_on`)."""

_A_MU = 1.0  # A of MF 6's digressive friction scaling LMU' (`_mu_prime`)
_EPS = 1e-6  # MFeval's epsilon in B = K / (C D + eps sgn D), K / (Kya + eps sgn Kya)
_TINY = 1e-12  # floor of LMUY* where Bt, Br divide by it (mu_scale = 0 means no friction)


MF6_NOTE = """MF 6.1 / 6.2 (FITTYP 61, 62), Pacejka (2012) ch. 4.3.2 eqs. 4.E1-4.E78 with turn slip off
(all zeta = 1): the same kernel with, where the file is MF 6.x,
- the inflation pressure dpi = (INFLPRES - NOMPRES) / NOMPRES in Kxk (PPX1, PPX2), mu_x (PPX3,
  PPX4), Kya (PPY1, PPY2), mu_y (PPY3, PPY4), the camber stiffness (PPY5), Dt (PPZ1), Dr (PPZ2),
  the carcass stiffnesses of the relaxation lengths (PCFX3, PCFY3), the radial stiffness (PFZ1)
  and the rolling resistance ((p / p0)^QSY8);
- MF 6's camber: Kya (1 - PKY3 |g|) sin(PKY4 atan(Fz / Fz0' / ((PKY2 + PKY5 g^2)(1 + PPY2 dpi)))),
  the camber stiffness Kyg0 = Fz (PKY6 + PKY7 dfz)(1 + PPY5 dpi) LKYC, SVyg = Fz (PVY3 + PVY4 dfz)
  g LKYC LMUY', SHy = (PHY1 + PHY2 dfz) LHY + (Kyg0 g - SVyg) / Kya', Ey with PEY5 g^2, Bxa with
  RBX3 g^2, Byk with RBY4 g^2, Dt with QDZ3 g (signed: Besselink et al. 2010, A60, as TNO's solver and
  MFeval; Pacejka 2012 4.E43 has |g|), Dr with (QDZ10 + QDZ11 dfz) |g| g LKZC;
- the "primed" friction scaling LMU' = A LMU* / (1 + (A - 1) LMU*) in the vertical shifts (4.E8) with
  A = 1 (TNO's solver and MFeval; the book suggests 10), so LMU' = LMU*;
- Mz' = -t Fy' with Fy' = Gyk Fy0(g = 0) (the lateral force without camber);
- My = -R0 Fz0 LMY (QSY1 + QSY2 Fx/Fz0 + QSY3 |V/V_ref| + QSY4 (V/V_ref)^4)
  (Fz/Fz0)^QSY7 (p/p0)^QSY8 (QSY5, QSY6, camber in My, not evaluated).
Slip angle and camber enter as in the MF 5.2 path (alpha and gamma, not alpha* = tan alpha and
gamma* = sin gamma; the two differ by less than 0.3 % below 5 deg), so a 6.x file at its nominal
pressure with its 6.x-only coefficients zero (and QSY7 = 1, QSY8 = 0) gives the 5.2 result at
zero camber; with camber the 6.x terms take over from MF 5.2's PHY3 and LGAY (MF 6 files carry
no LGA* scalings: they default to 1)."""


def param_index(name: str) -> int:
    """Index of TIR coefficient `name` (any case) in the packed array."""
    return int(P[name.upper()])


def pack_params(coefficients: Mapping[str, float | str]) -> np.ndarray:
    """The flat float64 array of a complete coefficient dict: `PARAM_NAMES`, then p[SIDE]."""
    side = RIGHT if str(coefficients.get("TYRESIDE", "LEFT")).strip().upper() == "RIGHT" else LEFT
    return np.array([float(coefficients[name]) for name in PARAM_NAMES] + [side], dtype=np.float64)


@njit(cache=True, error_model="numpy")
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True, error_model="numpy")
def _sign(x):
    """sign(x) with sign(0) = 0 (MATLAB's sign, which MFeval's Ex and alpha_eq use)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy")
def _sign1(x):
    """sign(x) with sign(0) = 1 (MFeval's guard on divisors and on the sign in Ey)."""
    return -1.0 if x < 0.0 else 1.0


@njit(cache=True, error_model="numpy")
def _cos_atan(x):
    """cos(atan(x)) = 1 / sqrt(1 + x^2), without the two transcendental calls."""
    return 1.0 / math.sqrt(1.0 + x * x)


@njit(cache=True, error_model="numpy")
def _magic(b, c, d, e, x):
    """D sin(C atan(B x - E (B x - atan(B x)))): the Magic Formula itself."""
    bx = b * x
    return d * math.sin(c * math.atan(bx - e * (bx - math.atan(bx))))


@njit(cache=True, error_model="numpy")
def _load(p, fz):
    """(Fz0' = FNOMIN LFZO, dfz = (Fz - Fz0') / Fz0')."""
    fz0p = p[P.FNOMIN] * p[P.LFZO]
    return fz0p, (fz - fz0p) / fz0p


@njit(cache=True, error_model="numpy")
def _mf6(p):
    """Whether the coefficients are an MF 6.1 / 6.2 set (FITTYP 61, 62): `MF6_NOTE`."""
    return p[P.FITTYP] >= 61.0


@njit(cache=True, error_model="numpy")
def _dpi(p):
    """Normalised inflation pressure (INFLPRES - NOMPRES) / NOMPRES of an MF 6.x file; 0 for MF 5.2."""
    if not _mf6(p):
        return 0.0
    return (p[P.INFLPRES] - p[P.NOMPRES]) / p[P.NOMPRES]


@njit(cache=True, error_model="numpy")
def _mu_prime(lmu):
    """MF 6's LMU' = A LMU* / (1 + (A - 1) LMU*) (4.E8): the vertical shifts' friction scaling. The
    book suggests A = 10; A = 1 (so LMU' = LMU*) is what TNO's solver does, as MFeval found and as
    MFeval's output for a scaled file shows (tests/test_tire_mf6.py: A = 10 moved Fy by up to 1 %)."""
    return _A_MU * lmu / (1.0 + (_A_MU - 1.0) * lmu)


@njit(cache=True, error_model="numpy")
def _kxk(p, fz, dfz):
    """Longitudinal slip stiffness Kxk = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz) LKX (4.E15), times
    (1 + PPX1 dpi + PPX2 dpi^2) for MF 6.x."""
    k = fz * (p[P.PKX1] + p[P.PKX2] * dfz) * math.exp(p[P.PKX3] * dfz) * p[P.LKX]
    if _mf6(p):
        dpi = _dpi(p)
        k *= 1.0 + p[P.PPX1] * dpi + p[P.PPX2] * dpi * dpi
    return k


@njit(cache=True, error_model="numpy")
def _kya(p, fz, fz0p, gamma_y):
    """Cornering stiffness Kya = PKY1 Fz0' sin(PKY4 atan(Fz / (PKY2 Fz0'))) (1 - PKY3 |gy|) LKY;
    MF 6.x: PKY1 Fz0' (1 + PPY1 dpi) (1 - PKY3 |g|) sin(PKY4 atan(Fz / Fz0' / ((PKY2 + PKY5 g^2)
    (1 + PPY2 dpi)))) LKY (4.E25)."""
    return _kya_s(p, fz0p, gamma_y, _kya_sin(p, fz, fz0p, gamma_y))


@njit(cache=True, error_model="numpy")
def _kya_sin(p, fz, fz0p, gamma_y):
    """The load's factor sin(PKY4 atan(...)) of `_kya` (MF 5.2: independent of the camber)."""
    if _mf6(p):
        dpi = _dpi(p)
        return math.sin(p[P.PKY4] * math.atan(fz / fz0p / ((p[P.PKY2] + p[P.PKY5] * gamma_y * gamma_y)
                                                           * (1.0 + p[P.PPY2] * dpi))))
    return math.sin(p[P.PKY4] * math.atan(fz / (p[P.PKY2] * fz0p)))


@njit(cache=True, error_model="numpy")
def _kya_s(p, fz0p, gamma_y, s):
    """`_kya` from its sin factor s (`_kya_sin` at the same load and camber), in the same order of
    operations, so the same bits."""
    if _mf6(p):
        dpi = _dpi(p)
        return (p[P.PKY1] * fz0p * (1.0 + p[P.PPY1] * dpi) * (1.0 - p[P.PKY3] * abs(gamma_y))
                * s * p[P.LKY])
    return (p[P.PKY1] * fz0p * s
            * (1.0 - p[P.PKY3] * abs(gamma_y)) * p[P.LKY])


L_FZ, L_FZ0P, L_DFZ, L_KXK, L_KYSIN = range(5)
"""Layout of `load_terms`' tuple."""


@njit(cache=True, error_model="numpy")
def load_terms(p, fz):
    """What depends on the load alone, computed once per wheel and step and shared by the force
    evaluations, the relaxation lengths and the slip stiffnesses at that load (`*_at` kernels):
    (Fz clipped to FZMAX, Fz0', dfz, Kxk, the sin factor of Kya at zero camber) (`L_*`).
    Fz > 0. Each `*_at` kernel gives exactly the bits of its plain form at the same Fz (the force
    kernel up to its fastmath contraction: `mf52_forces_at`)."""
    fz = min(fz, p[P.FZMAX])
    fz0p, dfz = _load(p, fz)
    return fz, fz0p, dfz, _kxk(p, fz, dfz), _kya_sin(p, fz, fz0p, 0.0)


@njit(cache=True, error_model="numpy")
def _mu_pressure(p, dpi):
    """MF 6.x pressure factors of (mu_x, mu_y): (1 + PPX3 dpi + PPX4 dpi^2, 1 + PPY3 dpi + PPY4 dpi^2)."""
    return (1.0 + p[P.PPX3] * dpi + p[P.PPX4] * dpi * dpi, 1.0 + p[P.PPY3] * dpi + p[P.PPY4] * dpi * dpi)


@njit(cache=True, error_model="numpy")
def mf52_forces(p, fz, kappa, alpha, gamma, mu_scale):
    """(Fx, Fy, Mz) in ISO-W at the contact point, N and N m, for combined slip.

    p: packed coefficients (`pack_params`); fz: normal load, N; kappa: longitudinal slip, -;
    alpha: slip angle, rad; gamma: inclination, rad; mu_scale: road adhesion factor, -.
    See the module docstring for the slip definitions and the input clipping.
    """
    if fz <= 0.0:
        return 0.0, 0.0, 0.0
    return mf52_forces_at(p, load_terms(p, fz), kappa, alpha, gamma, mu_scale, math.nan)


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp"})
def mf52_forces_at(p, lt, kappa, alpha, gamma, mu_scale, tan_alpha):
    """`mf52_forces` at the load of ``lt`` (`load_terms` of a load Fz > 0), with ``tan_alpha`` NaN
    the same arithmetic. A caller that has tan(alpha) (`vsvd_mj.wheel`: alpha = atan(v / sigma_alpha))
    passes it, and cos(alpha) is then 1 / sqrt(1 + tan^2 alpha), the same in exact arithmetic,
    within round-off in floating point (`tests/test_tire.py`), one libm call fewer.
    Compiled with fastmath {contract, arcp} (fused multiply-adds, reciprocal divisions: round-off;
    the fusing is LLVM's per call site once inlined, so two callers may differ in the last bits,
    while each gives the same bits every time)."""
    fz = lt[L_FZ]
    alpha_in = alpha
    kappa = _clip(kappa, p[P.KPUMIN], p[P.KPUMAX])
    alpha = _clip(alpha, p[P.ALPMIN], p[P.ALPMAX])
    gamma = _clip(gamma, p[P.CAMMIN], p[P.CAMMAX])
    mu = max(mu_scale, 0.0)
    lmux = p[P.LMUX] * mu
    lmuy = p[P.LMUY] * mu
    fz0 = p[P.FNOMIN]
    r0 = p[P.UNLOADED_RADIUS]
    fz0p, dfz = lt[L_FZ0P], lt[L_DFZ]
    gx = gamma * p[P.LGAX]
    gy = gamma * p[P.LGAY]
    gz = gamma * p[P.LGAZ]

    mf6 = _mf6(p)
    dpi = _dpi(p)
    px_mu, py_mu = _mu_pressure(p, dpi)
    # the vertical shifts' friction scaling: LMU* in MF 5.2, LMU' in MF 6 (equal at mu_scale = 1)
    lmux_v = _mu_prime(lmux) if mf6 else lmux
    lmuy_v = _mu_prime(lmuy) if mf6 else lmuy

    # --- pure longitudinal slip (4.E9-4.E18) ---
    cx = p[P.PCX1] * p[P.LCX]
    mux = (p[P.PDX1] + p[P.PDX2] * dfz) * (1.0 - p[P.PDX3] * gx * gx) * lmux
    if mf6:
        mux *= px_mu
    dx = mux * fz
    kxk = lt[L_KXK]
    bx = kxk / (cx * dx + _EPS * _sign1(dx))
    shx = (p[P.PHX1] + p[P.PHX2] * dfz) * p[P.LHX]
    svx = fz * (p[P.PVX1] + p[P.PVX2] * dfz) * p[P.LVX] * lmux_v
    kx = kappa + shx
    ex = min((p[P.PEX1] + p[P.PEX2] * dfz + p[P.PEX3] * dfz * dfz)
             * (1.0 - p[P.PEX4] * _sign(kx)) * p[P.LEX], 1.0)
    fx0 = _magic(bx, cx, dx, ex, kx) + svx

    # --- pure lateral slip (4.E19-4.E30; MF 5.2 or MF 6 camber terms) ---
    cy = p[P.PCY1] * p[P.LCY]
    muy = (p[P.PDY1] + p[P.PDY2] * dfz) * (1.0 - p[P.PDY3] * gy * gy) * lmuy
    if mf6:
        muy *= py_mu
    dy = muy * fz
    # MF 5.2's sin factor does not depend on the camber: the load's (MF 6's does)
    kya = _kya(p, fz, fz0p, gy) if mf6 else _kya_s(p, fz0p, gy, lt[L_KYSIN])
    by = kya / (cy * dy + _EPS * _sign1(dy))
    if mf6:
        svyg = fz * (p[P.PVY3] + p[P.PVY4] * dfz) * gy * p[P.LKYC] * lmuy_v
        kyg0 = fz * (p[P.PKY6] + p[P.PKY7] * dfz) * (1.0 + p[P.PPY5] * dpi) * p[P.LKYC]
        shy = (p[P.PHY1] + p[P.PHY2] * dfz) * p[P.LHY] + (kyg0 * gy - svyg) / (kya + _EPS * _sign1(kya))
        svy = fz * (p[P.PVY1] + p[P.PVY2] * dfz) * p[P.LVY] * lmuy_v + svyg
        ay = alpha + shy
        ey = min((p[P.PEY1] + p[P.PEY2] * dfz)
                 * (1.0 + p[P.PEY5] * gy * gy - (p[P.PEY3] + p[P.PEY4] * gy) * _sign1(ay)) * p[P.LEY], 1.0)
    else:
        shy = (p[P.PHY1] + p[P.PHY2] * dfz) * p[P.LHY] + p[P.PHY3] * gy
        svy = fz * ((p[P.PVY1] + p[P.PVY2] * dfz) * p[P.LVY] + (p[P.PVY3] + p[P.PVY4] * dfz) * gy) * lmuy
        ay = alpha + shy
        ey = min((p[P.PEY1] + p[P.PEY2] * dfz) * (1.0 - (p[P.PEY3] + p[P.PEY4] * gy) * _sign1(ay))
                 * p[P.LEY], 1.0)
    fy0 = _magic(by, cy, dy, ey, ay) + svy

    # --- combined slip: Fx = Gxa Fx0 (4.E50-4.E57) ---
    cxa = p[P.RCX1]
    exa = min(p[P.REX1] + p[P.REX2] * dfz, 1.0)
    shxa = p[P.RHX1]
    rbx1 = p[P.RBX1] + p[P.RBX3] * gx * gx if mf6 else p[P.RBX1]
    bxa = rbx1 * _cos_atan(p[P.RBX2] * kappa) * p[P.LXAL]
    a_s = alpha + shxa
    gxa0 = math.cos(cxa * math.atan(bxa * shxa - exa * (bxa * shxa - math.atan(bxa * shxa))))
    gxa = math.cos(cxa * math.atan(bxa * a_s - exa * (bxa * a_s - math.atan(bxa * a_s)))) / gxa0
    fx = gxa * fx0

    # --- combined slip: Fy = Gyk Fy0 + SVyk (4.E58-4.E67) ---
    dvyk = (muy * fz * (p[P.RVY1] + p[P.RVY2] * dfz + p[P.RVY3] * gamma)
            * _cos_atan(p[P.RVY4] * alpha))
    x = p[P.RVY6] * kappa
    # sin(2 atan x) = 2 x / (1 + x^2) exactly in arithmetic (within round-off in floating point,
    # `tests/test_tire.py`); RVY5 = 2 is common (TNO's and MFeval's files), and it spares two libm calls
    sk = 2.0 * x / (1.0 + x * x) if p[P.RVY5] == 2.0 else math.sin(p[P.RVY5] * math.atan(x))
    svyk = dvyk * sk * p[P.LVYKA]
    shyk = p[P.RHY1] + p[P.RHY2] * dfz
    eyk = min(p[P.REY1] + p[P.REY2] * dfz, 1.0)
    cyk = p[P.RCY1]
    rby1 = p[P.RBY1] + p[P.RBY4] * gy * gy if mf6 else p[P.RBY1]
    byk = rby1 * _cos_atan(p[P.RBY2] * (alpha - p[P.RBY3])) * p[P.LYKA]
    k_s = kappa + shyk
    gyk0 = math.cos(cyk * math.atan(byk * shyk - eyk * (byk * shyk - math.atan(byk * shyk))))
    gyk = math.cos(cyk * math.atan(byk * k_s - eyk * (byk * k_s - math.atan(byk * k_s)))) / gyk0
    fy = gyk * fy0 + svyk

    # --- aligning moment (4.E31-4.E49, 4.E71-4.E78; MF 5.2 Mz' = -t (Fy - SVyk)) ---
    lmuy_d = max(lmuy, _TINY)
    sht = p[P.QHZ1] + p[P.QHZ2] * dfz + (p[P.QHZ3] + p[P.QHZ4] * dfz) * gz
    kya_p = kya + _EPS * _sign1(kya)
    shf = shy + svy / kya_p
    a_r = alpha + shf
    a_t = alpha + sht
    # Fz R0 / Fz0 (not Fz0'): MFeval's Dt uses Fz0' and multiplies t by LFZO, the same thing
    if mf6:
        # QDZ3 on the signed camber, as in TNO's solver and MFeval (Besselink et al. 2010, A60), not
        # on |gamma| as in Pacejka (2012) 4.E43: tests/test_tire_mf6.py's MFeval reference tells them apart
        dt = (fz * (r0 / fz0) * (p[P.QDZ1] + p[P.QDZ2] * dfz) * (1.0 - p[P.PPZ1] * dpi)
              * (1.0 + p[P.QDZ3] * gz + p[P.QDZ4] * gz * gz) * p[P.LTR])
    else:
        dt = (fz * (r0 / fz0) * (p[P.QDZ1] + p[P.QDZ2] * dfz)
              * (1.0 + p[P.QDZ3] * gz + p[P.QDZ4] * gz * gz) * p[P.LTR])
    bt = ((p[P.QBZ1] + p[P.QBZ2] * dfz + p[P.QBZ3] * dfz * dfz)
          * (1.0 + p[P.QBZ4] * gz + p[P.QBZ5] * abs(gz)) * p[P.LKY] / lmuy_d)
    ct = p[P.QCZ1]
    et = min((p[P.QEZ1] + p[P.QEZ2] * dfz + p[P.QEZ3] * dfz * dfz)
             * (1.0 + (p[P.QEZ4] + p[P.QEZ5] * gz) * (2.0 / math.pi) * math.atan(bt * ct * a_t)), 1.0)
    br = p[P.QBZ9] * p[P.LKY] / lmuy_d + p[P.QBZ10] * by * cy
    # cos(alpha') = V_cx / V_c for forward rolling
    cos_a = _cos_atan(tan_alpha) if (tan_alpha == tan_alpha and alpha == alpha_in) else math.cos(alpha)
    if mf6:
        dr = (fz * r0 * ((p[P.QDZ6] + p[P.QDZ7] * dfz) * p[P.LRES]
                         + ((p[P.QDZ8] + p[P.QDZ9] * dfz) * (1.0 + p[P.PPZ2] * dpi)
                            + (p[P.QDZ10] + p[P.QDZ11] * dfz) * abs(gz)) * gz * p[P.LKZC])
              * lmuy * cos_a)
    else:
        dr = (fz * r0 * ((p[P.QDZ6] + p[P.QDZ7] * dfz) * p[P.LRES] + (p[P.QDZ8] + p[P.QDZ9] * dfz) * gz)
              * lmuy * cos_a)
    k2 = (kxk / kya_p * kappa) ** 2
    tan_t = math.tan(a_t)
    tan_r = math.tan(a_r)
    a_t_eq = math.atan(math.sqrt(tan_t * tan_t + k2)) * _sign(a_t)
    a_r_eq = math.atan(math.sqrt(tan_r * tan_r + k2)) * _sign(a_r)
    t = dt * math.cos(ct * math.atan(bt * a_t_eq - et * (bt * a_t_eq - math.atan(bt * a_t_eq)))) * cos_a
    mzr = dr * _cos_atan(br * a_r_eq)
    s = r0 * (p[P.SSZ1] + p[P.SSZ2] * (fy / fz0) + (p[P.SSZ3] + p[P.SSZ4] * dfz) * gz) * p[P.LS]
    if mf6:
        # Mz' = -t Fy' with Fy' = Gyk Fy0 at zero camber (MF 6: camber acts on Mz through Mzr)
        dy0 = (p[P.PDY1] + p[P.PDY2] * dfz) * lmuy * py_mu * fz
        by0 = _kya_s(p, fz0p, 0.0, lt[L_KYSIN]) / (cy * dy0 + _EPS * _sign1(dy0))
        ay0 = alpha + (p[P.PHY1] + p[P.PHY2] * dfz) * p[P.LHY]
        ey0 = min((p[P.PEY1] + p[P.PEY2] * dfz) * (1.0 - p[P.PEY3] * _sign1(ay0)) * p[P.LEY], 1.0)
        fy0_g0 = _magic(by0, cy, dy0, ey0, ay0) + fz * (p[P.PVY1] + p[P.PVY2] * dfz) * p[P.LVY] * lmuy_v
        mz = -t * gyk * fy0_g0 + mzr + s * fx
    else:
        mz = -t * (fy - svyk) + mzr + s * fx
    return fx, fy, mz


@njit(cache=True, error_model="numpy")
def mf52_forces_on(p, side, fz, kappa, alpha, gamma, mu_scale):
    """`mf52_forces` of the tire mounted on a corner of `side` (LEFT = +1, RIGHT = -1; 0: as fitted).

    A tire on the side opposite its file's TYRESIDE is mirrored about its x-z plane, as MFeval
    and MF-Tyre do: evaluated at (-alpha, -gamma), with Fy and Mz negated (Fx unchanged). The
    mirror image of a lateral slip or camber is its negative in the tire's own ISO-W axes, so a
    mirrored pair gives exactly opposite Fy and Mz (bit for bit: negation is exact, as long as
    the two call sites compile alike under `mf52_forces_at`'s fastmath contraction, which
    `tests/test_tire.py` checks here; the car's mirror symmetry is tested to round-off) for
    mirrored motions, and the file's conicity and ply-steer offsets cancel across the axle.
    """
    if side * p[SIDE] < 0.0:
        fx, fy, mz = mf52_forces(p, fz, kappa, -alpha, -gamma, mu_scale)
        return fx, -fy, -mz
    return mf52_forces(p, fz, kappa, alpha, gamma, mu_scale)


@njit(cache=True, error_model="numpy")
def mf52_forces_on_at(p, side, lt, kappa, alpha, gamma, mu_scale, tan_alpha):
    """`mf52_forces_on` at the load of ``lt`` (`load_terms` of a load Fz > 0), with
    `mf52_forces_at`'s ``tan_alpha`` (NaN: `mf52_forces_on`'s arithmetic)."""
    if side * p[SIDE] < 0.0:
        fx, fy, mz = mf52_forces_at(p, lt, kappa, -alpha, -gamma, mu_scale, -tan_alpha)
        return fx, -fy, -mz
    return mf52_forces_at(p, lt, kappa, alpha, gamma, mu_scale, tan_alpha)


@njit(cache=True, error_model="numpy")
def rolling_resistance_moment(p, fz, fx, vcx):
    """Rolling resistance moment My of MF 5.2, N m, ISO-W (negative: it opposes forward rolling).

    My = -R0 Fz LMY (QSY1 + QSY2 Fx/Fz0 + QSY3 |V_cx/V_ref| + QSY4 (V_cx/V_ref)^4), V_ref =
    LONGVL, Fz not clipped (the MF-Tyre 5.2 equation manual, as MFeval evaluates FITTYP 6/21;
    QSY5-8 are MF 6.x terms). The caller fades it out near standstill and reverses it for a wheel
    rolling backwards (`vsvd_mj.wheel`). A file without QSY* takes MFeval's defaults
    (QSY1 = 0.01, QSY3 = 4e-4, QSY4 = 4e-5: about 1.07 % of Fz R0 at 80 km/h)."""
    if fz <= 0.0:
        return 0.0
    v = vcx / p[P.LONGVL]
    fz0 = p[P.FNOMIN]
    if _mf6(p):  # MF 6.x (4.E70): Fz0 (Fz/Fz0)^QSY7 (p/p0)^QSY8 in place of Fz (`MF6_NOTE`)
        load = fz0 * (fz / fz0) ** p[P.QSY7] * (p[P.INFLPRES] / p[P.NOMPRES]) ** p[P.QSY8]
    else:
        load = fz
    return -p[P.UNLOADED_RADIUS] * load * p[P.LMY] * (
        p[P.QSY1] + p[P.QSY2] * fx / fz0 + p[P.QSY3] * abs(v) + p[P.QSY4] * v * v * v * v)


@njit(cache=True, error_model="numpy")
def cornering_stiffness(p, fz):
    """Kya = dFy/dalpha at alpha = -SHy, kappa = gamma = 0, N/rad, with the file's sign
    (negative for PKY1 < 0): PKY1 Fz0' sin(PKY4 atan(Fz / (PKY2 Fz0'))) LKY, Fz0' = FNOMIN LFZO."""
    if fz <= 0.0:
        return 0.0
    fz = min(fz, p[P.FZMAX])
    fz0p, _ = _load(p, fz)
    return _kya(p, fz, fz0p, 0.0)


@njit(cache=True, error_model="numpy")
def cornering_stiffness_at(p, lt):
    """`cornering_stiffness` at the load of ``lt`` (`load_terms`), bit for bit."""
    return _kya_s(p, lt[L_FZ0P], 0.0, lt[L_KYSIN])


@njit(cache=True, error_model="numpy")
def longitudinal_stiffness_at(lt):
    """`longitudinal_stiffness` at the load of ``lt`` (`load_terms`), bit for bit."""
    return lt[L_KXK]


@njit(cache=True, error_model="numpy")
def longitudinal_stiffness(p, fz):
    """Kxk = dFx/dkappa at kappa = -SHx, alpha = 0, N: Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz) LKX."""
    if fz <= 0.0:
        return 0.0
    fz = min(fz, p[P.FZMAX])
    _, dfz = _load(p, fz)
    return _kxk(p, fz, dfz)


@njit(cache=True, error_model="numpy")
def relaxation_lengths(p, fz):
    """(sigma_kappa, sigma_alpha), m, at zero camber.

    MF 5.2 (MF-Tyre 5.2 manual, as MFeval):
        sigma_kappa = (PTX1 + PTX2 dfz) exp(-PTX3 dfz) R0 (Fz / Fz0) LSGKP
        sigma_alpha = PTY1 sin(2 atan(Fz / (PTY2 Fz0'))) R0 LFZO LSGAL
    A file without them (PTX1 = 0, resp. PTY1 = 0, the readTIR default, would give a zero
    length) falls back on the carcass-stiffness relation of MF 6.1 (Besselink et al. 2010, eq. 19):
        sigma_kappa = |Kxk| / Cx LSGKP,  Cx = LONGITUDINAL_STIFFNESS (1 + PCFX1 dfz + PCFX2 dfz^2)
        sigma_alpha = |Kya| / Cy LSGAL,  Cy = LATERAL_STIFFNESS (1 + PCFY1 dfz + PCFY2 dfz^2)
    (a tread element relaxes over the length where the carcass and slip stiffnesses balance).
    Both tend to 0 with Fz: the caller floors them.
    """
    if fz <= 0.0:
        return 0.0, 0.0
    return relaxation_lengths_at(p, load_terms(p, fz))


@njit(cache=True, error_model="numpy")
def relaxation_lengths_at(p, lt):
    """`relaxation_lengths` at the load of ``lt`` (`load_terms` of a load Fz > 0), bit for bit."""
    fz, fz0p, dfz = lt[L_FZ], lt[L_FZ0P], lt[L_DFZ]
    r0 = p[P.UNLOADED_RADIUS]
    if p[P.PTX1] != 0.0:
        s_k = ((p[P.PTX1] + p[P.PTX2] * dfz) * math.exp(-p[P.PTX3] * dfz) * r0 * (fz / p[P.FNOMIN])
               * p[P.LSGKP])
    else:
        c_x = p[P.LONGITUDINAL_STIFFNESS] * (1.0 + p[P.PCFX1] * dfz + p[P.PCFX2] * dfz * dfz)
        if _mf6(p):
            c_x *= 1.0 + p[P.PCFX3] * _dpi(p)
        s_k = abs(lt[L_KXK]) / max(c_x, _TINY) * p[P.LSGKP]
    if p[P.PTY1] != 0.0:
        s_a = (p[P.PTY1] * math.sin(2.0 * math.atan(fz / (p[P.PTY2] * fz0p))) * r0 * p[P.LFZO]
               * p[P.LSGAL])
    else:
        c_y = p[P.LATERAL_STIFFNESS] * (1.0 + p[P.PCFY1] * dfz + p[P.PCFY2] * dfz * dfz)
        if _mf6(p):
            c_y *= 1.0 + p[P.PCFY3] * _dpi(p)
        s_a = abs(_kya_s(p, fz0p, 0.0, lt[L_KYSIN])) / max(c_y, _TINY) * p[P.LSGAL]
    return s_k, s_a


@njit(cache=True, error_model="numpy")
def rolling_radius(p, fz, omega):
    """Effective rolling radius R_e, m (MF 5.2 / MFeval):

        R_e = R_Omega - (Fz0 / Cz) (DREFF atan(BREFF Fz / Fz0) + FREFF Fz / Fz0),
        R_Omega = R0 (Q_RE0 + Q_V1 (Omega R0 / LONGVL)^2),

    Cz = VERTICAL_STIFFNESS, Fz0 = FNOMIN, Fz >= 0 (not clipped to FZMAX); Q_RE0 = 1, Q_V1 = 0
    (the defaults) give MF 5.2's R_Omega = R0."""
    fz = max(fz, 0.0)
    r0 = p[P.UNLOADED_RADIUS]
    fz0 = p[P.FNOMIN]
    v = omega * r0 / p[P.LONGVL]
    r_omega = r0 * (p[P.Q_RE0] + p[P.Q_V1] * v * v)
    return r_omega - (fz0 / vertical_stiffness(p)) * (
        p[P.DREFF] * math.atan(p[P.BREFF] * fz / fz0) + p[P.FREFF] * fz / fz0)


@njit(cache=True, error_model="numpy")
def vertical_stiffness(p):
    """Radial stiffness Cz, N/m: VERTICAL_STIFFNESS, times (1 + PFZ1 dpi) for MF 6.x."""
    if _mf6(p):
        return p[P.VERTICAL_STIFFNESS] * (1.0 + p[P.PFZ1] * _dpi(p))
    return p[P.VERTICAL_STIFFNESS]


@njit(cache=True, error_model="numpy")
def peak_mu(p, fz, mu_scale):
    """(|Dx| / Fz, |Dy| / Fz) at zero camber: the peak friction coefficients of pure slip."""
    fz = min(max(fz, 0.0), p[P.FZMAX])
    _, dfz = _load(p, fz)
    mu = max(mu_scale, 0.0)
    mux = abs((p[P.PDX1] + p[P.PDX2] * dfz) * p[P.LMUX] * mu)
    muy = abs((p[P.PDY1] + p[P.PDY2] * dfz) * p[P.LMUY] * mu)
    if _mf6(p):
        px_mu, py_mu = _mu_pressure(p, _dpi(p))
        mux *= abs(px_mu)
        muy *= abs(py_mu)
    return mux, muy


# --- loops behind MagicFormula's array methods: the same kernels, element by element ---

@njit(cache=True, error_model="numpy")
def forces_loop(p, side, fz, kappa, alpha, gamma, mu_scale, fx, fy, mz):
    """fx[i], fy[i], mz[i] = mf52_forces_on(p, side, fz[i], ...) over 1-d arrays of equal length."""
    for i in range(fz.size):
        fx[i], fy[i], mz[i] = mf52_forces_on(p, side, fz[i], kappa[i], alpha[i], gamma[i], mu_scale[i])


STIFF_KY, STIFF_KX, SIGMA_K, SIGMA_A, MU_X, MU_Y = range(6)
"""What `load_loop` computes."""


@njit(cache=True, error_model="numpy")
def load_loop(p, fz, mu_scale, which, out):
    """out[i] = one load-dependent quantity (`which`, see STIFF_KY...) at fz[i]."""
    for i in range(fz.size):
        if which == STIFF_KY:
            out[i] = cornering_stiffness(p, fz[i])
        elif which == STIFF_KX:
            out[i] = longitudinal_stiffness(p, fz[i])
        elif which == SIGMA_K:
            out[i] = relaxation_lengths(p, fz[i])[0]
        elif which == SIGMA_A:
            out[i] = relaxation_lengths(p, fz[i])[1]
        elif which == MU_X:
            out[i] = peak_mu(p, fz[i], mu_scale[i])[0]
        else:
            out[i] = peak_mu(p, fz[i], mu_scale[i])[1]


@njit(cache=True, error_model="numpy")
def rolling_radius_loop(p, fz, omega, out):
    for i in range(fz.size):
        out[i] = rolling_radius(p, fz[i], omega[i])
