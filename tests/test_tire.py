"""Magic Formula 5.2 physics on the shared truck-tire file and the project's default tire.

Tolerances are stated where they are used; the laws are Pacejka's (peak = D, slope at the
shifted origin = B C D = K, combined slip never above pure slip, odd symmetry without the
asymmetry coefficients) plus the ISO-W sign convention and an independent numpy transcription.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from vsvd_mj.tire import (
    LEFT,
    PARAM_NAMES,
    RIGHT,
    SIDE,
    MagicFormula,
    P,
    cornering_stiffness,
    longitudinal_stiffness,
    mf52_forces,
    param_index,
    peak_mu,
    read_tir,
    relaxation_lengths,
    rolling_radius,
)

ROOT = Path(__file__).resolve().parents[1]
SHARED_TIR = Path(__file__).parent / "data" / "MagicFormula52_Parameters.tir"  # its source: tests/data/README.md
DEFAULT_TIR = ROOT / "assets" / "tires" / "tno_205_60R15_mf52.tir"

TIRES = {"shared": MagicFormula.from_tir(SHARED_TIR), "default": MagicFormula.from_tir(DEFAULT_TIR)}
NAMES = list(TIRES)
LOAD_FRACTIONS = (0.4, 0.7, 1.0, 1.4)


def dfz_of(c, fz):
    fz0p = c["FNOMIN"] * c["LFZO"]
    return (fz - fz0p) / fz0p


# --- independent numpy transcription of the MF 5.2 equations (pure and combined slip, Mz) ---

def _mf(b, c, d, e, x):
    return d * np.sin(c * np.arctan(b * x - e * (b * x - np.arctan(b * x))))


def ref_mf52(c, fz, kappa, alpha, gamma=0.0):
    """Fx0, Fy0, Fx, Fy, Mz, written out again from the equations (no clipping of inputs)."""
    fz0 = c["FNOMIN"]
    fz0p = fz0 * c["LFZO"]
    dfz = (fz - fz0p) / fz0p
    r0 = c["UNLOADED_RADIUS"]
    gx, gy, gz = gamma * c["LGAX"], gamma * c["LGAY"], gamma * c["LGAZ"]
    # pure longitudinal
    cx = c["PCX1"] * c["LCX"]
    dx = (c["PDX1"] + c["PDX2"] * dfz) * (1 - c["PDX3"] * gx**2) * c["LMUX"] * fz
    kx = fz * (c["PKX1"] + c["PKX2"] * dfz) * np.exp(c["PKX3"] * dfz) * c["LKX"]
    xk = kappa + (c["PHX1"] + c["PHX2"] * dfz) * c["LHX"]
    ex = np.minimum((c["PEX1"] + c["PEX2"] * dfz + c["PEX3"] * dfz**2) * (1 - c["PEX4"] * np.sign(xk))
                    * c["LEX"], 1.0)
    fx0 = _mf(kx / (cx * dx), cx, dx, ex, xk) + fz * (c["PVX1"] + c["PVX2"] * dfz) * c["LVX"] * c["LMUX"]
    # pure lateral
    cy = c["PCY1"] * c["LCY"]
    mu_y = (c["PDY1"] + c["PDY2"] * dfz) * (1 - c["PDY3"] * gy**2) * c["LMUY"]
    dy = mu_y * fz
    ky = (c["PKY1"] * fz0p * np.sin(c["PKY4"] * np.arctan(fz / (c["PKY2"] * fz0p)))
          * (1 - c["PKY3"] * abs(gy)) * c["LKY"])
    by = ky / (cy * dy)
    shy = (c["PHY1"] + c["PHY2"] * dfz) * c["LHY"] + c["PHY3"] * gy
    svy = fz * ((c["PVY1"] + c["PVY2"] * dfz) * c["LVY"] + (c["PVY3"] + c["PVY4"] * dfz) * gy) * c["LMUY"]
    xa = alpha + shy
    ey = np.minimum((c["PEY1"] + c["PEY2"] * dfz) * (1 - (c["PEY3"] + c["PEY4"] * gy) * np.where(xa < 0, -1, 1))
                    * c["LEY"], 1.0)
    fy0 = _mf(by, cy, dy, ey, xa) + svy

    # combined slip: weighting functions G = cos(C atan(B x - E (B x - atan(B x)))) / G(shift)
    def weight(b, cc, e, shift, x):
        def g(v):
            return np.cos(cc * np.arctan(b * v - e * (b * v - np.arctan(b * v))))
        return g(x) / g(shift)

    bxa = c["RBX1"] * np.cos(np.arctan(c["RBX2"] * kappa)) * c["LXAL"]
    exa = np.minimum(c["REX1"] + c["REX2"] * dfz, 1.0)
    fx = weight(bxa, c["RCX1"], exa, c["RHX1"], alpha + c["RHX1"]) * fx0
    byk = c["RBY1"] * np.cos(np.arctan(c["RBY2"] * (alpha - c["RBY3"]))) * c["LYKA"]
    eyk = np.minimum(c["REY1"] + c["REY2"] * dfz, 1.0)
    shyk = c["RHY1"] + c["RHY2"] * dfz
    svyk = (mu_y * fz * (c["RVY1"] + c["RVY2"] * dfz + c["RVY3"] * gamma) * np.cos(np.arctan(c["RVY4"] * alpha))
            * np.sin(c["RVY5"] * np.arctan(c["RVY6"] * kappa)) * c["LVYKA"])
    fy = weight(byk, c["RCY1"], eyk, shyk, kappa + shyk) * fy0 + svyk

    # aligning moment, MF 5.2: Mz = -t (Fy - SVyk) + Mzr + s Fx
    alpha_t = alpha + c["QHZ1"] + c["QHZ2"] * dfz + (c["QHZ3"] + c["QHZ4"] * dfz) * gz
    alpha_r = alpha + shy + svy / ky
    bt = ((c["QBZ1"] + c["QBZ2"] * dfz + c["QBZ3"] * dfz**2) * (1 + c["QBZ4"] * gz + c["QBZ5"] * abs(gz))
          * c["LKY"] / c["LMUY"])
    ct = c["QCZ1"]
    dt = fz * r0 / fz0 * (c["QDZ1"] + c["QDZ2"] * dfz) * (1 + c["QDZ3"] * gz + c["QDZ4"] * gz**2) * c["LTR"]
    et = np.minimum((c["QEZ1"] + c["QEZ2"] * dfz + c["QEZ3"] * dfz**2)
                    * (1 + (c["QEZ4"] + c["QEZ5"] * gz) * 2 / np.pi * np.arctan(bt * ct * alpha_t)), 1.0)
    br = c["QBZ9"] * c["LKY"] / c["LMUY"] + c["QBZ10"] * by * cy
    dr = (fz * r0 * ((c["QDZ6"] + c["QDZ7"] * dfz) * c["LRES"] + (c["QDZ8"] + c["QDZ9"] * dfz) * gz)
          * c["LMUY"] * np.cos(alpha))
    k2 = (kx / ky * kappa) ** 2
    at_eq = np.arctan(np.sqrt(np.tan(alpha_t) ** 2 + k2)) * np.sign(alpha_t)
    ar_eq = np.arctan(np.sqrt(np.tan(alpha_r) ** 2 + k2)) * np.sign(alpha_r)
    t = dt * np.cos(ct * np.arctan(bt * at_eq - et * (bt * at_eq - np.arctan(bt * at_eq)))) * np.cos(alpha)
    mzr = dr * np.cos(np.arctan(br * ar_eq))
    s = r0 * (c["SSZ1"] + c["SSZ2"] * fy / fz0 + (c["SSZ3"] + c["SSZ4"] * dfz) * gz) * c["LS"]
    return dict(fx0=fx0, fy0=fy0, fx=fx, fy=fy, mz=-t * (fy - svyk) + mzr + s * fx)


def ref_fx0(c, fz, kappa, gamma=0.0):
    return ref_mf52(c, fz, kappa, 0.0, gamma)["fx0"]


def ref_fy0(c, fz, alpha, gamma=0.0):
    return ref_mf52(c, fz, 0.0, alpha, gamma)["fy0"]


def kya_formula(c, fz):
    """The file's cornering stiffness: PKY1 FNOMIN sin(PKY4 atan(Fz/(PKY2 FNOMIN))) LFZO LKY (PKY4 = 2
    in MF 5.2 files)."""
    return (c["PKY1"] * c["FNOMIN"] * math.sin(c["PKY4"] * math.atan(fz / (c["PKY2"] * c["FNOMIN"])))
            * c["LFZO"] * c["LKY"])


def kxk_formula(c, fz):
    dfz = dfz_of(c, fz)
    return fz * (c["PKX1"] + c["PKX2"] * dfz) * math.exp(c["PKX3"] * dfz) * c["LKX"]


def loads(tire):
    return [f * tire.fnomin for f in LOAD_FRACTIONS]


# --- peaks and slopes ---

@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("frac", LOAD_FRACTIONS)
def test_peak_fy_is_dy(name, frac):
    """Half the peak-to-peak Fy(alpha) at kappa = gamma = 0 is |Dy| = |muy| Fz (0.5 %);
    the half-range removes the vertical shift SVy that adds to one peak and takes from the other."""
    tire = TIRES[name]
    c = tire.coefficients
    fz = frac * tire.fnomin
    alpha = np.linspace(-0.8, 0.8, 40001)
    _, fy, _ = tire.forces(fz, 0.0, alpha)
    dy = abs((c["PDY1"] + c["PDY2"] * dfz_of(c, fz)) * c["LMUY"]) * fz
    assert (fy.max() - fy.min()) / 2 == pytest.approx(dy, rel=5e-3)
    assert float(tire.peak_mu_y(fz)) * fz == pytest.approx(dy, rel=1e-12)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("frac", LOAD_FRACTIONS)
def test_peak_fx_is_dx(name, frac):
    tire = TIRES[name]
    c = tire.coefficients
    fz = frac * tire.fnomin
    kappa = np.linspace(-1.0, 1.0, 40001)
    fx, _, _ = tire.forces(fz, kappa, 0.0)
    dx = abs((c["PDX1"] + c["PDX2"] * dfz_of(c, fz)) * c["LMUX"]) * fz
    assert (fx.max() - fx.min()) / 2 == pytest.approx(dx, rel=5e-3)
    assert float(tire.peak_mu_x(fz)) * fz == pytest.approx(dx, rel=1e-12)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("frac", LOAD_FRACTIONS)
def test_lateral_slope_is_kya(name, frac):
    """dFy/dalpha at alpha = -SHy (central difference, h = 1e-5 rad) equals the file's Kya
    within 0.5 %, and `cornering_stiffness` is that formula (1e-12)."""
    tire = TIRES[name]
    c = tire.coefficients
    fz = frac * tire.fnomin
    a0 = -(c["PHY1"] + c["PHY2"] * dfz_of(c, fz)) * c["LHY"]
    h = 1e-5
    _, fy, _ = tire.forces(fz, 0.0, np.array([a0 - h, a0 + h]))
    slope = (fy[1] - fy[0]) / (2 * h)
    k = kya_formula(c, fz)
    assert k < 0  # both files: PKY1 < 0
    assert slope == pytest.approx(k, rel=5e-3)
    assert float(tire.cornering_stiffness(fz)) == pytest.approx(k, rel=1e-12)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("frac", LOAD_FRACTIONS)
def test_longitudinal_slope_is_kxk(name, frac):
    tire = TIRES[name]
    c = tire.coefficients
    fz = frac * tire.fnomin
    k0 = -(c["PHX1"] + c["PHX2"] * dfz_of(c, fz)) * c["LHX"]
    h = 1e-6
    fx, _, _ = tire.forces(fz, np.array([k0 - h, k0 + h]), 0.0)
    slope = (fx[1] - fx[0]) / (2 * h)
    k = kxk_formula(c, fz)
    assert slope == pytest.approx(k, rel=5e-3)
    assert float(tire.longitudinal_stiffness(fz)) == pytest.approx(k, rel=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_mu_scale_scales_peak_not_stiffness(name):
    """mu_scale = 0.3 (ice): the peak falls to 0.3 of the dry one (0.5 %), the slope at the
    origin stays Kya (0.5 %), and mu_scale = 0 leaves no force."""
    tire = TIRES[name]
    fz = tire.fnomin
    alpha = np.linspace(-0.8, 0.8, 40001)
    _, fy1, _ = tire.forces(fz, 0.0, alpha)
    _, fy3, _ = tire.forces(fz, 0.0, alpha, 0.0, 0.3)
    assert np.ptp(fy3) == pytest.approx(0.3 * np.ptp(fy1), rel=5e-3)
    c = tire.coefficients
    a0 = -(c["PHY1"] + c["PHY2"] * dfz_of(c, fz)) * c["LHY"]
    _, fy, _ = tire.forces(fz, 0.0, np.array([a0 - 1e-6, a0 + 1e-6]), 0.0, 0.3)
    assert (fy[1] - fy[0]) / 2e-6 == pytest.approx(kya_formula(c, fz), rel=5e-3)
    fx, fy, mz = tire.forces(fz, 0.1, 0.1, 0.0, 0.0)
    assert abs(fx) < 1e-6 and abs(fy) < 1e-6 and abs(mz) < 1e-6


# --- combined slip never above pure slip ---

SLIPS = dict(kappa=st.floats(-1.0, 1.0), alpha=st.floats(-0.5, 0.5), fz=st.floats(500.0, 8000.0))


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(NAMES), **SLIPS)
def test_combined_within_pure_bounds(name, kappa, alpha, fz):
    """With the file as it is: |Fx| <= |Fx0| / Gxa0 (Gxa peaks at 1/Gxa0 where its argument is 0)
    and |Fy| <= |Fy0| / Gyk0 + max |SVyk|, max |SVyk| = |muy Fz (RVY1 + RVY2 dfz)| LVYKA."""
    tire = TIRES[name]
    c = tire.coefficients
    dfz = dfz_of(c, fz)
    fx, fy, _ = tire.forces(fz, kappa, alpha)
    fx0, _, _ = tire.forces(fz, kappa, 0.0)
    _, fy0, _ = tire.forces(fz, 0.0, alpha)
    bxa = c["RBX1"] * math.cos(math.atan(c["RBX2"] * kappa)) * c["LXAL"]
    exa = min(c["REX1"] + c["REX2"] * dfz, 1.0)
    s = bxa * c["RHX1"]
    gxa0 = math.cos(c["RCX1"] * math.atan(s - exa * (s - math.atan(s))))
    byk = c["RBY1"] * math.cos(math.atan(c["RBY2"] * (alpha - c["RBY3"]))) * c["LYKA"]
    eyk = min(c["REY1"] + c["REY2"] * dfz, 1.0)
    s = byk * (c["RHY1"] + c["RHY2"] * dfz)
    gyk0 = math.cos(c["RCY1"] * math.atan(s - eyk * (s - math.atan(s))))
    svyk_max = abs(float(tire.peak_mu_y(fz)) * fz * (c["RVY1"] + c["RVY2"] * dfz)) * c["LVYKA"]
    assert abs(fx) <= abs(fx0) / gxa0 * (1 + 1e-12) + 1e-9
    assert abs(fy) <= abs(fy0) / gyk0 * (1 + 1e-12) + svyk_max + 1e-9


SHIFTS = ("RHX1", "RHY1", "RHY2", "RVY1", "RVY2", "RVY3")
SHIFT_FREE = {name: MagicFormula(coefficients={**t.coefficients, **dict.fromkeys(SHIFTS, 0.0)},
                                 source=f"{t.source} without combined-slip shifts")
              for name, t in TIRES.items()}


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(NAMES), **SLIPS)
def test_combined_never_exceeds_pure(name, kappa, alpha, fz):
    """Without the weighting functions' shifts (RHX1, RHY*) and the kappa-induced side force
    (RVY1-3), |Fx(kappa, alpha)| <= |Fx0(kappa)| and |Fy(kappa, alpha)| <= |Fy0(alpha)|."""
    tire = SHIFT_FREE[name]
    fx, fy, _ = tire.forces(fz, kappa, alpha)
    fx0, _, _ = tire.forces(fz, kappa, 0.0)
    _, fy0, _ = tire.forces(fz, 0.0, alpha)
    assert abs(fx) <= abs(fx0) * (1 + 1e-12) + 1e-9
    assert abs(fy) <= abs(fy0) * (1 + 1e-12) + 1e-9


# --- symmetry ---

# Every coefficient that makes a curve lopsided: shifts (PH*, PV*, QHZ*, RH*, RVY*), the
# sign-dependent curvatures (PEX4, PEY3, QEZ4), the residual torque at zero slip (QDZ6, QDZ7:
# Mzr is even in alpha), the Fx moment arm at zero Fy (SSZ1) and the offset of Byk (RBY3).
ASYMMETRY = ("PHX1", "PHX2", "PVX1", "PVX2", "PEX4", "PHY1", "PHY2", "PHY3", "PVY1", "PVY2", "PEY3",
             "QHZ1", "QHZ2", "QEZ4", "QDZ6", "QDZ7", "SSZ1", "RHX1", "RHY1", "RHY2", "RVY1", "RVY2",
             "RVY3", "RBY3")


@pytest.mark.parametrize("name", NAMES)
def test_symmetric_without_asymmetry_coefficients(name):
    t = TIRES[name]
    sym = MagicFormula(coefficients={**t.coefficients, **dict.fromkeys(ASYMMETRY, 0.0)}, source="symmetric")
    fz = np.array([0.5, 1.0, 1.5])[:, None] * t.fnomin
    s = np.linspace(0.0, 0.5, 51)[None, :]
    tol = dict(rtol=1e-12, atol=1e-9)
    fx_p, _, _ = sym.forces(fz, s, 0.0)
    fx_m, _, _ = sym.forces(fz, -s, 0.0)
    np.testing.assert_allclose(fx_m, -fx_p, **tol)
    for kappa in (0.0, 0.05, -0.2):
        fx_p, fy_p, mz_p = sym.forces(fz, kappa, s)
        fx_m, fy_m, mz_m = sym.forces(fz, kappa, -s)
        np.testing.assert_allclose(fy_m, -fy_p, **tol)
        np.testing.assert_allclose(mz_m, -mz_p, **tol)
        np.testing.assert_allclose(fx_m, fx_p, **tol)
    # and the original file is not symmetric, so the test above has something to remove
    _, fy_p, mz_p = t.forces(t.fnomin, 0.0, 0.02)
    _, fy_m, mz_m = t.forces(t.fnomin, 0.0, -0.02)
    assert abs(fy_p + fy_m) > 1.0 and abs(mz_p + mz_m) > 0.01


# --- signs, zero load, clipping ---

def slips_from_velocities(vcx, vcy, omega, re):
    """The docstring's definitions: kappa = -V_sx/|V_cx|, V_sx = V_cx - Omega R_e;
    tan(alpha) = V_cy/|V_cx|."""
    return -(vcx - omega * re) / abs(vcx), math.atan(vcy / abs(vcx))


@pytest.mark.parametrize("name", NAMES)
def test_iso_w_signs(name):
    """A wheel sliding to its left (V_cy > 0) is pushed to its right (Fy < 0) and turned toward
    its velocity (Mz > 0); a driven wheel (Omega R_e > V_cx) is pushed forward (Fx > 0)."""
    tire = TIRES[name]
    fz = tire.fnomin
    re = float(tire.rolling_radius(fz, 20.0 / tire.unloaded_radius))
    kappa, alpha = slips_from_velocities(20.0, 1.0, 20.0 / re, re)
    assert kappa == pytest.approx(0.0, abs=1e-12) and alpha > 0
    _, fy, mz = tire.forces(fz, kappa, alpha)
    assert fy < -0.5 * abs(float(tire.cornering_stiffness(fz))) * alpha
    assert mz > 0
    kappa, alpha = slips_from_velocities(20.0, 0.0, 1.05 * 20.0 / re, re)
    assert kappa == pytest.approx(0.05)
    fx, _, _ = tire.forces(fz, kappa, alpha)
    assert fx > 0.5 * float(tire.longitudinal_stiffness(fz)) * kappa
    fx, _, _ = tire.forces(fz, -kappa, alpha)
    assert fx < 0


@pytest.mark.parametrize("name", NAMES)
def test_zero_and_negative_load(name):
    tire = TIRES[name]
    for f in (tire.forces(0.0, 0.3, 0.2, 0.05), tire.forces(-500.0, -0.3, -0.2)):
        assert all(float(x) == 0.0 for x in f)
    assert float(tire.cornering_stiffness(0.0)) == 0.0
    assert float(tire.longitudinal_stiffness(-1.0)) == 0.0


@pytest.mark.parametrize("name", NAMES)
def test_inputs_clipped_to_file_ranges(name):
    """Fz above FZMAX acts as FZMAX; kappa, alpha, gamma outside the file's ranges act as the limit."""
    tire = TIRES[name]
    c = tire.coefficients
    at = tire.forces(c["FZMAX"], 0.1, 0.05)
    above = tire.forces(1.5 * c["FZMAX"], 0.1, 0.05)
    assert all(np.array_equal(a, b) for a, b in zip(at, above, strict=True))
    at = tire.forces(tire.fnomin, c["KPUMAX"], c["ALPMIN"], c["CAMMAX"])
    beyond = tire.forces(tire.fnomin, 5.0, -3.0, 1.0)
    assert all(np.array_equal(a, b) for a, b in zip(at, beyond, strict=True))


