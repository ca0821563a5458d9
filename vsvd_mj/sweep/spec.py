"""The sweep file: reading it, the grid, sampling (scipy.stats.qmc), and validating every case.

    [sweep]
    scenario = "paper_step_steer.toml"     # the base scenario, relative to this file (required)
    variants = ["uncontrolled", "onoff"]  # optional: a subset of the base scenario's variants
    workers = 2                           # LocalCluster worker processes; 0: run here, in order
    scheduler = "tcp://scheduler-host:8786"     # optional: run on this dask cluster instead
    retries = 2                           # optional: extra attempts of a task that failed outside its case

    [grid]                                # dotted keys into the scenario, lists of values
    "scenario.speed_kph" = [60.0, 80.0, 100.0]
    "strut.model" = ["chain", "chain-yield"]

    [sample]                              # n cases drawn from ranges and choices
    method = "sobol"                      # "random" | "lhs" | "sobol"
    n = 64
    seed = 3                              # default 0: the same file always gives the same cases
    "steering.amplitude" = [0.02, 0.06]   # two numbers: a range (uniform)
    "strut.k1" = {range = [5e4, 5e5], scale = "log"}  # a range, uniform in log
    "strut.model" = ["chain", "chain-yield"]          # strings: choices
    "variants.onoff.current" = {choices = [0.0, 1.0]}  # numbers as choices

A key is `table.key` of the scenario file (tables scenario, sim, vehicle, strut, mr, tire,
steering, brake) or `variants.<name>.<key>` of one of its variants, including
`variants.<name>.options.<controller>.<option>`. The cases are the grid's product in the order
the keys are written; with [sample] too, every grid combination is crossed with the n samples
(the grid outermost). Every case is built and validated here, before any task starts: an
unknown key, a wrong type or an out-of-range value anywhere is refused at once with its key
and the case it belongs to (a sampled range is first checked at both ends, so the message
names the range); when controller options are swept, every case's controllers are built too.

Each case has a key, a hash of its resolved scenario document (the base file with the case's
values set, the resolved vehicle parameters, the tire file's coefficients) and of the sweep
file; resuming a sweep (`vsvd_mj.sweep.results`) computes only the cases whose key is missing.
The sweep file's digest leaves out how the sweep runs (`workers`, `scheduler`, `retries`), so
moving a sweep to a cluster is not a change of sweep.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import VsvdInputError, did_you_mean
from ..scenario import Scenario, parse_scenario, read_toml

TABLES = ("sweep", "grid", "sample")
SWEEP_KEYS = ("scenario", "variants", "workers", "scheduler", "retries")
RUN_ONLY_KEYS = ("workers", "scheduler", "retries")
"""[sweep] keys that say how the sweep runs, not what it computes (left out of its digest)."""
SAMPLE_KEYS = ("method", "n", "seed")
METHODS = ("random", "lhs", "sobol")
SECTIONS = ("scenario", "sim", "vehicle", "strut", "mr", "tire", "steering", "brake", "road", "variants")
MAX_WORKERS = 64
"""Most LocalCluster worker processes (each holds a case's time series; a bigger sweep wants a cluster)."""
MAX_CASES = 100_000
"""Most cases a sweep may have: every case is built, validated and held (~1.5 ms and ~6 kB each)
before any runs, so 100 000 cases take a few minutes and ~0.6 GB before the first task; beyond
that, several sweeps (or a bigger grid step) are the better tool."""
MAX_RETRIES = 10


@dataclass(frozen=True, kw_only=True)
class Case:
    """One case of a sweep: its number, the swept values, its validated scenario and its key."""

    number: int
    values: dict[str, Any]
    """Swept key -> value, grid keys first, in the file's order."""
    scenario: Scenario
    key: str
    """Hex digest of the case's resolved scenario document and of the sweep file."""


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """A validated sweep file."""

    path: Path
    base: Path
    """The base scenario file (absolute)."""
    keys: tuple[str, ...]
    """The swept keys: grid keys, then sample keys."""
    cases: tuple[Case, ...]
    digest: str
    """Hex digest of what the sweep file asks to compute (see the module docstring)."""
    workers: int = 2
    scheduler: str | None = None
    retries: int = 2
    log_keys: tuple[str, ...] = ()
    """Sample keys drawn uniformly in log (their plots get a log axis)."""
    notes: tuple[str, ...] = ()
    """Things worth saying that are not errors (e.g. a Sobol' n that is not a power of 2)."""

    @property
    def scenarios(self) -> list[Scenario]:
        return [c.scenario for c in self.cases]

    def variants(self) -> list[str]:
        """Variant names of the cases (the same in every case)."""
        return [v.name for v in self.cases[0].scenario.variants] if self.cases else []


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def _sha(*parts: str) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode())
        h.update(b"\0")
    return h.hexdigest()


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _whole(value, lo: int, hi: int, *, key: str, source: str | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise VsvdInputError(f"{value!r} is out of range; allowed a whole number in [{lo}, {hi}]", source=source,
                             key=key)
    return value


def _check_key(k: str, base: dict, *, source: str, table: str, variants: list[str] | None) -> None:
    parts = k.split(".")
    if len(parts) < 2 or parts[0] not in SECTIONS or not all(parts):
        raise VsvdInputError(f"{k!r} must be 'table.key' with table one of {list(SECTIONS)}", source=source,
                             key=f"{table}.{k}")
    if parts[0] == "variants":
        names = [n for n in (base.get("variants", {}) or {}) if variants is None or n in variants]
        if len(parts) < 3 or parts[1] not in names:
            raise VsvdInputError(f"{k!r} must be 'variants.<name>.<key>' with <name> one of the variants the sweep "
                                 f"runs {names}" + (did_you_mean(parts[1], names) if len(parts) > 1 else ""),
                                 source=source, key=f"{table}.{k}")


def _copy(doc):
    """A TOML document's copy (dicts and lists copied, scalars shared): deepcopy at a fifth of its cost."""
    if isinstance(doc, dict):
        return {k: _copy(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_copy(v) for v in doc]
    return doc


def _set(doc: dict, dotted: str, value: Any) -> None:
    *tables, last = dotted.split(".")
    node = doc
    for t in tables:
        nxt = node.setdefault(t, {})
        if not isinstance(nxt, dict):  # e.g. the key "scenario.speed_kph.x": refused by the scenario reader
            nxt = node[t] = {}
        node = nxt
    node[last] = value


# --- sampling ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Range:
    lo: float
    hi: float
    log: bool = False

    def at(self, u: float) -> float:
        if self.log:
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))


