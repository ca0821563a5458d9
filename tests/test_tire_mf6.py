"""MF 6.1 / 6.2 tire files: the reduction to MF 5.2, the 6.x camber and pressure terms, the two
places where TNO's solver differs from the book, the reader; and, opt-in, an independent
implementation's output.

(1) The reduction property: the shipped MF 5.2 reduction of TNO's 205/60R15 file, relabelled
FITTYP 62 at its nominal pressure with every 6.x-only coefficient zero (QSY7 = 1, QSY8 = 0), gives
the MF 5.2 forces, moments, stiffnesses and radii to rounding, pure and combined slip, several
loads. (2) The 6.x terms against their own equations (Pacejka 2012, 4.E25, 4.E30): the camber
stiffness at zero slip is Fz (PKY6 + PKY7 dfz), -3602 N/rad at 4000 N with TNO's PKY6 = -0.9004,
PKY7 = -0.2328 (the values the shipped file's header records from the MF 6.2 source), and each
pressure coefficient scales its stiffness or friction by its factor. (3) The trail's QDZ3 on the
signed camber (Besselink et al. 2010, A60) and LMU' = LMU* (A = 1), as TNO's solver and MFeval
do, against the book's |gamma| and A = 10. (4) Opt-in, `VSVD_MFEVAL_DATA`: MFeval 4.3.1's output
for the MF 6.1 tyre of Pacejka (2012) Appendix 3; the data are third-party and not shipped
(MFEVAL_HOWTO), so the test says so and skips where they are not given."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from vsvd_mj.errors import VsvdInputError
from vsvd_mj.scenario import DEFAULT_TIRE
from vsvd_mj.tire import MagicFormula, mf52
from vsvd_mj.tire.tir import read_tir

MF6_ONLY_ZERO = {k: 0.0 for k in ("PPX1", "PPX2", "PPX3", "PPX4", "PPY1", "PPY2", "PPY3", "PPY4", "PPY5",
                                  "PPZ1", "PPZ2", "PKY5", "PKY6", "PKY7", "PEY5", "RBX3", "RBY4", "QDZ10",
                                  "QDZ11", "PFZ1", "PCFX3", "PCFY3")}


def _mf6(**over) -> MagicFormula:
    d = dict(read_tir(DEFAULT_TIRE))
    d.update(FITTYP=62.0, **MF6_ONLY_ZERO, QSY7=1.0, QSY8=0.0, INFLPRES=d["NOMPRES"])
    d.update(over)
    return MagicFormula(coefficients=d, source="mf6 test")


MFEVAL_DATA = os.environ.get("VSVD_MFEVAL_DATA", "")
MFEVAL_HOWTO = (
    "set VSVD_MFEVAL_DATA to a folder holding pacejka_a3_205_60R15.tir, pacejka_a3_205_60R15_scaled.tir, "
    "mfeval/pacejka_a3_205_60R15.csv and mfeval/pacejka_a3_205_60R15_scaled.csv: MFeval 4.3.1's output "
    "(mfeval(p, inputs, 211)) for the Appendix 3 tyre of Pacejka (2012), as published in "
    "github.com/poguitos/multibody-pogos at commit 0e5515a7645cc105aad3a6b84c947295ee2777c9, "
    "tests/forces/data/; third-party data without a stated licence, so not redistributed here")
needs_mfeval = pytest.mark.skipif(not MFEVAL_DATA, reason=MFEVAL_HOWTO)


def _a3(tir: Path, pressure: float) -> MagicFormula:
    c = dict(read_tir(tir))
    c["INFLPRES"] = pressure
    return MagicFormula(coefficients=c, source=f"{tir.name} at {pressure:g} Pa")


def _compare_with_mfeval(stem: str) -> dict:
    """Our Fx, Fy, Mz, My, and where MFeval's file has them Kxk, Kya, the relaxation lengths and
    the peak frictions, at every row of MFeval's output for the tyre `stem`; asserts each within
    its tolerance and returns each channel's largest difference relative to its largest magnitude."""
    folder = Path(MFEVAL_DATA)
    tir = folder / f"{stem}.tir"
    lines = [ln for ln in (folder / "mfeval" / f"{stem}.csv").read_text().splitlines() if not ln.startswith("#")]
    d = np.genfromtxt(lines, delimiter=",", names=True)
    assert d.size > 0
    out = {k: np.empty(d.size) for k in ("Fx", "Fy", "Mz", "My")}
    for p in np.unique(d["p"]):
        t, sel = _a3(tir, float(p)), d["p"] == p
        assert t.fittyp == 61
        out["Fx"][sel], out["Fy"][sel], out["Mz"][sel] = t.forces(d["Fz"][sel], d["kappa"][sel], d["alpha"][sel],
                                                                 d["gamma"][sel])
        out["My"][sel] = [mf52.rolling_resistance_moment(t.params, f, x, v)
                          for f, x, v in zip(d["Fz"][sel], out["Fx"][sel], d["Vx"][sel], strict=True)]
    worst = {}
    # MFeval writes 12 significant digits; its trail has cos(alpha') = V_cx / (V_c + 1e-6), here V_cx / V_c
    for k, tol in (("Fx", 1e-9), ("Fy", 1e-9), ("My", 1e-9), ("Mz", 1e-6)):
        err = np.abs(out[k] - d[k])
        worst[k] = float(err.max() / np.abs(d[k]).max())
        i = int(np.argmax(err))
        assert worst[k] <= tol, (k, d[i], out[k][i])
    # the load's quantities, at zero camber (MFeval's Kya and sigma_alpha include camber)
    names = set(d.dtype.names)
    for row in d[d["gamma"] == 0.0] if {"Kxk", "Kya", "mux", "muy"} <= names else ():
        t, fz = _a3(tir, float(row["p"])), float(row["Fz"])
        s_k, s_a = t.relaxation_lengths(fz)
        for ours, key in ((t.longitudinal_stiffness(fz), "Kxk"), (t.cornering_stiffness(fz), "Kya"),
                          (s_k, "sigma_kappa"), (s_a, "sigma_alpha"), (t.peak_mu_x(fz), "mux"),
                          (t.peak_mu_y(fz), "muy")):
            if key in names:
                assert float(ours) == pytest.approx(float(row[key]), rel=1e-10), (key, row)
    return worst


