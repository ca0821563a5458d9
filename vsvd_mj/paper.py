"""`vsvd-mj paper`: every variant of the paper's step steer, the paper's Figs. 11-22, and a report.

Runs `scenarios/paper_step_steer.toml` (all variants: desired, uncontrolled, dyc, onoff,
dyc_onoff), or any scenario of that shape given with ``--scenario`` (a step steer with those
variants, e.g. `scenarios/paper_step_steer_limit.toml`, which adds `coordinated`), writes the
CSVs and summary.json like `vsvd-mj run`, then draws one PNG per figure
of Xu & Ahmadian 2013 §6 (`fig11_steering.png` ... `fig22_damping.png`; axes in SI units,
variants in a legend) and `report.md`: the paper's reported values (Xu & Ahmadian 2013, Figs. 11-22) beside this
run's. Corners: fl, fr, rl, rr = the paper's tires 1-4; in the paper's left turn the inside rear
tire is rl (3) and the outside rear rr (4), the outside front fr (2).
"""

from __future__ import annotations

import dataclasses
import gc
import os
import pickle
import sys
import threading
import time
import traceback
from pathlib import Path

import numpy as np

from .api import RunResult, run, with_strut_model
from .interrupt import Interrupted
from .output import atomic_path, write_text_atomic
from .scenario import ROOT, load_scenario

PAPER_SCENARIO = ROOT / "scenarios" / "paper_step_steer.toml"
STYLE = {"desired": ("k", "--"), "uncontrolled": ("tab:gray", "-"), "dyc": ("tab:blue", "-"),
         "onoff": ("tab:red", "-"), "dyc_onoff": ("tab:purple", "-"), "coordinated": ("tab:green", "-")}
LABEL = {"desired": "desired (2-DOF)", "uncontrolled": "uncontrolled", "dyc": "A: DYC", "onoff": "B: on/off",
         "dyc_onoff": "A+B: DYC + on/off", "coordinated": "coordinated DYC + VSVD"}
REPORT_TIMES = (1.0, 2.0, 3.0, 4.0, 5.0)
"""Times at which the inside-rear normal-force gain of on/off is reported, s."""


def _ax(fig, title, xlabel, ylabel):
    ax = fig.add_subplot(111)
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return ax


def _line(ax, res, name, x, y, suffix=""):
    color, ls = STYLE.get(name, (None, "-"))
    ax.plot(x, y, color=color, ls=ls, label=LABEL.get(name, name) + suffix)


def _save(fig, path: Path):
    with atomic_path(path) as tmp:
        # zlib level 1 instead of PIL's 6: the same pixels (PNG is lossless), 11 % larger files,
        # 5 % less CPU for the twelve figures (measured; the drawing of their text is the rest)
        fig.savefig(tmp, format="png", dpi=110, pil_kwargs={"compress_level": 1})


