"""How every report writes a number, a JSON document and a CSV table.

One place for the conventions the text layouts, the JSON and the CSV files
share: a value that is missing (``None``) or not finite is written as a
marker, never as a number; JSON is strict (NaN and infinities as ``null``,
numpy values as plain numbers, see ``clean``); CSV has
a header of the first row's keys and ``None`` as an empty field.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

from tacitarm._report import clean

__all__ = ["cell", "csv_text", "json_text"]


def cell(x: Any, spec: str = "", missing: str = "nan") -> str:
    """``x`` formatted with ``spec``; ``missing`` when ``x`` is ``None`` or a non-finite float.

    Parameters
    ----------
    x : float, int or None
        The value, in the unit of its column.
    spec : str
        A format specification (``".3f"``, ``"7.1f"``, ``""`` for ``str``).
    missing : str
        What a missing or non-finite value is written as (unpadded).
    """
    if x is None:
        return missing
    try:
        finite = math.isfinite(x)
    except TypeError:  # not a number: written as it is
        finite = True
    return format(x, spec) if finite else missing


def json_text(doc: Any) -> str:
    """``doc`` as strict JSON (see ``clean``), indented by one space."""
    return json.dumps(clean(doc), indent=1, allow_nan=False)


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """CSV with a header of the first row's keys, one line per row; ``None`` as empty."""
    if not rows:
        return ""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return buf.getvalue()
