"""Benchmark: the cost of the loop per physics step, of whole runs, and of starting a process.

Measured in one process (`measure`), on the paper scenario's car:

- ``bare_step_us``: a Python loop of `mujoco.mj_step` on the compiled car with no tire forces (the
  car falls freely, which costs MuJoCo the same);
- ``loop_step_us`` and ``ratio`` per variant (uncontrolled, onoff, dyc, dyc_onoff): `CarRun.run()`
  of the whole 6 s variant, controllers included, per step, and over the bare step measured in
  the same repeat. Every repeat measures the bare loop and each variant once, so a burst of load
  from elsewhere hits both; ``ratio`` is the median over the repeats, ``ratio_range`` the extremes;
- ``paper_run_s``: `vsvd_mj.run` of every variant of the paper scenario, warm (median);
- ``cold_run_s`` and ``cold_paper_s``: a fresh ``vsvd-mj run scenarios/paper_step_steer.toml``
  and ``vsvd-mj paper`` subprocess (numba's, the fuzzy surface's and Python's bytecode caches
  warm: PYTHONDONTWRITEBYTECODE is dropped from their environment), against
  ``import_baseline_s``, a fresh ``python -c "import mujoco, numpy"``, interleaved with them
  (medians; ``cold_run_ratio``, ``cold_paper_ratio``);
  and the same in CPU time (``*_cpu_s``, ``*_cpu_ratio``: user + system time of the process,
  which a loaded machine distorts far less than wall time);
- ``load_average`` at the start and the end (the machine may be shared: compare ratios);
- with ``--gym``: the Gymnasium environment's steps per second, single and vectorised
  (`vsvd_mj.gym.bench`);
- ``ratio_of_minima``: each variant's fastest repeat over the bare loop's fastest; and
  ``bare_step_cpu_us``, ``loop_step_cpu_us``, ``ratio_cpu``: the same medians in this thread's
  CPU time (`time.thread_time`), which time spent waiting for a core does not count.

With ``--phases``, instead: where one step's time goes (`phases`), each phase of `loop.advance`
timed alone in a compiled loop at one state of the paper car, against `mj_step1` + `mj_step2`.

The peer (`--peer commonroad`, the optional extra ``[peers]``): the CommonRoad multi-body model
(vehicle 2, BMW 320i; Althoff & Würsching 2020) on a 0.02 rad road-wheel step at 0.5 s from
80 km/h, 6 s, classical RK4 at 1 ms, timed in this process beside this testbed's uncontrolled and
dyc_onoff runs of the same manoeuvre, with both models' steady yaw rate and lateral acceleration.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from numba import njit

from .driveline import apply_drive
from .loop import _call_model_data, _strut_phase, advance, aero_step
from .scenario import ROOT, load_scenario
from .sim import CarRun, build_controllers, load_tire, vehicle_info
from .steering import Step
from .tire.mf52 import load_terms, mf52_forces_on_at, relaxation_lengths_at, rolling_radius
from .wheel import ALPHA, CORNER_SIDE, FZ, GAMMA, KAPPA, OMEGA, contact, tire_step

PAPER = ROOT / "scenarios" / "paper_step_steer.toml"
VARIANTS = ("uncontrolled", "onoff", "dyc", "dyc_onoff")
TARGETS = {"uncontrolled_ratio": 1.5, "dyc_onoff_ratio": 2.0, "cold_run_ratio": 5.0, "cold_paper_ratio": 10.0}
"""The issue's targets: ratios at or below these."""
PEER_STEER = 0.02
"""Road-wheel step of the peer comparison, rad (linear range: both models should agree)."""
PEER_T0 = 0.5
"""Time of the step, s."""
STEADY = (5.0, 6.0)
"""Window over which the steady yaw rate and lateral acceleration are averaged, s."""


_CPU = {"last": 0.0}
"""The CPU time (this thread's) of the latest `_timed_run` / `_bare`, s per run / per step."""


