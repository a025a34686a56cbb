"""Dask, secured: mutual TLS, checked addresses, a quick failure, a loopback-only LocalCluster.

A real ``tls://`` scheduler and two workers on 127.0.0.1 (``dask scheduler`` and
``dask worker`` with ``--tls-ca-file --tls-cert --tls-key``, certificates made
here with ``openssl``) compute a sweep that must be the same bits as a local one,
and refuse every client that has no certificate of the cluster's CA. Only
127.0.0.1 is used.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import ssl
import subprocess
import sys
import threading
import time
import types
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("distributed")

import dask
import distributed
import psutil
from distributed.security import Security

from tacitarm._validation import ParameterError
from tacitarm.sweeps import distributed as dd
from tacitarm.sweeps import run_sweep
from tacitarm.sweeps.distributed import TLSFiles, check_scheduler, cluster_security
from test_store import HERE, ROOT, assert_same_store, small_experiment

DASK = Path(sys.executable).with_name("dask")
OPENSSL = shutil.which("openssl")
needs_openssl = pytest.mark.skipif(
    OPENSSL is None,
    reason="the test certificates are made with the openssl command, which is not installed",
)
LOOPBACK = "127.0.0.1"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run([OPENSSL, *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def _ec_key() -> list[str]:
    return ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]


def _make_ca(d: Path, name: str) -> tuple[Path, Path]:
    _openssl("req", "-x509", *_ec_key(), "-days", "2", "-subj", f"/CN={name}",
             "-keyout", f"{name}.key", "-out", f"{name}.pem", cwd=d)  # fmt: skip
    return d / f"{name}.pem", d / f"{name}.key"


def _make_cert(d: Path, ca: tuple[Path, Path], name: str) -> tuple[Path, Path]:
    _openssl("req", *_ec_key(), "-subj", f"/CN={name}", "-keyout", f"{name}.key",
             "-out", f"{name}.csr", cwd=d)  # fmt: skip
    _openssl("x509", "-req", "-days", "2", "-in", f"{name}.csr", "-CA", str(ca[0]),
             "-CAkey", str(ca[1]), "-CAcreateserial", "-out", f"{name}.pem", cwd=d)  # fmt: skip
    return d / f"{name}.pem", d / f"{name}.key"


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> types.SimpleNamespace:
    """The cluster's CA and a certificate it signed; a rogue CA and a certificate of it."""
    if OPENSSL is None:
        pytest.skip("the test certificates are made with the openssl command (not installed)")
    d = tmp_path_factory.mktemp("pki")
    ca = _make_ca(d, "cluster-ca")
    node = _make_cert(d, ca, "node")
    rogue_ca = _make_ca(d, "rogue-ca")
    rogue = _make_cert(d, rogue_ca, "rogue")
    return types.SimpleNamespace(
        dir=d, ca=ca[0], cert=node[0], key=node[1], rogue_ca=rogue_ca[0], rogue=rogue
    )


