"""One base writes every experiment result's JSON and CSV (tacitarm._report)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tacitarm._report import Report, clean, csv_text, json_text
from tacitarm.experiments import (
    cerebellar,
    contrasts,
    forcefield,
    sensitivity,
    sensorimotor,
    table1,
    table2,
)


@pytest.mark.parametrize(
    "cls",
    [
        table1.Table1,
        table2.Table2,
        sensorimotor.SensorimotorResult,
        forcefield.ForceFieldResult,
        cerebellar.CerebellarResult,
        contrasts.Contrasts,
        sensitivity.SensitivityResult,
    ],
)
def test_every_result_writes_its_json_through_the_one_base(cls):
    assert issubclass(cls, Report)
    assert cls.to_json is Report.to_json  # no class writes its own JSON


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
