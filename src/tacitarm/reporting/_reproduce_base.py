"""What every ``reproduce_*`` function shares: its constants, what it returns, its checks.

Part of :mod:`tacitarm.reporting.reproduce` (which re-exports its public
names): the parts of ``reproduce all`` and their progress steps, the bounds
of Table 2's optimiser, :class:`Written` and :class:`Reproduction`, and the
checks and writing of a folder, its figure formats and its files.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tacitarm._io import write_text
from tacitarm._validation import ParameterError
from tacitarm.optimal.periodic import OptimalControlSettings
from tacitarm.paper import CONTROLLER_NAMES, PAPER_LOADS
from tacitarm.reporting.text import claims_summary, to_csv, to_json

try:  # the plots extra: matplotlib
    from tacitarm.reporting import figures
except ImportError as exc:  # pragma: no cover - matplotlib is installed in the test setup
    figures = None  # type: ignore[assignment]
    PLOTS_MISSING: str | None = str(exc)
else:
    PLOTS_MISSING = None

try:  # the figures of the studies beyond the paper: matplotlib too
    from tacitarm.plots import bastian as _bastian_plots
    from tacitarm.plots import contrasts as _contrast_plots
    from tacitarm.plots import forcefield as _forcefield_plots
except ImportError:  # pragma: no cover - their JSON is written without them
    _bastian_plots = _contrast_plots = _forcefield_plots = None  # type: ignore[assignment]


Progress = Callable[[str], Any] | None

#: What :func:`reproduce_all` writes into its folder, in order (``figures`` is a folder).
ALL_PARTS = (
    "table1.csv",
    "table2.json",
    "table2.csv",
    "figures",
    "contrasts.json",
    "cerebellar.json",
    "engines.json",
    "claims.json",
    "report.html",
)
#: Learning levels (fractions of the paper's C) of the cerebellar patient in the report.
CEREBELLAR_LEVELS = (1.0, 0.5, 0.2, 0.0)
#: Figure formats of Figs. 3-9 (empty where matplotlib is missing).
FIGURE_FORMATS: tuple[str, ...] = () if figures is None else tuple(figures.FIGURE_FORMATS)
#: Progress steps of Table 1: one per run (controllers x loads).
TABLE1_STEPS = len(CONTROLLER_NAMES) * len(PAPER_LOADS)
#: Progress steps of Table 2: a solve and a replay per load.
TABLE2_STEPS = 2 * len(PAPER_LOADS)
#: Fewest collocation intervals of Table 2's optimiser (OptimalControlSettings' own minimum).
MIN_INTERVALS = 10
#: Most collocation intervals of Table 2's optimiser. Measured here (one load from a cold
#: start, abs_work, hard tracking, 2 cores shared with other work): 50 intervals (the
#: paper's) solved in 3.6 s, 200 in 47 s, 300 in 70 s, 500 in 51 s at 0 kg and 285 s at
#: 0.5 kg (215 iterations), all under 200 MB; 1000 had not finished after 15 minutes.
#: Each IPOPT iteration factorises a system of some 9 N variables and the iterations vary
#: (30 to 215 above), while the energy moves by under 0.1 % beyond 50 (12.146 J at 50,
#: 12.154 J at 200, 300 and 500): more intervals buy minutes, not accuracy. Without a
#: bound, 10^5 ran over 5 minutes before its first iteration and 10^9 took 1 GB every 5 s.
MAX_INTERVALS = 500
#: Files of an earlier :func:`reproduce_all` removed before it starts.
_STALE = ("report.html", "claims.json")


@dataclass(frozen=True)
class Written:
    """What one ``reproduce_*`` function computed and wrote.

    Attributes
    ----------
    result : object
        What the experiment returned (a ``Table1``, ``Table2``, ``PaperRuns``,
        ``Contrasts``, ...).
    files : dict of str to Path
        File name -> path of every data file written, in the order written.
    figures : dict of str to list of Path
        Figure name -> its files, one per format; empty where none were drawn.
    """

    result: Any
    files: dict[str, Path] = field(default_factory=dict)
    figures: dict[str, list[Path]] = field(default_factory=dict)

    @property
    def n_figure_files(self) -> int:
        """Figure files written, over every figure and format."""
        return sum(len(p) for p in self.figures.values())


@dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce_all` wrote and found.

    Attributes
    ----------
    out : Path
        The folder.
    table1, table2
        Table 1 (``Table1``) and Table 2 (``Table2``; ``None`` when left out).
    table2_missing : str or None
        Why Table 2 was left out (``None`` when it was computed).
    figures : dict of str to list of Path
        Figs. 3-9: name -> files, one per format (png always).
    contrasts, cerebellar
        The ``Contrasts`` and the ``CerebellarResult`` the claims and the report use.
    claims : list of Claim
        Every claim checked, in the report's order.
    unchecked : list of Unchecked
        The claims left unchecked, with the reason.
    report : Path
        The HTML report.
    files : dict of str to Path
        Name (of :data:`ALL_PARTS`) -> path of everything written, in order.
    """

    out: Path
    table1: Any
    table2: Any | None
    table2_missing: str | None
    figures: dict[str, list[Path]]
    contrasts: Any
    cerebellar: Any
    claims: list[Any]
    unchecked: list[Any]
    report: Path
    files: dict[str, Path]

    def summary(self) -> str:
        """One line: how many claims were reproduced, partly reproduced and not."""
        return claims_summary(self.claims)


