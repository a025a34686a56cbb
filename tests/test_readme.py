"""README.md's code runs and prints what the README shows.

The convention (written in README.md, "Tests"): every ```python block of
README.md runs on its own in a fresh interpreter, in an empty folder;
the ```text block that follows it (after blank lines only) is what it
prints on standard output, exactly, and a block with no such output block
must print nothing. A block preceded by the line ``<!-- slow -->`` runs only
with ``-m slow``; one preceded by ``<!-- needs ode -->`` (before or after
that line) is skipped, with the reason, where the ODE library is missing.
Chaotic runs are shown by their status or class, never by
their numbers.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tacitarm import ParameterError
from tacitarm.engines.ode import _lib as ode_lib

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

_FENCE = re.compile(r"^```(\w*)\s*$")
SLOW_MARK = "<!-- slow -->"
ODE_MARK = "<!-- needs ode -->"


@dataclass(frozen=True)
class Snippet:
    line: int  # 1-based line of the opening fence
    code: str
    expected: str | None
    slow: bool
    needs_ode: bool = False


def snippets(text: str) -> list[Snippet]:
    """The python blocks of ``text`` with the text block that follows each."""
    lines = text.splitlines()
    blocks: list[tuple[int, str, str]] = []  # (line index of the fence, language, body)
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if m is None:
            i += 1
            continue
        start, lang, body = i, m.group(1), []
        i += 1
        while i < len(lines) and not lines[i].startswith("```"):
            body.append(lines[i])
            i += 1
        if i == len(lines):
            raise ValueError(f"README.md:{start + 1}: a code block is never closed")
        blocks.append((start, lang, "\n".join(body) + "\n"))
        i += 1
    out = []
    for k, (start, lang, body) in enumerate(blocks):
        if lang != "python":
            continue
        expected = None
        if k + 1 < len(blocks) and blocks[k + 1][1] == "text":
            gap = lines[_block_end(lines, start) + 1 : blocks[k + 1][0]]
            if all(not g.strip() for g in gap):
                expected = blocks[k + 1][2]
        before = [ln.strip() for ln in lines[:start] if ln.strip()]
        marks = set()
        while before and before[-1].startswith("<!--"):
            marks.add(before.pop())
        out.append(Snippet(start + 1, body, expected, SLOW_MARK in marks, ODE_MARK in marks))
    return out


def _block_end(lines: list[str], start: int) -> int:
    i = start + 1
    while not lines[i].startswith("```"):
        i += 1
    return i


def _params():
    out = []
    for s in snippets(README.read_text(encoding="utf-8")):
        marks = [pytest.mark.slow] if s.slow else []
        out.append(pytest.param(s, id=f"README.md:{s.line}", marks=marks))
    return out


def test_the_readme_has_examples_with_their_output():
    found = snippets(README.read_text(encoding="utf-8"))
    assert found, "README.md has no python block"
    assert any(s.expected is not None and not s.slow for s in found)


def test_the_parser_pairs_blocks():
    text = "\n".join(
        [
            "```python",
            "print(1)",
            "```",
            "",
            "```text",
            "1",
            "```",
            SLOW_MARK,
            "```python",
            "x = 1",
            "```",
            "words",
            "```text",
            "not paired",
            "```",
        ]
    )
    first, second = snippets(text)
    assert (first.code, first.expected, first.slow) == ("print(1)\n", "1\n", False)
    assert (second.expected, second.slow) == (None, True)


def _has_ode() -> bool:
    try:
        ode_lib.load()
    except ParameterError:
        return False
    return True


@pytest.mark.parametrize("snippet", _params())
def test_readme_snippet(snippet: Snippet, tmp_path):
    if snippet.needs_ode and not _has_ode():
        pytest.skip("the ODE library (libode8) is not installed: apt install libode8")
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "MPLBACKEND": "agg"}
    proc = subprocess.run(
        [sys.executable, "-c", snippet.code],
        cwd=tmp_path,  # a snippet that writes a file leaves the repository clean
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
        check=False,
    )
    where = f"README.md:{snippet.line}"
    assert proc.returncode == 0, f"{where} failed:\n{proc.stderr}"
    assert proc.stdout == (snippet.expected or ""), (
        f"{where} printed something else than the README's output block:\n{proc.stdout}"
    )
