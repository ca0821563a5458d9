"""`run_study`: build and validate every case, run them on the sweep engine, write the outputs.

Outputs in DIR: `study.parquet` (pyarrow) and `study.csv` (the same rows, columns of
`metrics.COLUMNS`), figures `fig_a_inside_rear_gain.png`, `fig_b_yaw_error.png`,
`fig_c_final_speed.png`, `fig_d_tradeoff.png`, and `study.md`. With ``keep_runs`` each case's CSVs go to
`DIR/runs/case_NNN/` (the per-variant CSVs of `vsvd-mj run`).
"""

from __future__ import annotations

import io
import time
from pathlib import Path

from ..errors import VsvdInputError
from ..output import atomic_path, ensure_out_dir, write_text_atomic
from ..scenario import Scenario
from . import engine
from .grid import BASE_SCENARIO, FULL, QUICK, ROW_VARIANTS, StudyGrid, build_cases, variant_name
from .metrics import COLUMNS, variant_metrics


def validate(scenarios: list[Scenario]) -> None:
    """Build every variant's controllers and plants (which checks their options) before anything runs."""
    from ..sim import load_tire, validate_scenario

    tires: dict = {}
    for sc in scenarios:
        validate_scenario(sc, tires.get(sc.tire_file) or tires.setdefault(sc.tire_file, load_tire(sc)))


def case_of(scenario: Scenario) -> dict:
    """The grid values of a study case, read back from its scenario."""
    return {"amplitude": float(scenario.steering.peak), "speed_kph": round(scenario.speed * 3.6, 9),
            "strut_model": scenario.strut_model}


def brake_limits_of(scenario: Scenario) -> list[float]:
    """The DYC brake limits of a study case, from its variant names (``dyc@1000``)."""
    return sorted({float(v.name.split("@", 1)[1]) for v in scenario.variants if "@" in v.name})


def measure_case(res) -> list[dict]:
    """The rows of one case (every variant at every brake limit) from its `RunResult` (on a worker)."""
    scenario = res.scenario
    case = case_of(scenario)
    tire = res.tire  # the one the runs used (a sweep worker's, read once per process)
    mu = min(scenario.mu)

    def peak_mu_y(fz):
        return tire.peak_mu_y(fz, mu)

    desired = res["desired"]
    unc = res["uncontrolled"]
    u_metrics = variant_metrics(unc, desired=desired, uncontrolled=unc, amplitude=case["amplitude"],
                                peak_mu_y=peak_mu_y)
    rows = []
    for b in brake_limits_of(scenario):
        for v in ROW_VARIANTS:
            r = res[variant_name(v, b)]
            m = variant_metrics(r, desired=desired, uncontrolled=unc if r.plant == "car" else None,
                                amplitude=case["amplitude"], peak_mu_y=peak_mu_y)
            rows.append({**case, "brake_max": float(b), "variant": v, "complete": bool(r.complete), **m,
                         "uncontrolled_peak_ay": u_metrics["peak_ay"],
                         "uncontrolled_rl_friction_use": u_metrics["rl_friction_use_max"]})
    return rows


def rows_to_table(rows: list[dict]):
    """The rows as a pyarrow Table with typed columns (`metrics.COLUMNS`)."""
    import pyarrow as pa

    types = {"strut_model": pa.string(), "variant": pa.string(), "complete": pa.bool_()}
    return pa.table({c: pa.array([r[c] for r in rows], type=types.get(c, pa.float64())) for c in COLUMNS})


def format_csv(rows: list[dict]) -> str:
    """The rows as CSV text, numbers with 10 significant digits (as every CSV of the testbed)."""
    buf = io.StringIO()
    buf.write(",".join(COLUMNS) + "\n")
    for r in rows:
        vals = []
        for c in COLUMNS:
            v = r[c]
            vals.append(("true" if v else "false") if isinstance(v, bool) else
                        (f"{v:.10g}" if isinstance(v, float) else str(v)))
        buf.write(",".join(vals) + "\n")
    return buf.getvalue()


def write_rows(rows: list[dict], out: Path) -> None:
    """study.parquet and study.csv, each written atomically."""
    import pyarrow.parquet as pq

    with atomic_path(out / "study.parquet") as tmp:
        pq.write_table(rows_to_table(rows), tmp)
    write_text_atomic(out / "study.csv", format_csv(rows))


def run_study(out: str | Path, *, grid: StudyGrid | None = None, quick: bool = False, workers: int = 2,
              keep_runs: bool = False, base: str | Path = BASE_SCENARIO, limit_amplitude: float | None = None,
              figures_and_report: bool = True) -> dict:
    """Run the study into ``out``; return {"rows", "seconds", "cases"}.

    ``grid`` overrides FULL / QUICK; ``limit_amplitude`` (rad) is the amplitude of the paper's
    regime scenario, marked in the figures and the report (None: read from
    `scenarios/paper_step_steer_limit.toml` when it exists).
    """
    if workers < 0:
        raise VsvdInputError(f"{workers!r} is out of range; allowed a whole number >= 0", key="--workers")
    grid = grid or (QUICK if quick else FULL)
    out = ensure_out_dir(out)
    t0 = time.perf_counter()
    cases, scenarios = build_cases(grid, base)
    validate(scenarios)
    runs = out / "runs"
    dirs = [str(runs / f"case_{n:03d}") if keep_runs else None for n in range(len(cases))]
    if keep_runs:
        runs.mkdir(exist_ok=True)
    rows = [r for part in engine.run_scenarios(scenarios, measure_case, workers=workers, out_dirs=dirs)
            for r in part]
    write_rows(rows, out)
    t_run = time.perf_counter() - t0
    if figures_and_report:
        from . import figures, report

        if limit_amplitude is None:
            limit_amplitude = _limit_from_file()
        figures.draw_all(rows, out, limit_amplitude=limit_amplitude)
        write_text_atomic(out / "study.md", report.study_md(rows, grid=grid, limit_amplitude=limit_amplitude,
                                                            seconds=t_run, workers=workers))
    return {"rows": rows, "seconds": time.perf_counter() - t0, "cases": cases}


def _limit_from_file() -> float | None:
    from ..scenario import ROOT, load_scenario

    p = ROOT / "scenarios" / "paper_step_steer_limit.toml"
    if not p.exists():
        return None
    return float(load_scenario(p).steering.peak)


def rows_by(rows: list[dict], **where) -> list[dict]:
    """The rows whose columns equal ``where`` (a small query helper for figures and report)."""
    return [r for r in rows if all(r[k] == v for k, v in where.items())]


__all__ = ["measure_case", "rows_by", "run_study", "validate", "write_rows"]
