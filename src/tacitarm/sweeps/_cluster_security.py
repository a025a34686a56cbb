"""The checks of a Dask sweep's address and TLS files, made before any connection.

Part of :mod:`tacitarm.sweeps.distributed` (which re-exports its public names
and describes the trust model): :func:`check_scheduler` reads a scheduler's
address, :class:`TLSFiles` holds the PEM files of mutual TLS, checked when
made, and :func:`cluster_security` checks both together.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import re
import ssl
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tacitarm._validation import ParameterError

if TYPE_CHECKING:
    from distributed.security import Security

log = logging.getLogger("tacitarm.sweeps.distributed")

#: The schemes a scheduler address may have; ``"HOST:PORT"`` means ``tcp://``.
SCHEMES = ("tcp", "tls")

#: What each :class:`TLSFiles` field is called in messages: the field and the option of
#: ``dask scheduler`` / ``dask worker`` (and ``tacitarm sweep``) that gives it.
TLS_OPTIONS = {
    "ca_file": "ca_file (--tls-ca-file)",
    "cert_file": "cert_file (--tls-cert)",
    "key_file": "key_file (--tls-key)",
}

_ADDRESS = re.compile(
    r"(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?"
    r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_](?:[A-Za-z0-9_.-]*[A-Za-z0-9_])?)"
    r":(?P<port>[0-9]{1,5})"
)
_EXPECTED = "give tcp://HOST:PORT, or tls://HOST:PORT for a cluster secured with TLS"


def check_scheduler(scheduler: str) -> tuple[str, str, int]:
    """Check a scheduler address without connecting; return ``(scheme, host, port)``.

    Parameters
    ----------
    scheduler : str
        ``"tcp://HOST:PORT"``, ``"tls://HOST:PORT"`` or ``"HOST:PORT"`` (which is
        ``tcp://``); an IPv6 host in brackets, ``"tcp://[::1]:8786"``.

    Returns
    -------
    scheme : str
        ``"tcp"`` or ``"tls"``.
    host : str
        As given (brackets kept for IPv6).
    port : int
        1 to 65535.

    Raises
    ------
    ParameterError
        Another scheme (``http://``, ``ws://``, ``inproc://``, ...), no port, or
        anything that is not an address; the message names the value.
    """
    if not isinstance(scheduler, str):
        raise ParameterError(f"scheduler must be an address string, got {scheduler!r}")
    text = scheduler.strip()
    scheme = text.split("://", 1)[0].lower() if "://" in text else "tcp"
    if scheme not in SCHEMES:
        raise ParameterError(
            f"scheduler {scheduler!r} has the scheme {scheme + '://'!r}, which a Dask "
            f"scheduler does not serve to tacitarm: {_EXPECTED}"
        )
    m = _ADDRESS.fullmatch(text)
    port = int(m["port"]) if m else 0
    if m is None or not 1 <= port <= 65535:
        raise ParameterError(
            f"scheduler {scheduler!r} is not a Dask scheduler address: {_EXPECTED}"
        )
    return scheme, m["host"], port


def _check_pem_file(what: str, path: str | os.PathLike[str]) -> Path:
    """``path`` as a :class:`~pathlib.Path`, if it is a readable PEM file; ``what`` names it."""
    try:
        p = Path(os.fspath(path)).expanduser()
    except TypeError:
        raise ParameterError(f"TLS {what} must be a path, got {path!r}") from None
    if not p.exists():
        raise ParameterError(f"TLS {what} {str(p)!r} does not exist")
    if not p.is_file():
        raise ParameterError(f"TLS {what} {str(p)!r} is not a file")
    try:
        with p.open("rb") as f:
            head = f.read(1 << 20)
    except OSError as exc:
        raise ParameterError(f"TLS {what} {str(p)!r} cannot be read: {exc.strerror}") from None
    if b"-----BEGIN " not in head:
        raise ParameterError(f"TLS {what} {str(p)!r} is not a PEM file (no '-----BEGIN')")
    return p


def _no_password() -> bytes:
    raise ParameterError("encrypted")


def _check_tls(what: Mapping[str, str], ca: Any, cert: Any, key: Any) -> None:
    """Load CA, certificate and key as Dask will, so a wrong file fails now, named."""
    paths = {}
    for field, value in (("ca_file", ca), ("cert_file", cert), ("key_file", key)):
        if value is None or (isinstance(value, str) and "\n" in value):  # in memory
            continue
        paths[field] = _check_pem_file(what[field], value)
    try:
        if "ca_file" in paths:
            ctx = ssl.create_default_context(cafile=str(paths["ca_file"]))
        else:
            ctx = ssl.create_default_context(cadata=ca)
    except ssl.SSLError as exc:
        raise ParameterError(
            f"TLS {what['ca_file']} {str(paths.get('ca_file', '<in memory>'))!r} holds no "
            f"CA certificate: {exc.reason or exc}"
        ) from None
    if "cert_file" not in paths or (key is not None and "key_file" not in paths):
        return  # in memory: Dask writes it to a file and loads it itself
    key_path = paths.get("key_file")
    try:
        ctx.load_cert_chain(str(paths["cert_file"]), key_path and str(key_path), _no_password)
    except ParameterError:
        raise ParameterError(
            f"TLS {what['key_file']} {str(key_path or paths['cert_file'])!r} is encrypted "
            "with a password, which Dask cannot ask for: give a key without one "
            "(openssl pkey -in KEY -out KEY.plain), readable only by you"
        ) from None
    except ssl.SSLError as exc:
        if key_path is None:
            raise ParameterError(
                f"TLS {what['cert_file']} {str(paths['cert_file'])!r} is not a certificate "
                f"followed by its key ({exc.reason or exc}): give the key as {what['key_file']}"
            ) from None
        raise ParameterError(
            f"TLS {what['cert_file']} {str(paths['cert_file'])!r} and {what['key_file']} "
            f"{str(key_path or paths['cert_file'])!r} are not a certificate and its key: "
            f"{exc.reason or exc}"
        ) from None
    mode = (key_path or paths["cert_file"]).stat().st_mode
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        log.warning(
            "TLS key %s can be read by other users (mode %o): chmod 600 it",
            key_path or paths["cert_file"],
            stat.S_IMODE(mode),
        )


@dataclasses.dataclass(frozen=True)
class TLSFiles:
    """The PEM files for mutual TLS with a Dask cluster (``tls://``).

    Checked when made: each file exists, is readable and is PEM; the CA loads,
    and the certificate and key belong together (a key with a password is
    refused, since Dask cannot ask for it). Messages name the field, the
    matching ``dask scheduler``/``dask worker`` option and the path.

    Parameters
    ----------
    ca_file : str or path-like
        The certificate of the cluster's certificate authority (CA): a peer
        (scheduler, worker) must present a certificate signed by it.
    cert_file : str or path-like
        This side's certificate, signed by that CA, presented to the scheduler
        and the workers (mutual TLS).
    key_file : str or path-like, optional
        The private key of ``cert_file``, without a password (default: the key
        is in ``cert_file``, after the certificate).
    """

    ca_file: str | os.PathLike[str]
    cert_file: str | os.PathLike[str]
    key_file: str | os.PathLike[str] | None = None

    def __post_init__(self) -> None:
        _check_tls(TLS_OPTIONS, self.ca_file, self.cert_file, self.key_file)
        for field in ("ca_file", "cert_file", "key_file"):
            value = getattr(self, field)
            if value is not None:
                object.__setattr__(self, field, str(Path(os.fspath(value)).expanduser()))

    def security(self, *, local_cluster: bool = False) -> Security:
        """A ``distributed.security.Security`` that requires TLS and presents ``cert_file``.

        Parameters
        ----------
        local_cluster : bool
            Also give the certificate to the scheduler and workers roles (for a
            ``LocalCluster`` this process starts); otherwise the client role only.

        Returns
        -------
        distributed.security.Security
        """
        from distributed.security import Security

        roles = ("client", "scheduler", "worker") if local_cluster else ("client",)
        kwargs: dict[str, Any] = {"tls_ca_file": self.ca_file}
        for role in roles:
            kwargs[f"tls_{role}_cert"] = self.cert_file
            kwargs[f"tls_{role}_key"] = self.key_file
        return Security(require_encryption=True, **kwargs)


_CONFIG = {
    "ca_file": "distributed.comm.tls.ca-file",
    "cert_file": "distributed.comm.tls.client.cert",
    "key_file": "distributed.comm.tls.client.key",
}

_SECURITY_FIELDS = {
    "ca_file": "Security.tls_ca_file",
    "cert_file": "Security.tls_client_cert",
    "key_file": "Security.tls_client_key",
}


def cluster_security(
    scheduler: str | None, security: Any = None, *, workers: int | None = None
) -> tuple[str | None, Security | None]:
    """Check the address and the TLS settings of a Dask sweep, before any connection.

    Parameters
    ----------
    scheduler : str or None
        The scheduler's address (:func:`check_scheduler`), or ``None`` for a
        ``LocalCluster`` (``workers``).
    security : TLSFiles or distributed.security.Security, optional
        The client's TLS credentials. ``None``: for ``tls://``, what Dask's
        configuration gives (``distributed.comm.tls.*``, read by
        ``Security()``); for ``tcp://`` and a ``LocalCluster``, none.
    workers : int, optional
        Given for a ``LocalCluster``: ``security`` then also serves its
        scheduler and workers, which run on ``tls://``.

    Returns
    -------
    address : str or None
        The scheduler's address with its scheme (``"HOST:PORT"`` becomes
        ``"tcp://HOST:PORT"``); ``None`` for a ``LocalCluster``.
    security : distributed.security.Security or None
        What the client (and a ``LocalCluster``) is to use; ``None``: Dask's
        default.

    Raises
    ------
    ParameterError
        A bad address; ``tls://`` without a CA, certificate and key (given or
        configured); credentials with a ``tcp://`` address; a file that is
        missing, unreadable or not what it should be (named).
    """
    sec: Security | None
    if isinstance(security, TLSFiles):
        sec = security.security(local_cluster=workers is not None)
    elif security is None:
        sec = None
    else:
        from distributed.security import Security

        if not isinstance(security, Security):
            raise ParameterError(
                "security must be a tacitarm.sweeps.distributed.TLSFiles or a "
                f"distributed.security.Security, got {type(security).__name__}"
            )
        sec = security
    if scheduler is None:
        return None, sec
    scheme, host, port = check_scheduler(scheduler)
    address = f"{scheme}://{host}:{port}"
    if scheme == "tcp":
        if sec is not None and sec.require_encryption:
            raise ParameterError(
                f"scheduler {scheduler!r} is unencrypted (tcp://) but security asks for "
                f"TLS: give tls://{host}:{port} for a scheduler started with TLS"
            )
        return address, sec
    what = _CONFIG if security is None else _SECURITY_FIELDS
    if sec is None:
        from distributed.security import Security

        sec = Security()  # what Dask's configuration (distributed.comm.tls.*) gives
    if not (sec.tls_ca_file and sec.tls_client_cert):
        raise ParameterError(
            f"scheduler {scheduler!r} needs TLS credentials: pass the cluster's CA "
            "certificate, this client's certificate and its key (security=TLSFiles(ca_file, "
            "cert_file, key_file); tacitarm sweep --tls-ca-file, --tls-cert, --tls-key), or "
            "set Dask's distributed.comm.tls.ca-file, distributed.comm.tls.client.cert and "
            "distributed.comm.tls.client.key"
        )
    if not isinstance(security, TLSFiles):
        _check_tls(what, sec.tls_ca_file, sec.tls_client_cert, sec.tls_client_key)
    return address, sec
