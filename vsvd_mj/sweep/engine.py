"""The engine: run many scenarios on a dask.distributed cluster (or here, in order), no case lost.

The public entry point, for the sweep and for any other study that runs many scenarios:

    from vsvd_mj.sweep.engine import run_cases
    results = run_cases(scenarios, workers=2)                     # a LocalCluster of 2 processes
    results = run_cases(scenarios, scheduler="tcp://scheduler-host:8786")  # any running cluster
    for r in results:                                             # case order, one per scenario
        r.index, r.complete, r.error, r.value                     # value: {variant: summary dict}

`measure` (a module-level function, so that it pickles) runs on the worker on each case's
`RunResult` and its return value comes back as `CaseResult.value`; the default, `summaries`,
gives `{variant: vsvd_mj.output.summarise(result)}`. Time series stay on the worker unless
`measure` returns them.

What the engine guarantees:
- One `CaseResult` per scenario, in the order given, whatever order the workers finish in.
- A case that diverges, or that the testbed refuses on the worker (a controller's options, say),
  is a result (`complete=False`, `error` its one-line message), not an exception: the other cases
  go on. An unexpected exception inside a case is caught the same way (its type leads the text).
- A worker process that dies mid-case loses nothing: the scheduler gives its tasks to another
  worker (up to dask's `distributed.scheduler.allowed-failures` deaths per task, default 3), and
  `retries` re-runs a task that failed for a reason outside the case (a task that could not be
  unpickled on a worker, say). A case the cluster still could not run comes back with
  `lost=True`: nothing was learnt about it, so a resumed sweep computes it again.
- The work a worker does once, not once per case: each distinct tire file is read and validated
  here, once, and sent to every worker once (`Client.scatter`, broadcast), where its
  `MagicFormula` is built on first use and kept; the compiled MuJoCo model is cached per
  process by `vsvd_mj.model.compile_car` (each variant gets its own copy); the fuzzy DYC
  surface is cached per process by `controllers.fuzzy_dyc`. A worker therefore reads no file:
  the cluster needs `vsvd_mj` installed on every worker, not a shared file system (except for
  `out_dirs`, which the workers write).
- Cases go to the workers in small batches (`batch_size`: up to `MAX_BATCH` cases a task, at
  least `TASKS_PER_WORKER` tasks a worker): the scheduler and the client spend ~3 ms of CPU per
  task, which on a short case is a tenth of the case, and batching spreads it. (Chunks that
  shrink towards the end, guided self-scheduling, were tried and measured slower on 2 workers:
  a worker holds its next task while it runs one, so a large chunk can still come last.)
- A LocalCluster runs with dask's background bookkeeping turned down (`LOCAL_CONFIG`): on a
  machine whose cores the workers use, its per-tick and per-sample work is taken from the cases.
- Workers are single-threaded processes: the compiled step loop holds the GIL, so threads only
  take turns (a worker with more threads is used, with a warning).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import logging
import os
import re
import signal
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import interrupt
from ..errors import VsvdError, VsvdInputError
from ..scenario import Scenario

CONNECT_TIMEOUT_S = 15.0
"""How long to wait for a scheduler given by address before giving up, s."""
DEFAULT_RETRIES = 2
"""Extra attempts of a task that failed outside the case itself (see the module docstring)."""
MAX_BATCH = 8
"""Most cases in one dask task (`batch_size`)."""
TASKS_PER_WORKER = 4
"""Tasks each worker gets at least, when there are enough cases (`batch_size`)."""
LOCAL_CONFIG = {
    # the statistical profiler samples every thread's stack 100 times a second: ~3-5 ms of a
    # worker's CPU per 40 ms case (measured with `vsvd-mj bench --sweep`), and of a case it sees
    # only the Python frame that calls the compiled step loop (the dashboard's Profile page is empty)
    "distributed.worker.profile.enabled": False,
    # the event-loop health check of every server (scheduler, nannies, workers), 50 times a second;
    # it only feeds the "event loop was unresponsive" warning, which the sweep silences
    "distributed.admin.tick.interval": "1s",
    # each nanny reads its worker's memory (psutil) 10 times a second: once a second still stops a
    # worker that outgrows its memory limit within a second
    "distributed.worker.memory.monitor-interval": "1s",
    # the CPU/memory/network samples behind the dashboard's system page, twice a second
    "distributed.admin.system-monitor.interval": "2s",
}
"""dask settings of a LocalCluster the engine starts (not of a cluster given by address: its
workers run with their own). Together they cut the idle CPU of the client process (scheduler,
nannies, client) from ~40 to ~10 ms/s and of each worker from ~25 to ~5 ms/s, on the cores the
cases run on."""
_ADDRESS = re.compile(r"^((tcp|tls|ucx|ws|wss)://)?[^\s/:]+:\d{1,5}$")


@dataclass(frozen=True, kw_only=True)
class CaseResult:
    """What came back for one scenario."""

    index: int
    """Position of the scenario in the sequence given to `run_cases` / `Engine.map`."""
    complete: bool
    """Every variant ran to the scenario's end."""
    error: str | None = None
    """Why not: the first incomplete variant's divergence, a refusal, or what the cluster said."""
    value: Any = None
    """`measure(run_result)`, computed on the worker; None when the case could not run at all."""
    lost: bool = False
    """The cluster could not run the case (its workers kept dying, or the task could not start):
    not a property of the case, so a resumed sweep computes it again."""


