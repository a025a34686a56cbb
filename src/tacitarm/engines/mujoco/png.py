"""A minimal PNG writer (zlib from the standard library), for rendered frames."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from tacitarm import _validation as v


def write_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB ``uint8`` image of shape ``(height, width, 3)`` to ``path``."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise v.ParameterError(
            f"image must be uint8 of shape (height, width, 3), got {img.dtype} {img.shape}"
        )
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[row].tobytes() for row in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        body = tag + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    path = Path(path)
    path.write_bytes(png)
    return path