@needs_mfeval
def test_mf61_matches_mfeval_for_pacejkas_appendix_3_tyre():
    """Every row of MFeval's output for the Appendix 3 tyre (pure and combined slip, 1500-7000 N,
    camber -0.08 to 0.08 rad, 1.8 / 2.2 / 2.6 bar): Fx, Fy and My within 1e-9 of each channel's
    largest magnitude, Mz within 1e-6, Kxk, Kya, the relaxation lengths and peak frictions within
    1e-10 (measured on 73 of its rows: 3e-12, Mz 5e-8). The issue's target is 0.1 %. This reference
    found the kernel's MF 6 Dt with the book's QDZ3 |gamma| (Mz up to 7 % off at negative camber)."""
    worst = _compare_with_mfeval("pacejka_a3_205_60R15")
    print("largest difference / largest magnitude:", worst)


@needs_mfeval
def test_mf61_with_scaling_factors_matches_mfeval():
    """The same tyre with 22 scaling factors other than 1 (the scaled file's), to the same
    tolerances (measured on 19 rows: Fx, Fy 1e-12, Mz 6e-8). This reference found the vertical
    shifts' LMU' with the book's A = 10 (Fy up to 1 % off, 52 N at 7000 N)."""
    worst = _compare_with_mfeval("pacejka_a3_205_60R15_scaled")
    print("largest difference / largest magnitude:", worst)


def test_mf6_trail_takes_qdz3_on_the_signed_camber():
    """Besselink et al. (2010), A60: Dt = Fz R0/Fz0 (QDZ1 + QDZ2 dfz)(1 - PPZ1 dpi)(1 + QDZ3 g +
    QDZ4 g^2) LTR, QDZ3 on the signed camber (TNO's solver and MFeval; Pacejka 2012, 4.E43, prints
    |g|). With every other camber term of Mz zero, the pneumatic trail's moment at +g and -g differ
    by the factor (1 + QDZ3 g) / (1 - QDZ3 g); with |g| they would be equal."""
    zero = {k: 0.0 for k in ("QDZ4", "QDZ8", "QDZ9", "QDZ10", "QDZ11", "QEZ4", "QEZ5", "QBZ4", "QBZ5", "QHZ3",
                             "QHZ4", "PVY3", "PVY4", "PKY6", "PKY7", "PHY3", "PEY3", "PEY4", "PEY5", "PKY3",
                             "PKY5", "PDY3")}
    qdz3 = 0.5
    base = _mf6(**zero, QDZ3=0.0)
    signed = _mf6(**zero, QDZ3=qdz3)
    g, fz, alpha = 0.06, 4000.0, 0.02
    m0 = float(base.forces(fz, 0.0, alpha, g)[2])
    mp, mn = (float(signed.forces(fz, 0.0, alpha, s * g)[2]) for s in (1.0, -1.0))
    # Mz = -t Fy' + Mzr: with the residual's camber terms zero only the trail's Dt sees QDZ3
    mr = float(base.forces(fz, 0.0, alpha, 0.0)[2])
    assert m0 == pytest.approx(mr, rel=1e-12)  # no camber left in Mz but QDZ3's
    mzr = mr - float(_mf6(**zero, QDZ3=0.0, QDZ1=0.0, QDZ2=0.0).forces(fz, 0.0, alpha, 0.0)[2])  # the trail's part
    assert mp - m0 == pytest.approx(qdz3 * g * mzr, rel=1e-9)
    assert mn - m0 == pytest.approx(-qdz3 * g * mzr, rel=1e-9)


