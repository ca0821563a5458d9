"""The paper step steer on the full car: controllers acting, braking limits, and the VSVD result.

One run of every variant (strut model `chain`) is shared by the module; the strut-model
comparison runs uncontrolled and onoff on the other two models.
"""

from __future__ import annotations

import numpy as np
import pytest

import vsvd_mj
from controllers.reference import ReferenceModel
from vsvd_mj.sim import load_tire, vehicle_info

from .conftest import PAPER


@pytest.fixture(scope="module")
def paper():
    return vsvd_mj.run(vsvd_mj.load_scenario(PAPER))


def _rms_error_vs_own_reference(res, v):
    """RMS of ω_r − ω_rd, ω_rd from the 2-DOF model on this car's own δ and speed."""
    sc = res.scenario
    info = vehicle_info(sc, load_tire(sc))
    ref = ReferenceModel(info)
    t = np.arange(0.0, sc.duration + 1e-9, sc.control_dt)
    vx = np.interp(t, v.t, v["vx"])
    delta = np.asarray(sc.steering(t))
    wrd = np.array([ref.step(d, u) for d, u in zip(delta, vx, strict=True)])
    err = np.interp(t, v.t, v["yaw_rate"]) - wrd
    return float(np.sqrt(np.mean(err**2)))


def test_every_variant_completes_with_physical_normal_forces(paper):
    assert set(paper) == {"desired", "uncontrolled", "dyc", "onoff", "dyc_onoff"}
    for name, v in paper.items():
        assert v.complete, (name, v.error)
        if v.plant == "car":
            for c in ("fl", "fr", "rl", "rr"):
                assert np.all(v[f"fz_{c}"] >= 0.0)


def test_dyc_lowers_the_rms_yaw_rate_error(paper):
    e_dyc = _rms_error_vs_own_reference(paper, paper["dyc"])
    e_unc = _rms_error_vs_own_reference(paper, paper["uncontrolled"])
    assert e_dyc < 0.5 * e_unc, (e_dyc, e_unc)


def test_dyc_brakes_the_assigned_tires_within_1000_n(paper):
    v = paper["dyc"]
    # left turn: understeer brakes the inside rear (rl), oversteer the outside front (fr)
    assert np.max(v["brake_rl"]) > 100.0
    for c in ("fl", "fr", "rl", "rr"):
        assert np.max(v[f"brake_{c}"]) <= 1000.0 + 1e-9
    assert np.max(v["brake_fl"]) == 0.0 and np.max(v["brake_rr"]) == 0.0


def test_torque_braking_never_exceeds_the_tires_friction(paper):
    # in torque mode the tire makes the braking force through slip: |Fx| <= mu_x(Fz) Fz
    tire = load_tire(paper.scenario)
    v = paper["dyc"]
    for c in ("fr", "rl"):
        fz = v[f"fz_{c}"]
        limit = tire.peak_mu_x(np.maximum(fz, 1.0)) * fz
        assert np.all(np.abs(v[f"fx_{c}"]) <= limit * 1.02 + 5.0)


def test_onoff_switches_the_front_dampers_to_full_current(paper):
    v = paper["onoff"]
    assert np.max(v["current_fl"]) == pytest.approx(2.0, abs=1e-3)
    assert np.max(v["damping_fl"]) == pytest.approx(1e5, rel=1e-3)  # Eq. 15 at 2 A (Fig. 22)
    assert np.max(v["current_rl"]) == 0.0 and np.max(v["damping_rl"]) == pytest.approx(2546.0)
    u = paper["uncontrolled"]
    assert np.all(u["current_fl"] == 0.0)


def test_dyc_and_onoff_columns_filled(paper):
    v = paper["dyc_onoff"]
    assert np.isfinite(v["yaw_rate_ref"][1:]).all() and np.isfinite(v["dmz"][1:]).all()
    assert np.max(v["current_fr"]) > 1.9 and np.max(v["brake_rl"]) > 0


@pytest.fixture(scope="module")
def struts():
    sc = vsvd_mj.load_scenario(PAPER).with_variants(["uncontrolled", "onoff"])
    return {m: vsvd_mj.run(sc, strut_model=m) for m in ("chain", "chain-yield", "equivalent")}


def _gain(res, t):
    o, u = res["onoff"], res["uncontrolled"]
    return float(np.interp(t, o.t, o["fz_rl"]) - np.interp(t, u.t, u["fz_rl"]))


def test_viscous_chain_relaxes_to_its_soft_static_stiffness(struts):
    # docs/paper.md §1: a purely viscous damper stiffens the corner only for a while (the pair k2 ∥ c
    # creeps with tau = c/k2 = 2.2 s at 1e5 N s/m), so on/off's extra inside-rear load fades
    g1, g4 = _gain(struts["chain"], 1.0), _gain(struts["chain"], 4.0)
    assert g1 > 500.0
    assert abs(g4) < 0.3 * g1