def figures(res: RunResult, out: Path) -> list[Path]:
    """Draw Figs. 11-22 from the run's data; return the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cars = [n for n, v in res.items() if v.plant == "car"]
    have = set(res)
    jobs = []  # (file name, title, x label, y label, draw): collected first, drawn by `_draw_all`

    def fig(name, title, xlabel, ylabel, draw):
        jobs.append((name, title, xlabel, ylabel, draw))

    first = res[next(iter(res))]
    fig("fig11_steering.png", "Fig. 11: road-wheel steering angle", "t (s)", "δ (rad)",
        lambda ax: ax.plot(first.t, first["delta"], color="k", label="δ"))

    def tracks(ax):
        for n, v in res.items():
            _line(ax, v, n, v["x"], v["y"])
        ax.set_aspect("equal", adjustable="datalim")
    fig("fig12_tracks.png", "Fig. 12: vehicle tracks", "X (m)", "Y (m)", tracks)

    fig("fig13_speed.png", "Fig. 13: longitudinal speed", "t (s)", "v_x (km/h)",
        lambda ax: [_line(ax, res[n], n, res[n].t, res[n]["vx"] * 3.6) for n in res])

    def yaw_error(ax):
        for n in cars:
            v = res[n]
            ref = v["yaw_rate_ref"]
            if np.isfinite(ref).any():
                _line(ax, v, n, v.t, v["yaw_rate"] - ref, " (vs own reference)")
            elif "desired" in have:
                _line(ax, v, n, v.t, v["yaw_rate"] - np.interp(v.t, res["desired"].t, res["desired"]["yaw_rate"]),
                      " (vs desired)")
        ax.axhspan(-0.015, 0.015, color="g", alpha=0.1, label="paper: ±0.015 rad/s")
    fig("fig14_yaw_rate_error.png", "Fig. 14: yaw-rate error ω_r − ω_rd", "t (s)", "Δω_r (rad/s)", yaw_error)

    dyc_like = [n for n in cars if (res[n]["brake_fr"] > 0).any() or (res[n]["brake_rl"] > 0).any()] or cars
    fig("fig15_brake_outside_front.png", "Fig. 15: braking force at the outside front tire (fr, 2)", "t (s)",
        "F_b (N)", lambda ax: [_line(ax, res[n], n, res[n].t, res[n]["brake_fr"]) for n in dyc_like])
    fig("fig16_brake_inside_rear.png", "Fig. 16: braking force at the inside rear tire (rl, 3)", "t (s)",
        "F_b (N)", lambda ax: [_line(ax, res[n], n, res[n].t, res[n]["brake_rl"]) for n in dyc_like])

    def side_bounds(ax):
        for n in cars:
            v = res[n]
            _line(ax, v, n, v.t, v["fy_rl"])
        v = res["dyc"] if "dyc" in have else res[cars[0]]
        ax.plot(v.t, 0.8 * v["fz_rl"], color="tab:orange", ls=":", label="±0.8·F_z (" + LABEL.get(v.name, v.name) + ")")
        ax.plot(v.t, -0.8 * v["fz_rl"], color="tab:orange", ls=":")
    fig("fig17_side_force_bounds.png", "Fig. 17: side force at the inside rear tire (rl) and ±0.8·F_z", "t (s)",
        "F_y (N)", side_bounds)

    pair = [n for n in ("uncontrolled", "onoff", "dyc_onoff", "coordinated") if n in have]
    fig("fig18_fz_inside_rear.png", "Fig. 18: normal force at the inside rear tire (rl, 3)", "t (s)", "F_z (N)",
        lambda ax: [_line(ax, res[n], n, res[n].t, res[n]["fz_rl"]) for n in pair])
    fig("fig19_fz_outside_rear.png", "Fig. 19: normal force at the outside rear tire (rr, 4)", "t (s)", "F_z (N)",
        lambda ax: [_line(ax, res[n], n, res[n].t, res[n]["fz_rr"]) for n in pair])
    fig("fig20_fy_inside_rear.png", "Fig. 20: side force at the inside rear tire (rl, 3)", "t (s)", "F_y (N)",
        lambda ax: [_line(ax, res[n], n, res[n].t, res[n]["fy_rl"]) for n in pair])
    fig("fig21_fy_outside_rear.png", "Fig. 21: side force at the outside rear tire (rr, 4)", "t (s)", "F_y (N)",
        lambda ax: [_line(ax, res[n], n, res[n].t, res[n]["fy_rr"]) for n in pair])

    def damping(ax):
        for n in [p for p in pair if p != "uncontrolled"] or pair:
            v = res[n]
            _line(ax, v, n, v.t, v["damping_fl"], " front (fl)")
            color, _ = STYLE.get(n, (None, "-"))
            ax.plot(v.t, v["damping_rl"], color=color, ls=":", label=LABEL.get(n, n) + " rear (rl)")
        ax.set_yscale("log")
    fig("fig22_damping.png", "Fig. 22: MR damper coefficient, front and rear", "t (s)", "c (N·s/m)", damping)
    _draw_all(plt, jobs, out)
    return [out / job[0] for job in jobs]


def _draw(plt, jobs, out: Path) -> None:
    # One figure and one Axes for all the jobs, emptied between them (`_empty`): a new Axes per
    # figure made its ticks (three lines and two labels each, ~20 a figure) and its spines anew,
    # a quarter of the drawing's CPU. The pixels are those of a fresh figure (tests/test_paper.py
    # compares the files of every order in which they are drawn).
    f = plt.figure(figsize=(7, 4.2))
    ax = None
    try:
        for name, title, xlabel, ylabel, draw in jobs:
            if ax is None:
                ax = _ax(f, title, xlabel, ylabel)
            else:
                _empty(ax)
                ax.set_title(title)
                ax.set_xlabel(xlabel)
                ax.set_ylabel(ylabel)
            draw(ax)
            ax.legend(fontsize=8)
            # fixed margins: tight_layout measured every label once more per figure, a third of
            # the drawing time; these fit every figure here (ticks to 5 digits, one-line titles)
            f.subplots_adjust(left=0.12, right=0.975, bottom=0.12, top=0.92)
            _save(f, out / name)
    finally:
        plt.close(f)


def _empty(ax) -> None:
    """Back to the state `_ax` leaves a new Axes in, keeping its ticks: no artists, no legend,
    linear scales, automatic limits and aspect, the colour cycle from its start."""
    for artist in [*ax.lines, *ax.patches, *ax.collections, *ax.texts, *ax.images]:
        artist.remove()
    legend = ax.get_legend()
    if legend is not None:
        legend.remove()
    ax.set_xscale("linear")
    ax.set_yscale("linear")
    ax.set_aspect("auto", adjustable="box")
    ax.set_prop_cycle(None)
    ax.relim()
    ax.autoscale(enable=True)


def _draw_all(plt, jobs, out: Path) -> None:
    """Draw the figures, half of them in a forked child where the system can fork.

    Drawing (FreeType text, Agg, PNG encoding) is most of `vsvd-mj paper` after the simulation
    and each figure is independent: a child forked from this process (matplotlib already
    imported, copy-on-write, no second interpreter) draws every other figure while this one
    draws the rest, so on two idle cores the figures take about half the wall time, for ~0.1 s more
    CPU (its first figure, copy-on-write faults).
    Each file is written by exactly one process, atomically, with the same code: the same bytes.
    The process has no threads to lose in the fork (one BLAS thread, `vsvd_mj/__init__.py`;
    numba and MuJoCo start none here). Where fork is missing, or the child fails, this process
    draws its share too.
    """
    mine, theirs = jobs[0::2], jobs[1::2]
    pid = _fork(lambda: _draw(plt, theirs, out)) if theirs else 0
    if pid == 0:  # no child: draw everything here
        _draw(plt, jobs, out)
        return
    try:
        _draw(plt, mine, out)
    finally:
        _, status = os.waitpid(pid, 0)
    if not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0:
        _draw(plt, theirs, out)  # the child failed (its message is on stderr): redo its share


def _fork(child) -> int:
    """Fork a process that runs `child()` and exits (0 on success); its pid, or 0 without fork."""
    if not hasattr(os, "fork") or threading.active_count() > 1:
        return 0
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid != 0:
        return pid
    code = 1
    try:  # in the child: leave by os._exit, never through the parent's exit handlers
        child()
        code = 0
    except KeyboardInterrupt:
        pass  # the parent, in the same process group, got the interrupt too and reports it
    except BaseException:
        traceback.print_exc()
    finally:
        os._exit(code)


def _at(v, key, t):
    return float(np.interp(t, v.t, v[key]))


def report(res: RunResult, strut_model: str) -> str:
    """report.md: the paper's values (Xu & Ahmadian 2013, Figs. 12-22) beside this run's."""
    have = set(res)
    cars = [n for n, v in res.items() if v.plant == "car"]
    rows = []

    def row(fig, what, paper, ours):
        rows.append(f"| {fig} | {what} | {paper} | {ours} |")

    def get(n):
        return res[n] if n in have else None

    xs = {n: (float(np.max(v["x"])), float(np.max(v["y"]))) for n, v in res.items()}
    row("12", "track extent (max X, max Y), m", "about 140 in X, up to 60 in Y; uncontrolled understeers",
        "; ".join(f"{n}: {x:.0f}, {y:.0f}" for n, (x, y) in xs.items()))
    row("13", "speed at 6 s, km/h", "80 falling to about 72-77",
        "; ".join(f"{n}: {res[n]['vx'][-1] * 3.6:.1f}" for n in res if n != "desired"))
    for n in ("dyc", "dyc_onoff", "coordinated"):
        v = get(n)
        if v is not None:
            err = v["yaw_rate"] - v["yaw_rate_ref"]
            late = v.t >= 1.5
            row("14", f"yaw-rate error {n}, rad/s", "within ±0.015",
                f"max |Δω_r| {np.nanmax(np.abs(err)):.3f} overall, {np.nanmax(np.abs(err[late])):.3f} after 1.5 s; "
                f"RMS {np.sqrt(np.nanmean(err ** 2)):.3f}")
    d = get("desired")
    if d is not None:
        from .study.metrics import rms, window_mask

        for n in cars:
            v = res[n]
            w = window_mask(v.t)
            e_des = rms((v["yaw_rate"] - np.interp(v.t, d.t, d["yaw_rate"]))[w])
            ref = v["yaw_rate_ref"]
            e_ref = rms((v["yaw_rate"] - ref)[w]) if np.isfinite(ref[w]).any() else float("nan")
            row("14", f"RMS yaw-rate error 1-6 s {n}: vs the desired vehicle / vs its own reference, rad/s",
                "within ±0.015 (against the controller's reference)",
                f"{e_des:.4f} / " + ("—" if e_ref != e_ref else f"{e_ref:.4f}"))
    u = get("uncontrolled")
    if u is not None and get("dyc") is not None:
        eu = u["yaw_rate"] - res["dyc"]["yaw_rate_ref"]
        row("14", "yaw-rate error uncontrolled (vs the DYC's reference), RMS rad/s", "(larger than DYC's)",
            f"{np.sqrt(np.nanmean(eu ** 2)):.3f}")
    for n in ("dyc", "dyc_onoff", "coordinated"):
        v = get(n)
        if v is not None:
            row("15-16", f"peak braking force fr / rl, {n}, N", "up to 1000",
                f"{np.max(v['brake_fr']):.0f} / {np.max(v['brake_rl']):.0f}")
    v = get("dyc")
    if v is not None:
        ratio = np.abs(v["fy_rl"]) / np.maximum(0.8 * v["fz_rl"], 1.0)
        late = v.t > 1.0
        row("17", "inside rear side force / (0.8 Fz), dyc, after 1 s", "near saturation",
            f"median {np.median(ratio[late]):.2f}, max {np.max(ratio[late]):.2f}")
    o = get("onoff")
    if u is not None and o is not None:
        gains = ", ".join(f"{t:g} s: {_at(o, 'fz_rl', t) - _at(u, 'fz_rl', t):+.0f}" for t in REPORT_TIMES)
        late = u.t >= 1.0
        mean_gain = float(np.mean(o["fz_rl"][late] - u["fz_rl"][late]))
        row("18", "inside rear Fz, on/off minus uncontrolled, N", "about +1200 (2000-4500 N scale)",
            f"{gains}; mean over 1-6 s {mean_gain:+.0f}; minimum {np.min(o['fz_rl']):.0f} vs {np.min(u['fz_rl']):.0f}")
        row("19", "outside rear Fz, on/off minus uncontrolled, mean 1-6 s, N", "(falls as load moves forward)",
            f"{float(np.mean(o['fz_rr'][late] - u['fz_rr'][late])):+.0f}")
        row("20-21", "rear side forces rl / rr, mean 1-6 s, on/off vs uncontrolled, N", "0-1500 N scale",
            f"{np.mean(o['fy_rl'][late]):.0f} / {np.mean(o['fy_rr'][late]):.0f} vs "
            f"{np.mean(u['fy_rl'][late]):.0f} / {np.mean(u['fy_rr'][late]):.0f}")
        row("22", "damping coefficient front max / rear max, on/off, N s/m", "nominal to about 1e5",
            f"{np.max(o['damping_fl']):.3g} / {np.max(o['damping_rl']):.3g}")
    head = [f"# {res.scenario.name}: Xu & Ahmadian 2013 against this run", "",
            f"Strut model: `{strut_model}`. Scenario: `{res.scenario.source}`. Corners fl fr rl rr = tires 1-4; "
            "left turn, so rl is the inside rear tire.", "",
            "| fig | quantity | paper (Xu & Ahmadian 2013) | this run |", "|---|---|---|---|"]
    return "\n".join(head + rows) + "\n"


def compare_struts(out: Path) -> str:
    """uncontrolled and onoff on each strut model: Fz at the inside rear tire; figure and table.

    Writes `strut_models.png` and returns the markdown table (also written to `strut_models.md`).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .strut import STRUT_MODELS

    base = load_scenario(PAPER_SCENARIO).with_variants(["uncontrolled", "onoff"])
    fig, axes = plt.subplots(1, len(STRUT_MODELS), figsize=(13, 4), sharey=True)
    lines = ["| strut model | " + " | ".join(f"gain at {t:g} s" for t in REPORT_TIMES)
             + " | mean gain 1-6 s | min Fz_rl on/off vs uncontrolled |", "|---" * (len(REPORT_TIMES) + 3) + "|"]
    for ax, model in zip(axes, STRUT_MODELS, strict=True):
        res = run(with_strut_model(base, model))
        u, o = res["uncontrolled"], res["onoff"]
        for n, v in (("uncontrolled", u), ("onoff", o)):
            _line(ax, v, n, v.t, v["fz_rl"])
        ax.set_title(f"strut model: {model}")
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
        late = u.t >= 1.0
        gains = " | ".join(f"{_at(o, 'fz_rl', t) - _at(u, 'fz_rl', t):+.0f} N" for t in REPORT_TIMES)
        lines.append(f"| {model} | {gains} | {np.mean(o['fz_rl'][late] - u['fz_rl'][late]):+.0f} N | "
                     f"{np.min(o['fz_rl']):.0f} vs {np.min(u['fz_rl']):.0f} N |")
    axes[0].set_ylabel("F_z inside rear (rl), N")
    axes[0].legend(fontsize=8)
    fig.suptitle("Inside rear normal force with and without on/off control, per strut model (paper Fig. 18)")
    fig.tight_layout()
    _save(fig, out / "strut_models.png")
    plt.close(fig)
    table = "\n".join(lines) + "\n"
    write_text_atomic(out / "strut_models.md", table)
    return table


