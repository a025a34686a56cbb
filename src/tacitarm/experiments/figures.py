"""The paper's figures (results section), drawn from our runs into an output folder."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tacitarm import _validation as v
from tacitarm.experiments.presets import CONTROLLER_NAMES, PAPER_LOADS, scenario
from tacitarm.metrics.cycles import CycleMetrics, cycle_metrics
from tacitarm.simulation.result import SimulationResult

__all__ = ["FIGURES", "PaperRuns", "make_figures", "run_paper"]

Progress = Callable[[str], None] | None


@dataclass(frozen=True)
class PaperRuns:
    """Every run the figures and claims need, with its metrics.

    Attributes
    ----------
    results, metrics : dict
        ``(controller, load_kg) -> SimulationResult / CycleMetrics`` of the 70 s runs.
    directions : list of (SimulationResult, CycleMetrics)
        Tacit learning on the three tilted lines (0 kg).
    """

    results: dict[tuple[str, float], SimulationResult]
    metrics: dict[tuple[str, float], CycleMetrics]
    directions: list[tuple[SimulationResult, CycleMetrics]]


def run_paper(
    *, engine: str = "native", com: str = "de_leva", progress: Progress = None
) -> PaperRuns:
    """Run the nine 70 s runs (3 controllers x 2 loads, 3 directions)."""
    results, metrics, directions = {}, {}, []
    names = [(c, ld) for ld in PAPER_LOADS for c in CONTROLLER_NAMES]
    for i, (ctrl, load) in enumerate(names):
        if progress:
            progress(f"run {i + 1}/9: {ctrl} at {load:g} kg")
        res = scenario(f"{ctrl}-{load:g}kg", com=com).run(engine=engine)
        results[(ctrl, load)] = res
        metrics[(ctrl, load)] = cycle_metrics(res)
    for d in range(3):
        if progress:
            progress(f"run {7 + d}/9: tacit, direction {d + 1}")
        res = scenario(f"tacit-direction{d + 1}", com=com).run(engine=engine)
        directions.append((res, cycle_metrics(res)))
    return PaperRuns(results, metrics, directions)


def _fig(rows: int, cols: int, size):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def fig3(runs: PaperRuns):
    """Endpoint trajectories, PD (cool) and tacit (jet), both loads."""
    from tacitarm.plots import plot_endpoint_trajectory

    fig, axes = _fig(2, 2, (9, 8))
    for i, load in enumerate(PAPER_LOADS):
        for j, ctrl in enumerate(("pd", "tacit")):
            ax = axes[i, j]
            plot_endpoint_trajectory(runs.results[(ctrl, load)], ax=ax)
            ax.set_title(f"({'AB'[j]}) {'PD feedback' if j == 0 else 'tacit learning'}, "
                         f"{load:g} kg")  # fmt: skip
    return fig


def fig4(runs: PaperRuns, load: float = 0.5):
    """Phase portraits of the three joints, PD against tacit."""
    from tacitarm.plots import plot_phase_portrait

    fig, axes = _fig(2, 3, (12, 7))
    for i, ctrl in enumerate(("pd", "tacit")):
        for j in range(3):
            plot_phase_portrait(runs.results[(ctrl, load)], j, ax=axes[i, j])
            axes[i, j].set_title(f"{'PD' if i == 0 else 'tacit'}, {load:g} kg")
    return fig


def fig5(runs: PaperRuns):
    """Shoulder against elbow angle, both loads, PD and tacit, with the correlation."""
    from tacitarm.plots import plot_joint_pair

    fig, axes = _fig(2, 2, (9, 8))
    for i, load in enumerate(PAPER_LOADS):
        for j, ctrl in enumerate(("pd", "tacit")):
            r = runs.metrics[(ctrl, load)].correlation[-1]
            plot_joint_pair(runs.results[(ctrl, load)], ax=axes[i, j], correlation=r)
            axes[i, j].set_title(f"{'PD' if j == 0 else 'tacit'}, {load:g} kg (r of last cycle)")
    return fig


def fig6(runs: PaperRuns, load: float = 0.5):
    """The wrist's integrated torque term: computed for PD, applied by tacit."""
    from tacitarm.plots import plot_feedback_integral

    fig, axes = _fig(1, 2, (11, 4))
    for j, ctrl in enumerate(("pd", "tacit")):
        plot_feedback_integral(runs.results[(ctrl, load)], 2, ax=axes[0, j])
        axes[0, j].set_title(f"{'PD (computed, not applied)' if j == 0 else 'tacit (applied)'}, "
                             f"{load:g} kg")  # fmt: skip
    return fig


def _cycles_fig(runs: PaperRuns, ctrl: str, load: float):
    from tacitarm.plots import plot_cycle_metrics

    fig, axes = _fig(3, 1, (6, 8))
    plot_cycle_metrics(runs.metrics[(ctrl, load)], axes[:, 0],
                       joint_names=runs.results[(ctrl, load)].arm.joint_names)  # fmt: skip
    axes[0, 0].set_title(f"{'tacit learning' if ctrl == 'tacit' else 'PD feedback'}, {load:g} kg")
    return fig


def fig7(runs: PaperRuns):
    """Tacit with 0.5 kg per cycle: error, energy (total/FF/FB), energy per joint."""
    return _cycles_fig(runs, "tacit", 0.5)


def fig8(runs: PaperRuns):
    """The same for PD with 0.5 kg."""
    return _cycles_fig(runs, "pd", 0.5)


def fig9(runs: PaperRuns):
    """Multidirectional reaching: three lines 60 degrees apart, error and energy of each."""
    from tacitarm.plots import plot_endpoint_trajectory

    fig, axes = _fig(1, 3, (14, 4.5))
    for d, (res, _) in enumerate(runs.directions):
        plot_endpoint_trajectory(res, ax=axes[0, 0], colorbar=d == 2)
    axes[0, 0].set_title("tacit learning, three directions (jet: time)")
    err = [m.error_rms[-1] for _, m in runs.directions]
    energy = [m.energy[-1] for _, m in runs.directions]
    labels = [f"dir. {d + 1}" for d in range(len(runs.directions))]
    axes[0, 1].bar(labels, err, color="0.4")
    axes[0, 1].set_ylabel("RMS error, last cycle [m]")
    axes[0, 2].bar(labels, energy, color="0.4")
    axes[0, 2].set_ylabel("energy, last cycle [J]")
    return fig


FIGURES = {"fig3": fig3, "fig4": fig4, "fig5": fig5, "fig6": fig6, "fig7": fig7, "fig8": fig8,
           "fig9": fig9}  # fmt: skip


def make_figures(
    runs: PaperRuns, out_dir: str | Path, *, formats=("png", "svg"), progress: Progress = None
) -> dict[str, list[Path]]:
    """Draw every figure into ``out_dir``; return ``name -> [paths]``."""
    formats = tuple(v.choice("format", f, ("png", "svg", "pdf")) for f in formats)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, list[Path]] = {}
    for name, build in FIGURES.items():
        if progress:
            progress(f"drawing {name}")
        fig = build(runs)
        paths[name] = []
        for fmt in formats:
            p = out / f"{name}.{fmt}"
            fig.savefig(p, dpi=110)
            paths[name].append(p)
    return paths
