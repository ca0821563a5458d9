"""numba's disk cache is keyed by every source file, so a change in a called kernel is never stale."""

import os
import time
from pathlib import Path

from vsvd_mj import _jit_cache


def _tree(tmp_path: Path, wheel_src: str) -> Path:
    pkg = tmp_path / "vsvd_mj"
    (pkg / "tire").mkdir(parents=True)
    (tmp_path / "controllers").mkdir()
    (pkg / "loop.py").write_text("from .wheel import tire_step\n")
    (pkg / "wheel.py").write_text(wheel_src)
    (pkg / "tire" / "mf52.py").write_text("x = 1\n")
    (tmp_path / "controllers" / "onoff.py").write_text("y = 2\n")
    return pkg


def test_key_changes_with_a_callee_and_not_otherwise(tmp_path):
    pkg = _tree(tmp_path / "a", "def tire_step(): return 1\n")
    files = _jit_cache.source_files(pkg)
    assert {f.name for f in files} == {"loop.py", "wheel.py", "mf52.py", "onoff.py"}
    k1 = _jit_cache.source_key(files, pkg.parent)
    assert _jit_cache.source_key(_jit_cache.source_files(pkg), pkg.parent) == k1  # deterministic
    # an identical tree elsewhere has the same key (names are relative)
    other = _tree(tmp_path / "b", "def tire_step(): return 1\n")
    assert _jit_cache.source_key(_jit_cache.source_files(other), other.parent) == k1
    # editing only the callee (loop.py untouched) must change the key
    (pkg / "wheel.py").write_text("def tire_step(): return 2\n")
    assert _jit_cache.source_key(_jit_cache.source_files(pkg), pkg.parent) != k1


def test_cache_dir_is_created_and_unused_keys_removed(tmp_path):
    pkg = _tree(tmp_path, "a = 1\n")
    stale = pkg / "__pycache__" / "numba-0000000000000000"
    recent = pkg / "__pycache__" / "numba-1111111111111111"
    stale.mkdir(parents=True)
    recent.mkdir()
    old = time.time() - _jit_cache.STALE_AFTER - 60
    os.utime(stale, (old, old))
    d = _jit_cache.cache_dir(pkg)
    assert d.parent == pkg / "__pycache__" and d.is_dir() and d.name.startswith("numba-")
    # a folder unused for STALE_AFTER goes; one a running process may still use stays
    assert not stale.exists() and recent.exists()


def test_the_running_package_uses_its_keyed_cache():
    # vsvd_mj was imported by the test session: numba caches into the keyed folder, unless the
    # environment chose a folder itself
    import numba

    d = os.environ.get("NUMBA_CACHE_DIR")
    assert d and numba.config.CACHE_DIR == d


def test_a_run_loads_no_scipy_linalg_and_numbas_linear_algebra_still_works():
    """numba's start-up BLAS probe is skipped (`skip_blas_probe`) and its compiler registries are
    not loaded to read cached kernels back (`light_cache_loads`): a run of the compiled car
    imports neither scipy.linalg nor numba's lowering registries (once its kernels are cached: a
    compilation loads them), and afterwards a new kernel with np.dot and a dict compiles and gives
    the right numbers, and scipy.linalg imports as usual."""
    import subprocess
    import sys

    run = ("import sys, numpy as np, vsvd_mj\n"
           "sc = vsvd_mj.load_scenario('scenarios/paper_step_steer.toml')\n"
           "r = vsvd_mj.run(sc, variants=['uncontrolled'])\n")
    code = (run +
            "assert r['uncontrolled'].complete\n"
            "assert 'scipy.linalg' not in sys.modules, 'scipy.linalg was imported'\n"
            "loaded = [m for m in ('numba.np.arraymath', 'numba.np.linalg', 'numba.typed.typeddict',\n"
            "                      'numba.cpython.listobj') if m in sys.modules]\n"
            "assert not loaded, f'registries loaded to read cached kernels: {loaded}'\n"
            "from numba import njit\n"
            "f = njit(lambda a, b: np.dot(a, b))\n"
            "assert f(np.eye(2), np.array([3.0, 4.0])).tolist() == [3.0, 4.0]\n"
            "g = njit(lambda n: len({str(i): i for i in range(n)}))\n"
            "assert g(50) == 50\n"
            "import scipy.linalg\n"
            "assert abs(scipy.linalg.expm(np.zeros((2, 2)))[0, 0] - 1.0) < 1e-15\n")
    root = Path(_jit_cache.PACKAGE).parent
    warm = subprocess.run([sys.executable, "-c", run], capture_output=True, text=True, timeout=600, cwd=root)
    assert warm.returncode == 0, warm.stderr[-2000:]  # the kernels cached (compiled if the sources changed)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=root)
    assert done.returncode == 0, done.stderr[-2000:]
