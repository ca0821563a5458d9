"""The `vsvd-mj` command line: a thin layer over the Python API.

Bad input exits 2 with one message (file, key, value, allowed range) and no traceback; a run
that diverges exits 3 after writing what it had; one interrupted by SIGINT or SIGTERM (run, paper,
rig, sweep, manoeuvres) stops between chunks of its step loop, writes what it had marked "interrupted"
(`vsvd_mj.interrupt`) and exits 130 or 143; `--debug` shows the traceback instead.

Viewers: `run --rrd FILE` writes a Rerun recording (`vsvd_mj.rerun`), `run --rerun-spawn`
streams it to a Rerun viewer, `run --viewer [VARIANT]` replays one car variant in MuJoCo's own
viewer, `view FILE` opens a recording. Where no display exists (no DISPLAY / WAYLAND_DISPLAY),
`--rerun-spawn` and `--viewer` print why on stderr and the run goes on (exit code unchanged);
`view` prints the command to open the file elsewhere and exits 0. Rerun is imported only when a
recording is asked for.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from . import interrupt
from .errors import VsvdError, VsvdInputError
from .interrupt import Interrupted


def _positive_float_list(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
    if not vals:
        raise argparse.ArgumentTypeError("needs at least one number")
    return vals


def cmd_run(args) -> int:
    from . import api
    from .output import ensure_out_dir, table

    scenario = api.load_scenario(args.scenario)
    scenario = api.with_strut_model(scenario.with_variants(args.variant), args.strut)
    if scenario.manoeuvre:
        return _run_manoeuvre(scenario, args)
    out = ensure_out_dir(args.out)
    viewers = _check_viewers(args, scenario)  # bad --rrd / --viewer refused here, before any simulation
    video = _check_video(args, scenario)
    begun = _announce(f"{scenario.name}: running {len(scenario.variants)} variant(s), {scenario.duration:g} s each "
                      f"-> {out}/")
    t0 = time.perf_counter()
    try:
        res = api.run(scenario, progress=begun)
    except Interrupted as e:
        _keep_partial(e, lambda partial: partial.write(out), out)
        raise
    wall = time.perf_counter() - t0
    summary = res.write(out)
    print(f"{scenario.name}: {len(res)} variant(s), {scenario.duration:g} s simulated in {wall:.2f} s wall "
          f"-> {out}/")
    print(table(summary))
    if not scenario.road.flat:  # ride on a road (issue 15): its table and figure
        from .ride import plot as plot_ride
        from .ride import table as ride_table

        plot_ride(out / "ride.png", res.variants.values())
        print(ride_table(summary))
        print(f"ride figure -> {out}/ride.png")
    _run_viewers(res, viewers)
    _write_video(res, video)
    for v in res.variants.values():
        if not v.complete:
            print(f"vsvd-mj: error: {v.error} (rows up to then kept; summary.json marks it incomplete)",
                  file=sys.stderr)
            return 3
    return 0


def _started(line: str) -> None:
    """The first line of a long command, out at once (a pipe would hold it): the run has begun."""
    print(line, flush=True)


def _progress(variant: str) -> None:
    print(f"  {variant} ...", flush=True)


def _announce(line: str):
    """A progress callback that says ``line`` (`_started`) at the first variant's start, i.e. once every
    controller and plant is built: a bad option is then the command's only output."""
    said = []

    def progress(variant: str) -> None:
        if not said:
            _started(line)
            said.append(True)
        _progress(variant)

    return progress


def _keep_partial(e: Interrupted, write, out, marker: str = "summary.json") -> None:
    """Write an interrupted run's partial result (if it has one) and say where, on the exception."""
    if e.partial is None:
        return
    write(e.partial)
    e.detail = f"{e.detail}; what it had is in {out}/ ({marker}: complete false, reason interrupted)"


