"""An experiment file read and checked: :class:`Experiment` and :func:`load_experiment`."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import stat
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tacitarm._registry import load_plugins
from tacitarm._validation import ParameterError, _fmt
from tacitarm._validation import int_at as _int
from tacitarm._validation import quote_key as _quote
from tacitarm._validation import table_at as _table
from tacitarm._validation import unknown_keys as _unknown
from tacitarm.spec.cost import (
    FIXED_OVERHEAD_S,
    RUN_OVERHEAD_S,
    STEP_COST_S,
    step_cost_factor,
)
from tacitarm.spec.run import _canonical, _dump, _sweep_path, build_run, resolve_run
from tacitarm.spec.sweep import (
    MAX_RUNS,
    _apply,
    _check_path,
    _check_real_target,
    _check_value,
    _expand_values,
    _flatten_sweep,
    _parse_sample,
    _point_text,
    _points,
    _samples,
)


# --- the experiment --------------------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    """One experiment file, read and checked: a run and the sweep over it.

    Attributes
    ----------
    name : str
        The file's ``name``, else its stem, else ``"experiment"``.
    run : dict
        The resolved ``[run]`` table (every default filled in), JSON-ready.
    sweep : dict
        The sweep, normalised: ``{"grid": {key: [values]}, "sample": {...} or None}``
        (empty grid and no sample: a single run).
    description : str
        The file's ``description``.
    source : str or None
        The file the experiment was read from.
    plugins : tuple of str
        The modules of ``[plugins] modules``, imported before the runs were
        checked (they register the file's own parts); a worker that builds
        the runs imports them too.
    """

    name: str
    run: dict[str, Any]
    sweep: dict[str, Any]
    description: str = ""
    source: str | None = field(default=None, compare=False)
    plugins: tuple[str, ...] = ()
    _runs: _Expansion | None = field(default=None, repr=False, compare=False)
    _document: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return self.n_runs

    @property
    def _x(self) -> _Expansion:
        if self._runs is None:
            raise ParameterError("an Experiment is made by load_experiment, not by its fields")
        return self._runs

    @property
    def _specs(self) -> tuple[str, ...]:
        return self._x.expand()[0]

    @property
    def expanded(self) -> bool:
        """Whether every run table is resolved and checked (``load_experiment(expand=True)``)."""
        return self._x.specs is not None

    @property
    def unchecked_values(self) -> int:
        """Swept values not yet checked on their own (0 once :attr:`expanded`).

        ``load_experiment(expand=False)`` checks at most :data:`VALUE_CHECKS`
        values, spread evenly over each swept key's list; the rest are checked,
        with every run, on first use of the run tables.
        """
        return 0 if self.expanded else self._x.unchecked

    def to_dict(self) -> dict[str, Any]:
        """The experiment as written (``name``, ``description``, ``run``, ``sweep``), JSON-ready.

        :meth:`from_dict` of it gives this experiment back (the same :meth:`digest`).
        """
        return json.loads(_dump(self._document))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Experiment:
        """The experiment of a :meth:`to_dict` document (or of any parsed TOML file)."""
        return load_experiment(data)

    @property
    def n_runs(self) -> int:
        """Number of runs (from the sweep's grid and samples; no run table is resolved)."""
        return self._x.n_runs

    def specs(self) -> list[dict[str, Any]]:
        """One fully resolved run table per run, in a fixed order (fresh copies)."""
        return [json.loads(s) for s in self._specs]

    def spec(self, i: int) -> dict[str, Any]:
        """The resolved run table of run ``i``."""
        return json.loads(self._specs[i])

    def swept_columns(self) -> list[str]:
        """The swept keys (dotted paths into [run]), grid keys then sampled keys."""
        cols = list(self.sweep["grid"])
        if self.sweep["sample"] is not None:
            cols.extend(self.sweep["sample"]["ranges"])
        return cols

    def swept_values(self, i: int) -> dict[str, Any]:
        """Dotted key -> value of run ``i``, for the swept keys."""
        return dict(zip(self.swept_columns(), self._x.expand()[1][i], strict=True))

    def digest(self) -> str:
        """SHA-256 (hex) of the canonical JSON of the resolved run and the expanded sweep.

        Formatting, comments, key order and defaults written out or left out
        do not change it; any change of a run does. It is computed from every
        resolved run table (for an experiment loaded with ``expand=False``, on
        the first call).
        """
        return self._x.expand()[2]

    def runs(self) -> list[Any]:
        """A :class:`tacitarm.Run` per run (:func:`build_run` of each spec)."""
        return [build_run(s) for s in self.specs()]

    def durations(self) -> list[float]:
        """The distinct run lengths [s], sorted (from the sweep's grid where not expanded)."""
        return sorted({d for d, _, _, _ in self._x.costs()})

    def total_steps(self) -> int:
        """Arm steps over all runs.

        Computed from the run tables where they are resolved, else from the
        sweep's grid: one run table is resolved per distinct value of the keys
        a run's cost depends on (:data:`COST_KEYS`), each counted for the runs
        that share it.
        """
        return sum(round(d / dt) * k for d, dt, _, k in self._x.costs())

    def estimated_seconds(self, threads: int | None = None) -> float:
        """Wall time the runs take on ``threads`` threads [s], from measured costs.

        Each arm step costs :data:`STEP_COST_S` (76 ns, native engine,
        semi-implicit Euler, per-cycle records, measured on a 2-core machine;
        times :func:`step_cost_factor` for RK4 and MuJoCo) and each run
        :data:`RUN_OVERHEAD_S` (0.25 ms: building, tables, classification,
        store) besides, and the sweep :data:`FIXED_OVERHEAD_S` (0.5 s); the
        runs share the threads. Neither the start of the process (about 1 s)
        nor a first compile of a new kind of run (up to a minute, then cached
        on disk) is included. Runs whose cost depends on their course (an arm
        flung out of reach, a diverging run stopped early) make the true time
        differ: the load-by-direction atlas took a fifth to a third longer than
        estimated. Like :meth:`total_steps`, it needs no resolved run table.

        Parameters
        ----------
        threads : int, optional
            Threads over runs (default: the CPU count).
        """
        if threads is None:
            threads = os.cpu_count() or 1
        threads = _int("threads", threads, minimum=1)
        total = 0.0
        longest = 0.0
        for duration, dt, kind, count in self._x.costs():
            c = step_cost_factor(*kind) * STEP_COST_S * round(duration / dt)
            total += c * count
            longest = max(longest, c)
        return max(total / threads, longest) + RUN_OVERHEAD_S * self.n_runs + FIXED_OVERHEAD_S

    def describe_changes(self, other: Experiment) -> list[str]:
        """What differs from ``other`` (an earlier version), one line per change.

        Empty when both expand to the same runs (the same :meth:`digest`).
        """
        if not isinstance(other, Experiment):
            raise ParameterError(f"other must be an Experiment, got {type(other).__name__}")
        if self.digest() == other.digest():
            return []
        out: list[str] = []
        a, b = _flat(other.run, "run"), _flat(self.run, "run")
        for key in dict.fromkeys([*a, *b]):
            if key not in a:
                out.append(f"{key}: added, {_fmt(b[key])}")
            elif key not in b:
                out.append(f"{key}: removed (was {_fmt(a[key])})")
            elif a[key] != b[key]:
                out.append(f"{key}: {_fmt(a[key])} -> {_fmt(b[key])}")
        ca, cb = other.swept_columns(), self.swept_columns()
        if ca != cb:
            out.append(f"swept keys: {ca} -> {cb}")
        ga, gb = other.sweep["grid"], self.sweep["grid"]
        for key in gb:
            if key in ga and ga[key] != gb[key]:
                out.append(f"{_sweep_path(key)}: {_fmt(ga[key])} -> {_fmt(gb[key])}")
        sa, sb = other.sweep["sample"], self.sweep["sample"]
        if sa != sb and sa is not None and sb is not None:
            for key in dict.fromkeys([*sa, *sb]):
                if sa.get(key) != sb.get(key):
                    out.append(f"sweep.sample.{key}: {_fmt(sa.get(key))} -> {_fmt(sb.get(key))}")
        elif sa != sb:
            out.append(f"sweep.sample: {'added' if sa is None else 'removed'}")
        if self.n_runs != other.n_runs:
            out.append(f"number of runs: {other.n_runs} -> {self.n_runs}")
        if not out:  # the same tables, other runs (a swept controller with other defaults)
            for i, (x, y) in enumerate(zip(other._specs, self._specs, strict=False)):
                if x != y:
                    fa, fb = _flat(json.loads(x), "run"), _flat(json.loads(y), "run")
                    diff = [k for k in dict.fromkeys([*fa, *fb]) if fa.get(k) != fb.get(k)]
                    k = diff[0] if diff else "run"
                    out.append(
                        f"run {i}: {k}: {_fmt(fa.get(k))} -> {_fmt(fb.get(k))} (the resolved "
                        "runs differ)"
                    )
                    break
        return out or ["the resolved runs differ"]


def _flat(d: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, x in d.items():
        key = f"{prefix}.{k}"
        if isinstance(x, Mapping):
            out.update(_flat(x, key))
        else:
            out[key] = x
    return out


# --- the runs, expanded on first use ----------------------------------------------------------
#: Keys of [run] that a run's cost (:meth:`Experiment.total_steps`) depends on: its resolved
#: duration, step, engine and integrator come from these alone (a task sets the default
#: duration: a centre-out task runs all its trials).
COST_KEYS = ("duration_s", "dt_s", "engine", "integrator", "task")
#: Swept values ``load_experiment(expand=False)`` checks on their own, at most; the run
#: tables, resolved on first use, check every one. Each check resolves a run table
#: (about 1 ms here), so that a dry run of a sweep of 10^6 values stays within seconds.
VALUE_CHECKS = 1000
#: Distinct values of the cost keys up to which the cost of an unexpanded sweep is
#: computed from its grid (one run table resolved each); beyond, every run is resolved.
COST_POINTS = 1000


def _spread(n: int, k: int) -> list[int]:
    """``min(n, k)`` indices of ``range(n)`` spread evenly, the first and the last included."""
    if n <= k:
        return list(range(n))
    return sorted({round(i * (n - 1) / (k - 1)) for i in range(k)})


class _Expansion:
    """An experiment's runs: counted from its sweep, resolved and digested on first use.

    Holds what :func:`load_experiment` read (the raw ``[run]`` table, the
    resolved base run, the swept keys' paths, values and samples). The
    run tables, the sweep's points and the digest are made by :meth:`expand`,
    once; the run count and the costs need none of them.
    """

    def __init__(
        self,
        raw: dict[str, Any],
        base: dict[str, Any],
        grid: dict[str, list[Any]],
        sample: dict[str, Any] | None,
        paths: dict[str, list[str | int]],
        checked: dict[str, list[int]],
    ) -> None:
        self.raw = raw
        self.base = base
        self.grid = grid
        self.sample = sample
        self.paths = paths
        self.checked = checked  # per grid key: the indices of the values checked on their own
        self.cols = list(grid) + (list(sample["ranges"]) if sample else [])
        self.n_runs = math.prod(len(x) for x in grid.values()) * (sample["n"] if sample else 1)
        self.unchecked = sum(len(grid[k]) - len(checked[k]) for k in grid)
        self.specs: tuple[str, ...] | None = None
        self.points: tuple[tuple[Any, ...], ...] = ()
        self.digest = ""
        self._costs: list[tuple[float, float, tuple[str, str], int]] | None = None

    def check_values(self, limit: int | None) -> None:
        """Check the swept values on their own: all, or about ``limit`` spread over the keys."""
        total = sum(len(v) for v in self.grid.values())
        for key, values in self.grid.items():
            share = len(values) if limit is None else max(2, limit * len(values) // total)
            done = set(self.checked[key])
            for i in _spread(len(values), share):
                if i not in done:
                    _check_value(self.raw, self.paths[key], values[i], _sweep_path(key, i))
                    self.checked[key].append(i)
        self.unchecked = sum(len(self.grid[k]) - len(self.checked[k]) for k in self.grid)

    def expand(self) -> tuple[tuple[str, ...], tuple[tuple[Any, ...], ...], str]:
        """Every run table resolved and checked, the points and the digest (made once)."""
        if self.specs is None:
            if self.unchecked:
                self.check_values(None)
            points = _points(self.grid, self.sample)
            specs: list[str] = []
            for i, point in enumerate(points):
                changes = [(self.paths[k], x) for k, x in zip(self.cols, point, strict=True)]
                where = (
                    "run"
                    if not self.cols
                    else f"run {i} of the sweep ({_point_text(self.cols, point)}): run"
                )
                specs.append(_dump(_apply(self.raw, changes, where)))
            sweep = {"grid": self.grid, "sample": self.sample}
            self.digest = hashlib.sha256(
                _canonical(
                    {"run": self.base, "sweep": sweep, "specs": [json.loads(s) for s in specs]}
                ).encode()
            ).hexdigest()
            self.points = tuple(tuple(p) for p in points)
            self.specs = tuple(specs)
            self._costs = None
        return self.specs, self.points, self.digest

    def costs(self) -> list[tuple[float, float, tuple[str, str], int]]:
        """``(duration [s], dt [s], (engine, integrator), runs)`` over the distinct run costs."""
        if self._costs is None:
            self._costs = self._grid_costs() if self.specs is None else None
            if self._costs is None:
                specs = [json.loads(s) for s in self.expand()[0]]
                self._costs = [
                    (s["duration_s"], s["dt_s"], (s["engine"], s["integrator"]), 1) for s in specs
                ]
        return self._costs

    def _grid_costs(self) -> list[tuple[float, float, tuple[str, str], int]] | None:
        """The costs from the cost keys' values alone; ``None`` where that is not possible."""
        heads = set(COST_KEYS)
        if "duration_s" in self.raw or any(self.paths[k][0] == "duration_s" for k in self.cols):
            heads.discard("task")  # a given duration: the task sets none
        axes = [k for k in self.grid if self.paths[k][0] in heads]
        sampled = self.sample is not None and any(
            self.paths[k][0] in heads for k in self.sample["ranges"]
        )
        sizes = [len(self.grid[k]) for k in axes] + ([self.sample["n"]] if sampled else [])
        points = math.prod(sizes)
        if points > COST_POINTS:
            return None
        samples = []
        if sampled:
            assert self.sample is not None
            keys = list(self.sample["ranges"])
            samples = [list(zip(keys, row, strict=True)) for row in _samples(self.sample)]
        per_point = self.n_runs // points
        out = []
        for combo in itertools.product(*(self.grid[k] for k in axes)):
            for extra in samples or [[]]:
                changes = [(self.paths[k], x) for k, x in zip(axes, combo, strict=True)]
                changes += [(self.paths[k], x) for k, x in extra]
                try:
                    s = _apply(self.raw, changes, "run")
                except ParameterError:
                    return None  # the full expansion names the run that fails
                out.append((s["duration_s"], s["dt_s"], (s["engine"], s["integrator"]), per_point))
        return out


# --- loading ---------------------------------------------------------------------------------
_TOP_KEYS = ("name", "description", "plugins", "run", "sweep")
#: How deeply tables and lists may nest in an experiment file (its deepest keys, a custom
#: arm's segments or a matrix field's rows, are four levels down).
MAX_DEPTH = 16


def _load_file_plugins(data: Mapping[str, Any]) -> tuple[str, ...]:
    """Import the modules of an experiment file's ``[plugins]`` table."""
    if "plugins" not in data:
        return ()
    table = _table("plugins", data["plugins"])
    _unknown("plugins", table, ("modules",))
    return load_plugins(table.get("modules", []), "plugins.modules")


_NOT_FILES = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a fifo (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


def _not_a_file(mode: int) -> str | None:
    """What a file of ``mode`` is, if it is not a regular file."""
    for test, what in _NOT_FILES:
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


def _read_file(path: Path) -> str:
    """The text of the experiment file ``path``: a regular UTF-8 file (a BOM is dropped).

    It is opened without blocking and checked before it is read, so that a
    fifo or a device is named, never waited on.
    """
    name = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise ParameterError(f"experiment file {name!r} does not exist") from None
    except IsADirectoryError:
        raise ParameterError(f"experiment file {name!r} is a folder, not a file") from None
    except OSError as exc:
        raise ParameterError(
            f"experiment file {name!r} cannot be opened: {exc.strerror or exc}"
        ) from None
    try:
        what = _not_a_file(os.fstat(fd).st_mode)
    except OSError:
        what = "not readable"
    if what is not None:
        os.close(fd)
        raise ParameterError(
            f"experiment file {name!r} is {what}, not a file; give the path of a .toml file"
        )
    with os.fdopen(fd, "rb") as fh:
        data = fh.read()
    try:
        return data.decode("utf-8-sig")  # a UTF-8 byte-order mark (some editors write one) dropped
    except UnicodeDecodeError as exc:
        raise ParameterError(f"experiment file {name!r} is not UTF-8 text: {exc}") from None


def _read(source: Any) -> tuple[dict[str, Any], str | None]:
    if isinstance(source, Mapping):
        return dict(source), None
    if isinstance(source, os.PathLike) or (
        isinstance(source, str) and "\n" not in source and source.strip().endswith(".toml")
    ):
        path = Path(source)
        return _parse_toml(_read_file(path), str(path)), str(path)
    if isinstance(source, str):
        return _parse_toml(source, "experiment text"), None
    raise ParameterError(
        f"an experiment is a TOML file's path, its text or a mapping, got {type(source).__name__}"
    )


def _parse_toml(text: str, what: str) -> dict[str, Any]:
    text = text.removeprefix("\ufeff")  # a byte-order mark
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{what} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(
            f"{what} nests tables or lists too deeply to be read (an experiment file needs at "
            f"most {MAX_DEPTH} levels)"
        ) from None


def _check_depth(data: Mapping[str, Any], what: str) -> None:
    """Refuse tables or lists nested more than :data:`MAX_DEPTH` levels (without recursion)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        node, where, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ParameterError(
                f"{what}: {where} nests tables or lists more than {MAX_DEPTH} levels deep; an "
                "experiment file needs at most four"
            )
        if isinstance(node, Mapping):
            items = [(f"{where}.{_quote(str(k))}" if where else _quote(str(k)), x)
                     for k, x in node.items()]  # fmt: skip
        elif isinstance(node, (list, tuple)):
            items = [(f"{where}[{i}]", x) for i, x in enumerate(node)]
        else:
            continue
        stack.extend((x, w, depth + 1) for w, x in items if isinstance(x, (Mapping, list, tuple)))


def load_experiment(
    source: str | os.PathLike[str] | Mapping[str, Any], *, expand: bool = True
) -> Experiment:
    """Read and check an experiment file.

    Parameters
    ----------
    source : str, path-like or mapping
        A path (a :class:`~pathlib.Path`, or a one-line string ending in
        ``.toml``), the TOML text itself, or the mapping ``tomllib`` would give.
        A file must be a regular UTF-8 file (a byte-order mark is dropped); a
        folder, a fifo or a device is refused, naming what it is.
    expand : bool
        Resolve and check every run now (default), and compute the digest.
        With ``False``, only the file, its base run and the swept values are
        checked (each value of each swept key, or :data:`VALUE_CHECKS` of
        them spread evenly where there are more:
        :attr:`Experiment.unchecked_values`); every run table is resolved and
        checked, and the digest computed, on the first call of
        :meth:`~Experiment.specs`, :meth:`~Experiment.spec`,
        :meth:`~Experiment.runs`, :meth:`~Experiment.swept_values` or
        :meth:`~Experiment.digest`, which then raises what ``expand=True``
        raises here. :attr:`~Experiment.n_runs`,
        :meth:`~Experiment.durations`, :meth:`~Experiment.total_steps` and
        :meth:`~Experiment.estimated_seconds` need no run table (what a dry
        run of a large sweep prints).

    Returns
    -------
    Experiment

    Raises
    ------
    ParameterError
        For any mistake, naming the key path, the value and what is allowed.
    """
    data, path = _read(source)
    _check_depth(data, path or "experiment")
    _unknown("experiment", data, _TOP_KEYS, " at the top level")
    plugins = _load_file_plugins(data)
    name = data.get("name", Path(path).stem if path else "experiment")
    if not isinstance(name, str) or not name.strip():
        raise ParameterError(f"name: must be a non-empty string, got {_fmt(name)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ParameterError(f"description: must be a string, got {_fmt(description)}")
    raw = _table("run", data.get("run", {}))
    base = resolve_run(raw)  # every key known, every value checked: raw is JSON-ready
    grid: dict[str, list[Any]] = {}
    paths: dict[str, list[str | int]] = {}
    sample = None
    if "sweep" in data:
        sweep_raw = _table("sweep", data["sweep"])
        if not sweep_raw:
            raise ParameterError(
                "sweep: is empty; give at least one key (a dotted path into [run]) or leave "
                "[sweep] out for a single run"
            )
        flat: dict[str, Any] = {}
        _flatten_sweep(sweep_raw, "", flat, "sweep")
        if "sample" in sweep_raw:
            sample = _parse_sample(sweep_raw["sample"])
        for key, value in flat.items():
            paths[key] = _check_path(key, _sweep_path(key))
            grid[key] = _expand_values(_sweep_path(key), value)
        if sample is not None:
            for key in sample["ranges"]:
                w = f"sweep.sample.ranges.{_quote(key)}"
                if key in grid:
                    raise ParameterError(f"{w}: {key!r} is swept twice, in [sweep] and here")
                paths[key] = _check_path(key, w)
        keys = list(paths)
        for a in keys:
            for b in keys:
                if a != b and b.startswith(a + "."):
                    raise ParameterError(
                        f"{_sweep_path(b)}: overlaps {_sweep_path(a)} (one key inside the other)"
                    )
        total = math.prod(len(x) for x in grid.values()) * (sample["n"] if sample else 1)
        if total > MAX_RUNS:
            raise ParameterError(
                f"sweep: expands to {total} runs, more than the {MAX_RUNS} allowed"
            )
    runs = _Expansion(raw, base, grid, sample, paths, {k: [] for k in grid})
    # each value on its own, so that a message names its place in the file
    runs.check_values(None if expand else VALUE_CHECKS)
    if sample is not None:
        for key, (lo, hi) in sample["ranges"].items():
            w = f"sweep.sample.ranges.{_quote(key)}"
            _check_real_target(base, paths[key], w)
            for x in (lo, hi):
                _check_value(raw, paths[key], x, w)
    if expand:
        runs.expand()
    return Experiment(
        name=name,
        run=base,
        sweep={"grid": grid, "sample": sample},
        description=description,
        source=path,
        _runs=runs,
        _document=_document(name, description, raw, data.get("sweep"), plugins),
        plugins=plugins,
    )


def _document(
    name: str, description: str, raw: Any, sweep: Any, plugins: tuple[str, ...] = ()
) -> dict[str, Any]:
    doc: dict[str, Any] = {"name": name, "description": description}
    if plugins:
        doc["plugins"] = {"modules": list(plugins)}
    doc["run"] = raw
    if sweep is not None:
        doc["sweep"] = sweep
    return json.loads(_dump(doc))