# --- one formula, two entry points ---

@pytest.mark.parametrize("name", NAMES)
def test_numpy_api_equals_scalar_kernel_bit_for_bit(name):
    tire = TIRES[name]
    rng = np.random.default_rng(7)
    n = 400
    fz = rng.uniform(-200.0, 2.2 * tire.fnomin, n)
    kappa = rng.uniform(-1.2, 1.2, n)
    alpha = rng.uniform(-0.6, 0.6, n)
    gamma = rng.uniform(-0.1, 0.1, n)
    mu = rng.uniform(0.2, 1.2, n)
    fx, fy, mz = tire.forces(fz, kappa, alpha, gamma, mu)
    p = tire.params
    for i in range(n):
        assert mf52_forces(p, fz[i], kappa[i], alpha[i], gamma[i], mu[i]) == (fx[i], fy[i], mz[i])
    assert tire.cornering_stiffness(fz).tolist() == [cornering_stiffness(p, f) for f in fz]
    assert tire.longitudinal_stiffness(fz).tolist() == [longitudinal_stiffness(p, f) for f in fz]
    sk, sa = tire.relaxation_lengths(fz)
    assert list(zip(sk.tolist(), sa.tolist(), strict=True)) == [relaxation_lengths(p, f) for f in fz]
    om = rng.uniform(0.0, 150.0, n)
    assert tire.rolling_radius(fz, om).tolist() == [rolling_radius(p, f, w) for f, w in zip(fz, om, strict=True)]
    assert tire.peak_mu_y(fz, mu).tolist() == [peak_mu(p, f, m)[1] for f, m in zip(fz, mu, strict=True)]