def cmd_paper(args) -> int:
    from . import paper

    args.viewer = None
    sc = paper.paper_scenario(args.strut, args.scenario)  # bad input refused before any simulation
    viewers = _check_viewers(args, sc)
    video = _check_video(args, sc)
    begun = _announce(f"paper step steer: running -> {args.out}/")
    try:
        t = paper.main(args.out, strut_model=args.strut, scenario=args.scenario, progress=begun)
    except Interrupted as e:
        _keep_partial(e, lambda partial: None, args.out)  # paper.main wrote it
        raise
    res = t["result"]
    _run_viewers(res, viewers)
    print(f"{res.scenario.name} ({res.scenario.strut_model} struts): simulation {t['simulation']:.2f} s, "
          f"figures and report {t['figures']:.2f} s -> {args.out}/ (CSVs, summary.json, fig11-fig22 PNGs, report.md)")
    print((Path(args.out) / "report.md").read_text())
    _write_video(res, video)
    if args.compare_struts:
        t0 = time.perf_counter()
        table = paper.compare_struts(Path(args.out))
        print(f"inside rear Fz, on/off minus uncontrolled, per strut model ({time.perf_counter() - t0:.1f} s; "
              f"strut_models.png, strut_models.md):")
        print(table)
    incomplete = [v.error for v in res.variants.values() if not v.complete]
    for e in incomplete:
        print(f"vsvd-mj: error: {e}", file=sys.stderr)
    return 3 if incomplete else 0


RIG_KEYS = {"k1": "--k1", "k2": "--k2", "c_list": "--c", "freqs": "--freq"}


def cmd_rig(args) -> int:
    from .output import ensure_out_dir
    from .rig import rig_main

    out = ensure_out_dir(args.out)
    try:
        r = rig_main(args.k1, args.k2, args.c, args.freq, str(out),
                     started=lambda n: _started(f"strut rig: running {n} runs -> {out}/"))
    except Interrupted as e:
        _keep_partial(e, lambda partial: None, out)  # rig_main wrote it
        raise
    except VsvdInputError as e:
        if e.key not in RIG_KEYS:
            raise
        # the API's argument names as the command line spells them
        raise VsvdInputError(str(e).split(": ", 2)[-1], source=e.source, key=RIG_KEYS[e.key]) from None
    rows = r["rows"]
    print(f"strut rig: k1 = {args.k1:g} N/m, k2 = {args.k2:g} N/m; {len(rows['f_hz'])} runs -> {r['csv']}, {r['png']}")
    print(f"{'f Hz':>7}{'c N s/m':>11}{'k_eq sim':>11}{'theory':>11}{'c_eq sim':>11}{'theory':>11}")
    for i in range(len(rows["f_hz"])):
        print(f"{rows['f_hz'][i]:>7.3g}{rows['c'][i]:>11.4g}{rows['k_eq_sim'][i]:>11.1f}{rows['k_eq_theory'][i]:>11.1f}"
              f"{rows['c_eq_sim'][i]:>11.1f}{rows['c_eq_theory'][i]:>11.1f}")
    print(f"largest deviation from Eq. 4-5: k_eq {r['max_err_k_pct']:.2f} %, c_eq {r['max_err_c_pct']:.2f} %")
    return 0


def _warn(msg: str) -> None:
    print(f"vsvd-mj: warning: {msg}", file=sys.stderr)


def _check_viewers(args, scenario) -> dict:
    """Check --rrd, --rerun-spawn and --viewer before the run; say now what cannot be done here."""
    want = {"rrd": None, "spawn": False, "viewer": None}
    if not (args.rrd or args.rerun_spawn or args.viewer is not None):
        return want  # nothing imported: a plain run never touches vsvd_mj.rerun (nor rerun)
    from . import rerun as rerun_log

    if args.rrd:
        want["rrd"] = rerun_log.check_rrd_path(args.rrd)
    if args.rerun_spawn:
        why = rerun_log.display_problem()
        if why:
            then = f"writing {args.rrd} only" if args.rrd else "nothing to stream to (--rrd FILE keeps a recording)"
            _warn(f"--rerun-spawn: {why}, so no Rerun viewer is started; {then}")
        else:
            want["spawn"] = True
    if args.viewer is not None:
        cars = [v.name for v in scenario.variants if v.plant == "car"]
        name = rerun_log.pick_viewer_variant([v.name for v in scenario.variants], args.viewer, cars=cars)
        why = rerun_log.mujoco_viewer_problem()
        if why:
            then = (f"open {args.rrd} where there is a display: vsvd-mj view {args.rrd}" if args.rrd else
                    "write a recording with --rrd FILE and open it where there is a display: vsvd-mj view FILE")
            _warn(f"--viewer: {why}, so MuJoCo's viewer cannot open; the run goes on without it ({then})")
        else:
            want["viewer"] = name
    want["follow"] = None
    if getattr(args, "rrd_follow", None):
        cars = [v.name for v in scenario.variants if v.plant == "car"]
        want["follow"] = rerun_log.pick_viewer_variant([v.name for v in scenario.variants], args.rrd_follow,
                                                       cars=cars, key="--rrd-follow")
    if want["rrd"] or want["spawn"]:
        want["recorder"] = rerun_log.BackgroundRecorder()  # imports rerun on another core during the run
    return want