@dataclass(frozen=True)
class _Choices:
    values: tuple

    def at(self, u: float):
        return self.values[min(int(u * len(self.values)), len(self.values) - 1)]


def _dimension(k: str, v, *, source: str):
    key = f"sample.{k}"
    hint = ("two numbers [lo, hi] for a range, a list of strings for choices, {range = [lo, hi], scale = \"log\"} "
            "or {choices = [...]}")
    if isinstance(v, dict):
        extra = set(v) - {"range", "scale", "choices"}
        if extra or ("range" in v) == ("choices" in v) or ("scale" in v and "range" not in v):
            raise VsvdInputError(f"{v!r} is not a sampled dimension; give {hint}", source=source, key=key)
        if "choices" in v:
            return _choices(v["choices"], source=source, key=key)
        scale = v.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise VsvdInputError(f"scale {scale!r} is not one of ['linear', 'log']", source=source, key=key)
        return _range(v["range"], log=scale == "log", source=source, key=key, hint=hint)
    if isinstance(v, list) and v and all(_is_number(x) for x in v):
        return _range(v, log=False, source=source, key=key, hint=hint)
    if isinstance(v, list) and v and all(isinstance(x, str | bool) for x in v):
        return _choices(v, source=source, key=key)
    raise VsvdInputError(f"{v!r} is not a sampled dimension; give {hint}", source=source, key=key)


def _range(v, *, log: bool, source: str, key: str, hint: str) -> _Range:
    if not (isinstance(v, list) and len(v) == 2 and all(_is_number(x) and math.isfinite(x) for x in v)):
        raise VsvdInputError(f"{v!r} is not a range of two finite numbers; give {hint}", source=source, key=key)
    lo, hi = float(v[0]), float(v[1])
    if not lo < hi:
        raise VsvdInputError(f"range [{lo:g}, {hi:g}] is empty; the first number must be the smaller", source=source,
                             key=key)
    if log and lo <= 0:
        raise VsvdInputError(f"a log-scale range needs positive ends, got [{lo:g}, {hi:g}]", source=source, key=key)
    return _Range(lo, hi, log)


