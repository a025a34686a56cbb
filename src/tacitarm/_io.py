"""Atomic file output: a file appears under its final name only when complete.

Every file tacitarm writes (results, tables, figures, reports, animations,
sweep chunks) goes through :func:`atomic_path` or :func:`write_text`/
:func:`write_bytes`: the data is written to a temporary name in the same
folder, closed, and renamed over the final name with :func:`os.replace`,
which is atomic on POSIX and Windows. An exception, a Ctrl-C or a SIGKILL
during the write leaves at most a hidden temporary file (``.NAME.tmp-XXXX``),
never a truncated file under ``NAME``: the data a killed process wrote is in
the operating system's cache, and the rename happens only after it.
``durable=True`` also forces the data to the disk (``fsync``) before the
rename, which protects against a crash of the operating system or a power
cut too, at about 10 ms per file here; the sweep store's many chunk files do
without it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "write_bytes", "write_text"]

_TMP_MARK = ".tmp-"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, durable: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` on success.

    The temporary name keeps the final suffix (``.NAME.tmp-XXXX.png``), so
    libraries that choose a format from the suffix (matplotlib, imageio) pick
    the right one. On any exception, including :class:`KeyboardInterrupt`,
    the temporary file is removed and the final name is left untouched.

    Parameters
    ----------
    path : str or path-like
        The final file name. Its folder must exist.
    durable : bool
        ``fsync`` the data before the rename (see the module docstring).

    Yields
    ------
    pathlib.Path
        Where to write.
    """
    final = Path(path)
    folder = final.parent if str(final.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{final.stem}{_TMP_MARK}", suffix=final.suffix, dir=folder
    )
    os.close(fd)
    tmp = Path(tmp_name)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(
                f"nothing was written to the temporary file for {str(final)!r}"
            )
        if durable:
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    final = Path(path)
    with atomic_path(final) as tmp:
        tmp.write_bytes(data)
    return final


def write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    return write_bytes(path, text.encode(encoding))
