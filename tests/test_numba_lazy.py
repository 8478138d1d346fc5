"""hybridnav._numba: kernels compile at their first call, cached where the user can write."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hybridnav import _numba
from hybridnav._numba import prange

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, env: dict[str, str] | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, cwd=cwd, timeout=300)


def test_importing_every_kernel_module_imports_no_numba():
    done = _python("""
        import sys
        import hybridnav.geometry, hybridnav.sensors, hybridnav.controllers, hybridnav.verify
        import hybridnav.controllers.dvz, hybridnav.verify._kernels
        print("numba" in sys.modules)
    """)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_load_validate_and_simulate_an_empty_world_without_sensors_imports_no_numba(tmp_path):
    scenario = tmp_path / "empty.yaml"
    scenario.write_text(textwrap.dedent("""
        version: 1
        name: empty
        world: {obstacles: []}
        robots:
          - name: r
            model: unicycle
            start: [0, 0, 0]
            controller: {type: move_to_point, goal: [1, 1]}
        sim: {dt: 0.01, duration: 2.0}
    """))
    done = _python(f"""
        import sys
        from hybridnav.cli import main
        for argv in (["validate", {str(scenario)!r}], ["run", {str(scenario)!r}, "--out", {str(tmp_path / "out")!r}]):
            try:
                main(argv)
            except SystemExit as exc:
                assert exc.code in (0, None), exc.code
        print("numba" in sys.modules)
    """)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "False"
    assert (tmp_path / "out" / "trace.csv").exists()


def test_kernels_call_each_other_and_run_in_parallel_loops():
    @_numba.jit(inline="always")
    def double(x):
        return 2.0 * x

    @_numba.jit(parallel=True, cache=False)
    def doubled(values):
        out = np.empty_like(values)
        for i in prange(values.shape[0]):
            out[i] = double(values[i])
        return out

    assert isinstance(doubled, _numba.Kernel) and doubled.dispatcher is None
    np.testing.assert_array_equal(doubled(np.arange(5.0)), 2.0 * np.arange(5.0))
    assert doubled.dispatcher is not None and doubled.dispatcher.signatures


def test_the_cache_goes_to_the_user_cache_dir_when_the_package_is_read_only(monkeypatch, tmp_path):
    package = Path(_numba.__file__).resolve().parent
    real = _numba._writable
    monkeypatch.setattr(_numba, "_writable", lambda d: not Path(d).resolve().is_relative_to(package) and real(d))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _numba.cache_dir() == str(tmp_path / "xdg" / "hybridnav" / "numba")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert _numba.cache_dir() == str(tmp_path / "home" / ".cache" / "hybridnav" / "numba")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert _numba.cache_dir() == str(tmp_path / "mine")


def test_numba_default_is_kept_for_a_writable_checkout(monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(_numba, "_writable", lambda d: True)
    assert _numba.cache_dir() is None


def _module_with_a_kernel(directory: Path) -> None:
    (directory / "kernel_mod.py").write_text(textwrap.dedent("""
        from hybridnav._numba import jit

        @jit
        def add(a, b):
            return a + b
    """))


def test_a_compile_prints_one_notice_on_a_terminal_and_a_cached_run_none(tmp_path):
    pty = pytest.importorskip("pty")
    _module_with_a_kernel(tmp_path)
    code = "import kernel_mod; print(kernel_mod.add(1, 2)); print(kernel_mod.add(1.5, 2))"
    outputs = []
    for _ in range(2):
        leader, follower = pty.openpty()
        done = subprocess.run([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=follower, text=True,
                              cwd=tmp_path, env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
                                                 "PYTHONPATH": str(tmp_path)}, timeout=300)
        os.close(follower)
        chunks = []
        while True:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # EIO: the child's end is closed and everything was read
                break
            if not chunk:
                break
            chunks.append(chunk)
        os.close(leader)
        err = b"".join(chunks).decode()
        assert done.returncode == 0, err
        assert done.stdout.split() == ["3", "3.5"]
        outputs.append(err)
    assert outputs[0].count(_numba.NOTICE) == 1
    assert _numba.NOTICE not in outputs[1]


def test_no_notice_when_stderr_is_not_a_terminal(tmp_path):
    _module_with_a_kernel(tmp_path)
    done = _python("import kernel_mod; print(kernel_mod.add(1, 2))", cwd=tmp_path,
                   env={"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    assert _numba.NOTICE not in done.stderr


def test_a_read_only_source_tree_caches_in_the_user_cache_dir(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes read-only directories")
    source = tmp_path / "src"
    source.mkdir()
    _module_with_a_kernel(source)
    source.chmod(0o555)
    try:
        env = {"XDG_CACHE_HOME": str(tmp_path / "xdg"), "PYTHONPATH": str(source), "PYTHONDONTWRITEBYTECODE": "1"}
        env.pop("NUMBA_CACHE_DIR", None)
        done = _python("import kernel_mod; print(kernel_mod.add(1, 2))", env={**env, "NUMBA_CACHE_DIR": ""})
        assert done.returncode == 0, done.stderr
        assert any((tmp_path / "xdg" / "hybridnav" / "numba").rglob("*.nbi"))
    finally:
        source.chmod(0o755)


@pytest.mark.slow
def test_warm_up_reaches_every_kernel():
    import json

    from click.testing import CliRunner

    from hybridnav.cli import cli

    # the closed loops generated for batches are compiled too (into the cache), gtg_ao_fw's among them;
    # in a fresh process: which loops are new depends on what the process has loaded before
    code = """
        import json, yaml
        from importlib import resources
        from hybridnav._warmup import warm_up
        report = warm_up(echo=lambda line: None, jobs=1)
        scenarios = resources.files("hybridnav.data").joinpath("scenarios")
        print(json.dumps(sorted({yaml.safe_load(scenarios.joinpath(name).read_text())["robots"][0]["controller"]["type"]
                                 for name in report["closed_loops"]})))
    """
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=1800)
    assert done.returncode == 0, done.stderr
    types = set(json.loads(done.stdout.strip().splitlines()[-1]))
    assert {"move_to_point", "gtg_ao_fw"} <= types
    result = CliRunner().invoke(cli, ["warm-up"])
    assert result.exit_code == 0, result.output
    assert "warning" not in result.output
    compiled, _, total = result.output.split(" kernels")[0].split()[-3:]
    assert compiled == total


def test_parallel_threads_wait_passively_unless_the_user_says_otherwise():
    """OpenMP's idle threads would spin between the step-outer loop's short parallel phases."""
    code = "import os, hybridnav.geometry; print(os.environ['OMP_WAIT_POLICY'])"
    unset = {name: value for name, value in os.environ.items() if name != "OMP_WAIT_POLICY"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=unset, timeout=300)
    assert done.stdout.strip() == "PASSIVE", done.stderr
    assert _python(code, env={"OMP_WAIT_POLICY": "ACTIVE"}).stdout.strip() == "ACTIVE"


def test_a_thread_limit_asked_before_numba_loads_applies_when_a_kernel_loads_it():
    done = _python("""
        import sys
        import numpy as np
        from hybridnav._numba import limit_threads
        from hybridnav.geometry import Circle, World
        print(limit_threads(1), "numba" in sys.modules)
        World.from_shapes([Circle(center=np.zeros(2), radius=1.0, id="c")]).signed_distance(np.ones((5000, 2)))
        import numba
        print(numba.get_num_threads(), limit_threads(None), numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS)
    """, env={"NUMBA_NUM_THREADS": "2"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["None", "False", "1", "1", "True"]
