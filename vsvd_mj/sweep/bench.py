"""`vsvd-mj bench --sweep`: sweep throughput, cases per second on 2 LocalCluster workers against 1.

The cases: the paper's step steer, variants `uncontrolled` and `onoff`, `DURATION` s each, over
`N_CASES` steer amplitudes. One LocalCluster of 2 workers is started (as `vsvd-mj sweep` starts
it) and both are warmed up (imports, compiled kernels loaded) before the clock starts, so the
rate is the engine's steady state: task dispatch, per-case setup on the worker, the runs, the
results' return. 1-worker passes (the cases pinned to one worker) and 2-worker passes (the
cases free to go to either, as in a sweep) alternate, `repeats` of each.

Reported, so that a run on a loaded machine can still be judged:
- cases per second, best and median pass, for 1 and 2 workers, and the ratio 2 / 1 of the best
  passes and the median ratio of the interleaved pairs;
- CPU time per case of the workers and of this process (the client, the scheduler and the
  nannies of a LocalCluster live here), which the load barely moves, and this process's CPU per
  second while the cluster idles;
- voluntary context switches per case of the workers' threads and of this process's (where
  Linux counts them, in /proc): each is a thread that slept and was woken, which on an otherwise
  idle machine can mean waking an idle core, and in a worker a hand-over of the GIL by the case;
- the ratio those CPU times allow on 2 otherwise idle cores (`cpu_ratio`): one worker's CPU per
  case against half of what 2 workers and this process together spend per case;
- the load average before and after.
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import time
from pathlib import Path

from ..scenario import ROOT, load_scenario
from .engine import Engine, batch_size, warm_up

N_CASES = 24
DURATION = 2.0
TARGET = 1.7
"""Cases per second on 2 workers over 1 worker, at least (on an otherwise idle 2-core machine)."""
IDLE_S = 2.0
"""How long this process's CPU rate is measured while the cluster idles, s."""


def _wakeups() -> int | None:
    """Voluntary context switches of every thread of this process so far (None off Linux)."""
    total = 0
    try:
        tasks = list(Path("/proc/self/task").iterdir())
    except OSError:
        return None
    for t in tasks:
        try:
            for line in (t / "status").read_text().splitlines():
                if line.startswith("voluntary_ctxt_switches:"):
                    total += int(line.split()[1])
        except OSError:  # a thread that ended meanwhile
            pass
    return total


def cases(n: int = N_CASES, duration: float = DURATION) -> list:
    sc = load_scenario(ROOT / "scenarios" / "paper_step_steer.toml")
    variants = (sc.variant("uncontrolled"), sc.variant("onoff"))
    return [dataclasses.replace(sc, duration=duration, variants=variants,
                                steering=dataclasses.replace(sc.steering, amplitude=0.01 + 0.09 * i / max(1, n - 1)))
            for i in range(n)]