@njit(cache=False)
def _four_corners(p, fz, kappa, alpha, gamma, mu, out):
    """What the vehicle step kernel does: call the kernels from its own compiled code."""
    for k in range(4):
        fx, fy, mz = mf52_forces(p, fz[k], kappa[k], alpha[k], gamma[k], mu)
        s_k, s_a = relaxation_lengths(p, fz[k])
        out[k, 0] = fx
        out[k, 1] = fy
        out[k, 2] = mz
        out[k, 3] = cornering_stiffness(p, fz[k]) + longitudinal_stiffness(p, fz[k])
        out[k, 4] = rolling_radius(p, fz[k], 50.0) + s_k + s_a + peak_mu(p, fz[k], mu)[0]
        out[k, 5] = p[P.FNOMIN]


def test_kernels_callable_from_other_compiled_code():
    tire = TIRES["default"]
    fz = np.array([3000.0, 3500.0, 4200.0, 0.0])
    kappa = np.array([0.02, -0.05, 0.1, 0.1])
    alpha = np.array([0.01, -0.03, 0.05, 0.05])
    gamma = np.zeros(4)
    out = np.empty((4, 6))
    _four_corners(tire.params, fz, kappa, alpha, gamma, 0.9, out)
    fx, fy, mz = tire.forces(fz, kappa, alpha, gamma, 0.9)
    np.testing.assert_array_equal(out[:, 0], fx)
    np.testing.assert_array_equal(out[:, 1], fy)
    np.testing.assert_array_equal(out[:, 2], mz)
    assert np.all(out[:, 5] == 4000.0)