@dataclass(frozen=True, kw_only=True)
class TireData:
    """A tire file's validated coefficients, sent to the workers instead of the file's path."""

    source: str
    coefficients: dict
    digest: str


def summaries(result) -> dict[str, dict]:
    """The default `measure`: `vsvd_mj.output.summarise` of every variant, by variant name."""
    from ..output import summarise

    return {name: summarise(v) for name, v in result.items()}


# --- on the worker ----------------------------------------------------------------------------

_TIRES: dict[str, Any] = {}
"""This process's tires by content digest (MagicFormula is immutable: shared by every case)."""


def _tire(data: TireData):
    tire = _TIRES.get(data.digest)
    if tire is None:
        from ..tire import MagicFormula

        tire = _TIRES[data.digest] = MagicFormula(coefficients=data.coefficients, source=data.source)
    return tire


def run_batch(cases: list[tuple]) -> list[tuple[bool, str | None, Any]]:
    """`run_case` of each (scenario, tire, measure, out_dir), in order: one dask task."""
    return [run_case(*c) for c in cases]


def run_case(scenario: Scenario, tire: TireData, measure: Callable | None = None,
             out_dir: str | None = None) -> tuple[bool, str | None, Any]:
    """Run one case where it is called (a worker): (complete, error, measure(result)).

    Never raises for anything the case itself does (a divergence, a refusal, a bug): the text
    comes back instead, so that one bad case does not stop a sweep of thousands.
    """
    from ..api import run

    try:
        res = run(scenario, tire=_tire(tire))
        # run here (not on a worker), a signal stops the step loop between chunks and the case is
        # dropped (not finished); once it ran, a signal waits until its files are written and its
        # result is kept (the sweep's runner then stops)
        with interrupt.holding():
            if out_dir is not None:
                res.write(out_dir)
            value = (measure or summaries)(res)
    except VsvdError as e:
        return False, str(e), None
    except Exception as e:  # a bug in a controller or a measure: the case's row says so, others go on
        return False, f"{type(e).__name__}: {e}", None
    bad = [v.error or f"variant {v.name!r} did not complete" for v in res.variants.values() if not v.complete]
    return not bad, (bad[0] if bad else None), value


def warm_up() -> str:
    """Import the testbed and load its compiled kernels in this process (a benchmark's warm-up)."""
    from .. import api, scenario

    sc = dataclasses.replace(scenario.load_scenario(scenario.ROOT / "scenarios" / "paper_step_steer.toml"),
                             duration=0.02)
    api.run(sc)
    return "ok"