def measure(n: int = N_CASES, *, repeats: int = 5, duration: float = DURATION) -> dict:
    """{1: {...}, 2: {...}, "ratio", "ratio_median", "cpu_ratio", ...}: per worker count the best
    and median `cases_per_s` of `repeats` passes and the CPU time per case of the workers
    (`worker_cpu_ms`) and of this process (`client_cpu_ms`) over those passes (see the module
    docstring for the rest).

    The 1-worker passes are the same cases pinned to one of the 2 workers, interleaved with the
    2-worker passes, so that a change of load on a shared machine falls on both alike.
    """
    scs = cases(n, duration)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    walls: dict[int, list[float]] = {1: [], 2: []}
    cpu = {1: [0.0, 0.0], 2: [0.0, 0.0]}  # workers, this process; summed over passes
    wake: dict[int, list | None] = {1: [0, 0], 2: [0, 0]}  # the same for voluntary context switches
    with Engine(workers=2) as engine:
        engine.client.run(warm_up)
        startup = time.perf_counter() - t0
        c0, t1 = time.process_time(), time.perf_counter()
        time.sleep(IDLE_S)
        idle = (time.process_time() - c0) / (time.perf_counter() - t1)
        addrs = engine.worker_addresses()
        for _ in range(repeats):
            for w in (1, 2):
                s0, z0 = engine.client.run(_wakeups), _wakeups()
                w0, c0, t1 = engine.client.run(time.process_time), time.process_time(), time.perf_counter()
                done = list(engine.map(scs, workers=addrs[:1] if w == 1 else None))
                walls[w].append(time.perf_counter() - t1)
                c1, w1 = time.process_time(), engine.client.run(time.process_time)
                s1, z1 = engine.client.run(_wakeups), _wakeups()
                cpu[w][0] += sum(w1[a] - w0[a] for a in w0)
                cpu[w][1] += c1 - c0
                if wake[w] is not None and z0 is not None and None not in s0.values():
                    wake[w][0] += sum(s1[a] - s0[a] for a in s0)
                    wake[w][1] += z1 - z0
                else:
                    wake[w] = None
                bad = [r.error for r in done if not r.complete]
                if len(done) != n or bad:
                    raise RuntimeError(f"the benchmark's cases did not all complete: {bad[:3]}")
    out: dict = {w: {"cases_per_s": n / min(walls[w]), "cases_per_s_median": n / statistics.median(walls[w]),
                     "worker_cpu_ms": 1e3 * cpu[w][0] / (n * repeats),
                     "client_cpu_ms": 1e3 * cpu[w][1] / (n * repeats),
                     "worker_wakeups": None if wake[w] is None else wake[w][0] / (n * repeats),
                     "client_wakeups": None if wake[w] is None else wake[w][1] / (n * repeats),
                     "tasks_per_pass": -(-n // batch_size(n, w))} for w in (1, 2)}
    out["ratio"] = out[2]["cases_per_s"] / out[1]["cases_per_s"]
    out["ratio_median"] = statistics.median(a / b for a, b in zip(walls[1], walls[2], strict=True))
    out["cpu_ratio"] = out[1]["worker_cpu_ms"] / ((out[2]["worker_cpu_ms"] + out[2]["client_cpu_ms"]) / 2)
    out["client_idle_cpu_ms_per_s"] = 1e3 * idle
    out["startup_s"] = startup
    out["load_before"], out["load_after"] = load0[0], os.getloadavg()[0]
    out["cores"] = os.cpu_count()
    out.update(cases=n, duration_s=duration, repeats=repeats)
    return out


def report(r: dict) -> str:
    lines = [f"sweep throughput: {r['cases']} cases (paper step steer, uncontrolled + onoff, {r['duration_s']:g} s "
             f"each), {r['repeats']} passes each, 1-worker and 2-worker passes interleaved, workers warm:"]
    for w in (1, 2):
        x = r[w]
        lines.append(f"  {w} worker(s)  {x['cases_per_s']:6.2f} cases/s best, {x['cases_per_s_median']:6.2f} median "
                     f"({x['tasks_per_pass']} tasks a pass)   CPU per case: workers {x['worker_cpu_ms']:.1f} ms, "
                     f"client and scheduler {x['client_cpu_ms']:.2f} ms")
    if r[1]["worker_wakeups"] is not None and r[2]["worker_wakeups"] is not None:
        lines.append("  thread wake-ups (voluntary context switches) per case: " + "; ".join(
            f"{w} worker(s): workers {r[w]['worker_wakeups']:.0f}, client and scheduler {r[w]['client_wakeups']:.0f}"
            for w in (1, 2)))
    lines += [f"  client and scheduler while idle: {r['client_idle_cpu_ms_per_s']:.1f} ms of CPU per s",
              f"  (cluster start and warm-up, not counted: {r['startup_s']:.1f} s)",
              f"  2 workers / 1: {r['ratio']:.2f} x best, {r['ratio_median']:.2f} x median of pairs   "
              f"(target >= {TARGET:g} x on an otherwise idle 2-core machine)",
              f"  the CPU per case allows {r['cpu_ratio']:.2f} x on {r['cores']} idle cores; load average "
              f"{r['load_before']:.1f} before, {r['load_after']:.1f} after (other processes make wall-clock "
              "ratios noisy)"]
    return "\n".join(lines)


def main(n: int = N_CASES, repeats: int = 5, json_path: str | None = None) -> int:
    r = measure(n, repeats=repeats)
    print(report(r))
    if json_path is not None:
        from ..output import write_text_atomic

        write_text_atomic(Path(json_path), json.dumps({str(k): v for k, v in r.items()}, indent=2) + "\n")
    return 0