def paper_scenario(strut_model: str | None = None, scenario: str | Path | None = None):
    """The paper step steer (or the scenario file ``scenario`` of that shape), on `strut_model` (None: the file's)."""
    sc = load_scenario(PAPER_SCENARIO if scenario is None else scenario)
    check_paper_shape(sc)
    return with_strut_model(sc, strut_model)


def check_paper_shape(sc) -> None:
    """Refuse a scenario the paper's figures cannot be drawn from: it needs the uncontrolled car."""
    from .errors import VsvdInputError

    names = [v.name for v in sc.variants]
    if "uncontrolled" not in names:
        raise VsvdInputError(f"the paper's figures need a variant 'uncontrolled'; the scenario has {names}",
                             source=sc.source, key="variants")


def main(out: str | Path, strut_model: str | None = None, scenario: str | Path | None = None,
         progress=None) -> dict:
    """Run the paper scenario (or ``scenario``), write its data, figures and report.

    The figures are drawn by a process forked before the simulation (`_Drawer`), which imports
    matplotlib while this one simulates; where that is not possible, here. Returns the timings
    (s) and the result."""
    from .output import ensure_out_dir

    sc = paper_scenario(strut_model, scenario)
    out = ensure_out_dir(out)
    drawer = _Drawer.start()
    try:
        t0 = time.perf_counter()
        try:
            res = run(sc, progress=progress)
        except Interrupted as e:  # the rows it had, marked; no figures of a partial run
            if e.partial is not None:
                e.partial.write(out)
            raise
        t1 = time.perf_counter()
        drawer.send(res, out)  # it draws while this process writes the data and the report
        res.write(out)
        try:
            write_text_atomic(out / "report.md", report(res, sc.strut_model))
            if not drawer.wait():
                figures(res, out)
        except Interrupted as e:  # the run's data are whole; the figures each whole or not there
            e.detail = e.detail or f"after the simulation: the CSVs and summary.json in {out}/ are complete, not " \
                                   "every figure or report.md is"
            raise
    finally:
        drawer.close()
    t2 = time.perf_counter()
    return {"simulation": t1 - t0, "figures": t2 - t1, "result": res}