# --- golden: an independent transcription of the equations ---

# every scaling factor away from 1, so that the transcription checks where each one acts
SCALED = {**TIRES["shared"].coefficients, "LFZO": 1.15, "LCX": 1.05, "LMUX": 0.9, "LEX": 0.8, "LKX": 1.1,
          "LHX": 1.3, "LVX": 0.7, "LGAX": 1.2, "LCY": 0.95, "LMUY": 0.85, "LEY": 1.1, "LKY": 0.9, "LHY": 1.4,
          "LVY": 0.6, "LGAY": 1.3, "LTR": 1.2, "LRES": 0.8, "LGAZ": 0.7, "LXAL": 1.1, "LYKA": 0.9,
          "LVYKA": 1.2, "LS": 0.75}
GOLDEN = {**TIRES, "scaled": MagicFormula(coefficients=SCALED, source="shared, scaled")}


@pytest.mark.parametrize("name", list(GOLDEN))
@pytest.mark.parametrize("gamma", [-0.05, 0.0, 0.04])
def test_matches_independent_transcription(name, gamma):
    """Pure Fx0, Fy0, combined Fx, Fy and Mz against the numpy transcription above (to 1e-8 of
    the nominal load, times R0 for Mz; the kernel's eps = 1e-6 in B = K / (C D + eps) and
    K / (Kya + eps) is the only difference)."""
    tire = GOLDEN[name]
    c = tire.coefficients
    fz = np.array([0.3, 1.0, 1.7])[:, None, None] * tire.fnomin
    kappa = np.linspace(-0.6, 0.6, 25)[None, :, None]
    alpha = np.linspace(-0.4, 0.4, 21)[None, None, :]
    fx, fy, mz = tire.forces(fz, kappa, alpha, gamma)
    ref = ref_mf52(c, fz, kappa, alpha, gamma)
    atol = 1e-8 * tire.fnomin
    np.testing.assert_allclose(fx, ref["fx"], rtol=0, atol=atol)
    np.testing.assert_allclose(fy, ref["fy"], rtol=0, atol=atol)
    np.testing.assert_allclose(mz, ref["mz"], rtol=0, atol=atol * tire.unloaded_radius)
    fx0, _, _ = tire.forces(fz, kappa, 0.0, gamma)
    _, fy0, _ = tire.forces(fz, 0.0, alpha, gamma)
    np.testing.assert_allclose(fx0, ref["fx0"], rtol=0, atol=atol)
    np.testing.assert_allclose(fy0, ref["fy0"], rtol=0, atol=atol)