def test_mf6_vertical_shifts_take_lmu_star_unprimed():
    """LMU' = A LMU* / (1 + (A - 1) LMU*) (Pacejka 2012, 4.E8) with A = 1 (TNO's solver, MFeval), so
    the MF 6 vertical shift SVy = Fz (PVY1 + PVY2 dfz) LVY LMUY' scales with LMUY itself. Without
    camber and horizontal shift (PHY1 = PHY2 = 0, gamma = 0) the lateral force at zero slip is SVy
    alone: halving LMUY halves it (A = 10 would leave 10/11 of it)."""
    flat = _mf6(PHY1=0.0, PHY2=0.0, PVY1=0.05)
    half = _mf6(PHY1=0.0, PHY2=0.0, PVY1=0.05, LMUY=0.5)
    fy1 = float(flat.forces(4000.0, 0.0, 0.0, 0.0)[1])
    fy2 = float(half.forces(4000.0, 0.0, 0.0, 0.0)[1])
    c = dict(read_tir(DEFAULT_TIRE))
    fz0 = c["FNOMIN"] * c.get("LFZO", 1.0)
    assert fy1 == pytest.approx(4000.0 * (0.05 + c["PVY2"] * (4000.0 - fz0) / fz0) * c.get("LVY", 1.0), rel=1e-12)
    assert fy2 == pytest.approx(0.5 * fy1, rel=1e-12)


@pytest.fixture(scope="module")
def pair():
    return MagicFormula.from_tir(DEFAULT_TIRE), _mf6()


def test_a_6x_file_at_nominal_pressure_without_6x_terms_is_the_52_tire(pair):
    t52, t6 = pair
    assert t52.fittyp == 6 and t6.fittyp == 62
    fz, kappa, alpha = np.meshgrid([500.0, 2000.0, 4000.0, 6500.0], np.linspace(-0.4, 0.4, 9),
                                   np.linspace(-0.25, 0.25, 11), indexing="ij")
    for side in (None, "left", "right"):
        a = t52.forces(fz, kappa, alpha, 0.0, side=side)
        b = t6.forces(fz, kappa, alpha, 0.0, side=side)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(y, x, rtol=1e-11, atol=1e-8)
    loads = np.array([300.0, 2500.0, 4000.0, 8000.0])
    np.testing.assert_allclose(t6.cornering_stiffness(loads), t52.cornering_stiffness(loads), rtol=1e-12)
    np.testing.assert_allclose(t6.longitudinal_stiffness(loads), t52.longitudinal_stiffness(loads), rtol=1e-12)
    for x, y in zip(t52.relaxation_lengths(loads), t6.relaxation_lengths(loads), strict=True):
        np.testing.assert_allclose(y, x, rtol=1e-12)
    np.testing.assert_allclose(t6.rolling_radius(loads, 70.0), t52.rolling_radius(loads, 70.0), rtol=1e-14)
    assert t6.vertical_stiffness == t52.vertical_stiffness
    for f in loads:
        m52 = mf52.rolling_resistance_moment(t52.params, f, 300.0, 22.0)
        m6 = mf52.rolling_resistance_moment(t6.params, f, 300.0, 22.0)
        assert m6 == pytest.approx(m52, rel=1e-12)


