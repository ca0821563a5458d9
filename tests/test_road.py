"""Roads: ISO 8608 profiles within their class, coherence of the tracks, the enveloping filter, the
deterministic and file roads, the compiled lookup, and the [road] table's refusals."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.signal import csd, welch

from vsvd_mj.errors import VsvdInputError
from vsvd_mj.road import RoadSpec, build_road, height_slope, parse_road, road_contact
from vsvd_mj.road.contact import envelope, envelope_gain
from vsvd_mj.road.iso8608 import CLASSES, N_MAX, N_MIN, class_of, coherence, generate, psd

DX = 0.05


def _octave_bands(lo=N_MIN, hi=N_MAX):
    """Octave bands covering [lo, hi], cycles/m (the last one clipped at hi)."""
    edges = [lo]
    while edges[-1] * 2 < hi:
        edges.append(edges[-1] * 2)
    edges.append(hi)
    return list(itertools.pairwise(edges))


@pytest.mark.parametrize("cls", ["A", "C", "E"])
def test_generated_profile_psd_lies_in_its_class_band(cls):
    """Welch's PSD estimate of a generated track, averaged over each octave of 0.011-2.83 cycles/m and
    normalised to n0 = 0.1 cycles/m with w = 2 (Gd(n) (n/n0)^2), lies inside the class's band of
    Gd(n0) (ISO 8608 Table 1: a factor 2 either side of the geometric mean) in every octave, for
    both tracks."""
    lo, mean, hi = CLASSES[cls]
    left, right = generate(gd_n0=mean, waviness=2.0, length=4000.0, dx=DX, seed=7, track_width=1.4)
    for track in (left, right):
        f, p = welch(track, fs=1 / DX, nperseg=2**14, detrend=False)
        for a, b in _octave_bands():
            sel = (f >= a) & (f < b)
            level = float(np.mean(p[sel] * (f[sel] / 0.1) ** 2))
            assert lo < level < hi, (cls, a, b, level, (lo, hi))
            assert class_of(level) == cls


def test_generated_profile_variance_is_the_psd_integral():
    """The left track's variance is exactly the sum of Gd(n_k) dn over the generated harmonics
    (Parseval: their amplitudes are deterministic), and within 3 % of the integral of Gd over
    0.011-2.83 cycles/m (the grid's Riemann sum, dn = 1/L)."""
    gd = CLASSES["C"][1]
    length = 2000.0
    left, _ = generate(gd_n0=gd, waviness=2.0, length=length, dx=DX, seed=3, track_width=1.4)
    n = np.arange(1, round(length / DX) // 2) / length
    n = n[(n >= N_MIN) & (n <= N_MAX)]
    assert np.var(left) == pytest.approx(float(np.sum(psd(n, gd))) / length, rel=1e-9)
    assert np.var(left) == pytest.approx(gd * 0.1**2 * (1 / N_MIN - 1 / N_MAX), rel=0.03)


def test_isotropic_coherence_of_the_two_tracks():
    """The tracks' measured coherency (real part of the normalised cross-spectrum) follows the
    isotropic model x K1(x), x = 2 pi n B, for w = 2 (Kamash & Robson 1978): within 0.1 in each
    octave; "independent" gives ~0 and "identical" exactly 1."""
    b = 1.4
    left, right = generate(gd_n0=CLASSES["C"][1], waviness=2.0, length=8000.0, dx=DX, seed=11, track_width=b)
    f, pxy = csd(left, right, fs=1 / DX, nperseg=2**13)
    _, pxx = welch(left, fs=1 / DX, nperseg=2**13)
    _, pyy = welch(right, fs=1 / DX, nperseg=2**13)
    g = np.real(pxy) / np.sqrt(pxx * pyy)
    for a, c in _octave_bands(0.05, 2.0):
        sel = (f >= a) & (f < c)
        assert np.mean(g[sel]) == pytest.approx(np.mean(coherence(f[sel], b)), abs=0.1), (a, c)
    # closed form for w = 2
    from scipy.special import k1

    x = 2 * np.pi * 0.3 * b
    assert coherence(0.3, b) == pytest.approx(x * k1(x), rel=1e-12)
    li, ri = generate(gd_n0=1e-4, waviness=2.0, length=2000.0, dx=DX, seed=1, track_width=b,
                      coherence_model="independent")
    assert abs(np.corrcoef(li, ri)[0, 1]) < 0.15
    ls, rs = generate(gd_n0=1e-4, waviness=2.0, length=500.0, dx=DX, seed=1, track_width=b,
                      coherence_model="identical")
    assert np.array_equal(ls, rs)


def test_same_seed_same_bits_other_seed_other_road():
    a = generate(gd_n0=1e-4, waviness=2.0, length=300.0, dx=DX, seed=5, track_width=1.4)
    b = generate(gd_n0=1e-4, waviness=2.0, length=300.0, dx=DX, seed=5, track_width=1.4)
    c = generate(gd_n0=1e-4, waviness=2.0, length=300.0, dx=DX, seed=6, track_width=1.4)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])


