"""Results as text, JSON and CSV: the one place where an experiment's data becomes a file.

An experiment returns data: its rows (``Report.records``)
and its whole document (``Report.document``). This
module writes them:

- :func:`to_text`: the fixed-width layout of the result's class (Table 1 in the
  paper's layout, the sensitivity study's indices, ...), looked up in one table
  of layouts (:data:`LAYOUTS`);
- :func:`to_json`: the document as strict JSON (NaN as ``null``);
- :func:`to_csv`: the records, one line each;
- :func:`claims_summary` and :func:`claims_to_json`: the verdicts of the paper's claims.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from typing import Any

from tacitarm._report import Report, clean
from tacitarm._validation import ParameterError
from tacitarm.experiments.cerebellar import CerebellarResult
from tacitarm.experiments.claims import VERDICTS, Claim
from tacitarm.experiments.contrasts import Contrasts
from tacitarm.experiments.engines import EnginesResult
from tacitarm.experiments.forcefield import ForceFieldResult
from tacitarm.experiments.modelfree import ModelFreeReport
from tacitarm.experiments.sensitivity import SensitivityResult
from tacitarm.experiments.sensorimotor import SensorimotorResult
from tacitarm.experiments.table1 import Table1
from tacitarm.experiments.table2 import Table2
from tacitarm.reporting._format import csv_text, json_text
from tacitarm.reporting._paper_text import (
    cerebellar_text,
    contrasts_text,
    engines_text,
    table1_text,
    table2_text,
)
from tacitarm.reporting._study_text import (
    forcefield_text,
    modelfree_text,
    sensitivity_text,
    sensorimotor_text,
)

__all__ = ["LAYOUTS", "claims_summary", "claims_to_json", "to_csv", "to_json", "to_text"]

#: The text layout of each result class.
LAYOUTS: dict[type, Callable[[Any], str]] = {
    Table1: table1_text,
    Table2: table2_text,
    EnginesResult: engines_text,
    Contrasts: contrasts_text,
    CerebellarResult: cerebellar_text,
    SensitivityResult: sensitivity_text,
    SensorimotorResult: sensorimotor_text,
    ForceFieldResult: forcefield_text,
    ModelFreeReport: modelfree_text,
}


def to_text(result: Report) -> str:
    """The result in its class's fixed-width text layout.

    Parameters
    ----------
    result : Report
        What an experiment returned (:class:`~tacitarm.experiments.table1.Table1`,
        :class:`~tacitarm.experiments.sensitivity.SensitivityResult`, ...).

    Raises
    ------
    tacitarm.ParameterError
        If the result's class has no layout (the classes that have one are named).
    """
    for cls in type(result).__mro__:
        layout = LAYOUTS.get(cls)
        if layout is not None:
            return layout(result)
    known = ", ".join(sorted(c.__name__ for c in LAYOUTS))
    raise ParameterError(
        f"result = {type(result).__name__} has no text layout; layouts exist for {known}"
    )


def to_json(result: Report) -> str:
    """The result's document (``Report.document``) as strict JSON."""
    return json_text(result.document())


def to_csv(result: Report) -> str:
    """The result's records (``Report.records``) as CSV, one line each."""
    return csv_text(result.records())


def claims_summary(claims: Iterable[Claim], *, name_failing: bool = True) -> str:
    """One line: "N of M claims reproduced, K marginal, J not reproduced".

    Parameters
    ----------
    claims : iterable of Claim
        Checked claims (:func:`tacitarm.experiments.claims.check_claims`).
    name_failing : bool
        Whether the claims not reproduced follow, after a colon.
    """
    claims = list(claims)
    n = {v: [c for c in claims if c.verdict == v] for v in VERDICTS}
    line = (
        f"{len(n['reproduced'])} of {len(claims)} claims reproduced, {len(n['marginal'])} "
        f"marginal, {len(n['not reproduced'])} not reproduced"
    )
    if name_failing and n["not reproduced"]:
        line += ": " + "; ".join(c.text for c in n["not reproduced"])
    return line


def claims_to_json(claims: Iterable[Claim]) -> str:
    """``claims.json``: a list of objects with id, claim, paper, ours, verdict and rule.

    Strict JSON (a NaN figure becomes ``null``), non-ASCII characters as they are.
    """
    doc = clean([c.to_dict() for c in claims])
    return json.dumps(doc, indent=1, ensure_ascii=False, allow_nan=False) + "\n"