def test_mf6_camber_stiffness_is_pky6_pky7():
    """dFy/dgamma at zero slip = Fz (PKY6 + PKY7 dfz) (1 + PPY5 dpi) LKYC (4.E30): central
    difference over +-1 mrad within 1 % (the curve's slope at SHy0 is not quite Kya), and the MF 6.2
    source's -3602 N/rad at 4000 N; without PKY6/7 the MF 6 camber thrust is ~0 (the PVY3 shift is
    taken back by SHy), where MF 5.2 gives Fz PVY3."""
    t6 = _mf6(PKY6=-0.9004, PKY7=-0.2328)
    g = 1e-3
    for fz in (2000.0, 4000.0, 6000.0):
        fy_p = t6.forces(fz, 0.0, 0.0, g)[1]
        fy_m = t6.forces(fz, 0.0, 0.0, -g)[1]
        dfz = (fz - 4000.0) / 4000.0
        assert float((fy_p - fy_m) / (2 * g)) == pytest.approx(fz * (-0.9004 - 0.2328 * dfz), rel=0.01)
    k4000 = float((t6.forces(4000.0, 0.0, 0.0, g)[1] - t6.forces(4000.0, 0.0, 0.0, -g)[1]) / (2 * g))
    assert k4000 == pytest.approx(-3602.0, rel=0.01)
    bare = _mf6()
    k0 = float((bare.forces(4000.0, 0.0, 0.0, g)[1] - bare.forces(4000.0, 0.0, 0.0, -g)[1]) / (2 * g))
    assert abs(k0) < 0.05 * abs(k4000)
    # mirrored on the other side: opposite camber thrust and Mz, bit for bit
    a = t6.forces(4000.0, 0.05, 0.03, 0.02, side="left")
    b = t6.forces(4000.0, 0.05, -0.03, -0.02, side="right")
    assert a[0] == b[0] and a[1] == -b[1] and a[2] == -b[2]


def test_mf6_pressure_terms_scale_their_quantities():
    """At INFLPRES = 1.2 NOMPRES (dpi = 0.2) each pressure coefficient acts by its own factor:
    Kya (1 + PPY1 dpi), Kxk (1 + PPX1 dpi + PPX2 dpi^2), the peak frictions (1 + PP*3 dpi +
    PP*4 dpi^2), the radial stiffness (1 + PFZ1 dpi); PPY2 stretches the load axis of Kya; with
    PPY1 > 0 (the coefficients here are illustrative, not a fitted tire's) a higher pressure
    raises the Fy at 2 deg."""
    nom = _mf6()
    p0 = float(nom.coefficients["NOMPRES"])
    hi = _mf6(INFLPRES=1.2 * p0, PPY1=0.5, PPX1=0.3, PPX2=-0.1, PPX3=-0.2, PPX4=0.1, PPY3=-0.3, PPY4=0.2,
              PFZ1=0.7)
    dpi = 0.2
    loads = np.array([1500.0, 4000.0, 6000.0])
    np.testing.assert_allclose(hi.cornering_stiffness(loads) / nom.cornering_stiffness(loads), 1 + 0.5 * dpi,
                               rtol=1e-12)
    np.testing.assert_allclose(hi.longitudinal_stiffness(loads) / nom.longitudinal_stiffness(loads),
                               1 + 0.3 * dpi - 0.1 * dpi**2, rtol=1e-12)
    np.testing.assert_allclose(hi.peak_mu_x(loads) / nom.peak_mu_x(loads), 1 - 0.2 * dpi + 0.1 * dpi**2, rtol=1e-12)
    np.testing.assert_allclose(hi.peak_mu_y(loads) / nom.peak_mu_y(loads), 1 - 0.3 * dpi + 0.2 * dpi**2, rtol=1e-12)
    assert hi.vertical_stiffness == pytest.approx(nom.vertical_stiffness * (1 + 0.7 * dpi), rel=1e-14)
    assert abs(hi.forces(4000.0, 0.0, np.radians(2.0))[1]) > abs(nom.forces(4000.0, 0.0, np.radians(2.0))[1])
    # PPY2 > 0: the same Kya is reached at a (1 + PPY2 dpi) higher load
    st = _mf6(INFLPRES=1.2 * p0, PPY2=0.5)
    assert float(st.cornering_stiffness(4000.0 * (1 + 0.5 * dpi))) == pytest.approx(
        float(nom.cornering_stiffness(4000.0)), rel=1e-12)