def _files(pki) -> TLSFiles:
    return TLSFiles(pki.ca, pki.cert, pki.key)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def tls_cluster(pki, tmp_path_factory):
    """A ``tls://`` scheduler and two workers on 127.0.0.1, and a local sweep to compare with."""
    port = _free_port()
    address = f"tls://{LOOPBACK}:{port}"
    tls = ["--tls-ca-file", str(pki.ca), "--tls-cert", str(pki.cert), "--tls-key", str(pki.key)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(ROOT / "src")]))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    scheduler = [str(DASK), "scheduler", "--host", LOOPBACK, "--port", str(port)]
    http = ["--no-dashboard", "--dashboard-address", f"{LOOPBACK}:0"]  # not on 0.0.0.0:8787
    procs = [subprocess.Popen([*scheduler, *http, *tls], **quiet)]
    try:
        for i in range(2):
            worker = [str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1"]
            procs.append(
                subprocess.Popen(
                    [*worker, *http, "--host", LOOPBACK, "--name", f"w{i}", *tls],
                    **quiet,
                )
            )
        local = tmp_path_factory.mktemp("local") / "sweep"  # while the workers start
        run_sweep(small_experiment(ks=(10.0, 20.0)), local, chunk_size=3, progress=False)
        security = _files(pki).security()
        with distributed.Client(address, security=security, timeout="60s") as client:
            client.wait_for_workers(2, timeout=60)
        yield types.SimpleNamespace(address=address, port=port, local=local)
    finally:
        for proc in reversed(procs):
            _stop(proc)


# --- a sweep through mutual TLS ----------------------------------------------------------------
@pytest.mark.slow
@needs_openssl
def test_tls_sweep_matches_local(tls_cluster, pki, tmp_path):
    summary = run_sweep(
        small_experiment(ks=(10.0, 20.0)),
        tmp_path / "s",
        scheduler=tls_cluster.address,
        security=_files(pki),
        chunk_size=3,
        progress=False,
    )
    assert summary.where == tls_cluster.address and summary.runs_done == 12
    assert summary.complete
    assert_same_store(tls_cluster.local, tmp_path / "s")


@pytest.mark.slow
@needs_openssl
def test_tls_from_dask_configuration(tls_cluster, pki, tmp_path):
    """With ``security=None``, Dask's ``distributed.comm.tls.*`` settings are used."""
    config = {
        "distributed.comm.tls.ca-file": str(pki.ca),
        "distributed.comm.tls.client.cert": str(pki.cert),
        "distributed.comm.tls.client.key": str(pki.key),
    }
    with dask.config.set(config):
        address, sec = cluster_security(tls_cluster.address)
        assert sec is not None and sec.tls_client_cert == str(pki.cert)
        summary = run_sweep(
            small_experiment(ks=(20.0,)), tmp_path / "s", scheduler=address, progress=False
        )
    assert summary.runs_done == 6 and summary.where == tls_cluster.address
    missing = str(pki.dir / "missing.key")
    with (
        dask.config.set({**config, "distributed.comm.tls.client.key": missing}),
        pytest.raises(ParameterError, match=r"distributed\.comm\.tls\.client\.key.*missing\.key"),
    ):
        cluster_security(tls_cluster.address)


# --- who is refused --------------------------------------------------------------------------
@pytest.mark.slow
@needs_openssl
def test_tls_scheduler_refuses_clients_without_the_clusters_certificate(
    tls_cluster, pki, tmp_path, monkeypatch
):
    monkeypatch.setattr(dd, "CONNECT_TIMEOUT_S", 2.0)
    port = tls_cluster.port
    # the audit's second client: plain tcp://, no credentials (it ran `id` on every worker)
    with pytest.raises(OSError):
        distributed.Client(f"tcp://{LOOPBACK}:{port}", timeout="2s", set_as_default=False)
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match=rf"'tcp://127\.0\.0\.1:{port}'.*needs tls://"):
        run_sweep(small_experiment(ks=(20.0,)), tmp_path / "a", scheduler=f"tcp://{LOOPBACK}:{port}",
                  progress=False)  # fmt: skip
    assert time.monotonic() - t0 < 10
    # a certificate of another CA, though it trusts the cluster's CA
    rogue = TLSFiles(pki.ca, *pki.rogue)
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match=r"cannot reach the Dask scheduler 'tls://127\.0\.0\.1"):
        run_sweep(small_experiment(ks=(20.0,)), tmp_path / "b", scheduler=tls_cluster.address,
                  security=rogue, progress=False)  # fmt: skip
    assert time.monotonic() - t0 < 10
    with pytest.raises(OSError):
        distributed.Client(tls_cluster.address, security=rogue.security(), timeout="2s",
                           set_as_default=False)  # fmt: skip
    # a TLS client that trusts the CA but presents no certificate
    ctx = ssl.create_default_context(cafile=str(pki.ca))
    ctx.check_hostname = False
    with pytest.raises((ssl.SSLError, ConnectionError)):
        _talk_without_certificate(ctx, port)
    # the scheduler trusts no other CA either: a client trusting the rogue CA refuses it
    wrong_ca = TLSFiles(pki.rogue_ca, *pki.rogue)
    with pytest.raises(RuntimeError, match="cannot reach"):
        run_sweep(small_experiment(ks=(20.0,)), tmp_path / "c", scheduler=tls_cluster.address,
                  security=wrong_ca, progress=False)  # fmt: skip


def _talk_without_certificate(ctx: ssl.SSLContext, port: int) -> None:
    with socket.create_connection((LOOPBACK, port), timeout=5) as raw, ctx.wrap_socket(raw) as tls:
        tls.sendall(b"\0" * 8)
        if not tls.recv(1):  # closed without a word is a refusal too
            raise ConnectionError("closed")


