"""An experiment file's text: read without following what is not a file, parsed, bounded.

Part of :mod:`tacitarm.spec.experiment` (which re-exports its public names):
the file (or text, or mapping) that :func:`~tacitarm.spec.load_experiment`
reads, its top-level keys and nesting depth checked, its ``[plugins]``
modules imported, and the document an experiment keeps of it.
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tacitarm._registry import load_plugins
from tacitarm._validation import ParameterError
from tacitarm._validation import quote_key as _quote
from tacitarm._validation import table_at as _table
from tacitarm._validation import unknown_keys as _unknown
from tacitarm.spec.run import _dump

# --- loading ---------------------------------------------------------------------------------
_TOP_KEYS = ("name", "description", "plugins", "run", "sweep")
#: How deeply tables and lists may nest in an experiment file (its deepest keys, a custom
#: arm's segments or a matrix field's rows, are four levels down).
MAX_DEPTH = 16


def _load_file_plugins(data: Mapping[str, Any]) -> tuple[str, ...]:
    """Import the modules of an experiment file's ``[plugins]`` table."""
    if "plugins" not in data:
        return ()
    table = _table("plugins", data["plugins"])
    _unknown("plugins", table, ("modules",))
    return load_plugins(table.get("modules", []), "plugins.modules")


_NOT_FILES = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a fifo (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


def _not_a_file(mode: int) -> str | None:
    """What a file of ``mode`` is, if it is not a regular file."""
    for test, what in _NOT_FILES:
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


def _read_file(path: Path) -> str:
    """The text of the experiment file ``path``: a regular UTF-8 file (a BOM is dropped).

    It is opened without blocking and checked before it is read, so that a
    fifo or a device is named, never waited on.
    """
    name = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise ParameterError(f"experiment file {name!r} does not exist") from None
    except IsADirectoryError:
        raise ParameterError(f"experiment file {name!r} is a folder, not a file") from None
    except OSError as exc:
        raise ParameterError(
            f"experiment file {name!r} cannot be opened: {exc.strerror or exc}"
        ) from None
    try:
        what = _not_a_file(os.fstat(fd).st_mode)
    except OSError:
        what = "not readable"
    if what is not None:
        os.close(fd)
        raise ParameterError(
            f"experiment file {name!r} is {what}, not a file; give the path of a .toml file"
        )
    with os.fdopen(fd, "rb") as fh:
        data = fh.read()
    try:
        return data.decode("utf-8-sig")  # a UTF-8 byte-order mark (some editors write one) dropped
    except UnicodeDecodeError as exc:
        raise ParameterError(f"experiment file {name!r} is not UTF-8 text: {exc}") from None


def _read(source: Any) -> tuple[dict[str, Any], str | None]:
    if isinstance(source, Mapping):
        return dict(source), None
    if isinstance(source, os.PathLike) or (
        isinstance(source, str) and "\n" not in source and source.strip().endswith(".toml")
    ):
        path = Path(source)
        return _parse_toml(_read_file(path), str(path)), str(path)
    if isinstance(source, str):
        return _parse_toml(source, "experiment text"), None
    raise ParameterError(
        f"an experiment is a TOML file's path, its text or a mapping, got {type(source).__name__}"
    )


def _parse_toml(text: str, what: str) -> dict[str, Any]:
    text = text.removeprefix("\ufeff")  # a byte-order mark
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{what} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(
            f"{what} nests tables or lists too deeply to be read (an experiment file needs at "
            f"most {MAX_DEPTH} levels)"
        ) from None


def _check_depth(data: Mapping[str, Any], what: str) -> None:
    """Refuse tables or lists nested more than :data:`MAX_DEPTH` levels (without recursion)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        node, where, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ParameterError(
                f"{what}: {where} nests tables or lists more than {MAX_DEPTH} levels deep; an "
                "experiment file needs at most four"
            )
        if isinstance(node, Mapping):
            items = [(f"{where}.{_quote(str(k))}" if where else _quote(str(k)), x)
                     for k, x in node.items()]  # fmt: skip
        elif isinstance(node, (list, tuple)):
            items = [(f"{where}[{i}]", x) for i, x in enumerate(node)]
        else:
            continue
        stack.extend((x, w, depth + 1) for w, x in items if isinstance(x, (Mapping, list, tuple)))


def _document(
    name: str, description: str, raw: Any, sweep: Any, plugins: tuple[str, ...] = ()
) -> dict[str, Any]:
    doc: dict[str, Any] = {"name": name, "description": description}
    if plugins:
        doc["plugins"] = {"modules": list(plugins)}
    doc["run"] = raw
    if sweep is not None:
        doc["sweep"] = sweep
    return json.loads(_dump(doc))
