"""Fuzzy direct yaw-moment control (paper §5): ΔM_z from the yaw-rate error and its rate, by braking.

Pipeline, once per control period:

1. ω_rd from a `ReferenceModel` run on the measured δ and v_x; Δω_r = ω_r − ω_rd.
2. Its rate dΔω_r/dt through a filtered ("dirty") derivative s/(τ·s + 1), discretised by
   backward Euler (stable for every τ ≥ 0 and period; τ = 0 is the plain backward difference):
   ė_k = ė_{k−1} + h/(τ + h)·((e_k − e_{k−1})/h − ė_{k−1}), ė = 0 on the first call.
3. Normalised inputs e_n = gain_error·Δω_r, ė_n = gain_rate·dΔω_r/dt; the fuzzy controller gives
   the normalised output u; ΔM_z = moment_scale·u.
4. Table 1 (`situation`) picks the tire: US → inside rear, OS → outside front, NEUTRAL (|Δω_r|
   under the deadband, or δ = 0) → none. That tire brakes with F = |ΔM_z|/lever, at most brake_max,
   and only when the yaw moment its braking makes has the sign of ΔM_z (a brake can only push the
   car one way; when the rate term reverses ΔM_z the controller lets go instead of braking the
   wrong way). lever = half the track of that tire's axle: a braking force F on a tire at
   y = ±track/2 gives M_z = ±F·track/2. The steer angle is neglected (at δ = 0.1 rad it
   lengthens the outside-front lever by a·sin δ ≈ 0.12 m, so the delivered moment is up to ~17 %
   larger than asked; the loop corrects it).

The fuzzy controller (scikit-fuzzy):

- Inputs "error" and "rate", output "moment"; seven triangular sets each, NB NM NS ZE PS PM PB;
  a complete 7×7 rule table; all of it is data (`UNIVERSES`, `SETS`, `RULES`) overridable through
  the options ``universes``, ``sets`` and ``rules`` and validated before anything is computed.
- Inference: AND = algebraic product, the firing strengths of the rules that share an output set
  summed (bounded at 1), each output set clipped at its strength (min implication), the clipped
  sets joined by max and defuzzified by centroid. With min-AND and max-accumulation (scikit-fuzzy's
  default) the saturated corners of the table make the surface non-monotone, by up to 1.5 % of
  the output range: moving e from NB towards NM strengthens the rule (NM, NS) → PB more than it
  weakens (NB, ·) → PB. With product and sum the strength of each output set moves smoothly and
  the surface of the default rule base is monotone (checked by the tests).
- Default universes: inputs ±1 (normalised). The output sets are full triangles centred on
  0, ±1/3, ±2/3, ±1, so the output universe is ±4/3 and a saturated output is exactly ±1:
  u = ±1 ↔ ΔM_z = ±moment_scale.

Scaling (defaults) and why:

- gain_error = 20 /(rad/s): the error universe is ±0.05 rad/s. The paper's yaw-rate error stays
  within ±0.015 rad/s (Fig. 14): that band then maps onto about ±0.3 of the input, i.e. the
  proportional part of the surface (roughly a third of the brake authority), and full braking
  is reached at about three times the band, so the controller is not bang-bang inside it.
- gain_rate = 2 s²/rad: the rate universe is ±0.5 rad/s², so the rate weighs like a derivative
  time gain_rate/gain_error = 0.1 s, the time constant of the yaw mode at 80 km/h (poles about
  −8 and −10 /s for the test car).
- moment_scale = brake_max·max(track_front, track_rear)/2 (about 690 N·m for 1.38 m tracks,
  brake_max = 1000 N): a saturated output asks exactly for the largest moment a single brake can
  give, so the full output range is usable and no part of it is clipped away by brake_max.

The control surface: one scikit-fuzzy `ControlSystemSimulation.compute()` costs ~10-20 ms, far too
slow for a 1 kHz loop, so the surface is computed once on a grid and looked up by bilinear
interpolation. scikit-fuzzy's simulation accepts numpy arrays as inputs (all of one shape; the
output has that shape), so the whole grid is one `compute()` call; it still defuzzifies element by
element in Python, ~0.1-0.2 ms each, so the default 37×37 grid takes 0.2-0.4 s (plus ~35 ms to
build the system, and once per process ~0.5 s to import skfuzzy.control, which imports matplotlib).
The bilinear table then agrees with `compute()` to ~0.1 % of the output range and a compiled lookup
(`lookup_scalar`) costs well under a microsecond. The grid per input axis is the sets' breakpoints
(and 0) with ``grid_subdivisions`` points between neighbours (default 6: 37 points per axis for the
default sets); it is also the fuzzy variables' universe, so the grid knots are exactly
scikit-fuzzy's values and the kinks of the triangles lie on grid lines. The surface is cached in-process,
and on disk (`vsvd_mj.cache`) keyed by a hash of the universes, sets, rules, grid, inference
settings and the scikit-fuzzy version, so a process that finds it there never imports scikit-fuzzy
(nor matplotlib); a changed rule base is a new key and is computed afresh. Inputs outside the
universe are clipped to its edges, as scikit-fuzzy does (``clip_to_bounds``).
"""

from __future__ import annotations