def test_envelope_is_a_moving_average_with_the_sinc_transfer_function():
    """A sine of wavelength lambda through the patch filter keeps its shape and phase and is scaled
    by |sin(pi n m dx) / (m sin(pi n dx))| (n = 1/lambda, m samples); a wave as long as the patch
    vanishes."""
    x = np.arange(0, 200, DX)
    for lam in (0.5, 1.0, 3.0):
        h = np.sin(2 * np.pi * x / lam)
        e = envelope(h, DX, 0.2)
        inner = slice(100, -100)
        gain = envelope_gain(1 / lam, 0.2, DX)
        np.testing.assert_allclose(e[inner], gain * h[inner], atol=1e-9)
    # a wave equal to the 5-sample patch (0.25 m with dx 0.05) is not felt
    assert np.max(np.abs(envelope(np.sin(2 * np.pi * x / 0.25), DX, 0.25)[100:-100])) < 1e-9
    # a step becomes a ramp over the patch
    step = (x > 100).astype(float)
    e = envelope(step, DX, 0.2)
    assert np.count_nonzero((e > 0) & (e < 1)) == 4


def test_lookup_interpolates_and_gives_the_plane():
    road = build_road(RoadSpec(type="sine", amplitude=0.02, wavelength=8.0, start=0.0, length=40.0, phase_right=math.pi,
                               patch_length=0.0), patch_length=0.2, track_width=1.4)
    p, h = road.kernel_arrays()
    x = 3.3
    z_l = 0.02 * math.sin(2 * math.pi * x / 8.0)
    # on the tracks: the sampled sine, linearly interpolated (error <= amplitude (pi dx / lambda)^2 / 2)
    assert height_slope(p, h, x, 0.7)[0] == pytest.approx(z_l, abs=4e-6)
    assert height_slope(p, h, x, -0.7)[0] == pytest.approx(-z_l, abs=4e-6)
    assert height_slope(p, h, x, 3.0)[0] == height_slope(p, h, x, 0.7)[0]  # beyond a track: that track
    z, sx, sy = height_slope(p, h, x, 0.0)  # halfway: the mean, lateral slope (zl - zr)/B
    assert z == pytest.approx(0.0, abs=1e-12)
    assert sy == pytest.approx(2 * z_l / 1.4, abs=1e-5)
    assert sx == pytest.approx(0.0, abs=1e-12)
    zc, nx, ny, nz = road_contact(p, h, x, 0.7)
    x0 = road.x0 + DX * math.floor((x - road.x0) / DX)  # the cell's ends: its slope is their chord's
    slope = 0.02 * (math.sin(2 * math.pi * (x0 + DX) / 8.0) - math.sin(2 * math.pi * x0 / 8.0)) / DX
    assert nz > 0 and nx * nx + ny * ny + nz * nz == pytest.approx(1.0, rel=1e-12)
    assert -nx / nz == pytest.approx(slope, rel=1e-6)
    assert zc == height_slope(p, h, x, 0.7)[0]
    # outside the sampled range the road is flat at its end values (zero here)
    assert height_slope(p, h, -100.0, 0.0) == (0.0, 0.0, 0.0)
    # the flat road has no samples
    flat = build_road(RoadSpec(), patch_length=0.2, track_width=1.4)
    assert flat.flat and height_slope(*flat.kernel_arrays(), 5.0, 1.0) == (0.0, 0.0, 0.0)


def test_bump_pothole_and_file_roads(tmp_path):
    bump = build_road(RoadSpec(type="bump", height=0.04, length=0.6, start=10.0, tracks="left", patch_length=0.0),
                      patch_length=0.2, track_width=1.4)
    assert np.max(bump.raw_left) == pytest.approx(0.04, rel=1e-3) and np.all(bump.raw_right == 0.0)
    hole = build_road(RoadSpec(type="bump", height=-0.03, length=0.6, start=10.0), patch_length=0.2, track_width=1.4)
    assert np.min(hole.raw_left) == pytest.approx(-0.03, rel=1e-3)
    assert np.min(hole.left) > -0.03  # the patch bridges the bottom of the hole
    f = tmp_path / "road.csv"
    f.write_text("distance,left,right\n# a comment\n0,0,0\n10,0.01,0.02\n20,0,0\n")
    road = build_road(RoadSpec(type="file", file=f, start=5.0, patch_length=0.0), patch_length=0.2, track_width=1.4)
    p, h = road.kernel_arrays()
    assert height_slope(p, h, 15.0, 0.7)[0] == pytest.approx(0.01)
    assert height_slope(p, h, 10.0, -0.7)[0] == pytest.approx(0.01)


