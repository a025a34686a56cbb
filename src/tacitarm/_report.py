"""One base for what an experiment returns: its JSON and CSV, written one way.

An experiment's result class computes and holds data; :class:`Report` turns
it into text files: :meth:`Report.to_json` writes :meth:`Report.document`
(NaN and infinities as ``null``, numpy values as plain numbers, so the file
is strict JSON) and :meth:`Report.to_csv` writes :meth:`Report.records`, one
line per record. The human-readable ``to_text`` layout stays with each class.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["Report", "clean", "csv_text", "json_text"]


def clean(x: Any) -> Any:
    """``x`` with every non-finite float as ``None`` and numpy values as Python ones."""
    if isinstance(x, Mapping):
        return {k: clean(e) for k, e in x.items()}
    if isinstance(x, list | tuple):
        return [clean(e) for e in x]
    if isinstance(x, np.ndarray):
        return clean(x.tolist())
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(float(x)) else None
    return x


def json_text(doc: Any) -> str:
    """``doc`` as strict JSON (see :func:`clean`), indented by one space."""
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


class Report:
    """The base of experiment results: JSON from :meth:`document`, CSV from :meth:`records`."""

    def records(self) -> list[dict[str, Any]]:
        """One plain dict per row of the result (what :meth:`to_csv` writes)."""
        rows = getattr(self, "rows", None)
        if rows is None:
            raise NotImplementedError(f"{type(self).__name__} has no records")
        return [dict(r) for r in rows]

    def document(self) -> Any:
        """What :meth:`to_json` writes (default: :meth:`records`)."""
        return self.records()

    def to_json(self) -> str:
        """:meth:`document` as strict JSON (NaN becomes null)."""
        return json_text(self.document())

    def to_csv(self) -> str:
        """:meth:`records` as CSV, one line per record."""
        return csv_text(self.records())