import functools
import itertools
import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numba import carray, cfunc, njit

from vsvd_mj import cache
from vsvd_mj.control import (
    C_BRAKE,
    C_DMZ,
    C_SET_BRAKE,
    C_YAW_RATE_REF,
    M_DELTA,
    M_VX,
    M_YAW_RATE,
    N_CMD,
    N_MEAS,
    Command,
    ControlKernel,
    Measurement,
    VehicleInfo,
    kernel_signature,
    no_command,
)
from vsvd_mj.errors import VsvdInputError, check_range, did_you_mean

from . import check_bool, reject_unknown_options
from .reference import N_REF_PARAMS, N_REF_STATE, ReferenceModel, check_info, reference_step
from .situation import Situation, assigned_corner_code, check_deadband, moment_sign_code, situation_code

LABELS = ("NB", "NM", "NS", "ZE", "PS", "PM", "PB")
"""The seven fuzzy sets of every variable, in increasing order."""
VARIABLES = ("error", "rate", "moment")
"""The two inputs (normalised Δω_r and its rate) and the output (normalised ΔM_z)."""

# ---- the rule base as data ------------------------------------------------------------------

_3 = 1.0 / 3.0
_INPUT_SETS = MappingProxyType({
    "NB": (-1.0, -1.0, -2 * _3), "NM": (-1.0, -2 * _3, -_3), "NS": (-2 * _3, -_3, 0.0),
    "ZE": (-_3, 0.0, _3),
    "PS": (0.0, _3, 2 * _3), "PM": (_3, 2 * _3, 1.0), "PB": (2 * _3, 1.0, 1.0),
})

UNIVERSES = MappingProxyType({"error": (-1.0, 1.0), "rate": (-1.0, 1.0), "moment": (-4 * _3, 4 * _3)})
"""(lower, upper) of each variable, normalised units. Each must contain 0 inside it."""

SETS = MappingProxyType({
    # inputs: evenly spaced triangles, half-triangle shoulders at the edges so an input at (or
    # clipped to) the edge is fully NB or PB
    "error": _INPUT_SETS,
    "rate": _INPUT_SETS,
    # output: full triangles centred on 0, ±1/3, ±2/3, ±1; the centroid of a fully active PB is
    # then exactly 1 (a shoulder would give 8/9)
    "moment": MappingProxyType({
        "NB": (-4 * _3, -1.0, -2 * _3), "NM": (-1.0, -2 * _3, -_3), "NS": (-2 * _3, -_3, 0.0),
        "ZE": (-_3, 0.0, _3),
        "PS": (0.0, _3, 2 * _3), "PM": (_3, 2 * _3, 1.0), "PB": (2 * _3, 1.0, 4 * _3),
    }),
})
"""Triangular membership functions (a, b, c): zero at a and c, one at b; a = b or b = c is a
shoulder. Normalised units."""

RULES = (
    # rate:  NB NM NS ZE PS PM PB        error
    "PB PB PB PB PM PS ZE",            # NB
    "PB PB PB PM PS ZE NS",            # NM
    "PB PB PM PS ZE NS NM",            # NS
    "PB PM PS ZE NS NM NB",            # ZE
    "PM PS ZE NS NM NB NB",            # PS
    "PS ZE NS NM NB NB NB",            # PM
    "ZE NS NM NB NB NB NB",            # PB
)
"""The 7×7 rule table: row = error set, column = rate set, entry = moment set. It is the diagonal
(PD-like) table moment = −(error + rate) in set steps, saturated at NB/PB: positive Δω_r (the car
yaws more anticlockwise than desired) and a growing error both ask for a negative (clockwise)
moment. It is odd, f(−e, −ė) = −f(e, ė), so left and right turns are treated alike."""


# ---- validation and the canonical, hashable rule base -----------------------------------------

def _number(value, key: str) -> float:
    if isinstance(value, bool):
        raise VsvdInputError(f"{value!r} is not a number", key=key)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise VsvdInputError(f"{value!r} is not a number", key=key) from None
    if not math.isfinite(v):
        raise VsvdInputError(f"{value!r} is not finite", key=key)
    return v


def _pair(value, key: str) -> tuple[float, float]:
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 2:
        raise VsvdInputError(f"{value!r} is not a pair [lower, upper]; allowed lower < 0 < upper",
                             key=key)
    return _number(value[0], key), _number(value[1], key)


def _triple(value, key: str) -> tuple[float, float, float]:
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 3:
        raise VsvdInputError(f"{value!r} is not a triangle [a, b, c]; allowed a <= b <= c, a < c, "
                             f"inside the universe", key=key)
    return _number(value[0], key), _number(value[1], key), _number(value[2], key)