def test_reader_takes_fittyp_61_and_62_and_checks_the_pressure(tmp_path):
    text = DEFAULT_TIRE.read_text()
    for fittyp in ("61", "62"):
        f = tmp_path / f"t{fittyp}.tir"
        f.write_text(text.replace("FITTYP                   = 6 ", f"FITTYP                   = {fittyp} "))
        assert read_tir(f)["FITTYP"] == float(fittyp)
        assert MagicFormula.from_tir(f).fittyp == int(fittyp)
    bad = tmp_path / "bad.tir"
    bad.write_text(text.replace("FITTYP                   = 6 ", "FITTYP                   = 62 ")
                   .replace("INFLPRES                 = 220000", "INFLPRES                 = 5000"))
    with pytest.raises(VsvdInputError) as e:
        read_tir(bad)
    assert e.value.key == "INFLPRES" and "PRESMIN" in str(e.value)


def test_a_car_on_the_relabelled_6x_file_runs_as_on_the_52_file(tmp_path):
    """End to end: the paper's car on the FITTYP 62 relabelling of its tire (6.x-only terms zero,
    nominal pressure) drives straight exactly as on the 5.2 file, to rounding (1e-6 N, 1e-9
    rad/s), until the steer step at 0.5 s; in the turn the wheels camber with the body's roll and
    the two models part by their camber structure only (MF 5.2's camber thrust Fz (PVY3 + PVY4 dfz)
    gamma, PVY3 = -0.16 here: some 10 N at 1500 N and 2 deg, which MF 6 with PKY6 = PKY7 = 0 does
    not have): under 5 % of each corner's peak lateral force (measured 0.4-0.7 %, 2.9 % at the
    unloaded inside rear)."""
    import vsvd_mj

    from .conftest import PAPER

    text = DEFAULT_TIRE.read_text().replace("FITTYP                   = 6 ", "FITTYP                   = 62 ")
    extra = "".join(f"{k} = {v!r}\n" for k, v in {**MF6_ONLY_ZERO, "QSY7": 1.0, "QSY8": 0.0}.items())
    f = tmp_path / "tno_mf62_reduced.tir"
    f.write_text(text + "[EXTRA_6X]\n" + extra)
    sc = vsvd_mj.load_scenario(PAPER).with_variants(["uncontrolled"])
    sc = dataclasses.replace(sc, duration=1.5)
    a = vsvd_mj.run(sc)["uncontrolled"]
    b = vsvd_mj.run(dataclasses.replace(sc, tire_file=f))["uncontrolled"]
    assert MagicFormula.from_tir(f).fittyp == 62 and a.complete and b.complete
    straight = a.t <= 0.5
    np.testing.assert_allclose(b["fy_fl"][straight], a["fy_fl"][straight], atol=1e-6)
    np.testing.assert_allclose(b["yaw_rate"][straight], a["yaw_rate"][straight], atol=1e-9)
    for c in ("fl", "fr", "rl", "rr"):
        fy = a[f"fy_{c}"]
        assert np.max(np.abs(b[f"fy_{c}"] - fy)) < 0.05 * np.max(np.abs(fy))
    assert np.max(np.abs(b["fy_fl"] - a["fy_fl"])) > 0.1  # the camber structure does differ


def test_scenario_tire_pressure_sets_an_mf6_files_inflation_pressure(tmp_path):
    from vsvd_mj.scenario import parse_scenario
    from vsvd_mj.sim import load_tire

    f = tmp_path / "t62.tir"
    f.write_text(DEFAULT_TIRE.read_text().replace("FITTYP                   = 6 ", "FITTYP                   = 62 ")
                 + "[EXTRA]\nPPY1 = 0.5\n")
    sc = parse_scenario({"scenario": {"duration": 1.0}, "tire": {"file": str(f), "pressure": 242000.0}})
    t = load_tire(sc)
    assert t.coefficients["INFLPRES"] == 242000.0
    base = load_tire(parse_scenario({"scenario": {"duration": 1.0}, "tire": {"file": str(f)}}))
    assert float(t.cornering_stiffness(4000.0) / base.cornering_stiffness(4000.0)) == pytest.approx(1.05, rel=1e-12)
    with pytest.raises(VsvdInputError) as e:  # an MF 5.2 file has no pressure terms
        load_tire(parse_scenario({"scenario": {"duration": 1.0}, "tire": {"pressure": 2.4e5}}))
    assert e.value.key == "tire.pressure"
    with pytest.raises(VsvdInputError) as e:  # outside the file's PRESMIN..PRESMAX
        load_tire(parse_scenario({"scenario": {"duration": 1.0}, "tire": {"file": str(f), "pressure": 5e6}}))
    assert e.value.key == "tire.pressure" and "PRESMAX" in str(e.value)
