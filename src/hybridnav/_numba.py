"""Numba on demand: the ``jit`` decorator of every compiled kernel in hybridnav.

``jit(**options)`` stands for ``numba.njit(cache=True, **options)`` with these differences:

- numba is imported at the first *call* of a kernel, not when a module of kernels is imported,
  so paths that need no kernel (validation, empty worlds without sensors) never import it;
- compiled kernels are cached where this user can write: numba's default (``__pycache__`` beside
  the sources) when the package directory is writable, else ``$XDG_CACHE_HOME/hybridnav/numba``
  (or ``~/.cache/hybridnav/numba``), else a per-user directory under the temporary directory;
  ``NUMBA_CACHE_DIR``, when set, always wins. Without any writable place kernels are compiled
  uncached, never failing;
- when a kernel is really compiled (not loaded from the cache) and stderr is a terminal, one line
  ``hybridnav: compiling kernels (first run only)…`` is printed to stderr;
- numba's BLAS probe at its first dispatch finds ``scipy.linalg.cython_blas`` loaded alone,
  without all of ``scipy.linalg`` (:func:`hybridnav._numba_start.preload_blas`);
- the threads of parallel kernels wait passively between parallel regions (OpenMP's
  ``OMP_WAIT_POLICY=PASSIVE`` unless set otherwise): a loop that alternates short parallel
  phases with Python (the step-outer loop of interacting robots) would otherwise have its idle
  threads spin, burning the CPU its own main thread and other processes need.

Kernels call each other as usual: at the first call every kernel defined so far gets its numba
dispatcher, and the globals (and closure cells) of the kernels' modules and of hybridnav's modules
that hold a kernel (or :data:`prange`) are pointed at the dispatcher (or ``numba.prange``), so
numba's compiler sees real dispatchers.
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any, Callable

__all__ = ["Kernel", "cache_dir", "compiled", "configure", "generated_dir", "intrinsic", "jit", "kernels", "limit_threads",
           "prange"]

NOTICE = "hybridnav: compiling kernels (first run only)…"

# read by OpenMP when numba's thread pool starts (set here, at import: before anything starts it)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

_lock = threading.RLock()
_kernels: list[Kernel] = []
_bound = 0  # how many of _kernels have their dispatcher and are patched into module globals
_configured = False
_cache: str | None = None  # the cache_dir() chosen at the first kernel call
_thread_limit: int | None = None  # limit_threads() asked before numba was loaded: set when it loads


def prange(*args: int) -> range:
    """``numba.prange`` in kernels (replaced by it when they compile); ``range`` in Python."""
    return range(*args)


class Kernel:
    """A function compiled by numba at its first call (see the module docstring).

    Attributes
    ----------
    py_func : callable
        The Python function.
    options : dict
        The ``numba.njit`` options (``cache=True`` unless given).
    """

    def __init__(self, py_func: Callable[..., Any], options: dict[str, Any]) -> None:
        self.py_func = py_func
        self.options = options
        self.dispatcher: Any = None
        self.__name__ = py_func.__name__
        self.__qualname__ = py_func.__qualname__
        self.__doc__ = py_func.__doc__
        self.__module__ = py_func.__module__
        self.__wrapped__ = py_func

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        dispatcher = self.dispatcher if self.dispatcher is not None else compiled(self)
        return dispatcher(*args, **kwargs)

    def __repr__(self) -> str:
        state = "bound" if self.dispatcher is not None else "not yet compiled"
        return f"<hybridnav kernel {self.__module__}.{self.__qualname__} ({state})>"


def jit(function: Callable[..., Any] | None = None, **options: Any) -> Any:
    """Decorate a numba kernel: ``@jit``, ``@jit(parallel=True, error_model="numpy")``, or
    ``jit(**options)(function)``; the options are those of ``numba.njit`` (``cache=True`` by
    default)."""
    options.setdefault("cache", True)

    def wrap(py_func: Callable[..., Any]) -> Kernel:
        kernel = Kernel(py_func, dict(options))
        with _lock:
            _kernels.append(kernel)
        return kernel

    return wrap(function) if function is not None else wrap


def intrinsic(factory: Callable[[], Any]) -> Kernel:
    """A numba intrinsic made on demand: ``factory()`` (called once numba is loaded, when the
    kernels are bound) returns the ``numba.extending.intrinsic``; kernels call it as any kernel
    (it is bound into their globals in its place)."""
    kernel = Kernel(factory, {"intrinsic": True})
    with _lock:
        _kernels.append(kernel)
    return kernel


def kernels() -> list[Kernel]:
    """Every kernel defined so far (in the modules imported so far)."""
    with _lock:
        return list(_kernels)


def _writable(directory: Path) -> bool:
    """Whether files can be created in ``directory`` (made if missing), as numba will try."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            return True
    except OSError:
        return False