def _run_viewers(res, want: dict) -> None:
    if not (want["rrd"] or want["spawn"] or want["viewer"]):
        return
    from . import rerun as rerun_log

    if want["rrd"] or want["spawn"]:
        info = want["recorder"].write(res, want["rrd"], spawn=want["spawn"], follow=want["follow"])
        where = [str(info["path"])] if info["path"] else []
        where += ["a Rerun viewer"] if info["spawned"] else []
        if where:
            print(f"recording: {info['entities']} entities -> {' and '.join(where)} in {info['seconds']:.2f} s")
    if want["viewer"]:
        print(f"MuJoCo viewer: replaying {want['viewer']!r}; close its window to finish")
        rerun_log.replay_in_mujoco_viewer(res[want["viewer"]])


def cmd_view(args) -> int:
    from . import rerun as rerun_log

    path = rerun_log.check_recording_file(args.file)
    if args.screenshot:
        return _view_screenshot(path, args)
    why = rerun_log.display_problem()
    if why:
        cmds = " or ".join(f"`{c}`" for c in rerun_log.view_commands(path))
        print(f"{why}, so the Rerun viewer cannot open here. On a machine with a display, open the recording "
              f"with {cmds} (or `vsvd-mj view {path}`).")
        return 0
    return rerun_log.open_viewer(path)


# -- view --screenshot: the headless Rerun viewer (issue 14) -------------------------------------
def _view_screenshot(path, args) -> int:
    from . import rerun as rerun_log

    if why := rerun_log.vulkan_problem():
        raise VsvdInputError(f"the headless Rerun viewer needs a Vulkan device: {why}", key="--screenshot")
    try:
        s = rerun_log.screenshot(path, args.screenshot, at=args.time)
    except (RuntimeError, TimeoutError) as e:  # the viewer did not start, or did not load in time
        if args.debug:
            raise
        print(f"vsvd-mj: error: {path}: --screenshot: {e}", file=sys.stderr)
        return 1
    print(f"{path}: {len(s.views)} views loaded; time cursor at {s.time:g} s of {s.time_range[0]:g}-"
          f"{s.time_range[1]:g} s -> {s.png} ({s.seconds:.1f} s)")
    return 0


def cmd_sweep(args) -> int:
    from .sweep.command import cmd_sweep as run

    return run(args)


def cmd_study(args) -> int:
    from .study import run_study

    r = run_study(args.out, quick=args.quick, workers=args.workers, keep_runs=args.keep_runs)
    rows = r["rows"]
    print(f"study: {len(r['cases'])} case(s), {len(rows)} rows in {r['seconds']:.1f} s -> {args.out}/study.parquet, "
          f"study.csv, study.md, fig_a/b/c/d PNGs")
    bad = [x for x in rows if not x["complete"]]
    for x in bad:
        print(f"vsvd-mj: error: {x['strut_model']} {x['speed_kph']:g} km/h {x['amplitude']:g} rad, variant "
              f"{x['variant']} did not complete", file=sys.stderr)
    return 3 if bad else 0


# --- standard manoeuvres (issue 13) -------------------------------------------------------------

def _run_manoeuvre(scenario, args) -> int:
    """`vsvd-mj run` on a scenario with a [manoeuvre] table: the standard's runs and metrics."""
    from .manoeuvres import runner

    if args.rrd or args.rerun_spawn or args.viewer is not None or getattr(args, "video", None):
        raise VsvdInputError("recordings, videos and the viewer are not available for manoeuvre scenarios yet",
                             key="--rrd/--rerun-spawn/--viewer/--video")
    t0 = time.perf_counter()
    m = runner.run_manoeuvre(scenario, args.out)
    print(f"{scenario.name}: {len(m['metrics'])} variant(s) in {time.perf_counter() - t0:.1f} s wall -> {args.out}/ "
          f"(CSVs, summary.json with the metrics, {m['standard']}.png)")
    print(runner.table(m))
    bad = [v.error for v in m["result"].variants.values() if not v.complete]
    for e in bad:
        print(f"vsvd-mj: error: {e}", file=sys.stderr)
    return 3 if bad else 0


