"""Run a standard manoeuvre scenario end to end, and all of them (`vsvd-mj manoeuvres`).

A scenario with a `[manoeuvre]` table names its standard (`standard = "iso7401_step"`, ...). Its
module's `prepare` turns the scenario into the runs the standard asks for (finding amplitudes,
laying out the cones, giving the driver its path), then every variant runs, `evaluate` computes
the standard's metrics per variant from the results, and the outputs are written: the CSVs,
summary.json (with `manoeuvre`: the standard and its settings, and `metrics`: per variant), the
figure `<standard>.png`. `run_all` does this for every manoeuvre file and writes one table of
every metric per manoeuvre and variant, `manoeuvres.md` and `manoeuvres.csv`.
"""

from __future__ import annotations

import io
import json
import math
import time
from pathlib import Path

from .. import interrupt
from ..errors import VsvdInputError, did_you_mean
from ..interrupt import Interrupted
from ..output import atomic_path, ensure_out_dir, write_outputs, write_text_atomic
from ..scenario import ROOT, Scenario, load_scenario
from . import braking, iso3888, iso4138, iso7401, swd

STANDARDS = {"iso7401_step": iso7401, "iso7401_frequency": iso7401, "iso4138_circle": iso4138,
             "iso3888_2_lane_change": iso3888, "sine_with_dwell": swd, "mu_split_braking": braking}
"""`[manoeuvre] standard` -> the module that prepares, evaluates and draws it."""
FILES = ("iso7401_step", "iso7401_frequency", "iso4138_circle", "iso3888_2_lane_change", "sine_with_dwell",
         "mu_split_braking")
"""The manoeuvre scenarios under scenarios/, in the order `run_all` runs them."""


def module(sc: Scenario):
    name = sc.manoeuvre.get("standard")
    if name not in STANDARDS:
        raise VsvdInputError(f"{name!r} is not one of {sorted(STANDARDS)}" + did_you_mean(str(name), STANDARDS),
                             source=sc.source, key="manoeuvre.standard")
    return STANDARDS[name]


def validate(sc: Scenario) -> None:
    """Build every variant's controllers and plants once (their options checked) before any simulation."""
    from ..sim import validate_scenario

    validate_scenario(sc)


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def run_manoeuvre(sc: Scenario | str | Path, out: str | Path | None = None, *, figure: bool = True,
                  more: bool = True) -> dict:
    """Prepare, run and evaluate one manoeuvre scenario; write its outputs into `out` (if given).

    `more=False` skips the further runs some standards need for their figure of merit (the ISO
    3888-2 speed search, the rest of the sine-with-dwell series).

    Returns {"scenario", "standard", "settings", "metrics": {variant: {...}}, "result", "summary"}.
    """
    from ..api import run

    if not isinstance(sc, Scenario):
        sc = load_scenario(sc)
    mod = module(sc)
    validate(sc)
    prepared, notes = mod.prepare(sc)
    res = run(prepared)
    metrics = {}
    for name, r in res.items():
        try:
            metrics[name] = {k: _clean(v) for k, v in mod.evaluate(r, prepared, notes).items()}
        except (ValueError, IndexError) as e:  # a run that never did what the metric needs
            metrics[name] = {"error": f"metrics not computable: {e}"}
        if not r.complete:
            metrics[name]["incomplete"] = True
    if more and hasattr(mod, "more_metrics"):  # further runs the standard's figure of merit needs
        for name, extra in mod.more_metrics(prepared, notes, metrics).items():
            metrics[name].update({k: _clean(v) for k, v in extra.items()})
    settings = {k: v for k, v in notes.items() if k not in ("cones", "lanes", "path")}
    summary = None
    if out is not None:
        out = ensure_out_dir(out)
        extra = {"manoeuvre": {"standard": sc.manoeuvre["standard"], "settings": settings}, "metrics": metrics}
        summary = write_outputs(res.variants.values(), out, scenario_name=sc.name, scenario_source=sc.source,
                                extra=extra)
        if figure:
            draw(mod, res, prepared, notes, out / f"{sc.manoeuvre['standard']}.png")
    return {"scenario": sc.name, "standard": sc.manoeuvre["standard"], "settings": settings, "metrics": metrics,
            "result": res, "summary": summary}


def draw(mod, res, sc: Scenario, notes: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 6.5))
    mod.figure(dict(res.items()), sc, notes, fig)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)


