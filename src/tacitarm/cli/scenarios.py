"""``tacitarm scenarios``: the named scenarios and what each runs."""

from __future__ import annotations

import argparse
from typing import Any

from tacitarm.paper import scenario, scenario_names
from tacitarm.spec import RunSpec


def add_parser(sub: Any) -> None:
    """``scenarios`` (no options)."""
    sub.add_parser("scenarios", help="list the named scenarios and what each runs")


def command(args: argparse.Namespace) -> int:
    """Run ``scenarios``: one line per scenario, its name and its run spec's ``describe()``."""
    names = scenario_names()
    width = max(len(n) for n in names)
    for name in names:
        print(f"{name:<{width}}  {RunSpec(scenario(name).to_table()).describe()}")
    return 0