def cmd_manoeuvres(args) -> int:
    from .manoeuvres import runner

    t0 = time.perf_counter()
    done = runner.run_all(args.out, only=args.only)
    print(f"{len(done)} manoeuvre(s) in {time.perf_counter() - t0:.1f} s -> {args.out}/manoeuvres.md, "
          f"manoeuvres.csv")
    print(runner.table(done))
    bad = [f"{m['scenario']}/{n}" for m in done for n, v in m["metrics"].items() if v.get("incomplete")]
    for b in bad:
        print(f"vsvd-mj: error: {b} did not complete", file=sys.stderr)
    return 3 if bad else 0


def _manoeuvres_parser(sub) -> None:
    mp = sub.add_parser("manoeuvres", help="run the standard manoeuvres (ISO 7401, 4138, 3888-2, sine with dwell, "
                                           "mu-split braking) on every variant; one table of their metrics",
                        description="Run every scenario of scenarios/ named by a standard (iso7401_step, "
                                    "iso7401_frequency, iso4138_circle, iso3888_2_lane_change, sine_with_dwell, "
                                    "mu_split_braking) with the paper's controller variants into DIR/<name>/ "
                                    "(CSVs, summary.json with the metrics, a figure) and write DIR/manoeuvres.md "
                                    "and DIR/manoeuvres.csv: every metric per manoeuvre and variant.")
    mp.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    mp.add_argument("--only", action="append", metavar="NAME", help="run only this manoeuvre (repeatable)")
    mp.set_defaults(func=cmd_manoeuvres, interruptible=True)

# --- end of standard manoeuvres ----------------------------------------------------------------


BENCH_REPEATS = {"--repeats": (1, 100), "--cold-repeats": (1, 20)}
"""Allowed repeats of `bench`: each per-step repeat runs four variants of the paper scenario (~10 s),
each cold one three fresh processes (~10 s); more than these is hours, not a benchmark."""


def cmd_bench(args) -> int:
    for key, value in (("--repeats", args.repeats), ("--cold-repeats", args.cold_repeats)):
        lo, hi = BENCH_REPEATS[key]
        if not lo <= value <= hi:
            raise VsvdInputError(f"{value!r} is out of range; allowed a whole number in [{lo}, {hi}]", key=key)
    if args.sweep:
        from .sweep.bench import main as sweep_bench

        return sweep_bench(repeats=args.repeats, json_path=args.json)
    from .bench import main as bench_main

    return bench_main(repeats=args.repeats, json_path=args.json, peer_name=args.peer, cold=not args.no_cold,
                      cold_repeats=args.cold_repeats, gym=args.gym, phases_only=args.phases)


# ---- vsvd-mj tune (issue 18: the Gymnasium environment, CMA-ES) ----------------------------------

def _range_arg(text: str) -> tuple[float, float] | None:
    """LO,HI (or one value: fixed; 'scenario': the scenario's own) for the environment's ranges."""
    if text == "scenario":
        return None
    vals = _positive_float_list(text)
    if len(vals) not in (1, 2):
        raise argparse.ArgumentTypeError(f"{text!r} is not LO,HI or one value")
    return (vals[0], vals[-1])


def cmd_tune(args) -> int:
    try:
        from .gym.tune import TuneSettings, tune
    except ModuleNotFoundError as e:
        raise VsvdInputError(f"{e}", key="tune") from None
    env = {"channels": args.channels, "brake_max": args.brake_max}
    for name in ("amplitude", "speed_kph", "mu"):
        value = getattr(args, name)
        if value is not False:  # False: not given, the environment's default range
            env[name] = value
    if args.strut:
        env["strut_model"] = args.strut
    if args.both_turns:
        env["both_turns"] = True
    settings = TuneSettings(generations=args.generations, population=args.population, episodes=args.episodes,
                            held_out=args.held_out, seed=args.seed, workers=args.workers, sigma0=args.sigma, env=env)
    rec = tune(args.controller, args.scenario, args.out, settings, progress=print)
    s, b = rec["start"], rec["best"]
    print(f"tune {args.controller}: {len(rec['history'])} generations in {rec['wall_s']:.1f} s -> {args.out}/ "
          f"(tuned.toml, tune.json, convergence.png{', policy.npz' if args.controller == 'policy' else ''})")
    print(f"mean return  training {s['train']:.4f} -> {b['train']:.4f}   held out {s['held_out']:.4f} -> "
          f"{b['held_out']:.4f}")
    if "options" in b:
        print("  ".join(f"{k} {s['options'][k]:.4g} -> {v:.4g}" for k, v in b["options"].items()))
    return 0


