"""Where numba keeps the compiled kernels: a folder keyed by the testbed's own source files.

numba's on-disk cache (`cache=True`) checks only the file that defines a function. A kernel that
calls kernels of other modules (`loop.advance` calls `wheel.tire_step`, `strut.strut_update`, the
tire and controller kernels) would otherwise keep running their old code after one of those
modules changed, silently: a `git pull` or an edit would give stale physics until someone deleted
`__pycache__`. Keying the cache folder by a hash of every source file of `vsvd_mj` and
`controllers` makes any change start a fresh cache, and an unchanged tree reuse its cache.

`configure()` runs once, from `vsvd_mj/__init__.py`, before any kernel is defined. A user's own
`NUMBA_CACHE_DIR` is left alone. The folder is `vsvd_mj/__pycache__/numba-<key>` where the package
is writable, else `$XDG_CACHE_HOME/vsvd-mj/numba-<key>` (default `~/.cache/vsvd-mj`). Each use
touches the folder; folders of other keys beside it that no process has used for `STALE_AFTER`
are removed (not at once: a process started before an edit may still be running on its own). It
is exported as `NUMBA_CACHE_DIR`, so worker processes (sweeps) share it.

It also spares a fresh process two costs of numba's start-up that a run with warm caches never
uses: the probe of SciPy's BLAS (`skip_blas_probe`) and the loading of numba's compiler registries
before the first cached kernel is read back (`light_cache_loads`).
"""

from __future__ import annotations

import hashlib
import importlib.abc
import os
import shutil
import sys
import time
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
PREFIX = "numba-"
STALE_AFTER = 7 * 86400.0
"""Seconds after its last use that another key's cache folder is removed."""


def source_files(package: Path = PACKAGE) -> list[Path]:
    """The Python sources whose kernels may call each other: the testbed's and its controllers'."""
    roots = [package, package.parent / "controllers"]
    return sorted(p for r in roots if r.is_dir() for p in r.rglob("*.py"))


def source_key(files: list[Path], base: Path | None = None) -> str:
    """A short hash of the files' names (relative to `base`) and contents."""
    h = hashlib.sha256()
    for f in files:
        name = f.relative_to(base).as_posix() if base is not None else f.name
        h.update(name.encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _writable_dir(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def cache_dir(package: Path = PACKAGE) -> Path | None:
    """The cache folder for the current sources (created), or None when nowhere is writable."""
    key = source_key(source_files(package), package.parent)
    xdg = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "vsvd-mj"
    for base in (package / "__pycache__", xdg):
        d = base / f"{PREFIX}{key}"
        if d.is_dir() or _writable_dir(d):
            now = time.time()
            try:
                os.utime(d, (now, now))  # marks its last use
            except OSError:
                pass
            for old in base.glob(f"{PREFIX}*"):
                try:
                    stale = old != d and now - old.stat().st_mtime > STALE_AFTER
                except OSError:
                    continue
                if stale:
                    shutil.rmtree(old, ignore_errors=True)
            return d
    return None


class _SkipBlasProbe(importlib.abc.MetaPathFinder):
    """Refuses `scipy.linalg` once, to the probe in `numba.np.arraymath`'s import, and only there.

    When numba first loads its compiler's registries (to compile; a cached kernel is read back
    without them, `light_cache_loads`), `numba.np.arraymath` probes for a BLAS by importing
    `scipy.linalg.cython_blas`, which imports all of `scipy.linalg` (~0.1 s of CPU, ~0.25 s of
    wall time on a loaded machine), though no compiled code here uses linear algebra. The probe's answer only
    chooses how numba's `np.convolve` / `np.correlate` form an inner product (BLAS dot or a
    plain loop); `np.dot` and `np.linalg` check for BLAS again when they are compiled, and get
    it. Any other import of scipy.linalg, before or after, is untouched; the finder removes
    itself at the first lookup of `scipy.linalg`.
    """

    def find_spec(self, name, path=None, target=None):
        if name not in ("scipy.linalg", "scipy.linalg.cython_blas"):
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        arraymath = sys.modules.get("numba.np.arraymath")
        if arraymath is not None and not hasattr(arraymath, "_HAVE_BLAS"):  # inside its probe
            raise ImportError("scipy.linalg skipped for numba's start-up BLAS probe (vsvd_mj._jit_cache)")
        return None


def skip_blas_probe() -> None:
    """Install `_SkipBlasProbe` unless numba's registries or scipy.linalg are loaded already."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    if not any(isinstance(f, _SkipBlasProbe) for f in sys.meta_path):
        sys.meta_path.insert(0, _SkipBlasProbe())


OURS = ("vsvd_mj.", "controllers.")
"""Modules whose cached kernels `light_cache_loads` reads back without numba's registry refresh."""


def _is_ours(cache) -> bool:
    module = getattr(getattr(cache, "_py_func", None), "__module__", None) or ""
    return module.startswith(OURS)


def light_cache_loads() -> None:
    """Read this testbed's cached kernels back without first loading numba's compiler registries.

    numba's `Cache.load_overload` starts with `target_context.refresh()`, which imports and
    installs every typing and lowering registry of the compiler (numba.cpython.*, numba.np.*,
    numba.typed.*, numba.experimental.*: ~0.1 s of CPU, a tenth of a fresh `vsvd-mj run`). A
    kernel read back from the cache is object code that is only linked, never lowered again, so
    none of that is used. What the link does need is kept: the NRT runtime's symbols
    (`rtsys.initialize`); numba's C helpers and math symbols are installed when its target context
    is made. A compilation (a cache miss, a user's own `njit`) refreshes the contexts itself
    (`numba.core.compiler.CompilerBase`), so it is unaffected; so are cached kernels of other
    packages: only `OURS` take the short path (a numba module that a kernel's environment names,
    such as `numba.np.arrayobj`, is still imported when its environment is read back). Does
    nothing if numba's cache class lacks the methods this relies on.
    """
    from numba.core import caching

    cls = caching.Cache
    if getattr(cls.load_overload, "_vsvd_light", False):
        return
    if not all(hasattr(cls, a) for a in ("_load_overload", "_guard_against_spurious_io_errors")):
        return
    from numba.core.runtime import nrt

    full = cls.load_overload

    def load_overload(self, sig, target_context):
        if not _is_ours(self):
            return full(self, sig, target_context)
        nrt.rtsys.initialize(target_context)  # the NRT symbols the object code links against
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    load_overload._vsvd_light = True
    load_overload.__doc__ = full.__doc__
    cls.load_overload = load_overload


def configure() -> None:
    """Point numba's cache at `cache_dir()` unless the user chose one (NUMBA_CACHE_DIR); skip
    numba's start-up BLAS probe (`skip_blas_probe`) and its registry refresh before the first
    cached kernel is loaded (`light_cache_loads`)."""
    skip_blas_probe()
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    d = cache_dir()
    if d is None:
        return  # numba then caches beside the sources as usual, or not at all
    os.environ["NUMBA_CACHE_DIR"] = str(d)
    numba = sys.modules.get("numba")
    if numba is not None:  # imported before us: its config has already read the environment
        numba.config.CACHE_DIR = str(d)


def configure_numba() -> None:
    """What needs numba imported: `light_cache_loads`. Called by `vsvd_mj/__init__.py` after
    `configure()` (the package imports numba anyway, for its kernels)."""
    light_cache_loads()
