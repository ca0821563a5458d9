"""The Python API: load a scenario, run it, get each variant's time series as named arrays.

    import vsvd_mj
    sc = vsvd_mj.load_scenario("scenarios/paper_step_steer.toml")
    res = vsvd_mj.run(sc)                 # every variant; or variants=["uncontrolled"]
    fz = res["uncontrolled"]["fz_rl"]     # numpy array, N, one value per output sample
    t = res["uncontrolled"].t

Everything the CLI does goes through here, so the two always agree.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from . import interrupt
from .errors import VsvdInputError, did_you_mean
from .output import write_outputs
from .scenario import STRUT_MODELS, Scenario, load_scenario
from .sim import CarRun, VariantResult, build_variants, load_tire, run_plant, vehicle_info
from .tire import MagicFormula


@dataclass
class RunResult(Mapping):
    """Results by variant name (in the scenario's order)."""

    scenario: Scenario
    variants: dict[str, VariantResult]
    not_run: tuple[str, ...] = ()
    """Variants of the scenario that an interrupt kept from starting."""
    tire: MagicFormula | None = None
    """The tire the car variants ran on (as read from the scenario's file), for measures that need
    it (a tire's friction at a load) without reading the file again."""

    def __getitem__(self, name: str) -> VariantResult:
        return self.variants[name]

    def __iter__(self):
        return iter(self.variants)

    def __len__(self):
        return len(self.variants)

    @property
    def complete(self) -> bool:
        return not self.not_run and all(v.complete for v in self.variants.values())

    @property
    def reason(self) -> str | None:
        """Why the run is incomplete: "interrupted" if an interrupt stopped it, else "diverged"; None if complete."""
        if self.complete:
            return None
        reasons = {v.reason for v in self.variants.values() if not v.complete}
        return interrupt.REASON if self.not_run or interrupt.REASON in reasons else "diverged"

    def write(self, out_dir: str | Path) -> dict:
        """Write the CSVs and summary.json of the contract (docs/design.md §4) into `out_dir` (created if missing).

        An incomplete run's summary.json says so (`complete` false, `reason`, and `not_run`: the
        variants an interrupt kept from starting, whose CSVs from any earlier run are left alone)."""
        from .output import ensure_out_dir

        extra = None if self.complete else {"reason": self.reason, "not_run": list(self.not_run)}
        return write_outputs(self.variants.values(), ensure_out_dir(out_dir), scenario_name=self.scenario.name,
                             scenario_source=self.scenario.source, extra=extra)


def with_strut_model(scenario: Scenario, model: str | None) -> Scenario:
    """The scenario with every car variant on strut model `model` (None: unchanged)."""
    if model is None:
        return scenario
    if model not in STRUT_MODELS:
        raise VsvdInputError(f"{model!r} is not one of {list(STRUT_MODELS)}" + did_you_mean(model, STRUT_MODELS),
                             key="--strut")
    variants = tuple(dataclasses.replace(v, strut_model=model) for v in scenario.variants)
    return dataclasses.replace(scenario, strut_model=model, variants=variants)


def run(scenario: Scenario | str | Path, *, variants: list[str] | None = None,
        strut_model: str | None = None, progress: Callable[[str], None] | None = None,
        tire: MagicFormula | None = None) -> RunResult:
    """Run the scenario's variants (all, or those named) and return their time series.

    Every controller and plant is built (so its options validated) before any simulation starts.
    A variant that diverges comes back with ``complete=False`` and its rows up to that time.
    SIGINT or SIGTERM during the run stops it within a chunk of the step loop and raises
    `vsvd_mj.interrupt.Interrupted` (a KeyboardInterrupt) whose ``partial`` is the RunResult so
    far: the stopped variant with its rows (``reason`` "interrupted") and ``not_run`` the rest.
    `tire`: the scenario's tire already read (a sweep worker keeps one); default: read its file.
    `progress`, if given, is called with each variant's name as its run begins (after its set-up).
    """
    with interrupt.deferred():
        try:
            if not isinstance(scenario, Scenario):
                scenario = load_scenario(scenario)
            scenario = with_strut_model(scenario.with_variants(variants), strut_model)
            tire = load_tire(scenario) if tire is None else tire
            info = vehicle_info(scenario, tire)
            # every controller and plant built (their options validated) before anything runs
            built = build_variants(scenario, info)
        except interrupt.Interrupted as e:
            e.detail = e.detail or "while setting up, before any variant ran; nothing written"
            raise
        out: dict[str, VariantResult] = {}

        def so_far() -> RunResult:
            return RunResult(scenario=scenario, variants=dict(out),
                             not_run=tuple(v.name for v in scenario.variants if v.name not in out), tire=tire)

        try:
            for v in scenario.variants:
                if interrupt.pending():
                    break
                if v.plant == "car":
                    car = CarRun(scenario, v, tire=tire, info=info, controllers=built[v.name])
                    # set up: its run begins, and from the line that says so a signal keeps its rows
                    # (the step loop stops at its first check), however soon the signal comes
                    with interrupt.holding():
                        if progress is not None:
                            progress(v.name)
                        out[v.name] = car.run()
                else:  # a plant's run (no step loop to stop) is left at once: it is not kept
                    if progress is not None:
                        progress(v.name)
                    out[v.name] = run_plant(scenario, v, info, plant=built[v.name])
        except interrupt.Interrupted as e:  # raised at once outside a step loop: the variants done so far
            e.partial = so_far() if out else None
            e.detail = e.detail or (f"before variant {so_far().not_run[0]!r} finished" if out else
                                    "before the first variant ran; nothing written")
            raise
        res = so_far()
        if interrupt.pending():
            stopped = [v for v in out.values() if v.reason == interrupt.REASON]
            detail = stopped[0].error if stopped else f"before variant {res.not_run[0]!r} started"
            raise interrupt.Interrupted(interrupt.pending(), partial=res, detail=detail)
        return res
