"""The compile cache never runs stale code, and a read-only package still imports and runs."""

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import tacitarm

PACKAGE = Path(tacitarm.__file__).parent

SCRIPT = """
import warnings
from tacitarm import simulate
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task
res = simulate(paper_arm(0.5), make_controller("pd"), paper_task(), START_POSTURE, duration=0.2)
print(repr(float(res.tau_fb[-1, 0])), res.settings["path"])
"""


def run_python(
    code: str, env: dict[str, str], cwd: Path | None = None, timeout: float = 600
) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter with the environment ``env``."""
    return subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


def run_copy(root: Path, env_extra: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "TACITARM_CACHE_DIR"}
    env["PYTHONPATH"] = str(root)
    env.update(env_extra or {})
    return run_python(SCRIPT, env, cwd=root)


def copy_package(tmp_path: Path) -> Path:
    root = tmp_path / "src"
    shutil.copytree(PACKAGE, root / "tacitarm")  # with whatever compile cache it holds
    return root


@pytest.mark.slow  # three processes, a loop compiled afresh (the tampering tests stay default)
def test_an_edited_kernel_is_recompiled(tmp_path):
    root = copy_package(tmp_path)
    first = run_copy(root)
    assert first.returncode == 0, first.stderr
    value, path = first.stdout.split()
    assert path == "compiled"
    # double the feedback torque in the controller's kernel, in the copy only
    kernels = root / "tacitarm" / "controllers" / "_kernels.py"
    text = kernels.read_text()
    assert "        fb[i] = f\n" in text
    kernels.write_text(text.replace("        fb[i] = f\n", "        fb[i] = 2.0 * f\n"))
    second = run_copy(root)
    assert second.returncode == 0, second.stderr
    doubled = float(second.stdout.split()[0])
    assert doubled != float(value)
    # and the edit is undone: back to the first value, from the first loop's cache
    kernels.write_text(text)
    third = run_copy(root)
    assert float(third.stdout.split()[0]) == float(value)


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write to read-only folders")
def test_read_only_package_falls_back_to_the_user_cache(tmp_path):
    root = copy_package(tmp_path)
    shutil.rmtree(root / "tacitarm" / "_generated", ignore_errors=True)
    for p in [root, *root.rglob("*")]:
        p.chmod(p.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    try:
        cache = tmp_path / "user-cache"
        out = run_copy(root, {"XDG_CACHE_HOME": str(cache)})
        assert out.returncode == 0, out.stderr
        assert list((cache / "tacitarm").glob("loop_*.py"))
        # no home and no writable cache: runs uncached with one warning
        out = run_copy(root, {"XDG_CACHE_HOME": "/proc/no-such-dir", "HOME": "/proc/none"})
        assert out.returncode == 0, out.stderr
        assert out.stderr.count("TacitarmWarning") == 1
    finally:
        for p in [root, *root.rglob("*")]:
            p.chmod(p.stat().st_mode | stat.S_IWUSR)


@pytest.mark.slow  # compiles a whole loop afresh in another process (the fallbacks stay default)
def test_cache_folder_from_the_environment(tmp_path):
    root = copy_package(tmp_path)
    cache = tmp_path / "loops"
    out = run_copy(root, {"TACITARM_CACHE_DIR": str(cache)})
    assert out.returncode == 0, out.stderr
    assert list(cache.glob("loop_*.py"))


def test_cache_folder_fallbacks(tmp_path, monkeypatch):
    """The choice of folder, as a non-root user with a read-only package would see it."""
    from tacitarm import _cache

    package = Path(_cache.__file__).resolve().parent / "_generated"
    real = _cache._writable

    def writable(folder):
        return False if Path(folder) == package else real(folder)

    monkeypatch.delenv("TACITARM_CACHE_DIR", raising=False)
    monkeypatch.setattr(_cache, "_writable", writable)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    _cache.cache_dir.cache_clear()
    try:
        assert _cache.cache_dir() == tmp_path / "xdg" / "tacitarm"
        _cache.cache_dir.cache_clear()
        monkeypatch.setenv("XDG_CACHE_HOME", "/proc/no-such-dir")
        with pytest.warns(tacitarm.TacitarmWarning, match="for this process only"):
            folder = _cache.cache_dir()
        assert folder.exists() and folder != package
        _cache.cache_dir.cache_clear()
        monkeypatch.setenv("TACITARM_CACHE_DIR", "/proc/no-such-dir")
        with pytest.raises(tacitarm.ParameterError, match="TACITARM_CACHE_DIR"):
            _cache.cache_dir()
    finally:
        _cache.cache_dir.cache_clear()


def test_the_digest_of_a_kernel_covers_the_intrinsics_it_calls():
    # the controller kernel calls tacitarm.kernel.fma, a numba intrinsic (not a
    # compiled function): an edit to its code generator must change the loop's hash
    from tacitarm._jit import source_digest
    from tacitarm.controllers._kernels import task_space_step

    _, files = source_digest(task_space_step)
    assert str(PACKAGE / "kernel.py") in files
    assert str(PACKAGE / "controllers" / "_kernels.py") in files


DEP = """
from numba import njit