# --- on the client ----------------------------------------------------------------------------

def check_address(address: str, *, key: str = "--scheduler", source: str | None = None) -> str:
    """A scheduler address as dask takes it ('tcp://HOST:PORT' or 'HOST:PORT'), or VsvdInputError."""
    if not isinstance(address, str) or not _ADDRESS.match(address.strip()):
        raise VsvdInputError(f"{address!r} is not a scheduler address; expected tcp://HOST:PORT",
                             source=source, key=key)
    return address.strip()


def tire_data(scenarios: Sequence[Scenario]) -> list[TireData]:
    """Each scenario's tire, each distinct file read and validated once (VsvdInputError if bad)."""
    from ..sim import load_tire

    by_path: dict[Path, TireData] = {}
    out = []
    for sc in scenarios:
        path = Path(sc.tire_file).resolve()
        if path not in by_path:
            coeffs = dict(load_tire(dataclasses.replace(sc, tire_file=path)).coefficients)
            digest = hashlib.sha256(repr(sorted(coeffs.items())).encode()).hexdigest()
            by_path[path] = TireData(source=str(path), coefficients=coeffs, digest=digest)
        out.append(by_path[path])
    return out


class Engine:
    """A dask client for running cases: a LocalCluster of `workers` processes, or `scheduler`'s.

    Use as a context manager; `map` may be called several times on the same cluster.
    `workers=0` (and no scheduler) runs the cases here, one after the other, with no dask at all.
    """

    def __init__(self, *, workers: int = 2, scheduler: str | None = None, retries: int = DEFAULT_RETRIES):
        if scheduler is not None:
            scheduler = check_address(scheduler)
        elif isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise VsvdInputError(f"{workers!r} is not a number of worker processes; allowed a whole number >= 0",
                                 key="--workers")
        self.workers = workers
        self.scheduler = scheduler
        self.retries = retries
        self.client = None
        self._cluster = None
        self.notes: list[str] = []
        """What the user should know about the cluster (printed by the CLI)."""

    @property
    def serial(self) -> bool:
        return self.scheduler is None and self.workers == 0

    def __enter__(self) -> Engine:
        if self.serial:
            return self
        try:
            self._start()
        except BaseException:
            self.__exit__(*sys.exc_info())  # a cluster half started is closed too
            raise
        return self

    def _start(self) -> None:
        import dask
        from dask.distributed import Client, LocalCluster

        if self.scheduler is None:
            # processes, not threads: the compiled loop holds the GIL; loopback only, and the
            # scheduler's HTTP server (the dashboard, where bokeh is installed) on a free port
            # (the nannies hand the config to their worker processes)
            with dask.config.set(LOCAL_CONFIG):
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                             dashboard_address="127.0.0.1:0", host="127.0.0.1",
                                             silence_logs=logging.ERROR)
            self.client = Client(self._cluster)
        else:
            try:
                self.client = Client(self.scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError) as e:
                raise VsvdInputError(f"cannot reach the dask scheduler at {self.scheduler} "
                                     f"({type(e).__name__}: {e})", key="--scheduler") from None
            threads = self.client.nthreads()
            if not threads:
                self.notes.append(f"the scheduler at {self.scheduler} has no workers yet: the cases wait for them")
            many = sorted(n for n in threads.values() if n > 1)
            if many:
                self.notes.append(f"{len(many)} worker(s) have {many[-1]} threads: cases on one worker then take "
                                  f"turns on its GIL; start workers with --nthreads 1 (and more processes)")

    def __exit__(self, exc_type, exc, tb) -> None:
        client, cluster, self.client, self._cluster = self.client, self._cluster, None, None
        stopping = exc_type is not None and issubclass(exc_type, KeyboardInterrupt)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if client is not None:
                with contextlib.suppress(Exception):
                    client.close(timeout=5)
            if cluster is not None:
                if stopping:
                    # a worker in the middle of a case holds its GIL in compiled code and answers
                    # no "close" until the case ends (seconds): ours, and their cases are being
                    # thrown away, so end them now, and quietly: the scheduler here would log each
                    # closed connection with a traceback (found by a fresh-venv run of the suite:
                    # "distributed.batched - INFO - Batched Comm Closed" under the one line)
                    _quiet_distributed()
                    _terminate_workers(cluster)
                with contextlib.suppress(Exception):
                    cluster.close(timeout=5)

    @property
    def address(self) -> str | None:
        """The scheduler's address (None when running here)."""
        return self.client.scheduler.address if self.client is not None else None

    @property
    def dashboard(self) -> str | None:
        """The scheduler's dashboard URL when it serves one (its HTTP server runs, and bokeh is there)."""
        if self.client is None or "dashboard" not in self.client.scheduler_info().get("services", {}):
            return None
        try:
            has = self.client.run_on_scheduler(_has_bokeh)
        except Exception:  # a scheduler that refuses to run functions: say nothing rather than guess
            return None
        return self.client.dashboard_link if has else None

    def n_workers(self) -> int:
        """Worker processes now (1 when running here)."""
        return 1 if self.client is None else len(self.client.nthreads())

    def worker_addresses(self) -> list[str]:
        """The workers' addresses now, sorted (empty when running here)."""
        return [] if self.client is None else sorted(self.client.nthreads())

    def map(self, scenarios: Sequence[Scenario], *, measure: Callable | None = None,
            out_dirs: Sequence[str | None] | None = None,
            workers: Sequence[str] | None = None) -> Iterator[CaseResult]:
        """Run every scenario; yield a `CaseResult` as each finishes (here: in order).

        `workers`: addresses of the only workers the cases may run on (default: any).
        """
        scenarios = [_absolute(sc) for sc in scenarios]
        tires = tire_data(scenarios)  # a bad tire file is refused here, before any task
        dirs = list(out_dirs) if out_dirs is not None else [None] * len(scenarios)
        if len(dirs) != len(scenarios):
            raise ValueError(f"{len(dirs)} out_dirs for {len(scenarios)} scenarios")
        if self.serial:
            for i, (sc, tire, d) in enumerate(zip(scenarios, tires, dirs, strict=True)):
                ok, err, value = run_case(sc, tire, measure, d)
                yield CaseResult(index=i, complete=ok, error=err, value=value)
            return
        if self.client is None:
            raise RuntimeError("Engine.map outside its `with` block")
        yield from self._map_dask(scenarios, tires, measure, dirs, workers)

    def _map_dask(self, scenarios, tires, measure, dirs, workers) -> Iterator[CaseResult]:
        from dask.distributed import as_completed

        client = self.client
        distinct = {t.digest: t for t in tires}
        shipped = {k: client.scatter(t, broadcast=True, hash=False) for k, t in distinct.items()}
        size = batch_size(len(scenarios), len(workers) if workers else self.n_workers())
        batches = [list(range(k, min(k + size, len(scenarios)))) for k in range(0, len(scenarios), size)]
        futures = client.map(run_batch, [[(scenarios[i], shipped[tires[i].digest], measure, dirs[i]) for i in b]
                                         for b in batches],
                             pure=False, retries=self.retries, workers=list(workers) if workers else None,
                             allow_other_workers=False)
        index = {f.key: b for f, b in zip(futures, batches, strict=True)}
        try:
            # results fetched as they finish, in the client's event loop: no round trip per case
            for fut, res in as_completed(futures, with_results=True, raise_errors=False):
                if fut.status == "finished":
                    for i, (ok, err, value) in zip(index[fut.key], res, strict=True):
                        yield CaseResult(index=i, complete=ok, error=err, value=value)
                else:  # KilledWorker, a task that could not start, a lost scheduler: (type, exc, tb) or the error
                    e = res[1] if isinstance(res, tuple) else res
                    for i in index[fut.key]:
                        yield CaseResult(index=i, complete=False, error=f"{type(e).__name__}: {e}", lost=True)
                fut.release()
        finally:
            client.cancel(futures)  # an interrupted or abandoned map leaves nothing running
            client.cancel(list(shipped.values()))