def _tune_parser(sub) -> None:
    t = sub.add_parser("tune", help="tune a controller's options (or a linear policy) by CMA-ES on the Gymnasium "
                                    "environment's return",
                       description="CMA-ES (the cma package) over a controller's numeric options (dyc: gain_error, "
                                   "gain_rate, moment_scale; onoff: deadband, dwell) or a linear policy's weights "
                                   "(policy), on the mean return of vsvd_mj/VsvdCar-v0 over seeded episodes of the "
                                   "scenario, its manoeuvre drawn within the ranges; writes DIR/tuned.toml (a variant "
                                   "table for a scenario), DIR/tune.json, DIR/convergence.png (and DIR/policy.npz). "
                                   "Needs the [rl] extra.")
    t.add_argument("controller", metavar="CONTROLLER", help="dyc, onoff or policy")
    t.add_argument("--scenario", required=True, metavar="FILE", help="scenario TOML file (its car, road and steering)")
    t.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    t.add_argument("--generations", type=int, default=10, help="CMA-ES generations (default %(default)s)")
    t.add_argument("--population", type=int, default=8, help="candidates per generation (default %(default)s)")
    t.add_argument("--episodes", type=int, default=4, help="training episodes per candidate (default %(default)s)")
    t.add_argument("--held-out", type=int, default=4, help="held-out episodes at the end (default %(default)s)")
    t.add_argument("--seed", type=int, default=0, help="first training seed, and CMA-ES's (default %(default)s)")
    t.add_argument("--workers", type=int, default=0, help="worker processes (default 0: this process)")
    t.add_argument("--sigma", type=float, help="initial CMA-ES step size (default: 0.5 for options in log space, "
                                               "0.3 for policy weights)")
    t.add_argument("--channels", choices=["all", "paper"], default="all",
                   help="action channels of the environment and the policy (default %(default)s)")
    t.add_argument("--brake-max", type=float, default=1000.0, help="brake force of a full action, N (default 1000)")
    t.add_argument("--strut", metavar="MODEL", help="strut model: chain, chain-yield, equivalent (default the "
                                                    "scenario's)")
    t.add_argument("--both-turns", action="store_true",
                   help="also draw each episode's turn direction (the steering mirrored half the time)")
    for name, unit in (("amplitude", "rad"), ("speed_kph", "km/h"), ("mu", "")):
        t.add_argument(f"--{name.replace('_', '-')}", dest=name, type=_range_arg, default=False, metavar="LO,HI",
                       help=f"range of the episodes' {name} {unit} (one value: fixed; 'scenario': the scenario's "
                            "own; default the environment's)")
    t.set_defaults(func=cmd_tune)


def cmd_mjcf(args) -> int:
    from .mjcf import default_vehicle_xml
    from .output import write_text_atomic

    xml = default_vehicle_xml()
    if args.out == "-":
        sys.stdout.write(xml)
    else:
        write_text_atomic(Path(args.out), xml)
        print(f"wrote {args.out}")
    return 0


def _recording_args(p: argparse.ArgumentParser) -> None:
    """--rrd and --rerun-spawn, the same on every command that runs variants."""
    p.add_argument("--rrd", metavar="FILE",
                   help="also write a Rerun recording of every variant (a .rrd file: time series, 3D cars and tire "
                        "forces, a default layout); open it with vsvd-mj view FILE")
    p.add_argument("--rerun-spawn", action="store_true",
                   help="also stream the recording to a Rerun viewer it starts (needs a display)")
    p.add_argument("--rrd-follow", metavar="VARIANT",
                   help="the car variant the recording's 3D view follows (default: the first car variant)")