def _timed_run(sc, name, tire, info) -> tuple[float, object]:
    v = sc.variant(name)
    run = CarRun(sc, v, tire=tire, info=info, controllers=build_controllers(sc, v, info))
    c0 = time.thread_time()
    t0 = time.perf_counter()
    res = run.run()
    wall = time.perf_counter() - t0
    _CPU["last"] = time.thread_time() - c0
    return wall, res


def _bare(sc, tire, info, steps: int) -> float:
    run = CarRun(sc, sc.variant("uncontrolled"), tire=tire, info=info, controllers=[])
    m, d = run.model, run.data
    c0 = time.thread_time()
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    wall = (time.perf_counter() - t0) / steps
    _CPU["last"] = (time.thread_time() - c0) / steps
    return wall


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("vsvd-mj")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "vsvd_mj.cli"]


def _fresh_env() -> dict[str, str]:
    """The environment of the fresh processes: this one's, with Python's bytecode cache on.

    PYTHONDONTWRITEBYTECODE (set in some shells and CI images) makes every fresh process compile
    the testbed's ~30 modules from source again (~0.06 s of CPU here), while the baseline's mujoco
    and numpy load the bytecode pip wrote at install: the caches are warm for both, as for numba's.
    """
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _wall(cmd: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system, from the kernel's accounting of children) of ``cmd``."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=600,
                          env=_fresh_env())
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def measure(repeats: int = 5, cold_repeats: int = 3, cold: bool = True) -> dict:
    """Every number of the module docstring (without the peer), as a dict."""
    load0 = os.getloadavg()
    sc = load_scenario(PAPER)
    tire = load_tire(sc)
    info = vehicle_info(sc, tire)
    steps = round(sc.duration / sc.dt)
    for name in VARIANTS:  # warm-up: numba caches loaded (or compiled), fuzzy surface built
        _timed_run(sc, name, tire, info)
    bare, loop = [], {n: [] for n in VARIANTS}
    bare_cpu, loop_cpu = [], {n: [] for n in VARIANTS}
    for _ in range(repeats):
        bare.append(_bare(sc, tire, info, steps))
        bare_cpu.append(_CPU["last"])
        for name in VARIANTS:
            loop[name].append(_timed_run(sc, name, tire, info)[0] / steps)
            loop_cpu[name].append(_CPU["last"] / steps)
    import vsvd_mj

    paper = []
    for _ in range(max(1, repeats // 2)):
        t0 = time.perf_counter()
        vsvd_mj.run(sc)
        paper.append(time.perf_counter() - t0)
    out = {
        "steps": steps,
        "repeats": repeats,
        "bare_step_us": statistics.median(bare) * 1e6,
        "loop_step_us": {n: statistics.median(v) * 1e6 for n, v in loop.items()},
        "ratio": {n: statistics.median([a / b for a, b in zip(v, bare, strict=True)]) for n, v in loop.items()},
        "ratio_range": {n: [min(a / b for a, b in zip(v, bare, strict=True)),
                            max(a / b for a, b in zip(v, bare, strict=True))] for n, v in loop.items()},
        # each loop's fastest repeat over the bare loop's fastest: the uncontended costs' ratio, which
        # a loaded machine distorts least (a run of ~40 ms is preempted more often than the ~27 ms
        # bare loop, so under load the median of the ratios reads high)
        "ratio_of_minima": {n: min(v) / min(bare) for n, v in loop.items()},
        # the same in CPU time (this thread's: time.thread_time), which waiting for a core does not
        # count: on a shared machine the steadiest of the three
        "bare_step_cpu_us": statistics.median(bare_cpu) * 1e6,
        "loop_step_cpu_us": {n: statistics.median(v) * 1e6 for n, v in loop_cpu.items()},
        "ratio_cpu": {n: statistics.median([a / b for a, b in zip(v, bare_cpu, strict=True)])
                      for n, v in loop_cpu.items()},
        "paper_run_s": statistics.median(paper),
    }
    if cold:
        out.update(_cold(cold_repeats))
    out["load_average"] = [load0[0], os.getloadavg()[0]]
    out["cpus"] = os.cpu_count()
    out["python"] = platform.python_version()
    out["mujoco"] = mujoco.__version__
    out["targets"] = TARGETS
    out["met"] = _met(out)
    return out


def _cold(repeats: int) -> dict:
    cli = _cli()
    with tempfile.TemporaryDirectory(prefix="vsvd-mj-bench-") as tmp:
        cmds = {"run": [*cli, "run", str(PAPER), "--out", os.path.join(tmp, "run")],
                "paper": [*cli, "paper", "--out", os.path.join(tmp, "paper")],
                "base": [sys.executable, "-c", "import mujoco, numpy"]}
        _wall(cmds["run"])  # caches warm (numba's, the fuzzy surface's, Python's bytecode), as the targets say
        got = {k: [] for k in cmds}
        for _ in range(repeats):
            for k in ("base", "run", "base", "paper"):
                got[k].append(_wall(cmds[k]))
    wall = {k: statistics.median(w for w, _ in v) for k, v in got.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in got.items()}
    return {"import_baseline_s": wall["base"], "cold_run_s": wall["run"], "cold_paper_s": wall["paper"],
            "cold_run_ratio": wall["run"] / wall["base"], "cold_paper_ratio": wall["paper"] / wall["base"],
            # CPU time is what a loaded machine distorts least (wall time then waits for other work)
            "import_baseline_cpu_s": cpu["base"], "cold_run_cpu_s": cpu["run"], "cold_paper_cpu_s": cpu["paper"],
            "cold_run_cpu_ratio": cpu["run"] / cpu["base"], "cold_paper_cpu_ratio": cpu["paper"] / cpu["base"]}


def _met(out: dict) -> dict:
    met = {"uncontrolled_ratio": out["ratio"]["uncontrolled"] <= TARGETS["uncontrolled_ratio"],
           "dyc_onoff_ratio": out["ratio"]["dyc_onoff"] <= TARGETS["dyc_onoff_ratio"]}
    for k in ("cold_run_ratio", "cold_paper_ratio"):
        if k in out:
            met[k] = out[k] <= TARGETS[k]
    return met


# ---- where a step's time goes ------------------------------------------------------------------
# Each phase of the compiled step (`loop.advance`) timed alone: a compiled loop of PHASE_CALLS calls
# (compiled as advance is, without numba's reference counting) at one state of the paper car in its
# turn, MuJoCo's state and every buffer the phase writes restored before each repeat, the repeats of
# all phases interleaved (a burst of load from elsewhere hits every phase alike), minimum and median
# kept. PHASE_CALLS is small so that a repeat (about 1.5 ms) often runs without being preempted on a
# shared machine: the minima are then the phases' own costs.

PHASE_CALLS = 200
PHASE_T = 3.0
"""Simulated time of the state the phases are timed at, s (the car steady in its turn)."""


@njit(cache=True, _nrt=False)
def _time_step12(n, f1, f2, m_addr, d_addr):
    for _ in range(n):
        _call_model_data(f1, m_addr, d_addr)
        _call_model_data(f2, m_addr, d_addr)


@njit(cache=True, _nrt=False)
def _time_tires(n, args):
    for _ in range(n):
        tire_step(*args)


@njit(cache=True, _nrt=False)
def _time_mf(n, p, out, gamma, mu):
    acc = 0.0
    for _ in range(n):
        for k in range(4):
            lt = load_terms(p, out[k, FZ])
            fx, fy, mz = mf52_forces_on_at(p, CORNER_SIDE[k], lt, out[k, KAPPA], out[k, ALPHA], gamma[k], mu[k],
                                           math.tan(out[k, ALPHA]))
            acc += fx + fy + mz
    return acc


@njit(cache=True, _nrt=False)
def _time_load_terms(n, p, out):
    acc = 0.0
    for _ in range(n):
        for k in range(4):
            acc += load_terms(p, out[k, FZ])[3]
    return acc


@njit(cache=True, _nrt=False)
def _time_contact(n, xpos, xmat, cvel, subtree_com, rootid, wheel_body, hub_body, road_p, road_h):
    acc = 0.0
    for _ in range(n):
        for k in range(4):
            c = contact(xpos, xmat, cvel, subtree_com, rootid, wheel_body[k], hub_body[k], road_p, road_h)
            acc += c[0] + c[15] + c[20]
    return acc


@njit(cache=True, _nrt=False)
def _time_load(n, p, out):
    acc = 0.0
    for _ in range(n):
        for k in range(4):
            s_k, s_a = relaxation_lengths_at(p, load_terms(p, out[k, FZ]))
            acc += rolling_radius(p, out[k, FZ], out[k, OMEGA]) + s_k + s_a
    return acc


@njit(cache=True, _nrt=False)
def _time_struts(n, kind, sp, i_eff, i_cmd, regime, qvel, qpos, jnt_stiffness, qpos_spring, dof_damping,
                 qfrc_applied, k2_jnt, k2_dof, k2_qpos, dt, scratch):
    for _ in range(n):
        _strut_phase(kind, sp, i_eff, i_cmd, regime, qvel, qpos, jnt_stiffness, qpos_spring, dof_damping,
                     qfrc_applied, k2_jnt, k2_dof, k2_qpos, dt, scratch)


@njit(cache=True, _nrt=False)
def _time_aero_drive(n, aero, chassis_body, xipos, xmat, cvel, subtree_com, rootid, xfrc_applied, qfrc_applied,
                     spin_dof, drive):
    for _ in range(n):
        aero_step(aero, chassis_body, xipos, xmat, cvel, subtree_com, rootid, xfrc_applied)
        apply_drive(qfrc_applied, spin_dof, drive)


@njit(cache=True, _nrt=False)
def _time_advance(f1, f2, m_addr, d_addr, n, tail):
    return advance(f1, f2, m_addr, d_addr, 0, n, *tail)


def phases(repeats: int = 100, t: float = PHASE_T) -> dict:
    """Per-phase cost of one 1 ms step of the paper car (uncontrolled, at PHASE_T into its turn), us.

    Returns {phase: {"min_us", "median_us"}} per step (four corners where a phase is per corner),
    and the load average around the measurement. The phases are `loop.advance`'s
    (steer, strut, mj_step1, tires, air, driveline, mj_step2, a row every `n_out` steps) and,
    for reference, the bench's bare loop (`mujoco.mj_step` from Python) at the same state.
    """
    load0 = os.getloadavg()
    sc = load_scenario(PAPER)
    tire = load_tire(sc)
    info = vehicle_info(sc, tire)
    run = CarRun(sc, sc.variant("uncontrolled"), tire=tire, info=info, controllers=[])
    run.start()
    r = run._r
    n0 = round(t / sc.dt)
    while run.running and r.i < n0:
        run._advance_compiled([], n0 - r.i)
    m, d = run.model, run.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    f1, f2, m_addr, d_addr = r.head
    tail = r.tail
    nt = 28  # tire_step's arguments, then aero_step's 2, the strut phase's 14, the recording's 12, drive
    tire_args = tail[3:3 + nt]
    aero_args = tail[3 + nt:5 + nt]
    (kind, sp, i_eff, i_cmd, regime, qvel, qpos, jnt_stiffness, qpos_spring, dof_damping, k2_jnt, k2_dof, k2_qpos,
     scratch) = tail[5 + nt:19 + nt]
    drive = tail[-1]
    (p, _r0, _kt, _ct, _vxlow, dt, mu, xpos, xmat, xipos, cvel, subtree_com, rootid, wheel_body, hub_body, spin_dof,
     _inertia, _brake, _mode, _xfrc, _qfrc, slip, out, road_p, road_h, _cdof, _chain, _dofs) = tire_args
    # what the phases write, restored before each repeat (with MuJoCo's state and a mj_forward)
    saved = [(a, a.copy()) for a in (jnt_stiffness, qpos_spring, dof_damping, i_eff, regime, scratch, slip, out,
                                     r.rows, r.xpos_rec, r.xquat_rec, r.status)]
    gamma = out[:, GAMMA].copy()

    def restore():
        for a, v in saved:
            a[...] = v
        r.i = n0
        mujoco.mj_setState(m, d, state, spec)
        mujoco.mj_forward(m, d)

    n = PHASE_CALLS
    tail_rec = (*tail[:19 + nt], 10, *tail[20 + nt:])  # advance's recording as in a run: a row every 10 steps

    def bare():
        for _ in range(n):
            mujoco.mj_step(m, d)

    jobs = {
        "mj_step from Python (the bench's bare loop)": bare,
        "mj_step1 + mj_step2 (compiled calls)": lambda: _time_step12(n, f1, f2, m_addr, d_addr),
        "tires (wheel.tire_step, 4 corners)": lambda: _time_tires(n, tire_args),
        "... Magic Formula with its load terms (4 x)": lambda: _time_mf(n, p, out, gamma, mu),
        "... ... the load terms alone (4 x mf52.load_terms)": lambda: _time_load_terms(n, p, out),
        "... contact geometry (4 x wheel.contact)": lambda: _time_contact(n, xpos, xmat, cvel, subtree_com, rootid,
                                                                          wheel_body, hub_body, road_p, road_h),
        "... load terms, rolling radius, relaxation lengths (4 x)": lambda: _time_load(n, p, out),
        "struts (loop._strut_phase, 4 struts)": lambda: _time_struts(
            n, kind, sp, i_eff, i_cmd, regime, qvel, qpos, jnt_stiffness, qpos_spring, dof_damping, d.qfrc_applied,
            k2_jnt, k2_dof, k2_qpos, dt, scratch),
        "air and driveline (aero_step, apply_drive)": lambda: _time_aero_drive(n, *aero_args, xipos, xmat, cvel,
                                                                               subtree_com, rootid, d.xfrc_applied,
                                                                               d.qfrc_applied, spin_dof, drive),
        "whole compiled step (loop.advance, a row every 10 steps)": lambda: _time_advance(f1, f2, m_addr, d_addr, n,
                                                                                          tail_rec),
    }
    times = {k: [] for k in jobs}
    for job in jobs.values():  # compile / load, once
        restore()
        job()
    for _ in range(repeats):
        for k, job in jobs.items():
            restore()
            t0 = time.perf_counter()
            job()
            times[k].append((time.perf_counter() - t0) / n * 1e6)
    restore()
    res = {k: {"min_us": min(v), "median_us": statistics.median(v)} for k, v in times.items()}
    return {"phases": res, "calls": n, "repeats": repeats, "t": t,
            "load_average": [load0[0], os.getloadavg()[0]]}


def phases_report(ph: dict) -> str:
    base = ph["phases"]["mj_step1 + mj_step2 (compiled calls)"]["min_us"]
    lines = [f"where a step goes (paper car, uncontrolled, at t = {ph['t']:g} s; {ph['calls']} calls a repeat, "
             f"{ph['repeats']} repeats; load {ph['load_average'][0]:.1f} -> {ph['load_average'][1]:.1f}):",
             f"  {'phase':58s} {'min us':>7s} {'median':>7s} {'min / step1+2':>13s}"]
    for k, v in ph["phases"].items():
        lines.append(f"  {k:58s} {v['min_us']:7.3f} {v['median_us']:7.3f} {100 * v['min_us'] / base:12.0f}%")
    return "\n".join(lines)


# ---- the peer ----------------------------------------------------------------------------------

def peer_available() -> bool:
    try:
        import vehiclemodels  # noqa: F401
    except ImportError:
        return False
    return True


def commonroad_step_steer(duration: float = 6.0, dt: float = 1e-3, speed: float = 80 / 3.6,
                          t0: float = PEER_T0, steer: float = PEER_STEER) -> dict:
    """The CommonRoad multi-body model (vehicle 2) on the step steer, classical RK4 at ``dt``.

    The steering angle is a state of that model (driven by a steering rate); the step sets it at
    ``t0`` and holds it (zero rate), zero acceleration input: the car coasts, as ours does.
    Returns t, yaw_rate (rad/s), ay (m/s², heading-frame lateral acceleration v̇_y + v_x·ψ̇ of the
    sprung mass) and the wall time of the integration.
    """
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

    p = parameters_vehicle2()
    x = np.array(init_mb([0.0, 0.0, 0.0, speed, 0.0, 0.0, 0.0], p), dtype=float)
    u = [0.0, 0.0]
    n = round(duration / dt)
    k0 = round(t0 / dt)

    def f(x):
        return np.asarray(vehicle_dynamics_mb(x, u, p), dtype=float)

    yaw_rate = np.empty(n + 1)
    ay = np.empty(n + 1)
    started = time.perf_counter()
    for k in range(n + 1):
        if k == k0:
            x[2] = steer
        d = f(x)
        yaw_rate[k] = x[5]
        ay[k] = d[10] + x[3] * x[5]
        if k == n:
            break
        k1 = d
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    wall = time.perf_counter() - started
    return {"t": np.arange(n + 1) * dt, "yaw_rate": yaw_rate, "ay": ay, "wall_s": wall, "vx_end": float(x[3])}


def _steady(t, y) -> float:
    sel = (t >= STEADY[0]) & (t <= STEADY[1])
    return float(np.mean(np.asarray(y)[sel]))


def peer(repeats: int = 3) -> dict:
    """The peer comparison (module docstring): wall times, ratios and steady values."""
    sc = load_scenario(PAPER)
    sc = dataclasses.replace(sc, steering=Step(t0=PEER_T0, amplitude=PEER_STEER))
    tire = load_tire(sc)
    info = vehicle_info(sc, tire)
    ours = {}
    for name in ("uncontrolled", "dyc_onoff"):
        _timed_run(sc, name, tire, info)  # warm
        walls = []
        for _ in range(repeats):
            wall, res = _timed_run(sc, name, tire, info)
            walls.append(wall)
        ours[name] = {"wall_s": min(walls), "yaw_rate": _steady(res.t, res["yaw_rate"]),
                      "ay": _steady(res.t, res["ay"]), "vx_end": float(res["vx"][-1])}
    cr = commonroad_step_steer(duration=sc.duration, dt=sc.dt, speed=sc.speed)
    return {
        "manoeuvre": f"road-wheel step {PEER_STEER} rad at {PEER_T0} s from {sc.speed * 3.6:g} km/h, "
                     f"{sc.duration:g} s, dt {sc.dt:g} s; steady values are means over {STEADY[0]:g}-{STEADY[1]:g} s",
        "commonroad_mb": {"wall_s": cr["wall_s"], "yaw_rate": _steady(cr["t"], cr["yaw_rate"]),
                          "ay": _steady(cr["t"], cr["ay"]), "vx_end": cr["vx_end"], "integrator": "classical RK4"},
        "vsvd_mj": ours,
        "speedup_uncontrolled": cr["wall_s"] / ours["uncontrolled"]["wall_s"],
        "speedup_dyc_onoff": cr["wall_s"] / ours["dyc_onoff"]["wall_s"],
    }


# ---- the command ---------------------------------------------------------------------------------

def main(repeats: int = 5, json_path: str | None = None, peer_name: str | None = None, cold: bool = True,
         cold_repeats: int = 3, gym: bool = False, phases_only: bool = False) -> int:
    if peer_name is not None and not peer_available():
        print(f"vsvd-mj: error: --peer {peer_name} needs the CommonRoad vehicle models: "
              f"pip install -e '.[peers]' (commonroad-vehicle-models)", file=sys.stderr)
        return 2
    if gym:
        try:
            from .gym import bench as gym_bench
        except ModuleNotFoundError as e:
            print(f"vsvd-mj: error: --gym: {e}", file=sys.stderr)
            return 2
    if phases_only:  # where a step's time goes (`phases`), instead of the whole-run measurement
        ph = phases()
        print(phases_report(ph))
        if json_path:
            from .output import write_text_atomic

            write_text_atomic(Path(json_path), json.dumps(_plain(ph), indent=2) + "\n")
            print(f"-> {json_path}")
        return 0
    r = measure(repeats=repeats, cold_repeats=cold_repeats, cold=cold)
    if peer_name is not None:
        r["peer"] = peer()
    if gym:  # the Gymnasium environment's steps per second (`vsvd_mj.gym.bench`)
        r["gym"] = gym_bench.measure(repeats=max(1, repeats // 2))
    print(f"per physics step, {r['steps']} steps, median of {repeats} repeats (load average "
          f"{r['load_average'][0]:.1f} -> {r['load_average'][1]:.1f} on {r['cpus']} cpus):")
    print(f"  bare mj_step loop       {r['bare_step_us']:7.2f} us   (CPU time {r['bare_step_cpu_us']:.2f} us)")
    for n in VARIANTS:
        lo, hi = r["ratio_range"][n]
        print(f"  {n:22s}  {r['loop_step_us'][n]:7.2f} us   {r['ratio'][n]:.2f} x bare ({lo:.2f}-{hi:.2f}; "
              f"fastest over fastest {r['ratio_of_minima'][n]:.2f}; CPU time {r['ratio_cpu'][n]:.2f})")
    print(f"  paper scenario, all variants, warm: {r['paper_run_s']:.3f} s")
    if cold:
        print(f"  fresh `python -c 'import mujoco, numpy'`: {r['import_baseline_s']:.2f} s; fresh `vsvd-mj run` "
              f"{r['cold_run_s']:.2f} s ({r['cold_run_ratio']:.1f} x), `vsvd-mj paper` {r['cold_paper_s']:.2f} s "
              f"({r['cold_paper_ratio']:.1f} x)")
        print(f"  the same in CPU time: {r['import_baseline_cpu_s']:.2f} s; {r['cold_run_cpu_s']:.2f} s "
              f"({r['cold_run_cpu_ratio']:.1f} x); {r['cold_paper_cpu_s']:.2f} s ({r['cold_paper_cpu_ratio']:.1f} x)")
    print("  targets: " + ", ".join(f"{k} <= {v:g} {'met' if r['met'].get(k) else 'NOT met'}"
                                    for k, v in TARGETS.items() if k in r["met"]))
    if "peer" in r:
        pr = r["peer"]
        c, u, d = pr["commonroad_mb"], pr["vsvd_mj"]["uncontrolled"], pr["vsvd_mj"]["dyc_onoff"]
        print(f"peer: {pr['manoeuvre']}")
        print(f"  CommonRoad MB (RK4)      {c['wall_s']:7.3f} s   yaw rate {c['yaw_rate']:.4f} rad/s   "
              f"ay {c['ay']:.3f} m/s^2")
        print(f"  vsvd-mj uncontrolled     {u['wall_s']:7.3f} s   yaw rate {u['yaw_rate']:.4f} rad/s   "
              f"ay {u['ay']:.3f} m/s^2   ({pr['speedup_uncontrolled']:.0f} x faster)")
        print(f"  vsvd-mj dyc_onoff        {d['wall_s']:7.3f} s   yaw rate {d['yaw_rate']:.4f} rad/s   "
              f"ay {d['ay']:.3f} m/s^2   ({pr['speedup_dyc_onoff']:.0f} x faster)")
    if "gym" in r:
        print(gym_bench.report(r["gym"]))
    if json_path:
        from .output import write_text_atomic

        write_text_atomic(Path(json_path), json.dumps(_plain(r), indent=2) + "\n")
        print(f"-> {json_path}")
    return 0


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


__all__ = ["TARGETS", "commonroad_step_steer", "main", "measure", "peer", "peer_available", "phases", "phases_report"]