def batch_size(n_cases: int, n_workers: int) -> int:
    """Cases per dask task: enough to spread the scheduler's few ms per task over several cases,
    few enough that every worker gets `TASKS_PER_WORKER` tasks (balance, progress, and little
    work redone when a worker dies), and at most `MAX_BATCH`."""
    return max(1, min(MAX_BATCH, n_cases // (TASKS_PER_WORKER * max(1, n_workers))))


def _quiet_distributed() -> None:
    """Only critical records from distributed's loggers (each has its own level from dask's config)."""
    for name in [n for n in logging.root.manager.loggerDict if n == "distributed" or n.startswith("distributed.")]:
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _terminate_workers(cluster) -> None:
    """SIGTERM the worker processes of a LocalCluster we started (its nannies live in this process)."""
    for nanny in list(getattr(cluster, "workers", {}).values()):
        proc = getattr(getattr(nanny, "process", None), "process", None)  # Nanny -> WorkerProcess -> AsyncProcess
        pid = getattr(proc, "pid", None)
        if pid:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGTERM)


def _has_bokeh() -> bool:
    """On the scheduler: can it draw its dashboard (distributed serves only a notice without bokeh)?"""
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _absolute(sc: Scenario) -> Scenario:
    """The scenario with an absolute tire path (a worker's working folder may differ)."""
    p = Path(sc.tire_file)
    return sc if p.is_absolute() else dataclasses.replace(sc, tire_file=p.resolve())


def run_cases(scenarios: Sequence[Scenario], *, workers: int = 2, scheduler: str | None = None,
              on_result: Callable[[CaseResult], None] | None = None, measure: Callable | None = None,
              retries: int = DEFAULT_RETRIES, out_dirs: Sequence[str | None] | None = None) -> list[CaseResult]:
    """Run every scenario on the engine and return one `CaseResult` per scenario, in their order.

    scenarios  validated `Scenario`s (each runs all its variants, as `vsvd_mj.run` does).
    workers    LocalCluster worker processes (ignored with `scheduler`); 0 runs here, in order.
    scheduler  a running dask scheduler's address, 'tcp://HOST:PORT': its workers run the cases.
    on_result  called here with each `CaseResult` as it arrives (completion order), e.g. to save
               it or show progress; an exception it raises (KeyboardInterrupt too) stops the run
               and cancels what is left.
    measure    a module-level function of a `vsvd_mj.RunResult`, run on the worker; its return
               value is `CaseResult.value` (default `summaries`: per-variant summary dicts).
    retries    extra attempts of a task that failed outside the case (worker deaths are
               rescheduled by the scheduler on top of this).
    out_dirs   per scenario, a folder where the worker writes the case's CSVs and summary.json
               (None: nothing written), as `RunResult.write`.

    Input the testbed refuses before any task (a bad tire file, a bad address) raises
    `VsvdInputError`; anything a case does is in its result (see the module docstring).
    """
    out: list[CaseResult | None] = [None] * len(scenarios)
    with Engine(workers=min(workers, max(1, len(scenarios))) if workers else 0, scheduler=scheduler,
                retries=retries) as engine:
        for r in engine.map(scenarios, measure=measure, out_dirs=out_dirs):
            out[r.index] = r
            if on_result is not None:
                on_result(r)
    return out  # type: ignore[return-value]


__all__ = ["CaseResult", "Engine", "TireData", "batch_size", "check_address", "run_batch", "run_case", "run_cases",
           "summaries", "warm_up"]