@pytest.mark.parametrize(("table", "key"), [
    ({"type": "iso8608"}, "road.class"),
    ({"type": "iso8608", "class": "Q"}, "road.class"),
    ({"type": "iso8608", "class": "C", "length": 50}, "road.length"),
    ({"type": "iso8608", "class": "C", "seed": 1.5}, "road.seed"),
    ({"type": "iso8608", "class": "C", "amplitude": 0.1}, "road.amplitude"),
    ({"type": "sine", "amplitude": -0.1}, "road.amplitude"),
    ({"type": "bump", "height": 2.0}, "road.height"),
    ({"type": "gravel"}, "road.type"),
    ({"type": "file"}, "road.file"),
    ({"type": "iso8608", "class": "C", "coherence": "full"}, "road.coherence"),
    ({"type": "iso8608", "class": "C", "length": 10**400}, "road.length"),  # beyond any float
])
def test_bad_road_tables_are_refused_with_their_key(table, key):
    with pytest.raises(VsvdInputError) as e:
        parse_road(table, source="s.toml", base=None)
    assert e.value.key == key


def test_bad_road_file_names_the_line(tmp_path):
    f = tmp_path / "r.csv"
    f.write_text("0,0\n1,x\n")
    spec = parse_road({"type": "file", "file": str(f)}, source="s.toml", base=None)
    with pytest.raises(VsvdInputError, match="line 2"):
        build_road(spec, patch_length=0.2, track_width=1.4)
    f.write_text("0,0\n2,0\n1,0\n")
    with pytest.raises(VsvdInputError, match="does not rise"):
        build_road(spec, patch_length=0.2, track_width=1.4)


def test_psd_of_the_class_boundaries():
    """Class bounds are a factor 4 apart, the geometric means 16e-6 m^3 x 4^i (ISO 8608 Table 1)."""
    assert CLASSES["A"][1] == pytest.approx(16e-6) and CLASSES["C"] == pytest.approx((128e-6, 256e-6, 512e-6))
    assert psd(0.2, 256e-6) == pytest.approx(64e-6)


def test_a_bad_road_table_is_one_line_and_exit_2(tmp_path, capsys):
    from vsvd_mj.cli import main

    sc = tmp_path / "s.toml"
    sc.write_text('[scenario]\nduration = 1.0\n[road]\ntype = "iso8608"\nclass = "C"\nseeed = 3\n')
    assert main(["run", str(sc), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "road.seeed" in err[0] and "seed" in err[0]


def test_rough_road_runs_are_bit_identical_and_the_measurement_matches_mujoco():
    """Same scenario and seed, same bits; the controllers' new vertical velocities equal MuJoCo's
    own body and wheel velocities (mj_objectVelocity) at a control instant on the road."""
    import mujoco

    import vsvd_mj
    from vsvd_mj.scenario import Scenario, Variant
    from vsvd_mj.sim import CarRun

    sc = Scenario(duration=1.0, road=RoadSpec(type="iso8608", road_class="D", seed=2, length=200.0),
                  variants=(Variant(name="a"),))
    r1, r2 = vsvd_mj.run(sc)["a"], vsvd_mj.run(sc)["a"]
    for k in r1.columns:
        assert np.array_equal(r1[k], r2[k], equal_nan=True), k
    run = CarRun(sc, sc.variants[0])
    run.run()
    m, d = run.model, run.data
    mujoco.mj_forward(m, d)
    body_vz, wheel_vz, v_d = run.corner_vertical()
    v = np.zeros(6)
    for k in range(4):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, run.idx.wheel_body[k], v, 0)
        assert wheel_vz[k] == pytest.approx(v[5], abs=1e-9)
        # the sprung body's velocity at the wheel centre's point
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, run.idx.chassis, v, 0)
        w, lin = v[:3], v[3:]
        r = d.xpos[run.idx.wheel_body[k]] - d.xpos[run.idx.chassis]
        assert body_vz[k] == pytest.approx(lin[2] + w[0] * r[1] - w[1] * r[0], abs=1e-9)
        assert v_d[k] == d.qvel[run.idx.k2_dof[k]]
    assert np.max(np.abs(wheel_vz - body_vz)) > 1e-3  # on a class D road the wheels move on their own


def test_a_sweep_can_vary_the_road(tmp_path):
    """[road] keys are sweepable: two seeds, two different roads (the peak normal forces differ)."""
    from vsvd_mj.scenario import ROOT
    from vsvd_mj.sweep import run_sweep

    f = tmp_path / "sweep.toml"
    f.write_text(f'[sweep]\nscenario = "{ROOT / "scenarios" / "iso8608_class_c.toml"}"\nvariants = ["passive"]\n'
                 'workers = 0\n[grid]\n"road.seed" = [1, 2]\n"scenario.duration" = [1.0]\n')
    rows = run_sweep(f, tmp_path / "out").rows
    assert [r["road.seed"] for r in rows] == [1, 2] and all(r["complete"] for r in rows)
    assert rows[0]["fz_max_fl"] != rows[1]["fz_max_fl"]
