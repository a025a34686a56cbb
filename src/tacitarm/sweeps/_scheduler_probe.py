"""Is a Dask scheduler there? One short look before a ``Client`` (or a store) exists.

Dask's client, pointed at a port where something else listens, waits as
long as that peer keeps the connection open (an HTTP server waiting for a
request: about a minute) or reads the peer's first bytes as the length of a
message and tries to allocate it (``HTTP/1.0`` is 3.4e18 bytes: a
``MemoryError``). :func:`probe_scheduler` instead opens one connection of
its own, with a deadline: a Dask scheduler sends its handshake as soon as a
connection opens (TLS first, for ``tls://``), a message of a few hundred
bytes that starts with its 8-byte length. Anything else (nothing within the
time, a closed connection, bytes that are no such message) is refused in one
line naming the address. The probe reads only that length and the frame
header after it; nothing is unpickled.
"""

from __future__ import annotations

import socket
import ssl
import struct
import time
from typing import Any

from tacitarm.sweeps._cluster_security import check_scheduler

__all__ = ["MAX_HANDSHAKE_BYTES", "probe_scheduler"]

#: The largest first message accepted from a scheduler [bytes]: its handshake is some
#: 200 bytes (its Python version, pickle protocol and compression).
MAX_HANDSHAKE_BYTES = 1 << 20
_LENGTH = struct.Struct("Q")  # Dask's frame lengths: unsigned 64-bit, native order


class _NotDask(Exception):
    """The peer answered, but not as a Dask scheduler does."""


def _hint(scheme: str) -> str:
    if scheme == "tls":
        return (
            "is a TLS scheduler listening there, signed by this CA, and does it accept this "
            "certificate?"
        )
    return "is a scheduler listening there? (one started with TLS needs tls://)"


def _left(deadline: float) -> float:
    left = deadline - time.monotonic()
    if left <= 0:
        raise TimeoutError("timed out")
    return left


def _open(host: str, port: int, deadline: float) -> socket.socket:
    """A TCP connection, retried until ``deadline`` (a scheduler may still be starting)."""
    wait = 0.01
    while True:
        try:
            return socket.create_connection((host, port), timeout=_left(deadline))
        except (ConnectionRefusedError, ConnectionResetError):
            if deadline - time.monotonic() <= wait:
                raise
            time.sleep(wait)
            wait = min(2 * wait, 0.5)


def _read(sock: socket.socket, n: int, deadline: float) -> bytes:
    """Exactly ``n`` bytes, or what came before the peer closed the connection."""
    data = b""
    while len(data) < n:
        sock.settimeout(_left(deadline))
        part = sock.recv(n - len(data))
        if not part:
            break
        data += part
    return data


def _handshake(sock: socket.socket, deadline: float, timeout: float) -> None:
    """Read the scheduler's first message: its length, then its frame header."""
    try:
        head = _read(sock, _LENGTH.size, deadline)
    except TimeoutError:
        raise _NotDask(
            f"it accepted the connection but sent nothing within {timeout:g} s (a Dask "
            "scheduler sends its handshake at once)"
        ) from None
    if len(head) < _LENGTH.size:
        raise _NotDask(
            "it closed the connection without a Dask handshake"
            + (f" (it sent {head!r})" if head else "")
        )
    (nbytes,) = _LENGTH.unpack(head)
    if not 2 * _LENGTH.size <= nbytes <= MAX_HANDSHAKE_BYTES:
        raise _NotDask(f"its first bytes, {head!r}, are not the length of a Dask message")
    try:
        body = _read(sock, nbytes, deadline)
    except TimeoutError:
        raise _NotDask(f"its first message was not whole within {timeout:g} s") from None
    if len(body) < nbytes:
        raise _NotDask("it closed the connection in the middle of its first message")
    (frames,) = _LENGTH.unpack_from(body)
    header = _LENGTH.size * (1 + frames)
    lengths = struct.unpack_from(f"{frames}Q", body, _LENGTH.size) if header <= nbytes else ()
    if not 1 <= frames <= 64 or header > nbytes or header + sum(lengths) > nbytes:
        raise _NotDask(f"its first message ({nbytes} bytes) is not Dask's frames")


def _unreachable(address: str, timeout: float, scheme: str, exc: BaseException) -> RuntimeError:
    """The one line for a scheduler not reached in time (refused, no route, TLS failed)."""
    reason = " ".join(str(exc).split()) or type(exc).__name__
    return RuntimeError(
        f"cannot reach the Dask scheduler {address!r} within {timeout:g} s ({reason}): "
        f"{_hint(scheme)}"
    )


def probe_scheduler(address: str, security: Any, timeout: float) -> None:
    """Raise :class:`RuntimeError` unless a Dask scheduler answers at ``address`` in time.

    Parameters
    ----------
    address : str
        ``"tcp://HOST:PORT"`` or ``"tls://HOST:PORT"``, checked
        (:func:`tacitarm.sweeps._cluster_security.cluster_security`).
    security : distributed.security.Security or None
        The client's credentials (for ``tls://``).
    timeout : float
        Seconds for all of it: connecting (a refused port is retried until
        then), the TLS handshake, and the scheduler's first message.

    Raises
    ------
    RuntimeError
        One line naming the address: not reached in time (refused, no
        route, a failed TLS handshake), or reached but not a Dask scheduler
        (it sends nothing, closes, or sends bytes that are no Dask message).
    """
    scheme, host, port = check_scheduler(address)
    host = host[1:-1] if host.startswith("[") else host
    deadline = time.monotonic() + timeout
    try:
        sock = _open(host, port, deadline)
    except (OSError, TimeoutError) as exc:
        raise _unreachable(address, timeout, scheme, exc) from None
    try:
        if scheme == "tls":
            args = security.get_connection_args("client") if security is not None else {}
            ctx = args.get("ssl_context")
            if ctx is None:  # pragma: no cover - cluster_security gives credentials
                ctx = ssl.create_default_context()
            sock.settimeout(_left(deadline))
            sock = ctx.wrap_socket(sock, server_hostname=host if ctx.check_hostname else None)
        _handshake(sock, deadline, timeout)
    except _NotDask as exc:
        if scheme == "tls":  # after a TLS handshake: most often a refused certificate
            raise RuntimeError(
                f"cannot reach the Dask scheduler {address!r}: {exc}: {_hint(scheme)}"
            ) from None
        raise RuntimeError(
            f"{address!r} does not speak Dask's protocol: {exc}; is it the scheduler's port "
            "(8786 by default; 8787 is its HTTP dashboard)? (one started with TLS needs "
            "tls://)"
        ) from None
    except (OSError, TimeoutError) as exc:  # ssl.SSLError is an OSError
        raise _unreachable(address, timeout, scheme, exc) from None
    finally:
        sock.close()