def _choices(v, *, source: str, key: str) -> _Choices:
    if not isinstance(v, list) or not v or isinstance(v[0], dict | list):
        raise VsvdInputError(f"{v!r} must be a non-empty list of values", source=source, key=key)
    return _Choices(tuple(v))


def unit_samples(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) points in [0, 1): plain pseudo-random, Latin hypercube, or scrambled Sobol'."""
    if d == 0:
        return np.zeros((n, 0))
    if method == "random":
        return np.random.default_rng(seed).random((n, d))
    from scipy.stats import qmc

    if method == "lhs":
        return qmc.LatinHypercube(d, rng=np.random.default_rng(seed)).random(n)
    with warnings.catch_warnings():  # a non-power-of-2 n is allowed; the spec says so in its notes
        warnings.simplefilter("ignore", UserWarning)
        return qmc.Sobol(d, scramble=True, rng=np.random.default_rng(seed)).random(n)


# --- reading ----------------------------------------------------------------------------------

def load_sweep(path: str | Path, *, check_controllers: bool = True) -> SweepSpec:
    """Read a sweep file and validate every case (VsvdInputError, before anything runs)."""
    path = Path(path)
    src = str(path)
    doc = read_toml(path)
    for k in doc:
        if k not in TABLES:
            raise VsvdInputError(f"unknown table {k!r}; allowed: {list(TABLES)}" + did_you_mean(k, TABLES),
                                 source=src, key=k)
    sw = doc.get("sweep")
    if not isinstance(sw, dict) or "scenario" not in sw:
        raise VsvdInputError("missing required key 'scenario' (the base scenario file)", source=src,
                             key="sweep.scenario")
    for k in sw:
        if k not in SWEEP_KEYS:
            raise VsvdInputError(f"unknown key {k!r}; allowed: {sorted(SWEEP_KEYS)}" + did_you_mean(k, SWEEP_KEYS),
                                 source=src, key=f"sweep.{k}")
    if not isinstance(sw["scenario"], str):
        raise VsvdInputError(f"{sw['scenario']!r} is not a file name", source=src, key="sweep.scenario")
    workers = _whole(sw.get("workers", 2), 0, MAX_WORKERS, key="sweep.workers", source=src)
    retries = _whole(sw.get("retries", 2), 0, MAX_RETRIES, key="sweep.retries", source=src)
    scheduler = sw.get("scheduler")
    if scheduler is not None:
        from .engine import check_address

        scheduler = check_address(scheduler, key="sweep.scheduler", source=src)
    variants = sw.get("variants")
    if variants is not None and (not isinstance(variants, list) or not variants
                                 or not all(isinstance(v, str) for v in variants)):
        raise VsvdInputError(f"{variants!r} must be a non-empty list of variant names", source=src,
                             key="sweep.variants")
    base_path = (path.parent / sw["scenario"]).resolve()
    base = read_toml(base_path)

    grid = doc.get("grid", {})
    if not isinstance(grid, dict):
        raise VsvdInputError(f"must be a table of 'table.key' = [values], got {grid!r}", source=src, key="grid")
    for k, vals in grid.items():
        _check_key(k, base, source=src, table="grid", variants=variants)
        if not isinstance(vals, list) or not vals:
            raise VsvdInputError(f"{vals!r} must be a non-empty list of values", source=src, key=f"grid.{k}")

    sample = doc.get("sample", {})
    if not isinstance(sample, dict):
        raise VsvdInputError(f"must be a table, got {sample!r}", source=src, key="sample")
    dims = {}
    for k, v in sample.items():
        if k in SAMPLE_KEYS:
            continue
        if "." not in k:
            raise VsvdInputError(f"unknown key {k!r}; allowed: {list(SAMPLE_KEYS)} and 'table.key' = range or "
                                 "choices" + did_you_mean(k, SAMPLE_KEYS), source=src, key=f"sample.{k}")
        _check_key(k, base, source=src, table="sample", variants=variants)
        if k in grid:
            raise VsvdInputError(f"{k!r} is both in [grid] and in [sample]; give it in one", source=src,
                                 key=f"sample.{k}")
        dims[k] = _dimension(k, v, source=src)
    sizes = [len(v) for v in grid.values()]
    if sample and "n" in sample and isinstance(sample["n"], int) and not isinstance(sample["n"], bool):
        sizes.append(sample["n"])
    n_cases = math.prod(sizes)
    if n_cases > MAX_CASES:
        what = "the grid makes" if not sample else "the grid and the sample make" if grid else "the sample makes"
        raise VsvdInputError(f"{what} {n_cases} cases ({' x '.join(map(str, sizes))}); allowed at most "
                             f"{MAX_CASES}", source=src, key="grid" if grid else "sample.n")
    notes = []
    if sample:
        if not dims:
            raise VsvdInputError("[sample] needs at least one 'table.key' = range or choices", source=src,
                                 key="sample")
        method = sample.get("method", "sobol")
        if method not in METHODS:
            raise VsvdInputError(f"{method!r} is not one of {list(METHODS)}" + did_you_mean(str(method), METHODS),
                                 source=src, key="sample.method")
        if "n" not in sample:
            raise VsvdInputError("missing required key 'n' (the number of samples)", source=src, key="sample.n")
        n = _whole(sample["n"], 1, MAX_CASES, key="sample.n", source=src)
        seed = _whole(sample.get("seed", 0), 0, 2**63 - 1, key="sample.seed", source=src)
        if method == "sobol" and n & (n - 1):
            notes.append(f"sample.n = {n} is not a power of 2: Sobol' points are balanced only in powers of 2")
        samples = [dict(zip(dims, (d.at(float(u)) for d, u in zip(dims.values(), row, strict=True)), strict=True))
                   for row in unit_samples(method, n, len(dims), seed)]
    else:
        samples = [{}]

    def build(values: dict, where: str) -> Scenario:
        case_doc = _copy(base)
        for k, v in values.items():
            _set(case_doc, k, v)
        try:
            return parse_scenario(case_doc, source=str(base_path), base=base_path.parent).with_variants(variants), \
                case_doc
        except VsvdInputError as e:
            raise VsvdInputError(f"{e} ({where})", source=src) from None

    first_grid = {k: v[0] for k, v in grid.items()}
    first_sample = samples[0]
    for k, d in dims.items():  # a range is refused by its ends, before any sample is drawn from it
        if isinstance(d, _Range):
            for end in (d.lo, d.hi):
                build({**first_grid, **first_sample, k: end}, f"the end {end:g} of the range sample.{k} = "
                      f"[{d.lo:g}, {d.hi:g}]")

    run_only = {k: v for k, v in sw.items() if k not in RUN_ONLY_KEYS}
    digest = _sha(_canonical({**doc, "sweep": run_only}))
    cases, tire_digests = [], {}
    for combo in itertools.product(*grid.values()):
        for smp in samples:
            n = len(cases)
            values = {**dict(zip(grid, combo, strict=True)), **smp}
            sc, case_doc = build(values, f"sweep case {n}: {values}")
            if sc.tire_file not in tire_digests:
                tire_digests[sc.tire_file] = _file_digest(Path(sc.tire_file))
            key = _sha(digest, _canonical(case_doc), repr(sc.vehicle), tire_digests[sc.tire_file])
            cases.append(Case(number=n, values=values, scenario=sc, key=key))
    if check_controllers and any(k.startswith("variants.") and ".options." in k for k in (*grid, *dims)):
        _validate_cases(cases, src)
    return SweepSpec(path=path, base=base_path, keys=(*grid, *dims), cases=tuple(cases), digest=digest,
                     workers=workers, scheduler=scheduler, retries=retries,
                     log_keys=tuple(k for k, d in dims.items() if isinstance(d, _Range) and d.log), notes=tuple(notes))


def _file_digest(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return "missing"  # the run refuses it with its own message, naming the scenario key


def _validate_cases(cases: list[Case], src: str) -> None:
    """Build every case's controllers and plants here (so swept options are checked before any task)."""
    from ..sim import load_tire, validate_scenario

    tires, seen = {}, set()
    for c in cases:
        sc = c.scenario
        opts = _canonical([(v.name, v.options) for v in sc.variants])
        if opts in seen:
            continue
        seen.add(opts)
        path = Path(sc.tire_file).resolve()
        if path not in tires:
            tires[path] = load_tire(sc)
        try:
            validate_scenario(sc, tires[path])
        except VsvdInputError as e:
            raise VsvdInputError(f"{e} (sweep case {c.number}: {c.values})", source=src) from None


__all__ = ["MAX_CASES", "MAX_WORKERS", "Case", "SweepSpec", "load_sweep", "unit_samples"]