def test_tls_scheduler_needs_credentials(monkeypatch):
    for key in [k for k in os.environ if k.startswith("DASK_DISTRIBUTED__COMM")]:
        monkeypatch.delenv(key)
    with (
        dask.config.set(
            {"distributed.comm.tls.ca-file": None, "distributed.comm.tls.client.cert": None}
        ),  # fmt: skip
        pytest.raises(ParameterError) as err,
    ):
        dd.run_chunks([], print, compute=print, build_run=print, warm_spec={},
                      scheduler="tls://127.0.0.1:1")  # fmt: skip
    text = str(err.value)
    assert "'tls://127.0.0.1:1' needs TLS credentials" in text and "\n" not in text
    assert "--tls-ca-file" in text and "distributed.comm.tls.ca-file" in text


@needs_openssl
def test_tls_credentials_with_a_tcp_address_are_refused(pki):
    with pytest.raises(ParameterError, match=r"'tcp://127\.0\.0\.1:1' is unencrypted.*tls://"):
        cluster_security("tcp://127.0.0.1:1", _files(pki))
    with pytest.raises(ParameterError, match=r"security must be a .*TLSFiles.*got dict"):
        cluster_security("tls://127.0.0.1:1", {"ca_file": str(pki.ca)})


# --- addresses, and a quick failure ------------------------------------------------------------
@pytest.mark.parametrize(
    "address",
    ["http://x:1", "ws://127.0.0.1:8786", "inproc://127.0.0.1/1/2", "ucx://127.0.0.1:1",
     "garbage", "127.0.0.1", "tcp://127.0.0.1", "tcp://127.0.0.1:0", "tcp://127.0.0.1:70000",
     "tcp://127.0.0.1:8786/path", "tcp://:8786", "tcp://a b:1", ""],
)  # fmt: skip
def test_bad_scheduler_addresses_are_refused_before_connecting(address):
    t0 = time.monotonic()
    with pytest.raises(ParameterError) as err:
        dd.run_chunks([], print, compute=print, build_run=print, warm_spec={}, scheduler=address)
    assert time.monotonic() - t0 < 1
    text = str(err.value)
    assert f"scheduler {address!r}" in text and "\n" not in text
    assert "tcp://HOST:PORT" in text and "tls://HOST:PORT" in text


def test_http_scheduler_fails_at_once_naming_it(tmp_path):
    t0 = time.monotonic()
    with pytest.raises(ParameterError, match=r"scheduler 'http://x:1' has the scheme 'http://'"):
        run_sweep(small_experiment(ks=(20.0,)), tmp_path / "s", scheduler="http://x:1",
                  progress=False)  # fmt: skip
    assert time.monotonic() - t0 < 3


@pytest.mark.parametrize(
    ("address", "parsed"),
    [("127.0.0.1:8786", ("tcp", "127.0.0.1", 8786)),
     ("tcp://127.0.0.1:8786", ("tcp", "127.0.0.1", 8786)),
     ("TLS://node-1.cluster.local:1", ("tls", "node-1.cluster.local", 1)),
     ("tls://[::1]:8786", ("tls", "[::1]", 8786))],
)  # fmt: skip
def test_good_scheduler_addresses(address, parsed):
    assert check_scheduler(address) == parsed


@pytest.mark.slow
def test_refused_port_fails_within_seconds_in_one_line(tmp_path):
    address = f"tcp://{LOOPBACK}:{_free_port()}"
    t0 = time.monotonic()
    with pytest.raises(RuntimeError) as err:
        run_sweep(small_experiment(ks=(20.0,)), tmp_path / "s", scheduler=address, progress=False)
    assert time.monotonic() - t0 < 10  # CONNECT_TIMEOUT_S, 5 s
    text = str(err.value)
    assert text.startswith(f"cannot reach the Dask scheduler {address!r} within 5 s")
    assert "\n" not in text


# --- a port where something else listens (audit 21) --------------------------------------------
@contextlib.contextmanager
def _server(reply: bytes | None):
    """A TCP server on 127.0.0.1 that sends ``reply`` to each connection (None: nothing)."""
    srv = socket.socket()
    srv.bind((LOOPBACK, 0))
    srv.listen(8)
    srv.settimeout(0.2)
    stop = threading.Event()
    held: list[socket.socket] = []

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            if reply is not None:
                with contextlib.suppress(OSError):
                    conn.sendall(reply)
            held.append(conn)  # kept open, as an HTTP server waiting for a request does

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://{LOOPBACK}:{srv.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        srv.close()


