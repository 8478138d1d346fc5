"""hybridnav._numba_start: numba's BLAS probe without all of scipy.linalg; the forkserver's warm-up."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hybridnav import _numba_start


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env=dict(os.environ), timeout=300)


_KERNELS = """
    import sys
    import numpy as np
    from hybridnav import _numba

    @_numba.jit(cache=False)
    def plus_one(x):
        return x + 1.0

    @_numba.jit(cache=False)
    def dotted(a, b):
        return np.dot(a, b)

    assert plus_one(1.0) == 2.0
    import numba.np.arraymath
    print("first dispatch:", "scipy.linalg" in sys.modules, "scipy.linalg.cython_blas" in sys.modules,
          numba.np.arraymath._HAVE_BLAS)
    a = np.array([[3.0, 1.0], [1.0, 2.0]])
    b = np.array([9.0, 8.0])
    np.testing.assert_allclose(dotted(a, b), a @ b)
    print("after np.dot:", "scipy.linalg" in sys.modules)
"""

_SCIPY_LINALG_WORKS = """
    import scipy.linalg
    from scipy.linalg import cython_blas
    assert scipy.linalg.cython_blas is cython_blas is sys.modules["scipy.linalg.cython_blas"]
    assert scipy.linalg.__spec__.loader is scipy.linalg.__loader__
    assert type(scipy.linalg.__loader__).__name__ == "SourceFileLoader"
    np.testing.assert_allclose(scipy.linalg.solve(a, b), [2.0, 3.0])
    np.testing.assert_allclose(scipy.linalg.blas.dgemv(1.0, a, b), a @ b)
    print("ok")
"""


def test_first_dispatch_skips_scipy_linalg_and_blas_kernels_still_work():
    done = _python(_KERNELS + _SCIPY_LINALG_WORKS)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[:3] == ["first dispatch: False True True", "after np.dot: False", "ok"]


@pytest.mark.slow  # compiling np.linalg.solve: ~10-20 s
def test_lapack_kernels_work_after_the_shortcut_and_scipy_linalg_too():
    done = _python(_KERNELS + """
    @_numba.jit(cache=False)
    def solved(a, b):
        return np.linalg.solve(a, b)

    np.testing.assert_allclose(solved(a, b), np.linalg.solve(a, b))  # numba imports scipy.linalg for LAPACK
    """ + _SCIPY_LINALG_WORKS)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[:3] == ["first dispatch: False True True", "after np.dot: False", "ok"]


def test_an_unexpected_layout_falls_back_to_the_normal_import(tmp_path):
    assert _numba_start._extension_spec(tmp_path, "cython_blas") is None  # no package, no file
    (tmp_path / "__init__.py").write_text("")
    assert _numba_start._extension_spec(tmp_path, "cython_blas") is None  # no extension file
    done = _python(f"""
        import sys
        import numpy as np
        from hybridnav import _numba, _numba_start

        _numba_start._extension_spec = lambda folder, stem: None  # as for a layout it does not know
        assert not _numba_start.preload_blas()
        assert "scipy.linalg.cython_blas" not in sys.modules

        @_numba.jit(cache=False)
        def dotted(a, b):
            return np.dot(a, b)

        a = np.eye(2)
        np.testing.assert_allclose(dotted(a, np.ones(2)), np.ones(2))
        print("scipy.linalg" in sys.modules)
    """)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"


def test_nothing_is_preloaded_once_scipy_linalg_is_imported():
    pytest.importorskip("scipy.linalg")
    finders = list(sys.meta_path)
    assert not _numba_start.preload_blas()
    assert sys.meta_path == finders