class _Drawer:
    """A child process, forked before the simulation, that draws the figures once it has the result.

    Importing matplotlib (~0.3 s of CPU) and drawing the twelve figures are most of `vsvd-mj
    paper` after the simulation and need nothing from it but its result. The child imports
    matplotlib while this process simulates (the second core), then receives the `RunResult`
    through a pipe (pickled, ~4 MB, ~10 ms) and draws with `figures` (which forks once more, so
    two processes draw). Where fork is missing, this process has threads, or the child fails,
    `wait` returns False and the caller draws here: the same code, the same bytes.
    """

    def __init__(self, pid: int = 0, fd: int | None = None):
        self.pid, self.fd, self.sent = pid, fd, False

    @classmethod
    def start(cls) -> _Drawer:
        if not hasattr(os, "fork") or threading.active_count() > 1:
            return cls()
        r, w = os.pipe()
        pid = _fork(lambda: _drawer_child(r, w))
        os.close(r)
        if pid == 0:
            os.close(w)
            return cls()
        return cls(pid, w)

    def send(self, res: RunResult, out: Path) -> None:
        """Send the result to the child, which then draws the figures into `out`."""
        if self.fd is None:
            return
        fd, self.fd = self.fd, None
        try:
            # the figures need the variants' columns only (the tire is not picklable)
            data = pickle.dumps((dataclasses.replace(res, tire=None), Path(out)),
                                protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, TypeError, AttributeError):
            os.close(fd)  # the child reads end-of-file and leaves; `wait` says nothing was drawn
            return
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            self.sent = True
        except OSError:  # the child is gone (its message is on stderr); `wait` says so
            pass

    def wait(self) -> bool:
        """Wait for the child; True if it drew every figure (sent, and it exited 0)."""
        return self._wait() == 0 and self.sent

    def _wait(self) -> int | None:
        if not self.pid:
            return None
        _, status = os.waitpid(self.pid, 0)
        self.pid = 0
        return os.WEXITSTATUS(status) if os.WIFEXITED(status) else None

    def close(self) -> None:
        """Without a result sent (an interrupt, an error): the child reads end-of-file and leaves."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        self._wait()


def _drawer_child(r: int, w: int) -> None:
    os.close(w)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # the import this child exists to do early

    # matplotlib's objects live until this child exits: frozen, no collection walks them; and
    # the drawing runs without the collector (~5 % of its CPU in collections that free little
    # before the child exits: the figures' cycles, a few MB each, go with the process)
    gc.freeze()
    gc.disable()

    with os.fdopen(r, "rb") as f:
        try:
            res, out = pickle.load(f)
        except EOFError:  # the parent sent nothing: no figures wanted
            return
    figures(res, out)