@njit(inline="always")
def value():
    return {value}
"""

CALLER = """
from tacitarm._jit import cached_njit

from dep import value


@cached_njit()
def read():
    return value()
"""


@pytest.mark.slow  # three fresh interpreters, each compiling
def test_a_cached_function_compiles_afresh_when_a_function_it_calls_in_another_file_changes(
    tmp_path,
):
    # numba alone keys the cache of ``read`` on caller.py only and would load 1.0 again
    (tmp_path / "dep.py").write_text(DEP.format(value="1.0"))
    (tmp_path / "caller.py").write_text(CALLER)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(tmp_path)

    def read() -> float:
        out = run_python("import caller; print(caller.read())", env, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        return float(out.stdout)

    assert read() == 1.0
    assert list((tmp_path / "__pycache__").glob("caller.read-*.nbi"))  # it was cached
    (tmp_path / "dep.py").write_text(DEP.format(value="2.0"))
    assert read() == 2.0
    (tmp_path / "dep.py").write_text(DEP.format(value="1.0"))
    assert read() == 1.0


CLOSURE = """
from numba import njit


def make(f):
    def g():
        return f()

    return njit(g)
"""


def test_the_digest_follows_a_closure_to_the_function_it_captures(tmp_path, monkeypatch):
    # the native engine's step is built over the acceleration kernel it captures
    from tacitarm._jit import source_digest

    (tmp_path / "digest_dep.py").write_text(DEP.format(value="1.0"))
    (tmp_path / "digest_closure.py").write_text(CLOSURE)
    monkeypatch.syspath_prepend(str(tmp_path))
    import digest_closure
    import digest_dep

    _, files = source_digest(digest_closure.make(digest_dep.value))
    assert files == sorted([str(tmp_path / "digest_closure.py"), str(tmp_path / "digest_dep.py")])


def test_the_package_imports_with_numba_disabled():
    # NUMBA_DISABLE_JIT (used to debug kernels in Python) makes njit return plain functions
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = run_python("import tacitarm, tacitarm.envs; print('ok')", env)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


# --- one compile of a loop between processes ------------------------------------------------
def test_the_compile_lock_is_reentrant_and_released_at_the_last_hold(tmp_path):
    fcntl = pytest.importorskip("fcntl")
    from tacitarm._cache import CompileLock

    lock = CompileLock(tmp_path / "loop_x.lock")
    lock.acquire()
    lock.acquire()  # a loop's function compiling inside another's
    other = os.open(tmp_path / "loop_x.lock", os.O_RDWR)
    try:
        with pytest.raises(BlockingIOError):  # another open file (another process) must wait
            fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
        lock.release_to(1)
        with pytest.raises(BlockingIOError):
            fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
        lock.release_to(0)
        fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)  # free now
        fcntl.flock(other, fcntl.LOCK_UN)
        lock.release_to(0)  # nothing held: nothing happens
        assert lock.depth == 0
    finally:
        os.close(other)


def test_a_wait_for_a_lock_never_freed_is_given_up_with_a_warning(tmp_path, caplog):
    import logging

    fcntl = pytest.importorskip("fcntl")
    from tacitarm._cache import CompileLock

    path = tmp_path / "loop_y.lock"
    holder = os.open(path, os.O_RDWR | os.O_CREAT)
    fcntl.flock(holder, fcntl.LOCK_EX)  # a process stuck in its compile
    try:
        lock = CompileLock(path, wait_s=0.3)
        with caplog.at_level(logging.INFO, logger="tacitarm"):
            lock.acquire()  # returns after about 0.3 s: it compiles too
        assert "waiting for another process compiling loop_y" in caplog.text
        assert "waited 0 s for another process compiling loop_y; compiling here too" in (
            caplog.text
        )
        lock.release_to(0)
    finally:
        os.close(holder)


LOOP_STATS = """
import json, sys, warnings
warnings.simplefilter("ignore")
import tacitarm as ta
ta.simulate(ta.RunSpec(controller="pd", duration_s=2.0))
loops = [m for n, m in sys.modules.items() if n.startswith("tacitarm_generated_loop_")]
print(json.dumps([[sum(m.run.stats.cache_hits.values()), sum(m.run.stats.cache_misses.values())]
                  for m in loops]))
"""


@pytest.mark.slow
def test_two_processes_on_an_empty_cache_compile_the_loop_once(tmp_path):
    # without the lock both compile (each misses); with it the second waits for the first,
    # then loads what it saved
    import json

    env = dict(
        os.environ,
        TACITARM_CACHE_DIR=str(tmp_path / "cache"),
        NUMBA_CACHE_DIR=str(tmp_path / "numba"),
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", LOOP_STATS],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=900) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [err for _, err in outs]
    stats = [json.loads(out) for out, _ in outs]
    assert [len(s) for s in stats] == [1, 1]  # one loop each, the same one
    assert sorted(tuple(s[0]) for s in stats) == [(0, 1), (1, 0)]  # one miss, one hit
