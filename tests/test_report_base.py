"""Experiments return data; one reporting module writes it as text, JSON and CSV."""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import numpy as np
import pytest

import tacitarm
from tacitarm import ParameterError
from tacitarm._report import Report, clean
from tacitarm.experiments import (
    cerebellar,
    contrasts,
    engines,
    forcefield,
    modelfree,
    sensitivity,
    sensorimotor,
    table1,
    table2,
)
from tacitarm.reporting import LAYOUTS, to_text
from tacitarm.reporting._format import cell, csv_text, json_text

RESULTS = [
    table1.Table1,
    table2.Table2,
    engines.EnginesResult,
    sensorimotor.SensorimotorResult,
    forcefield.ForceFieldResult,
    cerebellar.CerebellarResult,
    contrasts.Contrasts,
    sensitivity.SensitivityResult,
    modelfree.ModelFreeReport,
]


@pytest.mark.parametrize("cls", RESULTS)
def test_every_result_is_data_with_one_text_layout(cls):
    assert issubclass(cls, Report)
    assert cls in LAYOUTS
    for name in ("to_text", "to_json", "to_csv", "to_html"):
        assert not hasattr(cls, name), f"{cls.__name__}.{name}: writing belongs to reporting"


def test_no_experiment_module_writes_json_or_formats_a_table():
    """No module of tacitarm.experiments writes a JSON document or defines to_text / to_json."""
    root = Path(tacitarm.__file__).parent / "experiments"
    bad = []
    for f in sorted(root.glob("*.py")):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and node.name in ("to_text", "to_json", "to_csv"):
                bad.append(f"{f.name}:{node.lineno} defines {node.name}")
            if (  # a canonical digest (no indent) is data; an indented document is a report
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == "dumps"
                and getattr(node.func.value, "id", "") == "json"
                and any(k.arg == "indent" for k in node.keywords)
            ):
                bad.append(f"{f.name}:{node.lineno} writes an indented JSON document")
    assert not bad, bad


def test_a_result_without_a_layout_is_refused_by_name():
    class Mine(Report):
        rows = ()

    with pytest.raises(ParameterError, match=r"result = Mine has no text layout; .*Table1"):
        to_text(Mine())


def test_cell_writes_missing_and_non_finite_values_as_the_marker():
    assert cell(1.23456, ".2f") == "1.23"
    assert cell(None, ".2f") == "nan" and cell(math.nan, "7.1f", "-") == "-"
    assert cell(math.inf, ".2f") == "nan" and cell(np.float64(-np.inf), ".1f", "-") == "-"
    assert cell(3, "", "-") == "3" and cell("ok", ">4") == "  ok"


def test_clean_makes_strict_json():
    doc = {
        "a": math.nan,
        "b": [np.float64(1.5), np.int64(2), np.inf],
        "c": np.array([1.0, -np.inf]),
    }
    assert clean(doc) == {"a": None, "b": [1.5, 2, None], "c": [1.0, None]}
    assert json.loads(json_text(doc)) == {"a": None, "b": [1.5, 2, None], "c": [1.0, None]}
    assert "NaN" not in json_text({"x": float("nan")})


def test_csv_text_writes_none_as_empty():
    assert csv_text([{"a": 1, "b": None}, {"a": 2, "b": 0.5}]) == "a,b\n1,\n2,0.5\n"
    assert csv_text([]) == ""