# -- videos (issue 14) ----------------------------------------------------------------------------
def _video_args(p: argparse.ArgumentParser) -> None:
    """--video and --video-variant, the same on run and paper."""
    p.add_argument("--video", metavar="FILE.mp4",
                   help="also render one car variant to an MP4 (MuJoCo offscreen, chase camera, tire force arrows, "
                        "overlay of time, speed and inside rear Fz; real time); needs imageio-ffmpeg")
    p.add_argument("--video-variant", metavar="VARIANT", help="the car variant of --video (default: the first car)")
    p.add_argument("--video-speed", type=float, default=1.0, metavar="X",
                   help="playback speed of --video: 1 real time (default), 0.5 slow motion")


def _check_video(args, scenario) -> tuple | None:
    """(path, variant) for --video, checked before the run; None without --video."""
    if not getattr(args, "video", None):
        if getattr(args, "video_variant", None):
            raise VsvdInputError("needs --video FILE.mp4", key="--video-variant")
        return None
    from . import video
    from .errors import check_range
    from .rerun import pick_viewer_variant

    path = video.check_video_path(args.video)
    check_range(args.video_speed, 0.01, 100.0, key="--video-speed", source="command line")
    cars = [v.name for v in scenario.variants if v.plant == "car"]
    name = pick_viewer_variant([v.name for v in scenario.variants], args.video_variant, cars=cars,
                               key="--video-variant")
    if why := video.render_problem():
        raise VsvdInputError(why, key="--video")
    return path, name, args.video_speed


def _write_video(res, want: tuple | None) -> None:
    if want is None:
        return
    from . import video

    path, name, speed = want
    info = video.render_video(res[name], path, speed=speed)
    print(f"video: {name!r}, {info['frames']} frames {info['size'][0]}x{info['size'][1]} at {info['fps']:g} fps "
          f"-> {info['path']} in {info['seconds']:.1f} s")