def _check_mapping_keys(value, allowed: Sequence[str], key: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise VsvdInputError(f"{value!r} is not a table; allowed keys: {', '.join(allowed)}", key=key)
    for k in value:
        if k not in allowed:
            raise VsvdInputError(f"unknown key {k!r}{did_you_mean(str(k), allowed)}; allowed: "
                                 f"{', '.join(allowed)}", key=key)
    return value


def _row(value, key: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = value.split()
    if not isinstance(value, Sequence):
        raise VsvdInputError(f"{value!r} is not a row of 7 set names", key=key)
    return tuple(str(v) for v in value)


def triangle(x, a: float, b: float, c: float):
    """Triangular membership of ``x`` (element-wise): 0 at a and c, 1 at b (shoulders allowed)."""
    x = np.asarray(x, float)
    up = np.where(b > a, (x - a) / (b - a if b > a else 1.0), 0.0)
    down = np.where(c > b, (c - x) / (c - b if c > b else 1.0), 0.0)
    mu = np.where(x < b, up, down)
    mu = np.where(x == b, 1.0, mu)
    return np.clip(np.where((x < a) | (x > c), 0.0, mu), 0.0, 1.0)


def _uncovered_point(sets: Sequence[tuple[float, float, float]], lo: float, hi: float) -> float | None:
    """A point of [lo, hi] where every set has zero membership, or None.

    Memberships are piecewise linear with kinks only at the breakpoints, so a zero stretch must
    contain a breakpoint or the midpoint of two neighbouring ones: checking those is exact.
    """
    pts = sorted({lo, hi, *(p for s in sets for p in s if lo <= p <= hi)})
    cand = [*pts, *((p + q) / 2 for p, q in itertools.pairwise(pts))]
    for x in sorted(cand):
        if max(float(triangle(x, *s)) for s in sets) <= 0.0:
            return x
    return None


@dataclass(frozen=True, kw_only=True)
class FuzzyRuleBase:
    """The fuzzy controller's data in canonical, hashable form (normalised units).

    Build it with `from_options`, which merges partial overrides with the defaults; the fields are
    validated here so that a bad rule base never reaches scikit-fuzzy.
    """

    universes: tuple[tuple[float, float], ...]
    """(lower, upper) per variable, in `VARIABLES` order."""
    sets: tuple[tuple[tuple[float, float, float], ...], ...]
    """Per variable (`VARIABLES` order), per set (`LABELS` order), the triangle (a, b, c)."""
    rules: tuple[tuple[str, ...], ...]
    """7 rows (error NB..PB) of 7 output set names (rate NB..PB)."""

    def __post_init__(self):
        if len(self.universes) != len(VARIABLES) or len(self.sets) != len(VARIABLES):
            raise VsvdInputError(f"need universes and sets for each of {', '.join(VARIABLES)}",
                                 key="universes")
        for var, (lo, hi) in zip(VARIABLES, self.universes, strict=True):
            if not lo < 0.0 < hi:
                raise VsvdInputError(f"[{lo:g}, {hi:g}] does not contain zero inside it; allowed "
                                     f"lower < 0 < upper (normalised units)", key=f"universes.{var}")
        for var, (lo, hi), var_sets in zip(VARIABLES, self.universes, self.sets, strict=True):
            if len(var_sets) != len(LABELS):
                raise VsvdInputError(f"need the seven sets {' '.join(LABELS)}", key=f"sets.{var}")
            for label, (a, b, c) in zip(LABELS, var_sets, strict=True):
                key = f"sets.{var}.{label}"
                if not (a <= b <= c and a < c):
                    raise VsvdInputError(f"[{a:g}, {b:g}, {c:g}] is not a triangle; allowed a <= b <= c "
                                         f"with a < c", key=key)
                if a < lo or c > hi:
                    raise VsvdInputError(f"[{a:g}, {b:g}, {c:g}] reaches outside the universe "
                                         f"[{lo:g}, {hi:g}]; allowed lower <= a and c <= upper", key=key)
            peaks = [s[1] for s in var_sets]
            if any(p >= q for p, q in itertools.pairwise(peaks)):
                raise VsvdInputError(f"peaks {peaks} are not increasing; the sets must be ordered "
                                     f"{' < '.join(LABELS)}", key=f"sets.{var}")
            if var != "moment":
                x = _uncovered_point(var_sets, lo, hi)
                if x is not None:
                    raise VsvdInputError(f"no set covers {var} = {x:g}: every input value needs a "
                                         f"membership > 0 in some set", key=f"sets.{var}")
        if len(self.rules) != len(LABELS):
            missing = LABELS[len(self.rules):] if len(self.rules) < len(LABELS) else ()
            raise VsvdInputError(f"{len(self.rules)} rows given; need 7 (error NB..PB), each of 7 entries "
                                 f"(rate NB..PB)" + (f"; rows for error = {' '.join(missing)} are "
                                                     f"missing, leaving them uncovered" if missing else ""),
                                 key="rules")
        for e_label, row in zip(LABELS, self.rules, strict=True):
            if len(row) < len(LABELS):
                raise VsvdInputError(f"row has {len(row)} entries; leaves error = {e_label}, rate = "
                                     f"{' '.join(LABELS[len(row):])} uncovered; need 7 (rate NB..PB)",
                                     key=f"rules.{e_label}")
            if len(row) > len(LABELS):
                raise VsvdInputError(f"row has {len(row)} entries; need 7 (rate NB..PB)",
                                     key=f"rules.{e_label}")
            for r_label, out in zip(LABELS, row, strict=True):
                if out not in LABELS:
                    raise VsvdInputError(f"{out!r} is not an output set{did_you_mean(out, LABELS)}; "
                                         f"allowed: {' '.join(LABELS)}", key=f"rules.{e_label}.{r_label}")

    @classmethod
    def from_options(cls, *, universes=None, sets=None, rules=None) -> FuzzyRuleBase:
        """Merge overrides with the defaults and validate.

        ``universes``: {variable: [lower, upper]} for any of error, rate, moment.
        ``sets``: {variable: {set: [a, b, c]}} for any variables and sets (the rest stay default).
        ``rules``: the whole table, either 7 rows (error NB..PB) or {error set: row}, each row
        7 output set names (rate NB..PB) as a list or a whitespace-separated string.
        """
        uni = dict(UNIVERSES)
        if universes is not None:
            for var, v in _check_mapping_keys(universes, VARIABLES, "universes").items():
                uni[var] = _pair(v, f"universes.{var}")
        st = {var: dict(SETS[var]) for var in VARIABLES}
        if sets is not None:
            for var, table in _check_mapping_keys(sets, VARIABLES, "sets").items():
                for label, tri in _check_mapping_keys(table, LABELS, f"sets.{var}").items():
                    st[var][label] = _triple(tri, f"sets.{var}.{label}")
        if rules is None:
            table = tuple(_row(r, "rules") for r in RULES)
        elif isinstance(rules, Mapping):
            _check_mapping_keys(rules, LABELS, "rules")
            for label in LABELS:
                if label not in rules:
                    raise VsvdInputError(f"no row for error = {label}: it leaves error = {label} "
                                         f"uncovered for every rate; give all 7 rows", key="rules")
            table = tuple(_row(rules[label], f"rules.{label}") for label in LABELS)
        elif isinstance(rules, Sequence) and not isinstance(rules, str):
            table = tuple(_row(r, f"rules.{LABELS[i] if i < len(LABELS) else i}")
                          for i, r in enumerate(rules))
        else:
            raise VsvdInputError(f"{rules!r} is not a rule table; allowed 7 rows of 7 set names, or "
                                 f"a table {{error set: row}}", key="rules")
        return cls(universes=tuple(uni[v] for v in VARIABLES),
                   sets=tuple(tuple(st[v][label] for label in LABELS) for v in VARIABLES),
                   rules=table)

    def universe(self, var: str) -> tuple[float, float]:
        """(lower, upper) of ``var``."""
        return self.universes[VARIABLES.index(var)]

    def sets_of(self, var: str) -> dict[str, tuple[float, float, float]]:
        """{set: (a, b, c)} of ``var``."""
        return dict(zip(LABELS, self.sets[VARIABLES.index(var)], strict=True))


# ---- scikit-fuzzy system and the control surface ---------------------------------------------

def grid_axis(rule_base: FuzzyRuleBase, var: str, subdivisions: int) -> np.ndarray:
    """The universe of ``var`` as a grid: breakpoints of its sets, the edges and 0, each gap
    divided into ``subdivisions`` equal steps."""
    lo, hi = rule_base.universe(var)
    knots = np.unique([lo, 0.0, hi, *(p for s in rule_base.sets[VARIABLES.index(var)] for p in s)])
    pieces = [np.linspace(p, q, subdivisions + 1) for p, q in itertools.pairwise(knots)]
    return np.unique(np.concatenate(pieces))


def _bounded_sum(a, b):
    # the accumulation of the firing strengths that share an output set (see the module docstring)
    return np.fmin(a + b, 1.0)


MAX_SURFACE_POINTS = 40_000
"""Largest control surface, grid points: scikit-fuzzy defuzzifies each in ~0.1-0.2 ms, so 40 000 take
4-8 s per process (the default 37 × 37 grid: 0.2-0.4 s, already within 0.1 % of compute())."""

OUTPUT_SUBDIVISIONS = 8
"""Points between neighbouring breakpoints of the output universe. scikit-fuzzy's centroid adds the
clip levels' crossings itself; 8 keeps the centroid within 5e-4 of a 3× finer universe (0.03 % of
the output range) at two thirds of the cost of 12."""


def build_control_system(rule_base: FuzzyRuleBase, subdivisions: int = 6,
                         output_subdivisions: int = OUTPUT_SUBDIVISIONS):
    """The scikit-fuzzy ControlSystem of ``rule_base``: (system, error axis, rate axis).

    The 49 table entries become one rule per output set, whose antecedent ORs (bounded sum) the
    ANDs (product) of its table cells: the same inference as 49 rules with summed accumulation,
    but scikit-fuzzy builds it in ~50 ms instead of ~0.5 s (adding a rule recomposes its graph).
    An output set no cell uses gets a rule of weight 0, which keeps scikit-fuzzy's array path
    (it indexes every set's strength) working.
    """
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    axes = {var: grid_axis(rule_base, var, subdivisions if var != "moment" else output_subdivisions)
            for var in VARIABLES}
    error = ctrl.Antecedent(axes["error"], "error")
    rate = ctrl.Antecedent(axes["rate"], "rate")
    moment = ctrl.Consequent(axes["moment"], "moment", defuzzify_method="centroid")
    for var, fv in (("error", error), ("rate", rate), ("moment", moment)):
        for label, tri in rule_base.sets_of(var).items():
            fv[label] = fuzz.trimf(axes[var], list(tri))
    cells: dict[str, list] = {label: [] for label in LABELS}
    for e_label, row in zip(LABELS, rule_base.rules, strict=True):
        for r_label, out in zip(LABELS, row, strict=True):
            cells[out].append(error[e_label] & rate[r_label])
    rules = []
    for out, terms in cells.items():
        if terms:
            antecedent = functools.reduce(lambda p, q: p | q, terms)
            rules.append(ctrl.Rule(antecedent, moment[out], label=f"moment is {out}",
                                   and_func=np.multiply, or_func=_bounded_sum))
        else:
            rules.append(ctrl.Rule(error["ZE"] & rate["ZE"], moment[out] % 0.0, label=f"moment is {out}",
                                   and_func=np.multiply, or_func=_bounded_sum))
    return ctrl.ControlSystem(rules), axes["error"], axes["rate"]


@dataclass(frozen=True, kw_only=True)
class ControlSurface:
    """The fuzzy controller tabulated on a grid (normalised units), read-only."""

    error_axis: np.ndarray
    """Grid of the normalised error, increasing."""
    rate_axis: np.ndarray
    """Grid of the normalised rate, increasing."""
    values: np.ndarray
    """Normalised output u, shape (len(error_axis), len(rate_axis))."""
    build_seconds: float
    """Wall time it took to build the system and compute the grid, s (0 when read from the cache)."""
    source: str = "computed"
    """"computed" (scikit-fuzzy in this process) or "disk" (the disk cache, `vsvd_mj.cache`)."""


SURFACE_VERSION = 1
"""Bumped whenever the way the surface is computed changes (it is part of the disk-cache key)."""
INFERENCE = {"and": "product", "or": "bounded sum", "implication": "min", "aggregation": "max",
             "defuzzify": "centroid", "output_subdivisions": OUTPUT_SUBDIVISIONS}
"""The inference settings of `build_control_system`, as data for the disk-cache key."""
CHECK_POINTS = 5
"""Grid points recomputed one by one (scalar `compute()`) when a surface is built, against the
array `compute()`: the cache stores only what scikit-fuzzy gives point by point."""


def control_surface(rule_base: FuzzyRuleBase, subdivisions: int = 6) -> ControlSurface:
    """The control surface of ``rule_base``: from memory, else from the disk cache, else computed
    with scikit-fuzzy (and then stored on disk). scikit-fuzzy, and so matplotlib, is imported
    only to compute."""
    # one spelling of the key: lru_cache tells f(x) from f(x, 6)
    return _control_surface(rule_base, int(subdivisions))


def surface_key(rule_base: FuzzyRuleBase, subdivisions: int) -> str:
    """The disk-cache key of a surface: everything its values depend on."""
    from importlib.metadata import version

    return cache.digest("fuzzy surface", SURFACE_VERSION, rule_base.universes, rule_base.sets, rule_base.rules,
                        int(subdivisions), INFERENCE, version("scikit-fuzzy"))


@functools.lru_cache(maxsize=16)
def _control_surface(rule_base: FuzzyRuleBase, subdivisions: int) -> ControlSurface:
    key = surface_key(rule_base, subdivisions)
    e_axis = grid_axis(rule_base, "error", subdivisions)
    r_axis = grid_axis(rule_base, "rate", subdivisions)
    stored = cache.load("fuzzy-surface", key)
    if stored is not None and _valid(stored, e_axis, r_axis):
        for a in (e_axis, r_axis, stored["values"]):
            a.setflags(write=False)
        return ControlSurface(error_axis=e_axis, rate_axis=r_axis, values=stored["values"], build_seconds=0.0,
                              source="disk")
    surface = compute_surface(rule_base, subdivisions)
    cache.store("fuzzy-surface", key, {"error_axis": surface.error_axis, "rate_axis": surface.rate_axis,
                                       "values": surface.values})
    return surface


def _valid(stored: dict, e_axis: np.ndarray, r_axis: np.ndarray) -> bool:
    v = stored.get("values")
    return (v is not None and v.dtype == np.float64 and v.shape == (e_axis.size, r_axis.size)
            and bool(np.all(np.isfinite(v))) and np.array_equal(stored.get("error_axis"), e_axis)
            and np.array_equal(stored.get("rate_axis"), r_axis))


def compute_surface(rule_base: FuzzyRuleBase, subdivisions: int = 6) -> ControlSurface:
    """The control surface computed with scikit-fuzzy: the whole grid in one array `compute()`
    (see the module docstring), then `CHECK_POINTS` grid points one by one against it."""
    from skfuzzy import control as ctrl

    t0 = time.perf_counter()
    system, e_axis, r_axis = build_control_system(rule_base, subdivisions)
    sim = ctrl.ControlSystemSimulation(system)
    E, R = np.meshgrid(e_axis, r_axis, indexing="ij")
    with warnings.catch_warnings():
        # scikit-fuzzy 0.5 passes `out` to np.maximum positionally (deprecated in numpy 2.4; the
        # result is still right, one warning per grid point)
        warnings.simplefilter("ignore", DeprecationWarning)
        sim.input["error"] = E
        sim.input["rate"] = R
        sim.compute()
        values = np.array(sim.output["moment"], dtype=float)
        rng = np.random.default_rng(0)  # the same points every time: a build is reproducible
        for i, j in zip(rng.integers(0, e_axis.size, CHECK_POINTS), rng.integers(0, r_axis.size, CHECK_POINTS),
                        strict=True):
            one = ctrl.ControlSystemSimulation(system)
            one.input["error"] = float(e_axis[i])
            one.input["rate"] = float(r_axis[j])
            one.compute()
            if not abs(float(one.output["moment"]) - values[i, j]) <= 1e-12:
                raise RuntimeError(f"scikit-fuzzy's array compute() disagrees with its scalar compute() at "
                                   f"error={e_axis[i]:g}, rate={r_axis[j]:g}: {values[i, j]!r} vs "
                                   f"{float(one.output['moment'])!r}")
    for a in (e_axis, r_axis, values):
        a.setflags(write=False)
    return ControlSurface(error_axis=e_axis, rate_axis=r_axis, values=values,
                          build_seconds=time.perf_counter() - t0)


def _bracket(axis: np.ndarray, x):
    i = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, axis.size - 2)
    w = (x - axis[i]) / (axis[i + 1] - axis[i])
    return i, w


def lookup(surface: ControlSurface, error, rate):
    """Bilinear interpolation of the surface at normalised (error, rate), element-wise.

    Inputs outside the universe are clipped to its edges first, as scikit-fuzzy does.
    """
    if np.ndim(error) == 0 and np.ndim(rate) == 0:
        return float(lookup_scalar(surface.error_axis, surface.rate_axis, surface.values, float(error), float(rate)))
    ea, ra = surface.error_axis, surface.rate_axis
    e = np.clip(np.asarray(error, float), ea[0], ea[-1])
    r = np.clip(np.asarray(rate, float), ra[0], ra[-1])
    i, u = _bracket(ea, e)
    j, v = _bracket(ra, r)
    z = surface.values
    out = ((1 - u) * (1 - v) * z[i, j] + u * (1 - v) * z[i + 1, j]
           + (1 - u) * v * z[i, j + 1] + u * v * z[i + 1, j + 1])
    return float(out) if out.ndim == 0 else out


@njit(cache=True)
def _bracket_scalar(axis, x):
    # clip to the axis, then the cell [axis[i], axis[i+1]] holding x (bisect_right - 1, kept inside)
    n = axis.shape[0]
    x = min(max(x, axis[0]), axis[n - 1])
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if x < axis[mid]:
            hi = mid
        else:
            lo = mid + 1
    i = min(max(lo - 1, 0), n - 2)
    return i, (x - axis[i]) / (axis[i + 1] - axis[i])


@njit(cache=True)
def lookup_scalar(error_axis, rate_axis, values, error, rate):
    """`lookup` of one point (compiled; the controller's kernel calls it). ``values`` is 2-d
    (len(error_axis), len(rate_axis)) or the same flattened row by row."""
    i, u = _bracket_scalar(error_axis, error)
    j, v = _bracket_scalar(rate_axis, rate)
    z = values.reshape((error_axis.shape[0], rate_axis.shape[0]))
    return ((1 - u) * (1 - v) * z[i, j] + u * (1 - v) * z[i + 1, j]
            + (1 - u) * v * z[i, j + 1] + u * v * z[i + 1, j + 1])


# ---- pure helpers of the controller ------------------------------------------------------------

@njit(cache=True)
def filtered_derivative(e: float, e_prev: float, rate_prev: float, dt: float, tau: float) -> float:
    """One backward-Euler step of the filtered derivative s/(τ·s + 1): units of e per second."""
    raw = (e - e_prev) / dt
    return rate_prev + dt / (tau + dt) * (raw - rate_prev)


@njit(cache=True)
def _brake_into(out, dmz, situation, delta, track_front, track_rear, brake_max):
    corner = assigned_corner_code(situation, delta)
    if corner < 0 or dmz == 0.0 or math.copysign(1.0, dmz) != moment_sign_code(corner):
        return
    lever = 0.5 * (track_front if corner < 2 else track_rear)
    out[corner] = min(abs(dmz) / lever, brake_max)


def brake_forces(dmz: float, situation: Situation, delta: float, *, track_front: float,
                 track_rear: float, brake_max: float) -> np.ndarray:
    """Brake force per corner (N, fl fr rl rr) that realises ΔM_z (N·m) on the assigned tire.

    F = min(|ΔM_z|/(track/2), brake_max) on the tire of `assigned_corner`, and only when braking
    it yaws the car the way ΔM_z asks; otherwise no brake.
    """
    out = np.zeros(4)
    _brake_into(out, float(dmz), int(situation), float(delta), float(track_front), float(track_rear),
                float(brake_max))
    return out


# ---- the controller ---------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class FuzzyDYCOptions:
    """Options of `FuzzyDYC` (see the module docstring for the choice of defaults)."""

    gain_error: float = 20.0
    """Input scaling of Δω_r, 1/(rad/s): the error universe ±1 is ±1/gain_error = ±0.05 rad/s."""
    gain_rate: float = 2.0
    """Input scaling of dΔω_r/dt, s²/rad: the rate universe ±1 is ±1/gain_rate = ±0.5 rad/s²."""
    moment_scale: float | None = None
    """Output scaling, N·m per normalised unit (u = ±1 is full output); None: brake_max·(larger
    track)/2."""
    brake_max: float = 1000.0
    """Largest brake force on the assigned tire, N (the paper's limit)."""
    deadband: float = 0.002
    """|Δω_r| below which the situation is neutral and nothing brakes, rad/s."""
    rate_filter_tau: float = 0.02
    """Time constant of the derivative filter, s (corner 8 Hz, above the ~1.5 Hz yaw mode; 0 is
    the unfiltered backward difference)."""
    bounded: bool = False
    """Limit ω_rd to μ·g/v_x (see `ReferenceModel`); the paper's reference is unbounded."""
    grid_subdivisions: int = 6
    """Grid points between neighbouring breakpoints of the input sets (surface resolution)."""
    rule_base: FuzzyRuleBase
    """The validated universes, sets and rules."""

    def __post_init__(self):
        pos = dict(lo_open=True)
        object.__setattr__(self, "gain_error", check_range(self.gain_error, 0.0, None, key="gain_error",
                                                           unit="1/(rad/s)", **pos))
        object.__setattr__(self, "gain_rate", check_range(self.gain_rate, 0.0, None, key="gain_rate",
                                                          unit="s^2/rad", **pos))
        if self.moment_scale is not None:
            object.__setattr__(self, "moment_scale", check_range(self.moment_scale, 0.0, None,
                                                                 key="moment_scale", unit="N m", **pos))
        # 0 N would switch the DYC off without saying so; the upper end (the car's weight) is the
        # controller's check, as it belongs to the car
        object.__setattr__(self, "brake_max", check_range(self.brake_max, 0.0, None, key="brake_max",
                                                          unit="N", **pos))
        object.__setattr__(self, "deadband", check_deadband(self.deadband))
        object.__setattr__(self, "rate_filter_tau", check_range(self.rate_filter_tau, 0.0, None,
                                                                key="rate_filter_tau", unit="s"))
        for name in ("gain_error", "gain_rate", "moment_scale", "brake_max", "rate_filter_tau"):
            if getattr(self, name) is not None and not math.isfinite(getattr(self, name)):
                raise VsvdInputError(f"{getattr(self, name)!r} is not finite", key=name)
        check_bool(self.bounded, key="bounded")
        g = self.grid_subdivisions
        if isinstance(g, bool) or not isinstance(g, int) or not 1 <= g <= 100:
            raise VsvdInputError(f"{g!r} is out of range; allowed an integer in [1, 100]",
                                 key="grid_subdivisions")


# packed state after the reference's, parameters after the reference's (then the surface)
S_E_PREV, S_HAS_PREV, S_RATE, S_SITUATION, S_ERROR = range(N_REF_STATE, N_REF_STATE + 5)
N_STATE = N_REF_STATE + 5
(P_GAIN_E, P_GAIN_R, P_SCALE, P_BRAKE_MAX, P_DEADBAND, P_TAU, P_DT, P_TRACK_F, P_TRACK_R, P_NE,
 P_NR) = range(N_REF_PARAMS, N_REF_PARAMS + 11)
P_SURFACE = N_REF_PARAMS + 11
"""The surface follows: error axis (n_e), rate axis (n_r), values row by row (n_e·n_r)."""


@njit(cache=True)
def packed_surface(params):
    """Views (error axis, rate axis, values row by row) of the surface in the packed parameters."""
    ne, nr = int(params[P_NE]), int(params[P_NR])
    return (params[P_SURFACE:P_SURFACE + ne], params[P_SURFACE + ne:P_SURFACE + ne + nr],
            params[P_SURFACE + ne + nr:P_SURFACE + ne + nr + ne * nr])


@njit(cache=True)
def dyc_core(meas, state, params, cmd):
    """One control period of `FuzzyDYC` on packed vectors (pipeline in the module docstring)."""
    delta = meas[M_DELTA]
    wrd = reference_step(state[:N_REF_STATE], params[:N_REF_PARAMS], delta, meas[M_VX])
    e = meas[M_YAW_RATE] - wrd
    if state[S_HAS_PREV] != 0.0:
        state[S_RATE] = filtered_derivative(e, state[S_E_PREV], state[S_RATE], params[P_DT], params[P_TAU])
    state[S_E_PREV] = e
    state[S_HAS_PREV] = 1.0
    e_axis, r_axis, values = packed_surface(params)
    dmz = params[P_SCALE] * lookup_scalar(e_axis, r_axis, values, params[P_GAIN_E] * e,
                                          params[P_GAIN_R] * state[S_RATE])
    situation = situation_code(delta, e, params[P_DEADBAND])
    cmd[C_SET_BRAKE] = 1.0
    for k in range(4):
        cmd[C_BRAKE + k] = 0.0
    _brake_into(cmd[C_BRAKE:C_BRAKE + 4], dmz, situation, delta, params[P_TRACK_F], params[P_TRACK_R],
                params[P_BRAKE_MAX])
    cmd[C_YAW_RATE_REF] = wrd
    cmd[C_DMZ] = dmz
    state[S_SITUATION] = situation
    state[S_ERROR] = e


def _kernel_py(meas, state, n_state, params, n_params, cmd):
    dyc_core(carray(meas, N_MEAS), carray(state, n_state), carray(params, n_params), carray(cmd, N_CMD))


@functools.cache
def _kernel():
    # compiled (or loaded from numba's cache) on first use, not on import
    return cfunc(kernel_signature(), cache=True)(_kernel_py)


class FuzzyDYC:
    """Fuzzy direct yaw-moment control by braking one tire (paper §5, Table 1).

    ``FuzzyDYC(info, *, gain_error=20.0, gain_rate=2.0, moment_scale=None, brake_max=1000.0,
    deadband=0.002, rate_filter_tau=0.02, bounded=False, grid_subdivisions=6, universes=None,
    sets=None, rules=None)``; units and meaning in `FuzzyDYCOptions` and `FuzzyRuleBase`.
    Returns Command(brake_force=(4,) N, yaw_rate_ref=ω_rd, dmz=ΔM_z) with the extra diagnostics
    ``situation`` (0 neutral, 1 US, 2 OS), ``yaw_rate_error`` and ``yaw_rate_error_rate``.
    One compiled core (`dyc_core`) is both ``update`` and the kernel of ``compiled()``.
    """

    _D = FuzzyDYCOptions  # the defaults live in one place

    def __init__(self, info: VehicleInfo, *, gain_error: float = _D.gain_error, gain_rate: float = _D.gain_rate,
                 moment_scale: float | None = _D.moment_scale, brake_max: float = _D.brake_max,
                 deadband: float = _D.deadband, rate_filter_tau: float = _D.rate_filter_tau,
                 bounded: bool = _D.bounded, grid_subdivisions: int = _D.grid_subdivisions,
                 universes=None, sets=None, rules=None, **unknown):
        allowed = [*(f for f in FuzzyDYCOptions.__dataclass_fields__ if f != "rule_base"),
                   "universes", "sets", "rules"]
        reject_unknown_options(unknown, allowed, owner="the fuzzy DYC")
        self.info = check_info(info)
        rule_base = FuzzyRuleBase.from_options(universes=universes, sets=sets, rules=rules)
        self.options = FuzzyDYCOptions(gain_error=gain_error, gain_rate=gain_rate, moment_scale=moment_scale,
                                       brake_max=brake_max, deadband=deadband, rate_filter_tau=rate_filter_tau,
                                       bounded=bounded, grid_subdivisions=grid_subdivisions, rule_base=rule_base)
        o = self.options
        weight = float(info.mass) * float(info.gravity)
        # no tire on a road of mu <= 2 transmits a braking force beyond the whole car's weight
        check_range(o.brake_max, 0.0, weight, lo_open=True, key="brake_max", unit="N (up to the car's weight m g)")
        points = len(grid_axis(rule_base, "error", o.grid_subdivisions)) * len(grid_axis(rule_base, "rate",
                                                                                       o.grid_subdivisions))
        if points > MAX_SURFACE_POINTS:
            raise VsvdInputError(f"{o.grid_subdivisions!r} makes a control surface of {points} points; allowed at "
                                 f"most {MAX_SURFACE_POINTS} (fewer subdivisions, or fewer set breakpoints)",
                                 key="grid_subdivisions")
        self.moment_scale = (o.moment_scale if o.moment_scale is not None
                             else o.brake_max * 0.5 * max(info.track_front, info.track_rear))
        self.reference = ReferenceModel(info, bounded=o.bounded)
        self.surface = sf = control_surface(rule_base, o.grid_subdivisions)
        self._dt = float(info.dt_control)
        head = [o.gain_error, o.gain_rate, self.moment_scale, o.brake_max, o.deadband, o.rate_filter_tau, self._dt,
                info.track_front, info.track_rear, sf.error_axis.size, sf.rate_axis.size]
        self.params = np.concatenate([self.reference.params, np.asarray(head, float), sf.error_axis,
                                      sf.rate_axis, sf.values.ravel()])
        self.params.setflags(write=False)
        self.state = np.zeros(N_STATE)
        self.state[:N_REF_STATE] = self.reference.state
        self.reference.state = self.state[:N_REF_STATE]  # one state vector, the reference's at its head
        self.reset()

    def reset(self) -> None:
        """Forget the past: reference state, derivative filter."""
        self.reference.reset()
        self.state[N_REF_STATE:] = 0.0

    def moment(self, dwr: float, dwr_rate: float) -> float:
        """ΔM_z, N·m, for yaw-rate error ``dwr`` (rad/s) and its rate ``dwr_rate`` (rad/s²)."""
        o = self.options
        return self.moment_scale * lookup(self.surface, o.gain_error * dwr, o.gain_rate * dwr_rate)

    def update(self, m: Measurement) -> Command:
        cmd = no_command()
        dyc_core(m.packed(), self.state, self.params, cmd)
        st = self.state
        return Command.from_packed(cmd, extra={"situation": float(st[S_SITUATION]),
                                               "yaw_rate_error": float(st[S_ERROR]),
                                               "yaw_rate_error_rate": float(st[S_RATE])})

    def compiled(self) -> ControlKernel:
        """The compiled form: `dyc_core` on this controller's state and parameters."""
        k = _kernel()
        return ControlKernel(address=k.address, state=self.state, params=self.params, owner=k)