@pytest.mark.parametrize("model", ["chain-yield", "equivalent"])
def test_yield_and_equivalent_struts_keep_the_inside_rear_loaded(struts, model):
    # a damper that holds below its yield force (or the paper's equivalent spring) keeps the
    # front stiff in the steady turn: the gain stays (the paper reports about 1200 N)
    for t in (2.0, 4.0, 5.5):
        assert _gain(struts[model], t) > 600.0, (model, t)


def test_paper_command_writes_every_figure_and_the_report(tmp_path):
    from vsvd_mj import paper

    t = paper.main(tmp_path)
    names = sorted(p.name for p in tmp_path.glob("fig*.png"))
    assert [n[:5] for n in names] == [f"fig{k}" for k in range(11, 23)]
    report = (tmp_path / "report.md").read_text()
    assert "| 18 |" in report and "about +1200" in report
    assert {p.stem for p in tmp_path.glob("*.csv")} == {"desired", "uncontrolled", "dyc", "onoff", "dyc_onoff"}
    assert not list(tmp_path.glob("*.part"))
    assert t["simulation"] > 0 and t["figures"] > 0


def test_figures_drawn_by_a_forked_child_are_the_same_bytes_and_a_failed_child_is_redone(paper, tmp_path,
                                                                                         monkeypatch):
    """`paper.figures` draws every other figure in a forked child: the twelve files are byte for
    byte those of one process drawing all of them, and a child that fails has its share redrawn."""
    import os

    from vsvd_mj import paper as cmd

    monkeypatch.setattr(cmd.threading, "active_count", lambda: 1)  # pytest's own threads draw nothing
    one, forked, failed = tmp_path / "one", tmp_path / "forked", tmp_path / "failed"
    for d in (one, forked, failed):
        d.mkdir()
    forks = []
    real_fork = cmd._fork
    monkeypatch.setattr(cmd, "_fork", lambda child: forks.append(real_fork(child)) or forks[-1])
    cmd.figures(paper, forked)
    assert len(forks) == 1 and forks[0] > 0  # a child drew its share
    parent, real_draw = os.getpid(), cmd._draw

    def draw_failing_in_the_child(plt, jobs, out):
        if os.getpid() != parent:
            raise RuntimeError("a child that fails")
        real_draw(plt, jobs, out)
    monkeypatch.setattr(cmd, "_draw", draw_failing_in_the_child)
    cmd.figures(paper, failed)
    monkeypatch.setattr(cmd, "_draw", real_draw)
    monkeypatch.setattr(cmd, "_fork", lambda child: 0)
    cmd.figures(paper, one)
    names = sorted(p.name for p in one.glob("*.png"))
    assert len(names) == 12 and not list(tmp_path.rglob("*.part"))
    for d in (forked, failed):
        assert sorted(p.name for p in d.glob("*.png")) == names
        for n in names:
            assert (d / n).read_bytes() == (one / n).read_bytes(), (d.name, n)


def test_paper_draws_in_a_child_forked_before_the_simulation_and_redraws_if_it_fails(paper, tmp_path, monkeypatch):
    """`paper.main` forks the drawer (`_Drawer`) before simulating: the figures it draws are the
    bytes this process draws from the same result, report.md is written, and a drawer that fails
    leaves the drawing to this process (every figure still there, nothing half-written)."""
    import os

    from vsvd_mj import paper as cmd

    monkeypatch.setattr(cmd.threading, "active_count", lambda: 1)  # pytest's own threads draw nothing
    parent, real_figures = os.getpid(), cmd.figures
    drawn_here, fail_in_child = [], []

    def figures(res, out):
        if os.getpid() == parent:
            drawn_here.append(out)
        elif fail_in_child:
            raise RuntimeError("a drawer that fails")
        return real_figures(res, out)
    monkeypatch.setattr(cmd, "figures", figures)
    early, failed, here = tmp_path / "early", tmp_path / "failed", tmp_path / "here"
    cmd.main(early)
    assert drawn_here == []  # the forked drawer drew them all
    fail_in_child.append(True)
    cmd.main(failed)
    assert drawn_here == [failed]  # its child failed: drawn here
    monkeypatch.setattr(cmd, "_fork", lambda child: 0)
    here.mkdir()
    real_figures(paper, here)
    names = sorted(p.name for p in here.glob("*.png"))
    assert len(names) == 12 and not list(tmp_path.rglob("*.part"))
    for d in (early, failed):
        assert (d / "report.md").is_file()
        assert sorted(p.name for p in d.glob("*.png")) == names
        for n in names:
            assert (d / n).read_bytes() == (here / n).read_bytes(), (d.name, n)