def _fmt(v, key: str = "") -> str:
    if isinstance(v, bool):
        if key == "pass":
            return "pass" if v else "FAIL"
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def table(done: dict) -> str:
    """Fixed-width text: one block per manoeuvre, a row per variant, a column per metric."""
    lines = []
    for m in (done if isinstance(done, list) else [done]):
        keys = sorted({k for v in m["metrics"].values() for k in v})
        settings = ", ".join(f"{k} {_fmt(v)}" for k, v in m["settings"].items() if not isinstance(v, list))
        lines.append(f"{m['scenario']} ({m['standard']}): {settings}")
        w = max(12, *(len(n) for n in m["metrics"]))
        lines.append(f"{'variant':<{w}}" + "".join(f"{k:>{max(len(k), 9) + 2}}" for k in keys))
        for n, v in m["metrics"].items():
            lines.append(f"{n:<{w}}" + "".join(f"{_fmt(v.get(k, ''), k):>{max(len(k), 9) + 2}}" for k in keys))
        lines.append("")
    return "\n".join(lines)


def markdown(done: list) -> str:
    out = ["# Standard manoeuvres: every metric per manoeuvre and variant", "",
           "SI units unless the key says otherwise (`_deg`, `_kph`, `_deg_per_g`); ratios are fractions. "
           "Written by `vsvd-mj manoeuvres`; each manoeuvre's own folder holds its CSVs, summary.json and figure.", ""]
    for m in done:
        keys = sorted({k for v in m["metrics"].values() for k in v})
        out += [f"## {m['scenario']} ({m['standard']})", "",
                "Settings: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in m["settings"].items()), "",
                "| variant | " + " | ".join(f"`{k}`" for k in keys) + " |",
                "|---" * (len(keys) + 1) + "|"]
        for n, v in m["metrics"].items():
            out.append(f"| {n} | " + " | ".join(_fmt(v.get(k, ""), k) for k in keys) + " |")
        out += ["", f"![{m['standard']}]({m['scenario']}/{m['standard']}.png)", ""]
    return "\n".join(out)


def long_csv(done: list) -> str:
    buf = io.StringIO()
    buf.write("manoeuvre,standard,variant,metric,value\n")
    for m in done:
        for n, v in m["metrics"].items():
            for k, x in v.items():
                if x is None:
                    val = ""
                elif isinstance(x, bool):
                    val = int(x)
                else:
                    val = f"{x:.10g}" if isinstance(x, float) else x
                buf.write(f"{m['scenario']},{m['standard']},{n},{k},{val}\n")
    return buf.getvalue()


def run_all(out: str | Path, *, only: list[str] | None = None, folder: Path = ROOT / "scenarios",
            log=print) -> list[dict]:
    """Every manoeuvre scenario into out/<name>/; then out/manoeuvres.md and manoeuvres.csv."""
    out = ensure_out_dir(out)
    names = list(FILES)
    if only:
        for n in only:
            if n not in FILES:
                raise VsvdInputError(f"{n!r} is not one of {list(FILES)}" + did_you_mean(n, FILES), key="--only")
        names = [n for n in FILES if n in only]
    scenarios = [load_scenario(folder / f"{n}.toml") for n in names]  # every file validated before any run
    for sc in scenarios:
        module(sc)
        validate(sc)
    done = []
    running = None  # the manoeuvre being run, for an interruption's note
    try:
        for n, sc in zip(names, scenarios, strict=True):
            t0 = time.perf_counter()
            running = n
            m = run_manoeuvre(sc, out / n)
            running = None
            done.append({k: m[k] for k in ("scenario", "standard", "settings", "metrics")})
            log(f"{n}: {len(m['metrics'])} variant(s) in {time.perf_counter() - t0:.1f} s -> {out / n}/")
    except Interrupted as e:
        # the finished manoeuvres are kept and their table written; the interrupted one wrote nothing
        # (metrics of a cut-off run mean nothing) and the ones after it never started
        _write_tables(out, done, interrupted=running)
        e.detail = (f"{e.detail}; " if e.detail else "") + (
            f"{len(done)} of {len(names)} manoeuvre(s) finished, kept in {out}/ (manoeuvres.md says where it "
            "stopped)")
        raise
    _write_tables(out, done)
    return done


def _write_tables(out: Path, done: list, interrupted: str | bool | None = False) -> None:
    """manoeuvres.md, .csv and .json of the finished manoeuvres; `interrupted` (not False) marks an
    interrupted `run_all`: the name of the manoeuvre that was running, or None (between two)."""
    md = markdown(done)
    if interrupted is not False:
        where = f"while {interrupted} ran" if interrupted else "between two manoeuvres"
        md += (f"\n**Interrupted** {where}: only the {len(done)} manoeuvre(s) above finished; "
               "run `vsvd-mj manoeuvres` again for the rest.\n")
    with interrupt.holding():  # a first signal while the tables are written waits for them
        write_text_atomic(out / "manoeuvres.md", md + "\n")
        write_text_atomic(out / "manoeuvres.csv", long_csv(done))
        write_text_atomic(out / "manoeuvres.json", json.dumps(done, indent=2) + "\n")
