"""Sweeps on Dask: a real scheduler and two workers on 127.0.0.1, and a LocalCluster.

The stored tables must be the same bits as a local sweep's.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

import tacitarm
from tacitarm.spec import build_run
from tacitarm.sweeps import run_sweep
from tacitarm.sweeps.distributed import check_versions
from test_store import HERE, ROOT, assert_same_store, small_experiment

DASK = Path(sys.executable).with_name("dask")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def cluster():
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; yields the address."""
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(ROOT / "src")]))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    procs = [
        subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            **quiet,
        )
    ]
    try:
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(DASK),
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                        "--name",
                        f"w{i}",
                    ],
                    **quiet,
                )
            )
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            _stop(proc)


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local") / "sweep"
    run_sweep(small_experiment(), out, chunk_size=3, progress=False)
    return out


@pytest.mark.slow
def test_scheduler_sweep_matches_local(cluster, local_reference, tmp_path):
    summary = run_sweep(
        small_experiment(), tmp_path / "s", scheduler=cluster, chunk_size=3, progress=False
    )
    assert summary.where == cluster and summary.runs_done == 24 and summary.complete
    assert_same_store(local_reference, tmp_path / "s")


@pytest.mark.slow
def test_scheduler_resume_matches_local(cluster, local_reference, tmp_path):
    """Part locally, the rest on the cluster: one store, the same bits."""
    from tacitarm.sweeps import runner

    out = tmp_path / "s"
    real = runner.compute_chunk

    def stop_at_4(index, *a, **k):
        if index == 4:
            raise KeyboardInterrupt
        return real(index, *a, **k)

    runner.compute_chunk = stop_at_4
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(small_experiment(), out, chunk_size=3, progress=False)
    finally:
        runner.compute_chunk = real
    summary = run_sweep(small_experiment(), out, scheduler=cluster, progress=False)
    assert summary.resumed and summary.runs_ran == 12
    assert_same_store(local_reference, out)


@pytest.mark.slow
def test_workers_warm_up_once_and_versions_checked(cluster, tmp_path):
    from distributed import Client

    run_sweep(small_experiment(ks=(20.0,)), tmp_path / "s", scheduler=cluster, progress=False)
    with Client(cluster, timeout="30s") as client:
        info = check_versions(client)
        assert len(info) == 2
        assert {i["tacitarm"] for i in info.values()} == {tacitarm.__version__}
        warmed = client.run(lambda dask_worker: dask_worker.plugins["tacitarm-warm-up"].seconds)
        assert all(s is not None and s > 0 for s in warmed.values())  # ran once, at setup
        client.run(_set_version, "0.0.0-other")
        try:
            with pytest.raises(RuntimeError, match=r"2 of 2 Dask workers do not.*0\.0\.0-other"):
                check_versions(client)
        finally:
            client.run(_set_version, tacitarm.__version__)


def _set_version(version: str) -> None:
    import tacitarm

    tacitarm.__version__ = version


@pytest.mark.slow
def test_unreachable_scheduler_is_named(tmp_path, monkeypatch):
    from tacitarm.sweeps import distributed

    monkeypatch.setattr(distributed, "CONNECT_TIMEOUT_S", 2.0)
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    with pytest.raises((RuntimeError, OSError), match=r"127\.0\.0\.1"):
        run_sweep(small_experiment(ks=(20.0,)), tmp_path / "s", scheduler=address, progress=False)
    assert time.monotonic() - t0 < 20


@pytest.mark.slow
def test_local_cluster_matches_local(local_reference, tmp_path):
    summary = run_sweep(
        small_experiment(), tmp_path / "s", workers=2, chunk_size=3, progress=False
    )
    assert summary.where == "LocalCluster(2)"
    assert_same_store(local_reference, tmp_path / "s")


def _sleepy_build_run(spec):
    time.sleep(0.15)
    return build_run(spec)


class _Sleepy:
    """The experiment, with a build_run that takes 0.15 s (the workers import it from here)."""

    def __init__(self, experiment) -> None:
        self._experiment = experiment
        self.build_run = _sleepy_build_run

    def __getattr__(self, name):
        return getattr(self._experiment, name)


@pytest.mark.slow
def test_worker_killed_mid_chunk_loses_nothing(cluster, local_reference, tmp_path):
    """SIGKILL one worker while it computes; its chunk is rerun and the store is whole."""
    from distributed import Client

    exp = _Sleepy(small_experiment())  # about 0.5 s per chunk of 3
    out = tmp_path / "s"
    with Client(cluster, timeout="30s") as client:
        pids = client.run(os.getpid)
    victim = next(iter(pids.values()))

    state = {"killed": False}

    def kill_once(done, total):
        if not state["killed"]:
            state["killed"] = True
            with contextlib.suppress(ProcessLookupError):
                os.kill(victim, signal.SIGKILL)

    summary = run_sweep(exp, out, scheduler=cluster, chunk_size=3, progress=kill_once)
    assert summary.runs_done == 24
    assert_same_store(local_reference, out)
    with Client(cluster, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)  # the nanny restarted it
        assert victim not in client.run(os.getpid).values()


@pytest.mark.slow  # a local Dask cluster from the CLI
def test_cli_local_cluster_prints_no_dask_info_lines(tmp_path):
    # dask.distributed sets its loggers to INFO; with the CLI's logging configured their
    # records reached its handler (some 35 lines a sweep) until the CLI kept them to
    # warnings; -v shows them
    exp = tmp_path / "tiny.toml"
    exp.write_text("[run]\nduration_s = 2.0\n[sweep]\nload_kg = [0.0, 0.5]\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
    cmd = [str(Path(sys.executable).with_name("tacitarm")), "sweep", str(exp)]
    out = subprocess.run(
        [*cmd, "--out", str(tmp_path / "s"), "--workers", "1"],
        capture_output=True, text=True, env=env, timeout=300, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "INFO distributed" not in out.stderr, out.stderr
    assert "2 of 2 runs stored" in out.stdout


@pytest.mark.slow
def test_cli_sigterm_during_a_local_cluster_sweep_prints_one_line(tmp_path):
    # audit 21: SIGTERM during `sweep --workers 2` printed Dask's tracebacks of the cut
    # connections (distributed.worker - ERROR, broadcast failed, a future never
    # retrieved) around the one line
    exp = tmp_path / "long.toml"
    exp.write_text('[run]\nduration_s = 1500.0\n[sweep]\n"gains.k" = [10.0, 20.0, 30.0, 40.0]\n')
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
    cmd = [str(Path(sys.executable).with_name("tacitarm")), "sweep", str(exp)]
    proc = subprocess.Popen(
        [*cmd, "--out", str(tmp_path / "s"), "--workers", "2", "--chunk-size", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    try:
        manifest = tmp_path / "s" / "manifest.json"  # the store is made: the cluster starts
        deadline = time.monotonic() + 120
        while not manifest.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert manifest.exists(), proc.communicate(timeout=60)[1]
        time.sleep(3.0)  # the cluster starts, or its workers warm up
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=60)
        waited = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err
    lines = [ln for ln in err.splitlines() if not ln.startswith("sweep ")]
    assert lines == [
        "tacitarm: terminated; the stored runs are kept; rerun the same command to resume "
        f"into {tmp_path / 's'}"
    ], err
    assert waited < 20