def test_golden_values_default_tire():
    """A few values of the default tire, pinned (they follow from the file and the equations
    above; a change means the physics or the file changed)."""
    tire = TIRES["default"]
    c = tire.coefficients
    assert float(tire.cornering_stiffness(4000.0)) == pytest.approx(
        -15.314 * 4000 * math.sin(1.9896 * math.atan(1 / 1.7044)), rel=1e-12)
    assert float(tire.longitudinal_stiffness(4000.0)) == pytest.approx(21.69 * 4000, rel=1e-12)
    fx, fy, _ = tire.forces(4000.0, 0.0, 0.0)
    # at zero slip: Fx = Dx sin(Cx atan(Bx SHx)) + SVx, Fy likewise with SHy, SVy
    assert float(fx) == pytest.approx(float(ref_fx0(c, 4000.0, 0.0)), rel=1e-9)
    assert float(fy) == pytest.approx(float(ref_fy0(c, 4000.0, 0.0)), rel=1e-9)


# --- aligning moment ---

@pytest.mark.parametrize("name", NAMES)
def test_aligning_moment_pneumatic_trail(name):
    """For small alpha Mz ~ -t0 Fy + Mzr with t0 = Dt cos(Ct atan(Bt SHt...)) ~ Dt: the trail
    Mz / -Fy lies between 0 and 2 Dt; and the aligning moment peaks at a smaller slip angle than
    the side force (the trail shrinks as the contact patch slides)."""
    tire = TIRES[name]
    c = tire.coefficients
    fz = tire.fnomin
    dt = fz * c["UNLOADED_RADIUS"] / c["FNOMIN"] * c["QDZ1"] * c["LTR"]
    a = np.array([0.02, 0.04])
    _, fy_p, mz_p = tire.forces(fz, 0.0, a)
    _, fy_m, mz_m = tire.forces(fz, 0.0, -a)
    trail = (mz_p - mz_m) / -(fy_p - fy_m)
    assert np.all(trail > 0) and np.all(trail < 2 * dt)
    alpha = np.linspace(0.0, 0.6, 6001)
    _, fy, mz = tire.forces(fz, 0.0, alpha)
    assert 0.0 < alpha[np.argmax(mz)] < 0.6 * alpha[np.argmin(fy)]


