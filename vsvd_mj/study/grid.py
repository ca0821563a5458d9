"""The study's grid: points (amplitude, speed, strut model, DYC brake limit) and their scenarios.

Each point is the paper's manoeuvre (`scenarios/paper_step_steer.toml`: road-wheel step at 0.5 s,
6 s, coasting) with the step amplitude, the initial speed and the strut model changed. The DYC's
brake limit is an option of the controllers that brake (``brake_max`` of `dyc` and `coordinated`),
so the variants that do not brake (desired, uncontrolled, onoff) are the same at both limits: one
scenario per (amplitude, speed, strut model) runs them once and every braking variant once per
limit, named ``<variant>@<limit>``.
"""

from __future__ import annotations

import copy
import inspect
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import registry
from ..errors import VsvdInputError
from ..scenario import ROOT, STRUT_MODELS, Scenario, parse_scenario, read_toml

BASE_SCENARIO = ROOT / "scenarios" / "paper_step_steer.toml"
VARIANTS = ("desired", "uncontrolled", "onoff", "dyc", "dyc_onoff", "coordinated")
"""The paper's variants and the coordinated controller, at every point (the figures' lines)."""
TRADEOFF = {"coordinated_share_off": 0.0, "coordinated_share_0.51": 0.51, "coordinated_share_0.52": 0.52}
"""The coordinated controller's family beside its default (`default_front_share`): the base front
share χ_b of the lateral load transfer (0: the front never stiffened in understeer). Run at every
point, so that study.md can show the goal's two halves trading against each other along it."""
NO_INTEGRAL = "coordinated_no_integral"
"""The coordinated controller at its default χ_b without the integral moment (``integral_time`` inf:
the fuzzy surface alone, and no share added for it), so that study.md can show what the integral buys."""
ROW_VARIANTS = (*VARIANTS, *TRADEOFF, NO_INTEGRAL)
"""Every variant of every point, in row order."""


def default_front_share() -> float:
    """The base share χ_b of the `coordinated` controller as registered, when a scenario gives none: its
    own ``front_share`` default (read from the factory, so the number lives with the controller)."""
    factory = registry.resolve(registry.CONTROLLERS, "coordinated")
    return float(inspect.signature(factory).parameters["front_share"].default)


def family() -> list[str]:
    """The coordinated family's variant names (TRADEOFF and the default "coordinated") in χ_b order."""
    share = {"coordinated": default_front_share(), **TRADEOFF}
    return sorted(share, key=share.__getitem__)


BRAKING = {"dyc": ["dyc"], "dyc_onoff": ["dyc", "onoff"], "coordinated": ["coordinated"],
           **{name: ["coordinated"] for name in (*TRADEOFF, NO_INTEGRAL)}}
"""The variants whose controllers brake, with their controller lists; the brake limit is their option."""
PAPER_POINT = (0.1, 80.0)
"""The paper's own point: 0.1 rad road-wheel step at 80 km/h (§6)."""


@dataclass(frozen=True, kw_only=True)
class StudyGrid:
    """The values swept; every combination is a point."""

    amplitudes: tuple[float, ...]
    """Road-wheel step amplitudes, rad (left turn, > 0)."""
    speeds_kph: tuple[float, ...]
    """Initial speeds, km/h."""
    strut_models: tuple[str, ...]
    """Strut models (`vsvd_mj.scenario.STRUT_MODELS`)."""
    brake_limits: tuple[float, ...]
    """DYC brake limit per tire, N."""

    def __post_init__(self):
        for name in ("amplitudes", "speeds_kph", "strut_models", "brake_limits"):
            if not getattr(self, name):
                raise VsvdInputError("needs at least one value", key=f"study.{name}")
        for a in self.amplitudes:
            if not 0.0 < a <= 0.2:
                raise VsvdInputError(f"{a!r} is out of range; allowed (0, 0.2] rad", key="study.amplitudes")
        for m in self.strut_models:
            if m not in STRUT_MODELS:
                raise VsvdInputError(f"{m!r} is not one of {list(STRUT_MODELS)}", key="study.strut_models")

    def cases(self) -> list[dict]:
        """One case per (amplitude, speed, strut model): each runs every variant at every brake limit."""
        return [{"amplitude": a, "speed_kph": v, "strut_model": m}
                for m, v, a in itertools.product(self.strut_models, self.speeds_kph, self.amplitudes)]

    @property
    def n_points(self) -> int:
        return len(self.amplitudes) * len(self.speeds_kph) * len(self.strut_models) * len(self.brake_limits)


FULL = StudyGrid(amplitudes=tuple(float(a) for a in np.round(np.linspace(0.01, 0.10, 10), 3)),
                 speeds_kph=(60.0, 80.0, 100.0), strut_models=STRUT_MODELS, brake_limits=(1000.0, 3000.0))
"""The full study: 10 amplitudes 0.01-0.10 rad, 60/80/100 km/h, three strut models, 1000 and 3000 N."""
QUICK = StudyGrid(amplitudes=(0.02, 0.04, 0.06, 0.1), speeds_kph=(80.0,), strut_models=STRUT_MODELS,
                  brake_limits=(1000.0,))
"""The quick subset: 4 amplitudes (0.04 and 0.1 among them), 80 km/h, three strut models, 1000 N."""


def variant_name(variant: str, brake_max: float) -> str:
    """The scenario's name of ``variant`` at DYC brake limit ``brake_max`` (N)."""
    return f"{variant}@{brake_max:g}" if variant in BRAKING else variant


def case_document(base: dict, case: dict, brake_limits: tuple[float, ...]) -> dict:
    """The scenario document (TOML as a dict) of one case, from the base scenario's document."""
    doc = copy.deepcopy(base)
    doc.setdefault("scenario", {})["speed_kph"] = float(case["speed_kph"])
    doc["scenario"]["name"] = f"study_{case['strut_model']}_{case['speed_kph']:g}kph_{case['amplitude']:g}rad"
    doc.setdefault("strut", {})["model"] = case["strut_model"]
    steering = doc.setdefault("steering", {})
    if steering.get("type", "step") != "step":
        raise VsvdInputError("the study needs a step steer base scenario", key="steering.type")
    steering["amplitude"] = float(case["amplitude"])
    variants: dict = {"desired": {"plant": "reference"}, "uncontrolled": {"controllers": []},
                      "onoff": {"controllers": ["onoff"]}}
    for b in brake_limits:
        for v, ctrls in BRAKING.items():
            opts = {c: {"brake_max": float(b)} for c in ctrls if c in ("dyc", "coordinated")}
            if v in TRADEOFF:
                opts["coordinated"]["front_share"] = TRADEOFF[v]
            if v == NO_INTEGRAL:
                opts["coordinated"]["integral_time"] = math.inf
            variants[variant_name(v, b)] = {"controllers": list(ctrls), "options": opts}
    doc["variants"] = variants
    return doc


def build_cases(grid: StudyGrid, base_path: str | Path = BASE_SCENARIO) -> tuple[list[dict], list[Scenario]]:
    """Every case of ``grid`` and its validated scenario (a bad value is refused before any run)."""
    base_path = Path(base_path).resolve()
    base = read_toml(base_path)
    cases = grid.cases()
    scenarios = []
    for n, case in enumerate(cases):
        try:
            scenarios.append(parse_scenario(case_document(base, case, grid.brake_limits), source=str(base_path),
                                            base=base_path.parent))
        except VsvdInputError as e:
            raise VsvdInputError(f"{e} (study case {n}: {case})") from None
    return cases, scenarios
