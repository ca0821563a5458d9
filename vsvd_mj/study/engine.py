"""The study's one dependence on the sweep engine: run scenarios on Dask, measure each on its worker.

The study runs its points on the engine of `vsvd-mj sweep`: `vsvd_mj.sweep.engine.run_cases`
(a local dask.distributed cluster of worker processes, the tires sent once per worker, the
compiled car cached per process, no case lost to a dying worker), each case measured where it ran
(only the rows come back, not the time series), results in the order of the scenarios whatever
order they finish in, so the outputs are deterministic. ``workers=0`` runs them here, in order.
The study's measure takes the tire's peak friction from the tire the run used (`RunResult.tire`,
the engine's per-process copy), so no worker reads a tire file again.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from ..errors import VsvdError
from ..scenario import Scenario


def run_scenarios(scenarios: Sequence[Scenario], measure: Callable, *, workers: int,
                  out_dirs: Sequence[str | None] | None = None) -> list[Any]:
    """``[measure(run(s)) for s in scenarios]`` on ``workers`` Dask worker processes (0: here).

    ``measure`` is a module-level function of a `vsvd_mj.api.RunResult` (it pickles); ``out_dirs``
    per scenario a folder for the case's CSVs, or None. A diverged variant is measured like the
    others (its rows say ``complete = False``); a case that could not run at all stops the study
    with its reason.
    """
    from ..sweep.engine import run_cases

    results = run_cases(list(scenarios), workers=workers, measure=measure, out_dirs=out_dirs)
    for r in results:
        if r.value is None:
            raise VsvdError(f"study case {r.index} ({scenarios[r.index].name}) could not run: {r.error}")
    return [r.value for r in results]
