"""Numba's per-process start-up made cheap: the BLAS probe, and the work a worker pool does once.

At its first compilation or cache load numba imports ``numba.np.arraymath``, whose module-level
BLAS probe runs ``import scipy.linalg.cython_blas``; that import runs all of
``scipy/linalg/__init__`` (0.2-0.4 s: most of SciPy's array-API layer, ``numpy.f2py``...) to
reach one extension module. :func:`preload_blas` loads that extension alone, beforehand, under
its full name, so the probe (and numba's BLAS calls, ``np.dot`` & co.) find it in
``sys.modules``; a later ``import scipy.linalg`` runs as usual, reuses the loaded module and binds
it as its ``cython_blas`` attribute.

:func:`prepare_workers` is what a process that forks workers (a forkserver) runs once so that
each worker inherits numba imported, configured and its CPU target initialised, without starting
numba's thread pool (threads do not survive a fork).
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

__all__ = ["preload_blas", "prepare_workers"]

_BLAS = "scipy.linalg.cython_blas"


def preload_blas() -> bool:
    """Load ``scipy.linalg.cython_blas`` without importing ``scipy.linalg`` (see the module docstring).

    Does nothing when ``scipy.linalg`` or numba's BLAS probe is already imported, or SciPy is
    missing; falls back silently (numba then imports ``scipy.linalg`` as usual) when the file
    layout is not the expected one.

    Returns
    -------
    bool
        Whether the extension was loaded here.
    """
    if _BLAS in sys.modules or "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules:
        return False
    try:
        import scipy
    except ImportError:
        return False
    try:
        spec = _extension_spec(Path(scipy.__file__).parent / "linalg", "cython_blas")
        if spec is None:
            return False
        module = importlib.util.module_from_spec(spec)
        sys.modules[_BLAS] = module
        spec.loader.exec_module(module)  # type: ignore[union-attr]
        if not hasattr(module, "__pyx_capi__"):  # what numba reads the BLAS functions from
            raise ImportError(f"{spec.origin} has no __pyx_capi__")
    except Exception:  # noqa: BLE001 - any surprise: leave the import to numba's normal path
        sys.modules.pop(_BLAS, None)
        return False
    sys.meta_path.insert(0, _BindWhenImported(module))
    return True


def _extension_spec(folder: Path, stem: str) -> importlib.machinery.ModuleSpec | None:
    """The spec of extension module ``stem`` in the package folder ``folder`` (None if there is
    not exactly one file of it with a suffix this interpreter loads)."""
    files = [folder / f"{stem}{suffix}" for suffix in importlib.machinery.EXTENSION_SUFFIXES]
    files = [file for file in files if file.is_file()]
    if len(files) != 1 or not (folder / "__init__.py").is_file():
        return None
    spec = importlib.util.spec_from_file_location(f"scipy.linalg.{stem}", files[0])
    if spec is None or not isinstance(spec.loader, importlib.machinery.ExtensionFileLoader):
        return None
    return spec


class _BindWhenImported(importlib.abc.MetaPathFinder):
    """Binds the preloaded extension as an attribute of ``scipy.linalg`` when that is imported
    (the import system binds a submodule only when it loads it itself), then steps aside."""

    def __init__(self, blas: ModuleType) -> None:
        self.blas = blas

    def find_spec(self, fullname: str, path: Any, target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        if fullname != "scipy.linalg":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)  # as the import system would find it without this finder
        if spec is None or spec.loader is None:
            return spec
        spec.loader = _BindingLoader(spec.loader, self.blas)
        return spec


class _BindingLoader(importlib.abc.Loader):
    """``scipy.linalg``'s own loader, setting ``cython_blas`` before the package's code runs."""

    def __init__(self, loader: importlib.abc.Loader, blas: ModuleType) -> None:
        self.loader = loader
        self.blas = blas

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self.loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        module.__loader__ = self.loader
        if module.__spec__ is not None:
            module.__spec__.loader = self.loader
        module.cython_blas = self.blas  # type: ignore[attr-defined]
        self.loader.exec_module(module)


def prepare_workers() -> None:
    """Do once, in a process that forks workers, numba's per-process start-up: import and
    configure it (:func:`hybridnav._numba.configure`, with :func:`preload_blas`), initialise its
    CPU target's typing and target contexts (what a first dispatch does before loading a kernel:
    the registries of every NumPy and Python feature numba lowers) and type an array argument.

    Starts no thread: numba's thread pool starts in each worker at its first parallel kernel or
    thread-count setting (a thread pool does not survive a fork). Any failure is left for the
    workers to meet again (where it is reported), so this never fails.
    """
    try:
        from hybridnav import _numba

        if _numba._thread_limit is not None:  # noqa: SLF001 - configure() would start the thread pool
            return
        _numba.configure()
        from numba.core.registry import cpu_target

        cpu_target.typing_context.refresh()
        cpu_target.target_context.refresh()
        import numpy as np
        from numba import typeof

        typeof(np.empty(1))  # the first array argument's typing (imports numpy.ma)
    except Exception:  # noqa: BLE001, S110 - see the docstring
        pass