def test_a_port_that_answers_http_is_refused_at_once_and_no_store_is_made(tmp_path):
    # Dask's client read b'HTTP/1.0' as a length: MemoryError 'Unable to allocate 3.07 EiB'
    with _server(b"HTTP/1.0 200 OK\r\n\r\nhello") as address:
        t0 = time.monotonic()
        with pytest.raises(RuntimeError) as err:
            run_sweep(small_experiment(ks=(20.0,)), tmp_path / "s", scheduler=address,
                      progress=False)  # fmt: skip
        assert time.monotonic() - t0 < 5
    text = str(err.value)
    assert text.startswith(f"{address!r} does not speak Dask's protocol: its first bytes, ")
    assert "b'HTTP/1.0'" in text and "\n" not in text
    assert list(tmp_path.iterdir()) == []  # no empty store


@pytest.mark.slow
def test_a_port_that_sends_nothing_is_refused_within_the_stated_time(tmp_path, monkeypatch):
    # `python -m http.server` waits for a request: Dask's client waited 59 s, though
    # the message said 'within 5 s'
    monkeypatch.setattr(dd, "CONNECT_TIMEOUT_S", 1.0)
    with _server(None) as address:
        t0 = time.monotonic()
        with pytest.raises(RuntimeError) as err:
            run_sweep(small_experiment(ks=(20.0,)), tmp_path / "s", scheduler=address,
                      progress=False)  # fmt: skip
        assert time.monotonic() - t0 < 3
    assert str(err.value).startswith(
        f"{address!r} does not speak Dask's protocol: it accepted the connection but sent "
        "nothing within 1 s"
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_refused_scheduler_leaves_no_store_and_one_line_in_the_cli(
    tmp_path, monkeypatch, capsys
):
    from tacitarm.cli import main

    monkeypatch.setattr(dd, "CONNECT_TIMEOUT_S", 1.0)
    exp = tmp_path / "small.toml"
    exp.write_text('[run]\nduration_s = 2.0\n[sweep]\n"gains.k" = [10.0, 20.0]\n')
    out = tmp_path / "out"
    with _server(b"\xff" * 64) as garbage:
        assert main(["sweep", str(exp), "--out", str(out), "--scheduler", garbage]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"tacitarm: error: {garbage!r} does not speak Dask's protocol: its first "
                   "bytes, b'\\xff\\xff\\xff\\xff\\xff\\xff\\xff\\xff', are not the "
                   "length of a Dask message; is it the scheduler's port (8786 by default; "
                   "8787 is its HTTP dashboard)? (one started with TLS needs tls://)"]  # fmt: skip
    refused = f"tcp://{LOOPBACK}:{_free_port()}"
    assert main(["sweep", str(exp), "--out", str(out), "--scheduler", refused]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(
        f"tacitarm: error: cannot reach the Dask scheduler {refused!r} within 1 s"
    )
    assert not out.exists()  # the store is made only once the scheduler answered


# --- TLS files ---------------------------------------------------------------------------------
@needs_openssl
def test_tls_files_are_checked_and_named(pki, tmp_path):
    files = _files(pki)
    assert files.ca_file == str(pki.ca) and files.key_file == str(pki.key)
    sec = files.security()
    assert sec.require_encryption and sec.tls_client_cert == str(pki.cert)
    assert sec.tls_worker_cert is None  # the client role only, unless a LocalCluster
    assert files.security(local_cluster=True).tls_scheduler_key == str(pki.key)
    both = tmp_path / "both.pem"  # a key after its certificate: no key_file needed
    both.write_bytes(pki.cert.read_bytes() + pki.key.read_bytes())
    both.chmod(0o600)
    TLSFiles(pki.ca, both)
    with pytest.raises(ParameterError, match=r"cert_file \(--tls-cert\) .* give the key as key"):
        TLSFiles(pki.ca, pki.cert)
    with pytest.raises(ParameterError, match=r"ca_file \(--tls-ca-file\) '.*nope\.pem' does not"):
        TLSFiles(tmp_path / "nope.pem", pki.cert, pki.key)
    with pytest.raises(ParameterError, match=r"ca_file \(--tls-ca-file\) '.*' is not a file"):
        TLSFiles(tmp_path, pki.cert, pki.key)
    text = tmp_path / "ca.txt"
    text.write_text("not a certificate\n")
    with pytest.raises(
        ParameterError, match=r"ca_file \(--tls-ca-file\) '.*ca\.txt' is not a PEM"
    ):
        TLSFiles(text, pki.cert, pki.key)
    with pytest.raises(ParameterError, match=r"ca_file .*node\.key' holds no CA certificate"):
        TLSFiles(pki.key, pki.cert, pki.key)
    with pytest.raises(ParameterError, match=r"'.*node\.pem' and key_file .*rogue\.key' are not"):
        TLSFiles(pki.ca, pki.cert, pki.rogue[1])
    locked = tmp_path / "locked.key"
    _openssl("pkey", "-in", str(pki.key), "-out", str(locked), "-aes256", "-passout",
             "pass:secret", cwd=tmp_path)  # fmt: skip
    with pytest.raises(
        ParameterError, match=r"key_file \(--tls-key\) .*locked\.key' is encrypted"
    ):
        TLSFiles(pki.ca, pki.cert, locked)
    if os.geteuid() != 0:  # root reads everything
        unreadable = tmp_path / "unreadable.key"
        shutil.copy(pki.key, unreadable)
        unreadable.chmod(0)
        with pytest.raises(ParameterError, match=r"key_file .*unreadable\.key' cannot be read"):
            TLSFiles(pki.ca, pki.cert, unreadable)


# --- LocalCluster: 127.0.0.1 only, no dashboard ------------------------------------------------
def _listening(proc: psutil.Process) -> list[tuple[str, int]]:
    return [
        (c.laddr.ip, c.laddr.port)
        for c in proc.net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    ]


def _http_status(port: int, path: str) -> int:
    try:
        with urllib.request.urlopen(f"http://{LOOPBACK}:{port}{path}", timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


@pytest.mark.slow
@pytest.mark.parametrize("tls", [False, True], ids=["tcp", "tls"])
def test_local_cluster_listens_on_loopback_only_without_dashboard(tls, request):
    security = None
    if tls:
        if OPENSSL is None:
            pytest.skip("the test certificates are made with the openssl command (not installed)")
        security = _files(request.getfixturevalue("pki")).security(local_cluster=True)
    scheme = "tls" if tls else "tcp"
    cluster = dd._local_cluster(distributed, 1, security)
    try:
        assert cluster.scheduler_address.startswith(f"{scheme}://127.0.0.1:")
        assert list(cluster.scheduler.workers) and all(
            w.startswith(f"{scheme}://127.0.0.1:") for w in cluster.scheduler.workers
        )
        me = psutil.Process()
        procs = [me, *me.children(recursive=True)]
        listening = [a for p in procs for a in _listening(p)]
        assert listening and all(ip == LOOPBACK for ip, _ in listening), listening
        with distributed.Client(cluster, set_as_default=False) as client:
            http = [cluster.scheduler.http_server.port]
            http += client.run(lambda dask_worker: dask_worker.http_server.port).values()
        for port in http:  # no dashboard, and no info, JSON, metrics or proxy either
            for path in ("/status", "/info/main/workers.html", "/json/identity.json", "/metrics",
                         "/health", "/proxy/22/127.0.0.1/"):  # fmt: skip
                assert _http_status(port, path) == 404, (port, path)
    finally:
        cluster.close()


@needs_openssl
@pytest.mark.slow
def test_tls_local_cluster_sweep_matches_local(tls_cluster, pki, tmp_path):
    summary = run_sweep(
        small_experiment(ks=(10.0, 20.0)),
        tmp_path / "s",
        workers=2,
        security=_files(pki),
        chunk_size=3,
        progress=False,
    )
    assert summary.where == "LocalCluster(2)"
    assert_same_store(tls_cluster.local, tmp_path / "s")


def test_security_object_is_passed_through():
    sec = Security(require_encryption=False)
    assert cluster_security(None, sec, workers=2) == (None, sec)
    assert cluster_security("127.0.0.1:8786") == ("tcp://127.0.0.1:8786", None)
