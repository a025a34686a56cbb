import os
import sys

# the suite keeps the bytecode of its modules and of tacitarm's (in __pycache__, ignored by
# git) even where PYTHONDONTWRITEBYTECODE is set: each test process would otherwise compile
# them, and pytest rewrite the asserts of every test module, afresh (about 4 s a process)
sys.dont_write_bytecode = False

os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering for the MuJoCo tests
os.environ.setdefault("MPLBACKEND", "Agg")  # figures are drawn headless in the tests

import numpy as np  # noqa: E402 (after the bytecode switch above)
import pytest  # noqa: E402

from tacitarm.arm.model import ArmParams, Segment  # noqa: E402


def random_arm(rng: np.random.Generator, n: int, load: bool = True) -> ArmParams:
    """An arm with parameters in human ranges: 0.05-0.4 m, 0.1-3 kg."""
    segs = []
    for _ in range(n):
        L = rng.uniform(0.05, 0.4)
        m = rng.uniform(0.1, 3.0)
        segs.append(Segment(L, m, rng.uniform(0.2, 0.8) * L, m * (rng.uniform(0.2, 0.4) * L) ** 2))
    return ArmParams(tuple(segs), load_mass=rng.uniform(0.0, 1.0) if load else 0.0)


@pytest.fixture
def rng():
    return np.random.default_rng(20140101)


def _figure_pieces(ax, renderer):
    """What a panel draws outside its data: frame, title, axes (ticks, labels), legend, texts."""
    out = [("frame", ax.bbox)]
    if ax.title.get_visible() and ax.title.get_text():
        out.append(("title", ax.title.get_window_extent(renderer)))
    for what, axis in (("x axis", ax.xaxis), ("y axis", ax.yaxis)):
        box = axis.get_tightbbox(renderer)
        if box is not None and box.width > 0:
            out.append((what, box))
    if ax.get_legend() is not None:
        out.append(("legend", ax.get_legend().get_window_extent(renderer)))
    out += [(f"text {t.get_text()!r}", t.get_window_extent(renderer)) for t in ax.texts]
    return out


def layout_problems(fig, dpi: float = 110.0) -> list[str]:
    """Where a figure's panels overlap one another or leave the page (empty when none).

    Each panel's frame, title, x and y axes (tick labels and label), legend and
    texts are boxes; the figure's own texts (a suptitle) are boxes of a panel
    of their own. Two boxes of different panels may not overlap, and no box
    may leave the figure, by more than a pixel (extents are rounded to whole
    pixels at ``dpi``).
    """
    import itertools

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_dpi(dpi)
    FigureCanvasAgg(fig)
    fig.draw_without_rendering()
    renderer = fig.canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    pieces = [
        (i, what, b) for i, ax in enumerate(fig.axes) for what, b in _figure_pieces(ax, renderer)
    ]
    pieces += [
        (-1, f"figure text {t.get_text()!r}", t.get_window_extent(renderer)) for t in fig.texts
    ]
    assert len(pieces) > 2 * len(fig.axes)  # frames and axes were found
    bad = []
    for i, what, b in pieces:
        if b.x0 < -1 or b.y0 < -1 or b.x1 > width + 1 or b.y1 > height + 1:
            bad.append(f"panel {i}'s {what} leaves the figure ({b.extents.round()})")
    for (i, wa, a), (j, wb, b) in itertools.combinations(pieces, 2):
        w, h = min(a.x1, b.x1) - max(a.x0, b.x0), min(a.y1, b.y1) - max(a.y0, b.y0)
        if i != j and w > 1 and h > 1:
            bad.append(f"panel {i}'s {wa} overlaps panel {j}'s {wb} ({w:.0f} x {h:.0f} px)")
    return bad
