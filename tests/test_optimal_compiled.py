"""IPOPT's functions compiled to C: the same bits, one library per problem shape, checked.

See :mod:`tacitarm.optimal._clib`. Each test solves a small two-link problem
(10 intervals of one RK4 step) in a compile cache of its own.
"""

import contextlib
import json
import math
import os
import shutil
import threading
import warnings

import numpy as np
import pytest

pytest.importorskip("casadi")

from tacitarm import ParameterError, TacitarmWarning, _cache
from tacitarm.arm.model import ArmParams
from tacitarm.optimal import _clib
from tacitarm.optimal.casadi_dynamics import (
    inverse_dynamics_function,
    parametric_inverse_dynamics,
)
from tacitarm.optimal.periodic import OptimalControlSettings, prepare_compiled, solve_periodic
from tacitarm.paper import paper_arm
from tacitarm.tasks import LineTask

pytestmark = pytest.mark.skipif(_clib.compiler() is None, reason="no C compiler here")

SMALL = OptimalControlSettings(n_intervals=10, substeps=1)
START = (0.0, math.pi / 2)
ARM = ArmParams(paper_arm().segments[:2])
TASK = LineTask(p1=(0.2, -0.4), p2=(0.3, -0.2))


@contextlib.contextmanager
def _cache_in(folder):
    old = os.environ.get("TACITARM_CACHE_DIR")
    os.environ["TACITARM_CACHE_DIR"] = str(folder)
    _cache.cache_dir.cache_clear()
    try:
        yield folder / "casadi"
    finally:
        if old is None:
            del os.environ["TACITARM_CACHE_DIR"]
        else:
            os.environ["TACITARM_CACHE_DIR"] = old
        _cache.cache_dir.cache_clear()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty compile cache of the test's own; yields its folder of libraries."""
    monkeypatch.setattr(_clib, "_FAILED", {})  # what failed in other tests is not known here
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o755)
    with _cache_in(folder) as libraries:
        yield libraries


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A compile cache holding the small problem's library, and its solution."""
    folder = tmp_path_factory.mktemp("built")
    folder.chmod(0o755)
    with _cache_in(folder):
        return folder, solve()


@pytest.fixture
def filled(built, tmp_path):
    """A copy of ``built`` for the test; yields its folder of libraries and the solution."""
    folder = tmp_path / "cache"
    shutil.copytree(built[0], folder, symlinks=True)
    with _cache_in(folder) as libraries:
        yield libraries, built[1]


def solve(arm=ARM, compiled=None, lines=None):
    return solve_periodic(
        arm,
        TASK,
        SMALL,
        q_start=START,
        compiled=compiled,
        progress=None if lines is None else lines.append,
    )


