"""vsvd-mj: a MuJoCo vehicle testbed for VSVD suspension, MR-damper and direct yaw-moment control.

After Xu & Ahmadian 2013. The Python entry points: `load_scenario`, `run` (see `vsvd_mj.api`);
the tire model is `vsvd_mj.tire.MagicFormula`, the strut laws are in `vsvd_mj.strut`.
"""

import os

# Every matrix here is tiny (3x3 at most); a multi-threaded BLAS only spins its threads against
# the simulation's, and on a loaded 2-core machine that made scipy's 3x3 expm in the reference
# model 300x slower. Set before numpy loads (a user who set it keeps theirs).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# MuJoCo picks its OpenGL backend once, when it is imported: without a display (Linux, no DISPLAY
# or WAYLAND_DISPLAY) its default, GLFW, cannot render, so offscreen videos (`vsvd_mj.video`) use
# EGL there; a user who set MUJOCO_GL keeps theirs.
if os.name == "posix" and os.uname().sysname == "Linux" and not (os.environ.get("DISPLAY")
                                                               or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")

# numba's disk cache keyed by every source file (a kernel's cache otherwise misses changes in
# the kernels it calls): before any module below defines a kernel
from ._jit_cache import configure as _configure_jit_cache
from ._jit_cache import configure_numba as _configure_numba

_configure_jit_cache()
_configure_numba()  # cached kernels load without numba's compiler registries (imports numba)

from .api import RunResult, run  # noqa: E402
from .errors import DivergenceError, VsvdError, VsvdInputError  # noqa: E402
from .scenario import Scenario, Variant, load_scenario, parse_scenario  # noqa: E402

__all__ = ["DivergenceError", "RunResult", "Scenario", "Variant", "VsvdError", "VsvdInputError", "load_scenario",
           "parse_scenario", "run"]
__version__ = "0.1.0"
