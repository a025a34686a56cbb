"""One base for what an experiment returns: its data as records and a document.

An experiment's result class computes and holds data; :class:`Report` gives it
two views of that data, :meth:`Report.records` (one plain dict per row) and
:meth:`Report.document` (everything a JSON file should hold). Turning them into
text, JSON, CSV and HTML is the work of :mod:`tacitarm.reporting`, one floor up;
:func:`clean` (numbers as plain Python, non-finite as ``None``) is the one rule
for what a document may hold.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["Report", "clean"]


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


class Report:
    """The base of experiment results: their rows (:meth:`records`) and their document."""

    def records(self) -> list[dict[str, Any]]:
        """One plain dict per row of the result (what :func:`tacitarm.reporting.to_csv` writes)."""
        rows = getattr(self, "rows", None)
        if rows is None:
            raise NotImplementedError(f"{type(self).__name__} has no records")
        return [dict(r) for r in rows]

    def document(self) -> Any:
        """What :func:`tacitarm.reporting.to_json` writes (default: :meth:`records`)."""
        return self.records()