def check_intervals(optimal: OptimalControlSettings) -> OptimalControlSettings:
    """Refuse Table 2's optimiser settings whose intervals are beyond :data:`MAX_INTERVALS`.

    Parameters
    ----------
    optimal : OptimalControlSettings
        The settings to check.

    Returns
    -------
    OptimalControlSettings
        ``optimal``.

    Raises
    ------
    ParameterError
        Naming ``n_intervals``, its value and the allowed range.
    """
    if not isinstance(optimal, OptimalControlSettings):
        raise ParameterError(
            f"optimal must be an OptimalControlSettings, got {type(optimal).__name__}"
        )
    if optimal.n_intervals > MAX_INTERVALS:
        raise ParameterError(
            f"n_intervals {optimal.n_intervals}: Table 2's optimiser takes {MIN_INTERVALS} to "
            f"{MAX_INTERVALS} collocation intervals per cycle (the paper: 50; beyond "
            f"{MAX_INTERVALS} a solve takes many minutes and no more accuracy)"
        )
    return optimal


def _require_figures() -> Any:
    if figures is None:
        raise ParameterError(
            f"figures need matplotlib ({PLOTS_MISSING}); install it with pip install "
            "'tacitarm[plots]'"
        )
    return figures


# --- helpers -------------------------------------------------------------------------------------
def _folder(out: str | os.PathLike[str]) -> Path:
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ParameterError(f"out {str(path)!r} is an existing file; it must be a folder")
    return path


def _formats(formats: str | Sequence[str], *, need_png: bool = False) -> tuple[str, ...]:
    allowed = _require_figures().FIGURE_FORMATS
    items = (formats,) if isinstance(formats, str) else tuple(formats)
    items = tuple(dict.fromkeys(items))
    bad = [x for x in items if x not in allowed]
    if bad or not items:
        raise ParameterError(f"formats must each be one of {list(allowed)}, got {bad or 'none'}")
    if need_png and "png" not in items:
        items = ("png", *items)
    return items


def _sim(engine: str, integrator: str, dt: float) -> dict[str, Any]:
    return {"engine": engine, "integrator": integrator, "dt": dt}


def _save(
    result: Any,
    out: Path,
    name: str,
    *,
    csv: bool = False,
    figures_of: Callable[[Any, Path], Any] | None = None,
) -> Written:
    """Write ``out/NAME.json`` (and ``.csv``) and, where matplotlib is there, the figures."""
    out.mkdir(parents=True, exist_ok=True)
    files = {f"{name}.json": write_text(out / f"{name}.json", to_json(result))}
    if csv:
        files[f"{name}.csv"] = write_text(out / f"{name}.csv", to_csv(result))
    made: Any = figures_of(result, out) if figures_of is not None else {}
    drawn = made if isinstance(made, dict) else {name: list(made)}
    return Written(result, files, {k: list(v) for k, v in drawn.items() if v})