def cache_dir() -> str | None:
    """The directory the kernels are cached in; None for numba's default beside the sources.

    ``NUMBA_CACHE_DIR`` if set; None if every kernel module's ``__pycache__`` is writable; else
    the first writable of ``$XDG_CACHE_HOME/hybridnav/numba``, ``~/.cache/hybridnav/numba`` and
    ``<tmp>/hybridnav-<user>/numba``; else ``""`` (no writable place: kernels are not cached).
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    sources = {Path(k.py_func.__code__.co_filename).parent for k in kernels()} | {Path(__file__).parent}
    if all(_writable(source / "__pycache__") for source in sources):
        return None
    for candidate in (root / "numba" for root in _user_cache_roots()):
        if _writable(candidate):
            return str(candidate)
    return ""


def configure() -> None:
    """Choose the cache directory (before numba reads it) and install the compile notice, once;
    call it before compiling anything with numba directly."""
    with _lock:
        if not _configured:
            _configure()


def generated_dir() -> Path:
    """Where generated kernel sources are written (so numba can cache what it compiles from them):
    ``HYBRIDNAV_CACHE_DIR``, else the first writable of ``$XDG_CACHE_HOME/hybridnav``,
    ``~/.cache/hybridnav`` and ``<tmp>/hybridnav-<user>``, with ``/kernels`` appended.

    Raises
    ------
    OSError
        When none is writable (the caller then compiles in memory).
    """
    for root in _user_cache_roots(env="HYBRIDNAV_CACHE_DIR"):
        path = root / "kernels"
        if _writable(path):
            return path
    raise OSError("no writable cache directory for generated kernels")


def _user_cache_roots(env: str | None = None) -> list[Path]:
    """The per-user cache directories to try, in order."""
    roots = []
    if env and os.environ.get(env):
        roots.append(Path(os.environ[env]))
    if os.environ.get("XDG_CACHE_HOME"):
        roots.append(Path(os.environ["XDG_CACHE_HOME"]) / "hybridnav")
    try:
        roots.append(Path.home() / ".cache" / "hybridnav")
    except RuntimeError:  # no home directory
        pass
    user = str(os.getuid()) if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    roots.append(Path(tempfile.gettempdir()) / f"hybridnav-{user}")
    return roots


def _configure() -> None:
    """Choose the cache directory (before numba reads it) and install the compile notice."""
    global _configured, _cache
    directory = _cache = cache_dir()
    if directory:
        os.environ["NUMBA_CACHE_DIR"] = directory  # read when numba is imported (also by workers)
    from hybridnav._numba_start import preload_blas

    preload_blas()  # before numba's BLAS probe: spares it importing all of scipy.linalg
    import numba
    from numba.core import event

    if directory:
        numba.config.CACHE_DIR = directory  # numba may have been imported before

    class _Notice(event.Listener):
        """Prints :data:`NOTICE` once, at the first real compilation, if stderr is a terminal."""

        shown = False

        def on_start(self, _event: Any) -> None:
            if not _Notice.shown and _stderr_is_terminal():
                _Notice.shown = True
                print(NOTICE, file=sys.stderr, flush=True)

        def on_end(self, _event: Any) -> None:
            pass

    event.register("numba:compile", _Notice())
    _configured = True
    if _thread_limit is not None:
        numba.set_num_threads(max(1, min(_thread_limit, numba.config.NUMBA_NUM_THREADS)))


def limit_threads(n: int | None) -> int | None:
    """Run parallel kernels called from this thread on ``n`` threads (``None``: numba's default);
    return the previous setting. Before numba is loaded this does not load it (a second or
    more): the count is set when the first kernel loads it (from this thread), and the previous
    setting returned is ``None``."""
    global _thread_limit
    with _lock:
        if "numba" not in sys.modules or not _configured:
            previous, _thread_limit = _thread_limit, n
            return previous
    import numba

    previous = int(numba.get_num_threads())
    numba.set_num_threads(max(1, min(n if n is not None else numba.config.NUMBA_NUM_THREADS,
                                     numba.config.NUMBA_NUM_THREADS)))
    return previous


def _stderr_is_terminal() -> bool:
    try:
        return sys.stderr is not None and sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def _dispatcher(kernel: Kernel) -> Any:
    import numba

    options = dict(kernel.options)
    if options.pop("intrinsic", False):
        return kernel.py_func()
    if _cache == "":  # no writable place
        options["cache"] = False
    try:
        return numba.njit(**options)(kernel.py_func)
    except RuntimeError as exc:  # "cannot cache function ...: no locator available"
        if "cache" not in str(exc):
            raise
        options["cache"] = False
        return numba.njit(**options)(kernel.py_func)


def compiled(kernel: Kernel) -> Any:
    """The numba dispatcher of ``kernel``, binding every kernel defined so far on first need."""
    global _bound
    with _lock:
        if kernel.dispatcher is not None and _bound == len(_kernels):
            return kernel.dispatcher
        if not _configured:
            _configure()
        import numba

        fresh = _kernels[_bound:]
        for other in fresh:
            if other.dispatcher is None:
                other.dispatcher = _dispatcher(other)
        replacements = {id(k): k.dispatcher for k in _kernels}
        replacements[id(prange)] = numba.prange
        namespaces = {id(k.py_func.__globals__): k.py_func.__globals__ for k in _kernels}
        for name, module in list(sys.modules.items()):
            if module is not None and (name == "hybridnav" or name.startswith("hybridnav.")):
                namespaces[id(module.__dict__)] = module.__dict__
        namespaces.pop(id(globals()), None)
        for namespace in namespaces.values():
            for attribute, value in list(namespace.items()):
                if value is prange or isinstance(value, Kernel):
                    namespace[attribute] = replacements[id(value)]
        for other in _kernels:  # kernels defined in functions see each other through closures
            for cell in other.py_func.__closure__ or ():
                try:
                    value = cell.cell_contents
                except ValueError:  # an empty cell
                    continue
                if value is prange or isinstance(value, Kernel):
                    cell.cell_contents = replacements[id(value)]
        _bound = len(_kernels)
        return kernel.dispatcher