# --- radius, relaxation ---

@pytest.mark.parametrize("name", NAMES)
def test_rolling_radius(name):
    tire = TIRES[name]
    c = tire.coefficients
    r0 = tire.unloaded_radius
    fz0 = tire.fnomin
    re = float(tire.rolling_radius(fz0, 40.0))
    v = 40.0 * r0 / c["LONGVL"]
    expect = r0 * (c["Q_RE0"] + c["Q_V1"] * v * v) - fz0 / c["VERTICAL_STIFFNESS"] * (
        c["DREFF"] * math.atan(c["BREFF"]) + c["FREFF"])
    assert re == pytest.approx(expect, rel=1e-12)
    # between the loaded radius R0 - Fz/Cz and R0, and falling with load
    assert r0 - fz0 / tire.vertical_stiffness < re < r0 * c["Q_RE0"] * 1.001
    r = tire.rolling_radius(np.linspace(0.0, 2 * fz0, 50), 40.0)
    assert np.all(np.diff(r) < 0)
    assert float(tire.rolling_radius(-10.0, 0.0)) == pytest.approx(r0 * c["Q_RE0"])


def test_relaxation_lengths_mf52_formula():
    tire = TIRES["shared"]
    c = tire.coefficients
    fz = np.array([2000.0, 9416.6, 15000.0])
    dfz = dfz_of(c, fz)
    sk, sa = tire.relaxation_lengths(fz)
    np.testing.assert_allclose(sk, (c["PTX1"] + c["PTX2"] * dfz) * np.exp(-c["PTX3"] * dfz)
                               * c["UNLOADED_RADIUS"] * fz / c["FNOMIN"], rtol=1e-12)
    np.testing.assert_allclose(sa, c["PTY1"] * np.sin(2 * np.arctan(fz / (c["PTY2"] * c["FNOMIN"])))
                               * c["UNLOADED_RADIUS"], rtol=1e-12)


def test_relaxation_lengths_fallback_without_ptx_pty():
    """The default file has no PTX/PTY: sigma = |K| / C with the carcass stiffnesses."""
    tire = TIRES["default"]
    c = tire.coefficients
    assert c["PTX1"] == 0.0 and c["PTY1"] == 0.0
    fz = np.array([1000.0, 4000.0, 8000.0])
    dfz = dfz_of(c, fz)
    sk, sa = tire.relaxation_lengths(fz)
    cx = c["LONGITUDINAL_STIFFNESS"] * (1 + c["PCFX1"] * dfz + c["PCFX2"] * dfz**2)
    cy = c["LATERAL_STIFFNESS"] * (1 + c["PCFY1"] * dfz + c["PCFY2"] * dfz**2)
    np.testing.assert_allclose(sk, np.abs(tire.longitudinal_stiffness(fz)) / cx, rtol=1e-12)
    np.testing.assert_allclose(sa, np.abs(tire.cornering_stiffness(fz)) / cy, rtol=1e-12)
    # a passenger-car tire: a few tenths of a metre at nominal load
    assert 0.1 < sk[1] < 0.5 and 0.1 < sa[1] < 0.6


# --- the object ---