def same(a, b):
    for name in ("q", "qd", "tau"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert (a.energy, a.objective, a.iterations, a.status) == (
        b.energy,
        b.objective,
        b.iterations,
        b.status,
    )


def compiles(lines):
    return sum(line.startswith("compiling the problem's functions to C") for line in lines)


@pytest.mark.slow
def test_compiled_and_virtual_machine_give_the_same_bits(cache):
    vm = solve(compiled=False)
    c = solve(compiled=True)
    assert vm.evaluator == "virtual machine" and c.evaluator == "compiled"
    same(c, vm)
    heavy = ARM.with_load(0.3)
    same(solve(heavy, compiled=True), solve(heavy, compiled=False))


@pytest.mark.slow
def test_one_library_serves_every_load_and_is_loaded_the_second_time(cache):
    lines = []
    solve(lines=lines)
    assert compiles(lines) == 1
    lines.clear()
    solve(ARM.with_load(0.3), lines=lines)
    solve(lines=lines)
    assert compiles(lines) == 0
    assert len(list(cache.glob("nlp_*.json"))) == 1
    assert len(list(cache.glob("nlp_*.so"))) == 1
    assert not list(cache.glob(".*"))  # no temporary file left


def _manifest(cache):
    (path,) = cache.glob("nlp_*.json")
    return path, json.loads(path.read_text())


def tamper_library(cache):
    _path, doc = _manifest(cache)
    with open(cache / doc["library"], "ab") as fh:
        fh.write(b"\0code")


def garbage_manifest(cache):
    _manifest(cache)[0].write_text("{not json")


def foreign_name(cache):
    path, doc = _manifest(cache)
    path.write_text(json.dumps(doc | {"library": "../elsewhere.so"}))


def library_gone(cache):
    _path, doc = _manifest(cache)
    os.unlink(cache / doc["library"])


def library_a_link(cache):
    _path, doc = _manifest(cache)
    library = cache / doc["library"]
    os.replace(library, cache / "real.so")
    os.symlink(cache / "real.so", library)


@pytest.mark.parametrize(
    ("damage", "why"),
    [
        (tamper_library, "does not have the digest its manifest gives"),
        (garbage_manifest, "could not be read"),
        (foreign_name, "names an unexpected file '../elsewhere.so'"),
        (library_gone, "the library it names is missing"),
        (library_a_link, "is not a regular file"),
    ],
)
@pytest.mark.slow
def test_a_damaged_cache_entry_is_compiled_again_with_one_warning(filled, damage, why):
    cache, reference = filled
    damage(cache)
    lines = []
    with pytest.warns(TacitarmWarning, match="failed its check") as caught:
        again = solve(lines=lines)
    assert len(caught) == 1 and why in str(caught[0].message), str(caught[0].message)
    assert compiles(lines) == 1 and again.evaluator == "compiled"
    same(again, reference)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lines.clear()
        solve(lines=lines)  # the fresh entry checks out
    assert compiles(lines) == 0


def test_without_a_compiler_none_solves_on_the_vm_and_true_is_an_error(cache, monkeypatch):
    monkeypatch.setattr(_clib, "compiler", lambda: None)
    assert solve().evaluator == "virtual machine"
    with pytest.raises(ParameterError, match=r"compiled=True: no C compiler was found"):
        solve(compiled=True)
    assert not cache.exists() or not list(cache.iterdir())


@pytest.mark.slow
def test_a_library_prepared_ahead_is_the_one_the_solve_loads(cache):
    assert prepare_compiled(ARM, TASK, SMALL) is True
    assert len(list(cache.glob("nlp_*.so"))) == 1
    lines = []
    result = solve(ARM.with_load(0.3), lines=lines)  # its constants are parameters
    assert result.evaluator == "compiled" and compiles(lines) == 0
    assert prepare_compiled(ARM, TASK, SMALL) is True  # found, not compiled again
    assert len(list(cache.glob("nlp_*.so"))) == 1


@pytest.mark.slow
def test_a_solve_waits_for_the_compile_another_thread_began(cache, monkeypatch):
    calls, begun, release = [], threading.Event(), threading.Event()
    real = _clib._compile

    def slow(*args):
        calls.append(args[1])
        begun.set()
        release.wait(60)
        return real(*args)

    monkeypatch.setattr(_clib, "_compile", slow)
    ahead = threading.Thread(target=prepare_compiled, args=(ARM, TASK, SMALL))
    ahead.start()
    assert begun.wait(60)
    lines, out, waiting = [], {}, threading.Event()

    def seen(line):
        lines.append(line)
        if line.startswith("waiting for the problem's library"):
            waiting.set()

    def run():
        out["r"] = solve_periodic(ARM, TASK, SMALL, q_start=START, progress=seen)

    solver = threading.Thread(target=run)
    solver.start()
    waiting.wait(60)  # the solve says it waits (without the lock it would compile its own)
    release.set()
    ahead.join(60)
    solver.join(60)
    assert waiting.is_set() and len(calls) == 1 and compiles(lines) == 0
    assert out["r"].evaluator == "compiled"


def test_a_cancelled_prepare_kills_its_compiler_and_leaves_nothing(cache, tmp_path, monkeypatch):
    pid_file = tmp_path / "pid"
    slow = _script(
        tmp_path / "slow-cc",
        f'[ "$1" = --version ] && {{ echo slow-cc 1; exit 0; }}\necho $$ > {pid_file}\n'
        "exec sleep 60\n",
    )
    monkeypatch.setenv("CC", str(slow))
    cancel, out = threading.Event(), {}
    ahead = threading.Thread(
        target=lambda: out.setdefault("ok", prepare_compiled(ARM, TASK, SMALL, cancel=cancel))
    )
    ahead.start()
    for _ in range(600):  # the compiler started
        if pid_file.exists() and pid_file.read_text().strip():
            break
        ahead.join(0.05)
    pid = int(pid_file.read_text())
    cancel.set()
    ahead.join(10)
    assert not ahead.is_alive() and out["ok"] is False
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # killed and reaped
    assert list(cache.iterdir()) == []  # no library, manifest or temporary folder
    assert not _clib._FAILED  # the solve will try (and say) for itself


def test_table2_prepares_the_library_its_solves_load(monkeypatch):
    from tacitarm.experiments import table2 as table2_experiment

    class Stop(Exception):
        pass

    keys = []

    def record(key):
        keys.append(key)
        raise Stop

    monkeypatch.setattr(_clib, "_lock", record)
    settings = OptimalControlSettings()
    with pytest.raises(Stop):
        table2_experiment.prepare(settings)
    with pytest.raises(Stop):
        table2_experiment.table2(settings)
    assert len(keys) == 2 and keys[0] == keys[1]


def test_prepare_without_a_compiler_says_false_and_never_warns(cache, monkeypatch):
    monkeypatch.setattr(_clib, "compiler", lambda: None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert prepare_compiled(ARM, TASK, SMALL) is False
    assert not _clib._FAILED  # the solve decides (and says) what to do
    with pytest.raises(ParameterError, match="settings must be an OptimalControlSettings"):
        prepare_compiled(ARM, TASK, {"n_intervals": 10})


def _script(path, text):
    path.write_text("#!/bin/sh\n" + text)
    path.chmod(0o755)
    return path


def test_a_failing_compiler_is_one_warning_or_with_true_an_error(cache, tmp_path, monkeypatch):
    broken = _script(tmp_path / "broken-cc", "echo 'cc: fatal error: out of disk' >&2\nexit 1\n")
    monkeypatch.setenv("CC", str(broken))
    with pytest.warns(TacitarmWarning, match="virtual machine .*out of disk"):
        result = solve()
    assert result.evaluator == "virtual machine"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert solve().evaluator == "virtual machine"  # not tried (nor warned) again
    with pytest.raises(OSError, match="exit status 1: cc: fatal error: out of disk"):
        solve(compiled=True)
    assert list(cache.iterdir()) == []  # nothing left, under a final name or a temporary one


def test_a_library_that_does_not_load_here_is_one_warning(cache, tmp_path, monkeypatch):
    """A compiler that makes no loadable library (a cross compiler, a noexec folder)."""
    fake = _script(
        tmp_path / "fake-cc",
        'while [ $# -gt 0 ]; do [ "$1" = -o ] && echo garbage > "$2"; shift; done\n',
    )
    monkeypatch.setenv("CC", str(fake))
    with pytest.warns(TacitarmWarning, match="does not load"):
        first = solve()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = solve()
    assert first.evaluator == again.evaluator == "virtual machine"
    same(first, again)
    with pytest.raises(OSError, match="does not load"):
        solve(compiled=True)


@pytest.mark.slow
def test_the_same_problem_compiles_to_the_same_library(cache):
    solve()
    (library,) = cache.glob("nlp_*.so")
    first = library.read_bytes()
    os.unlink(_manifest(cache)[0])
    lines = []
    solve(lines=lines)
    assert compiles(lines) == 1
    assert list(cache.glob("nlp_*.so")) == [library] and library.read_bytes() == first


@pytest.mark.slow
def test_cc_may_carry_arguments_and_the_flags_keep_the_bits(cache, monkeypatch):
    monkeypatch.setenv("CC", "gcc -w")
    assert _clib.compiler()[1:] == ["-w"]
    assert "-ffp-contract=off" in _clib.C_FLAGS and "-fno-fast-math" in _clib.C_FLAGS
    assert solve().evaluator == "compiled"


@pytest.mark.parametrize("bad", ["no", 0, 1.0])
def test_compiled_is_true_false_or_none(bad):
    with pytest.raises(ParameterError, match=r"compiled must be True, False or None, got"):
        solve(compiled=bad)


def test_parametric_inverse_dynamics_gives_the_same_bits():
    ca = pytest.importorskip("casadi")
    arm = paper_arm(0.5)
    arm = ArmParams(
        arm.segments, armature=(0.01, 0.0, 0.02), damping=(0.1, 0.0, 0.3), load_mass=0.5
    )
    plain = inverse_dynamics_function(arm)
    fn, c = parametric_inverse_dynamics(arm)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, qd, qdd = rng.normal(size=(3, 3))
        a = np.asarray(plain(q, qd, qdd)).ravel()
        b = np.asarray(fn(q, qd, qdd, c)).ravel()
        np.testing.assert_array_equal(a, b)
    assert isinstance(fn, ca.Function)
