"""A sweep on a real dask cluster on loopback: `dask scheduler` and `dask worker` subprocesses.

The scheduler listens on a free port it picks (port 0; the address is read from its scheduler
file), its HTTP server too; workers are single-threaded processes without a nanny, so killing
one kills the worker itself, as a crash or an out-of-memory kill would. Every subprocess is
killed when the module ends, whatever happened.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from vsvd_mj.cli import main as cli_main
from vsvd_mj.sweep import load_sweep, run_sweep

from .test_sweep import _files, assert_rows_are_single_runs

distributed = pytest.importorskip("distributed")

TIMEOUT = 90.0
"""Generous: the machine is shared; nothing here waits this long unless something is broken."""
GRID = ('[grid]\n"scenario.speed_kph" = [50.0, 70.0]\n"steering.amplitude" = [0.01, 0.03]\n'
        '"strut.model" = ["chain", "chain-yield"]\n')  # 8 cases


def _poll(ok, what: str, procs=()):
    deadline = time.monotonic() + TIMEOUT
    while not ok():
        for p in procs:
            if p.poll() is not None:
                raise AssertionError(f"{what}: {p.args[3]} exited with {p.returncode}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


class LoopbackCluster:
    def __init__(self, folder):
        self.folder = folder
        self.procs: list[subprocess.Popen] = []
        # one BLAS thread, as vsvd_mj sets for itself (a worker may load numpy before vsvd_mj)
        self.env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
        file = folder / "scheduler.json"
        self.scheduler = self._start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                     "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(file))
        _poll(lambda: file.exists() and "address" in file.read_text(), "the scheduler file", [self.scheduler])
        self.address = json.loads(file.read_text())["address"]
        self.client = distributed.Client(self.address, timeout=TIMEOUT)

    def _start(self, *args) -> subprocess.Popen:
        # the child keeps the log open; ours is closed once it has its copy
        log = open(self.folder / f"{args[0]}-{len(self.procs)}.log", "w")
        p = subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log, stderr=subprocess.STDOUT,
                             env=self.env, cwd=self.folder)
        log.close()
        self.procs.append(p)
        return p

    def worker(self, name: str) -> subprocess.Popen:
        p = self._start("worker", self.address, "--name", name, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                        "--host", "127.0.0.1")
        _poll(lambda: name in self.names(), f"worker {name}", [p])
        return p

    def names(self) -> dict[str, str]:
        """Worker name -> address, as the scheduler knows them now."""
        return {w["name"]: a for a, w in self.client.scheduler_info(n_workers=-1)["workers"].items()}

    def close(self):
        try:
            self.client.close(timeout=10)
        finally:
            for p in self.procs:
                if p.poll() is None:
                    p.kill()
            for p in self.procs:
                p.wait(timeout=TIMEOUT)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = LoopbackCluster(tmp_path_factory.mktemp("dask"))
    try:
        c.worker("w1")
        c.worker("w2")
        yield c
    finally:
        c.close()


def test_a_sweep_on_a_cluster_gives_the_rows_of_the_cases_run_one_by_one(cluster, tmp_path, capsys):
    s = _files(tmp_path, GRID, duration=0.5)
    out = tmp_path / "out"
    assert cli_main(["sweep", str(s), "--out", str(out), "--scheduler", cluster.address]) == 0
    said = capsys.readouterr()
    assert f"running 8 case(s) on 2 worker(s) of {cluster.address} ->" in said.out  # and no dashboard: no bokeh
    assert f"on 2 worker(s), {cluster.address}" in said.out and "8 computed" in said.out and "dashboard" not in said.out
    spec = load_sweep(s)
    rows = run_sweep(spec, out).rows  # read back: every case is already there
    assert_rows_are_single_runs(rows, spec)
    serial = tmp_path / "serial"
    run_sweep(spec, serial, workers=0)
    for name in ("results.parquet", "sweep.csv"):  # the same bytes as the same sweep run here
        assert (out / name).read_bytes() == (serial / name).read_bytes(), name


def test_killing_a_worker_mid_sweep_loses_no_case(cluster, tmp_path):
    victim = cluster.worker("victim")
    addr = cluster.names()["victim"]
    done, killed_busy = threading.Event(), []

    def kill_when_busy():  # as soon as the scheduler has given the victim a case, kill it
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline and not done.is_set():
            busy = cluster.client.processing(workers=[addr]).get(addr)
            if busy:
                victim.send_signal(signal.SIGKILL)
                killed_busy.append(busy)
                return
            time.sleep(0.01)

    s = _files(tmp_path, GRID, duration=0.5)
    spec = load_sweep(s)
    watcher = threading.Thread(target=kill_when_busy, daemon=True)
    seen = []
    try:
        watcher.start()
        run = run_sweep(spec, tmp_path / "out", scheduler=cluster.address, on_result=lambda r: seen.append(r.index))
    finally:
        done.set()
        watcher.join(timeout=TIMEOUT)
    assert killed_busy, "the victim never had a case to lose"
    assert victim.wait(timeout=TIMEOUT) == -signal.SIGKILL
    assert run.workers == 3 and run.lost == [] and run.computed == 8
    assert sorted(seen) == list(range(8))  # each case reported once
    assert_rows_are_single_runs(run.rows, spec)  # and every row exactly once, in case order
    _poll(lambda: "victim" not in cluster.names(), "the scheduler to drop the dead worker")


def test_batched_cases_come_back_one_by_one_in_order(cluster, tmp_path):
    from vsvd_mj.sweep.engine import batch_size, run_cases

    s = _files(tmp_path, '[grid]\n"scenario.speed_kph" = [40.0, 50.0, 60.0, 70.0, 80.0, 90.0]\n'
                         '"steering.amplitude" = [0.01, 0.02, 0.03, 0.04]\n', duration=0.1)
    scenarios = load_sweep(s).scenarios
    assert batch_size(len(scenarios), 2) == 3  # 24 cases: 8 tasks of 3
    seen = []
    remote = run_cases(scenarios, scheduler=cluster.address, on_result=lambda r: seen.append(r.index))
    here = run_cases(scenarios, workers=0)
    assert sorted(seen) == list(range(24)) and [r.index for r in remote] == list(range(24))
    assert remote == here  # every field of every case, bit for bit