def test_immutable_and_layout():
    tire = TIRES["default"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        tire.source = "x"  # type: ignore[misc]
    with pytest.raises(ValueError):
        tire.params[0] = 1.0
    with pytest.raises(TypeError):
        tire.coefficients["PKY1"] = 0.0  # type: ignore[index]
    assert tire.params.dtype == np.float64 and tire.params.shape == (len(PARAM_NAMES) + 1,)
    assert tire.params[SIDE] == LEFT and tire.side == "left"  # TYRESIDE after the coefficients
    for i, name in enumerate(PARAM_NAMES):
        assert P[name] == i == param_index(name.lower())
        assert tire.params[i] == tire.coefficients[name]
    assert tire.source == str(DEFAULT_TIR)
    assert (tire.unloaded_radius, tire.width, tire.vertical_stiffness, tire.vertical_damping,
            tire.fnomin, tire.vxlow) == (0.3135, 0.205, 209651.5, 50.0, 4000.0, 1.0)


def test_broadcasting():
    tire = TIRES["shared"]
    fx, fy, mz = tire.forces(5000.0, 0.05, 0.02)
    assert fx.shape == fy.shape == mz.shape == ()
    fx, fy, mz = tire.forces(np.array([[3000.0], [6000.0], [9000.0]]), np.linspace(-0.1, 0.1, 4), 0.01)
    assert fx.shape == fy.shape == mz.shape == (3, 4)
    assert tire.cornering_stiffness([1000.0, 2000.0]).shape == (2,)
    assert tire.rolling_radius(np.ones((2, 3)) * 4000.0, 30.0).shape == (2, 3)


def test_default_file_holds_the_required_coefficients():
    """The project's tire carries its combined-slip, aligning, vertical and radius coefficients
    itself (not from defaults); PTX/PTY are absent from its source (see its header)."""
    text = DEFAULT_TIR.read_text()
    keys = {line.partition("=")[0].strip() for line in text.splitlines() if "=" in line and line[0] not in "$!"}
    required = ("RBX1 RBX2 RCX1 REX1 REX2 RHX1 RBY1 RBY2 RBY3 RCY1 REY1 REY2 RHY1 RHY2 RVY1 RVY2 RVY3 RVY4 "
                "RVY5 RVY6 QBZ1 QBZ2 QBZ3 QBZ4 QBZ5 QBZ9 QBZ10 QCZ1 QDZ1 QDZ2 QDZ3 QDZ4 QDZ6 QDZ7 QDZ8 QDZ9 "
                "QEZ1 QEZ2 QEZ3 QEZ4 QEZ5 QHZ1 QHZ2 QHZ3 QHZ4 SSZ1 SSZ2 SSZ3 SSZ4 VERTICAL_STIFFNESS "
                "VERTICAL_DAMPING VXLOW BREFF DREFF FREFF FNOMIN UNLOADED_RADIUS LONGITUDINAL_STIFFNESS "
                "LATERAL_STIFFNESS").split()
    assert not set(required) - keys
    assert "OpenTire/Sandbox" in text and "255038625061c0525af4a2ef779db08f3b5ae3f1" in text
    d = read_tir(DEFAULT_TIR)
    assert 3900 <= d["FNOMIN"] <= 4100 and 0.30 <= d["UNLOADED_RADIUS"] <= 0.32


def test_a_tire_on_the_other_side_is_its_exact_mirror_image():
    """MFeval / MF-Tyre mirroring: on the side opposite its TYRESIDE a tire gives, for the mirror
    image of a slip and camber (-alpha, -gamma), the same Fx and exactly the negated Fy and Mz
    (bit for bit: only signs change), including the zero-slip offsets (conicity, ply-steer),
    which then cancel across an axle. On its own side it is the tire as fitted."""
    tire = TIRES["default"]
    rng = np.random.default_rng(17)
    fz = rng.uniform(500.0, 8000.0, 200)
    kappa = rng.uniform(-0.3, 0.3, 200)
    alpha = rng.uniform(-0.3, 0.3, 200)
    gamma = rng.uniform(-0.1, 0.1, 200)
    fitted = tire.forces(fz, kappa, alpha, gamma)
    assert all(np.array_equal(a, b) for a, b in zip(tire.forces(fz, kappa, alpha, gamma, side="left"), fitted,
                                                     strict=True))
    fx, fy, mz = tire.forces(fz, kappa, -alpha, -gamma, side="right")
    assert np.array_equal(fx, fitted[0]) and np.array_equal(fy, -fitted[1]) and np.array_equal(mz, -fitted[2])
    _, fy_l, mz_l = tire.forces(fz, 0.0, 0.0, 0.0, side="left")
    _, fy_r, mz_r = tire.forces(fz, 0.0, 0.0, 0.0, side="right")
    assert np.all(fy_l > 0.0) and np.array_equal(fy_l + fy_r, np.zeros_like(fz))  # +74 N at 4 kN, cancelled
    assert np.array_equal(mz_l + mz_r, np.zeros_like(fz))
    with pytest.raises(ValueError, match="side"):
        tire.forces(fz, kappa, alpha, side="middle")


def test_a_right_hand_file_is_mirrored_on_the_left(tmp_path):
    """The same coefficients marked TYRESIDE = 'RIGHT' are the left file's mirror image: on a
    right corner they give the left file's own forces, on a left corner the mirrored ones."""
    left = MagicFormula.from_tir(DEFAULT_TIR)
    text = DEFAULT_TIR.read_text().replace("TYRESIDE                 = 'LEFT'", "TYRESIDE = 'RIGHT'")
    path = tmp_path / "right.tir"
    path.write_text(text)
    right = MagicFormula.from_tir(path)
    assert right.side == "right" and right.params[SIDE] == RIGHT
    args = (np.array([2500.0, 4000.0]), np.array([0.02, -0.05]), np.array([0.03, -0.01]), np.array([0.01, 0.0]))
    for a, b in zip(right.forces(*args, side="right"), left.forces(*args, side="left"), strict=True):
        assert np.array_equal(a, b)
    for a, b in zip(right.forces(*args, side="left"), left.forces(*args, side="right"), strict=True):
        assert np.array_equal(a, b)


# --- the step loop's shared load terms and exact identities (issue 11) ---

def _grid(tire, n=400, seed=11):
    """Loads, slips and cambers across the file's ranges (both signs, the sliding region included)."""
    rng = np.random.default_rng(seed)
    fz0 = float(tire.coefficients["FNOMIN"])
    return (rng.uniform(0.05, 2.0, n) * fz0, rng.uniform(-0.6, 0.6, n), rng.uniform(-0.25, 0.25, n),
            rng.uniform(-0.08, 0.08, n))


def _mf6_off_nominal() -> MagicFormula:
    """The default tire as an MF 6.2 file off its nominal pressure, every MF 6 term non-zero."""
    c = dict(TIRES["default"].coefficients)
    c.update(FITTYP=62.0, INFLPRES=1.1 * c["NOMPRES"], PPX1=-0.3, PPX2=0.1, PPX3=-0.1, PPX4=0.05, PPY1=0.2,
             PPY2=0.3, PPY3=-0.05, PPY4=0.02, PPY5=0.1, PPZ1=0.1, PPZ2=0.05, PKY5=0.5, PKY6=-0.9, PKY7=-0.23,
             PEY5=0.1, RBX3=1.0, RBY4=1.0, QDZ10=0.01, QDZ11=0.01, QSY7=0.9, QSY8=0.1, PFZ1=0.5, PCFX3=0.1,
             PCFY3=0.1)
    return MagicFormula(coefficients=c, source="MF 6.2 off nominal")


@pytest.mark.parametrize("name", [*NAMES, "mf6"])
def test_load_terms_kernels_are_their_plain_forms_bit_for_bit(name):
    """The `*_at` kernels on `mf52.load_terms` give exactly the bits of the kernels that compute the
    load's terms themselves, MF 6 included: the step loop computes them once per wheel. The force
    kernel is compiled with fastmath {contract}, whose fused multiply-adds LLVM picks per call site
    once it has inlined the kernel, so there the two forms agree within round-off (1e-12 of Fz)."""
    from vsvd_mj.tire import mf52

    t = _mf6_off_nominal() if name == "mf6" else TIRES[name]
    p = t.params
    fz, kappa, alpha, gamma = _grid(t)
    for i in range(fz.size):
        lt = mf52.load_terms(p, fz[i])
        for side in (LEFT, RIGHT):
            a = np.array(mf52.mf52_forces_on_at(p, side, lt, kappa[i], alpha[i], gamma[i], 0.9, math.nan))
            b = np.array(mf52.mf52_forces_on(p, side, fz[i], kappa[i], alpha[i], gamma[i], 0.9))
            assert np.max(np.abs(a - b)) <= 1e-12 * fz[i]
        assert mf52.relaxation_lengths_at(p, lt) == relaxation_lengths(p, fz[i])
        assert mf52.cornering_stiffness_at(p, lt) == cornering_stiffness(p, fz[i])
        assert mf52.longitudinal_stiffness_at(lt) == longitudinal_stiffness(p, fz[i])


@pytest.mark.parametrize("name", NAMES)
def test_cos_alpha_from_its_tangent_is_roundoff(name):
    """Given tan(alpha), the kernel takes cos(alpha) = 1 / sqrt(1 + tan^2 alpha) (exact in arithmetic):
    the forces agree with the cos(alpha) ones within 1e-12 of Fz, and exactly where the angle is
    clipped to the file's range (there the tangent is not the clipped angle's: cos of it is used)."""
    from vsvd_mj.tire import mf52

    t = TIRES[name]
    p = t.params
    fz, kappa, alpha, gamma = _grid(t)
    worst = 0.0
    for i in range(fz.size):
        lt = mf52.load_terms(p, fz[i])
        a = np.array(mf52.mf52_forces_on_at(p, RIGHT, lt, kappa[i], alpha[i], gamma[i], 1.0, math.tan(alpha[i])))
        b = np.array(mf52.mf52_forces_on_at(p, RIGHT, lt, kappa[i], alpha[i], gamma[i], 1.0, math.nan))
        worst = max(worst, float(np.max(np.abs(a - b))) / fz[i])
    assert worst < 1e-12
    big = float(p[P.ALPMAX]) + 0.2  # clipped: the same bits
    lt = mf52.load_terms(p, fz[0])
    assert mf52.mf52_forces_at(p, lt, 0.05, big, 0.0, 1.0, math.tan(big)) == \
        mf52.mf52_forces_at(p, lt, 0.05, big, 0.0, 1.0, math.nan)


def test_rvy5_two_identity_is_roundoff():
    """With RVY5 = 2 (the default tire's), SVyk's sin(2 atan x) is evaluated as 2x / (1 + x^2): the
    forces agree within 1e-12 of Fz with the same tire whose RVY5 is the next float above 2 (the
    libm composition sin(RVY5 atan x)), whose own difference from RVY5 = 2 is 4e-16 relative."""
    t = TIRES["default"]
    assert t.coefficients["RVY5"] == 2.0
    c = dict(t.coefficients)
    c["RVY5"] = float(np.nextafter(2.0, 3.0))
    t_libm = MagicFormula(coefficients=c, source="RVY5 just above 2")
    fz, kappa, alpha, gamma = _grid(t)
    worst = 0.0
    for i in range(fz.size):
        a = np.array(mf52_forces(t.params, fz[i], kappa[i], alpha[i], gamma[i], 1.0))
        b = np.array(mf52_forces(t_libm.params, fz[i], kappa[i], alpha[i], gamma[i], 1.0))
        worst = max(worst, float(np.max(np.abs(a - b))) / fz[i])
    assert worst < 1e-12
    # and the identity is not a no-op: some combined-slip shift is there to compute
    assert t.coefficients["RVY1"] != 0.0


@pytest.mark.parametrize("name", [*NAMES, "mf6"])
def test_fastmath_of_the_force_kernel_is_roundoff_and_deterministic(name):
    """`mf52.mf52_forces_at` is compiled with fastmath {contract, arcp} only (fused multiply-adds,
    division as multiplication by the reciprocal; no assumption about NaN, infinity or the order of
    sums): against the same source compiled without fastmath the forces agree within 1e-12 of Fz
    over 400 random loads, slips and cambers, and two evaluations give the same bits."""
    from vsvd_mj.tire import mf52

    assert mf52.mf52_forces_at.targetoptions["fastmath"] == {"contract", "arcp"}
    plain = njit(error_model="numpy")(mf52.mf52_forces_at.py_func)
    t = _mf6_off_nominal() if name == "mf6" else TIRES[name]
    p = t.params
    fz, kappa, alpha, gamma = _grid(t, seed=12)
    worst = 0.0
    for i in range(fz.size):
        lt = mf52.load_terms(p, fz[i])
        a = mf52.mf52_forces_at(p, lt, kappa[i], alpha[i], gamma[i], 1.0, math.tan(alpha[i]))
        assert a == mf52.mf52_forces_at(p, lt, kappa[i], alpha[i], gamma[i], 1.0, math.tan(alpha[i]))
        b = plain(p, lt, kappa[i], alpha[i], gamma[i], 1.0, math.tan(alpha[i]))
        worst = max(worst, float(np.max(np.abs(np.array(a) - np.array(b)))) / fz[i])
    assert worst < 1e-12