# -- tire curves (issue 14) -----------------------------------------------------------------------
def cmd_tire(args) -> int:
    from .tire_curves import tire_main

    r = tire_main(args.tir, args.out)
    print(r["properties"].text())
    print(f"-> {r['png']}, {r['md']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="vsvd-mj",
        description="MuJoCo vehicle testbed for variable stiffness and damping (VSVD) suspension, MR-damper "
                    "and fuzzy direct yaw-moment control (after Xu & Ahmadian 2013).")
    p.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    # --debug after the subcommand too; SUPPRESS so that its absence there keeps the top level's value
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show tracebacks instead of one-line errors")
    add_parser = sub.add_parser

    def _sub(*a, **kw):
        return add_parser(*a, parents=[common], **kw)

    sub.add_parser = _sub

    r = sub.add_parser("run", help="run a scenario's variants, write one CSV per variant and summary.json",
                       description="Run every variant of a scenario TOML file (or those named with --variant) and "
                                   "write DIR/<variant>.csv (SI units, ISO 8855 axes; columns as in docs/design.md §4) "
                                   "and DIR/summary.json; "
                                   "print a short table.")
    r.add_argument("scenario", help="scenario TOML file, e.g. scenarios/paper_step_steer.toml")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    r.add_argument("--variant", action="append", metavar="NAME", help="run only this variant (repeatable)")
    r.add_argument("--strut", metavar="MODEL", help="strut model for every car variant: chain, chain-yield, equivalent")
    _recording_args(r)
    r.add_argument("--viewer", nargs="?", const="", metavar="VARIANT",
                   help="replay one car variant (default: the first) in MuJoCo's viewer after the run (needs a "
                        "display; without one, a warning and the run goes on)")
    _video_args(r)
    r.set_defaults(func=cmd_run, interruptible=True)

    w = sub.add_parser("view", help="open a Rerun recording (.rrd) in the Rerun viewer",
                       description="Open a recording written by `vsvd-mj run --rrd FILE` in the Rerun viewer. "
                                   "Without a display, print the command to open it elsewhere and exit 0.")
    w.add_argument("file", metavar="FILE", help="a .rrd file")
    # -- issue 14: screenshots from the headless viewer, for machines without a display
    w.add_argument("--screenshot", metavar="PNG",
                   help="instead of opening a window, load FILE in a headless Rerun viewer (needs a Vulkan device; "
                        "without a GPU, Mesa's lavapipe: apt-get install mesa-vulkan-drivers) and save it as PNG")
    w.add_argument("--time", type=float, metavar="SECONDS",
                   help="with --screenshot: put the time cursor here (default: the end of the recording)")
    w.set_defaults(func=cmd_view)

    pp = sub.add_parser("paper", help="run the paper's four vehicles (and both controllers together), draw Figs. 11-22",
                        description="Run every variant of scenarios/paper_step_steer.toml, write the CSVs and "
                                    "summary.json, the paper's Figs. 11-22 as PNGs (figNN_*.png) and report.md, a "
                                    "table of the paper's reported values beside this run's.")
    pp.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    pp.add_argument("--scenario", metavar="FILE",
                    help="a scenario of the paper's shape instead of scenarios/paper_step_steer.toml, e.g. "
                         "scenarios/paper_step_steer_limit.toml")
    pp.add_argument("--strut", metavar="MODEL", help="strut model: chain (default), chain-yield, equivalent")
    pp.add_argument("--compare-struts", action="store_true",
                    help="also run uncontrolled and onoff on every strut model: strut_models.png and .md")
    _recording_args(pp)
    _video_args(pp)
    pp.set_defaults(func=cmd_paper, interruptible=True)

    from .params import StrutParams
    from .rig import DEFAULT_C, DEFAULT_FREQS

    rg = sub.add_parser("rig", help="the paper's Fig. 1 strut in MuJoCo: identified k_eq, c_eq against Eq. 4-5",
                        description="Simulate one VSVD strut (k1 in series with k2 parallel to c, the same chain "
                                    "as the car) under sinusoidal displacement, identify the equivalent stiffness "
                                    "and damping from the steady-state force and displacement phasors, and write "
                                    "DIR/rig.csv (f_hz, c, k_eq_sim, c_eq_sim, k_eq_theory, c_eq_theory), "
                                    "DIR/rig.png (like the paper's Figs. 3-4) and DIR/summary.json.")
    rg.add_argument("--k1", type=float, default=StrutParams.k1, help="series spring, N/m (default %(default)g)")
    rg.add_argument("--k2", type=float, default=StrutParams.k2,
                    help="spring beside the damper, N/m (default %(default)g)")
    rg.add_argument("--c", type=_positive_float_list, default=list(DEFAULT_C), metavar="C1,C2,...",
                    help="damper coefficients, N s/m (default %(default)s)")
    rg.add_argument("--freq", type=_positive_float_list, default=list(DEFAULT_FREQS), metavar="F1,F2,...",
                    help="excitation frequencies, Hz (default %(default)s)")
    rg.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    rg.set_defaults(func=cmd_rig, interruptible=True)

    tr = sub.add_parser("tire", help="a tire file's curves (Fx-κ, Fy-α, friction ellipse, Mz-α) and key numbers",
                        description="Read a Magic Formula 5.2 .tir file with the simulation's tire model and write "
                                    "DIR/tire_curves.png (Fx-κ and Fy-α at several loads, the Fy-Fx friction ellipse, "
                                    "Mz-α: like the paper's Figs. 9-10) and DIR/tire_properties.md (μx, μy, Kxκ, Kyα, "
                                    "pneumatic trail, relaxation lengths, vertical stiffness at FNOMIN), also printed.")
    tr.add_argument("tir", metavar="FILE.tir", help="an MF 5.2 tire property file, e.g. assets/tires/*.tir")
    tr.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    tr.set_defaults(func=cmd_tire)

    sw = sub.add_parser("sweep", help="run a scenario over a grid or a sample of parameters on a dask cluster",
                        description="Run every case of a sweep TOML file (a base scenario, a [grid] of 'table.key' = "
                                    "[values] and/or a [sample] of ranges and choices) on a local dask.distributed "
                                    "cluster or an existing one (--scheduler), and write DIR/results.parquet, "
                                    "DIR/sweep.csv and DIR/sweep.json: one row per case and variant. Rerun into the "
                                    "same DIR to compute only the cases not yet there.")
    from .sweep.command import add_arguments

    add_arguments(sw)
    sw.set_defaults(func=cmd_sweep, interruptible=True)

    st = sub.add_parser("study",
                        help="the paper's step steer across the handling range: study.parquet, figures, study.md",
                        description="Run the paper's manoeuvre over amplitude (0.01-0.10 rad), speed (60, 80, 100 "
                                    "km/h), "
                                    "strut model and DYC brake limit (1000, 3000 N) with every variant (desired, "
                                    "uncontrolled, onoff, dyc, dyc_onoff, coordinated) on the sweep engine, and write "
                                    "DIR/study.parquet, study.csv, figures (a)-(d) and study.md.")
    st.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    st.add_argument("--quick", action="store_true",
                    help="a subset: 4 amplitudes (0.02, 0.04, 0.06, 0.1 rad), 80 km/h, three strut models, 1000 N")
    st.add_argument("--workers", type=int, default=2, metavar="N", help="worker processes (default 2; 0 runs here)")
    st.add_argument("--keep-runs", action="store_true", help="also keep every case's CSVs in DIR/runs/case_NNN/")
    st.set_defaults(func=cmd_study)
    _manoeuvres_parser(sub)

    b = sub.add_parser("bench", help="per-step cost of each variant's loop against a bare mj_step loop; start-up",
                       description="Measure, in one process, the per-step cost of every variant of the paper "
                                   "scenario (tires, struts, controllers, recording) against a bare mj_step loop of "
                                   "the same model, the warm paper run, and fresh `vsvd-mj run` / `vsvd-mj paper` "
                                   "processes against a fresh `python -c 'import mujoco, numpy'`.")
    b.add_argument("--repeats", type=int, default=5,
                   help="repeats of the per-step measurement, or with --sweep the passes on 1 and on 2 workers "
                        "(default 5)")
    b.add_argument("--cold-repeats", type=int, default=3, help="repeats of the fresh-process timings (default 3)")
    b.add_argument("--no-cold", action="store_true", help="skip the fresh-process timings")
    b.add_argument("--json", metavar="FILE", help="also write every number to FILE (JSON)")
    b.add_argument("--peer", choices=["commonroad"],
                   help="also time the CommonRoad multi-body model on a 0.02 rad step steer (needs the [peers] extra)")
    b.add_argument("--gym", action="store_true",
                   help="also the Gymnasium environment's steps per second, single and vectorised (needs the [rl] "
                        "extra)")
    b.add_argument("--phases", action="store_true",
                   help="instead: where one physics step's time goes, each phase of the compiled step timed alone "
                        "(tires, Magic Formula, contact, struts, ...) against mj_step1 + mj_step2")
    b.add_argument("--sweep", action="store_true",
                   help="instead: sweep throughput, cases/s on 2 LocalCluster workers against 1 (24 short cases), "
                        "and the CPU per case of the workers and of the client and scheduler")
    b.set_defaults(func=cmd_bench)

    _tune_parser(sub)

    m = sub.add_parser("mjcf", help="write the car's MJCF generated from the default parameters",
                       description="Generate the MJCF car from vsvd_mj.params and the default tire file "
                                   "(assets/vehicle.xml is this output).")
    m.add_argument("--out", default="-", help="file to write, or - for standard output (default)")
    m.set_defaults(func=cmd_mjcf)
    return p


def main(argv: list[str] | None = None) -> int:
    if argv is None:  # the `vsvd-mj` program itself, not a caller in its own process
        import gc

        # The ~130 000 objects of the imports (numpy, numba, MuJoCo) are kept for the whole
        # process; frozen, the garbage collector no longer walks them at each full collection
        # (~15-35 ms each, about 5 % of a fresh `vsvd-mj run`). Not for in-process callers
        # (tests): freezing keeps whatever garbage exists at that moment for good.
        gc.freeze()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        if getattr(args, "interruptible", False):
            with interrupt.deferred():  # SIGINT/SIGTERM: stop between chunks, keep the rows (vsvd_mj.interrupt)
                return args.func(args)
        return args.func(args)
    except Interrupted as e:
        if args.debug:
            raise
        print(f"vsvd-mj: {e}", file=sys.stderr)
        return e.exit_code
    except VsvdError as e:
        if args.debug:
            raise
        print(f"vsvd-mj: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("vsvd-mj: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `vsvd-mj ... | head`: the reader left; stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


__all__ = ["VsvdInputError", "build_parser", "main"]

if __name__ == "__main__":
    sys.exit(main())
