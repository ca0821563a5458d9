"""`vsvd-mj study`: the paper's step steer across the handling range, the paper's own regime, and its
future work (the coordinated controller).

- `grid`: the grid of points (amplitude, speed, strut model, DYC brake limit), the variants run at
  each, and the scenario of each point, validated before anything runs.
- `metrics`: one row of numbers per (point, variant), pure functions of the time series.
- `engine`: the one function that hands the points to the sweep engine (Dask).
- `limit`: the amplitude of the paper's regime found by a stated physical criterion.
- `figures`, `report`: figures (a)-(d) and `study.md`, written from the rows.
- `run`: `run_study`, the whole thing end to end (what the CLI calls).
"""

from .grid import FULL, QUICK, StudyGrid
from .run import run_study

__all__ = ["FULL", "QUICK", "StudyGrid", "run_study"]
