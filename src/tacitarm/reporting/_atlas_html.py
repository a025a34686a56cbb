"""What the atlases found, in words, figures and an HTML page."""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from tacitarm._io import atomic_path, write_text
from tacitarm.experiments.atlas import (
    PAPER_POINT,
    confusion,
    prediction,
)
from tacitarm.plots._files import save_figure
from tacitarm.plots.atlas import class_map, metric_map, radius_map


def _pct(a: int, b: int) -> str:
    return f"{a} of {b} ({100.0 * a / b:.0f} %)" if b else "0 of 0"


def _agreement(table) -> tuple[int, int, list[str]]:
    """Agreement of 'stable orbit' with 'converged' over the sub-grid, and the mismatches."""
    sub = table[table["floquet"]]
    pred = prediction(sub) == "stable orbit"
    conv = (sub["class"] == "converged").to_numpy()
    agree = int(np.sum(pred == conv))
    wrong = []
    for (_, r), p, c in zip(sub.iterrows(), pred, conv, strict=True):
        if p != c:
            wrong.append(r)
    return agree, len(sub), wrong


def _describe_row(r, axes) -> str:
    parts = []
    for a in axes:
        unit = {"gains.k": "N/m", "gains.C": "1/s", "load_kg": "kg", "task.tilt_deg": "deg"}[a]
        name = {"gains.k": "k", "gains.C": "C", "load_kg": "load", "task.tilt_deg": "tilt"}[a]
        parts.append(f"{name} {r[a]:.3g} {unit}")
    rho = "n/a" if not np.isfinite(r["rho"]) else f"{r['rho']:.3g}"
    return f"{', '.join(parts)}: {r['class']}, radius {rho}, orbit {'yes' if r['orbit'] else 'no'}"


def _gain_findings(table) -> list[str]:
    out = []
    for load in sorted(table["load_kg"].unique()):
        t = table[table["load_kg"] == load]
        n = len(t)
        conv = t[t["class"] == "converged"]
        counts = t["class"].value_counts().to_dict()
        line = (
            f"Gain atlas, load {load:g} kg: converged in {_pct(len(conv), n)} of the (k, C) grid"
        )
        if len(conv):
            line += (
                f"; converged runs span k {conv['gains.k'].min():g} to {conv['gains.k'].max():g}"
                f" N/m and C {conv['gains.C'].min():.3g} to {conv['gains.C'].max():.3g} 1/s"
            )
            # the largest converged C at each k: where learning stops working
            edge = conv.groupby("gains.k")["gains.C"].max()
            k20 = t[np.isclose(t["gains.k"], 20.0)]
            if len(k20):
                c_ok = k20[k20["class"] == "converged"]["gains.C"]
                if len(c_ok):
                    line += (
                        f"; at k = 20 N/m it converges for C {c_ok.min():.3g} to "
                        f"{c_ok.max():.3g} 1/s"
                    )
                else:
                    line += "; at k = 20 N/m no C converges"
            line += (
                f"; the largest converged C rises from {edge.iloc[0]:.3g} 1/s at k "
                f"{edge.index[0]:g} to {edge.iloc[-1]:.3g} 1/s at k {edge.index[-1]:g}"
            )
        line += ". Classes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + "."
        paper = t[np.isclose(t["gains.k"], PAPER_POINT[0])]
        if len(paper):
            nearest = paper.iloc[(paper["gains.C"] - PAPER_POINT[1]).abs().argsort()[:1]]
            r = nearest.iloc[0]
            line += (
                f" Nearest grid cell to the paper's point (k 20, C {r['gains.C']:.3g}): "
                f"{r['class']}."
            )
        out.append(line)
    return out


def _direction_findings(table) -> list[str]:
    out = []
    for tilt in sorted(table["task.tilt_deg"].unique()):
        t = table[table["task.tilt_deg"] == tilt].sort_values("load_kg")
        ok = t[t["class"] == "converged"]["load_kg"]
        bad = t[t["class"] != "converged"]["load_kg"]
        if bad.empty:
            out.append(
                f"tilt {tilt:+g} deg: converges at every load up to {t['load_kg'].max():g} kg"
            )
        elif ok.empty:
            lo, hi = t["load_kg"].min(), t["load_kg"].max()
            out.append(
                f"tilt {tilt:+g} deg: never converges, at any load from {lo:g} to {hi:g} kg"
            )
        else:
            first_bad = bad.min()
            before = ok[ok < first_bad]
            why = t[t["load_kg"] == first_bad]["class"].iloc[0]
            again = ", ".join(f"{x:g}" for x in sorted(ok[ok > first_bad].tolist()))
            if len(before):
                head = f"converges up to {before.max():g} kg, first fails at {first_bad:g} kg"
            else:
                head = f"fails at {first_bad:g} kg ({why}), the lightest load tried"
                why = ""
            out.append(
                f"tilt {tilt:+g} deg: {head}"
                + (f" ({why})" if why else "")
                + (f"; converges again at {again} kg" if again else "")
            )
    return out


# --- figures and report ----------------------------------------------------------------------
def _pivot(table, x: str, y: str, col: str, xs, ys, fill=np.nan):
    grid = np.full((len(ys), len(xs)), fill, dtype=object if isinstance(fill, str) else float)
    xi = {val: i for i, val in enumerate(xs)}
    yi = {val: i for i, val in enumerate(ys)}
    for _, r in table.iterrows():
        if r[x] in xi and r[y] in yi:
            grid[yi[r[y]], xi[r[x]]] = r[col]
    return grid


def _figure(
    table,
    x: str,
    y: str,
    *,
    title: str,
    log_y: bool,
    xlabel: str,
    ylabel: str,
    mark,
    mark_label: str,
):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    xs = sorted(table[x].unique())
    ys = sorted(table[y].unique())
    conv = table.assign(
        error_mm=np.where(table["class"] == "converged", 1000.0 * table["error_rms_m"], np.nan),
        energy_c=np.where(table["class"] == "converged", table["energy_j"], np.nan),
        fb_c=np.where(table["class"] == "converged", 100.0 * table["share_fb"], np.nan),
    )
    fig, axes = plt.subplots(2, 3, figsize=(17, 9.5), constrained_layout=True)
    kw = dict(xlabel=xlabel, ylabel=ylabel, log_y=log_y, mark=mark, mark_label=mark_label)
    metric_map(
        xs,
        ys,
        _pivot(conv, x, y, "error_mm", xs, ys),
        ax=axes[0, 0],
        title="converged RMS error (last cycle)",
        cbar_label="mm",
        log_values=True,
        **kw,
    )
    metric_map(
        xs,
        ys,
        _pivot(conv, x, y, "energy_c", xs, ys),
        ax=axes[0, 1],
        title="converged energy (last cycle)",
        cbar_label="J",
        log_values=True,
        **kw,
    )
    metric_map(
        xs,
        ys,
        _pivot(conv, x, y, "fb_c", xs, ys),
        ax=axes[0, 2],
        title="converged FB share (last cycle)",
        cbar_label="%",
        cmap="magma",
        **kw,
    )
    classes = _pivot(table, x, y, "class", xs, ys, fill="invalid")
    class_map(xs, ys, classes, ax=axes[1, 0], title="class (with twin)", **kw)
    fl = table[table["floquet"]]
    if len(fl):
        fx = sorted(fl[x].unique())
        fy = sorted(fl[y].unique())
        rho = _pivot(fl, x, y, "rho", fx, fy)
        orbit = _pivot(fl.assign(orb=fl["orbit"].astype(float)), x, y, "orb", fx, fy) == 1.0
        radius_map(
            fx,
            fy,
            rho,
            closed=orbit,
            ax=axes[1, 1],
            title="Floquet spectral radius (hatched: no orbit found)",
            **kw,
        )
        pred = fl.assign(pred=prediction(fl))
        pc = _pivot(pred, x, y, "pred", fx, fy, fill="no orbit")
        code = {"stable orbit": "converged", "unstable orbit": "unsettled", "no orbit": "diverged"}
        class_map(
            fx,
            fy,
            np.vectorize(code.get)(pc),
            ax=axes[1, 2],
            legend=False,
            title="Floquet prediction: green stable orbit,\norange unstable, red none",
            **kw,
        )
    else:
        axes[1, 1].set_axis_off()
        axes[1, 2].set_axis_off()
    fig.suptitle(title)
    return fig


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    (written,) = save_figure(fig, path.parent, path.stem, ("png",), dpi=90)
    plt.close(fig)
    return written


def _table_html(conf: Mapping[str, Mapping[str, int]]) -> str:
    cols = ["stable orbit", "unstable orbit", "no orbit"]
    head = "<tr><th>class \\ Floquet</th>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>"
    body = "".join(
        f"<tr><td>{html.escape(k)}</td>" + "".join(f"<td>{row[c]}</td>" for c in cols) + "</tr>"
        for k, row in conf.items()
    )
    return f"<table border=1 cellpadding=4>{head}{body}</table>"


def _write_parquet(df, path: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df.reset_index(drop=True), preserve_index=False)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def _img(path: Path) -> str:
    return f'<p><img src="{html.escape(path.name)}" style="max-width:100%"></p>'


def _report(out: Path, sections: list[tuple[str, str]]) -> Path:
    css = "body{font-family:sans-serif;max-width:1200px;margin:auto} td,th{text-align:right}"
    body = "".join(f"<h2>{html.escape(h)}</h2>{t}" for h, t in sections)
    doc = (
        "<!doctype html><html><head><meta charset='utf-8'><title>tacitarm stability atlas"
        f"</title><style>{css}</style></head><body><h1>The stability atlas of tacit learning"
        f"</h1>{body}</body></html>"
    )
    return write_text(out / "atlas.html", doc)


def _ul(items: Sequence[str]) -> str:
    return "<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in items) + "</ul>"


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def _radii(rho) -> str:
    lo, hi = float(rho.min()), float(rho.max())
    return f"radius {lo:.3g}" if f"{lo:.3g}" == f"{hi:.3g}" else f"radii {lo:.3g} to {hi:.3g}"


def _runs(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _floquet_text(name: str, table, axes) -> tuple[list[str], str]:
    agree, total, wrong = _agreement(table)
    sub = table[table["floquet"]]
    lines = []
    if total:
        lines.append(
            f"{name}: the prediction 'converged iff the periodic orbit closed and its spectral "
            f"radius is below 1' agrees with the class in {_pct(agree, total)} of the "
            f"{total} Floquet cells"
        )
        orb = sub[sub["orbit"]]
        if len(orb):
            lines.append(
                f"{name}: the orbit closed in {_pct(len(orb), total)} cells; median "
                f"finite-difference agreement between h = 1e-6 and 1e-5: "
                f"{np.nanmedian(orb['h_agreement']):.2g} (monodromy, relative)"
            )
        conv = sub[(sub["class"] == "converged") & sub["orbit"]]
        if len(conv):
            lines.append(
                f"{name}: converged runs have {_radii(conv['rho'])} (median "
                f"{conv['rho'].median():.3g})"
            )
        slow = sub[(sub["class"] == "slow") & sub["orbit"]]
        n_cyc = int(np.nanmax(sub["n_cycles"])) if len(sub) else 0
        stable, unstable = slow[slow["rho"] < 1.0], slow[slow["rho"] >= 1.0]
        unknown = len(slow) - len(stable) - len(unstable)  # a closed orbit without a radius
        if len(stable):
            lines.append(
                f"{name}: {_runs(len(stable), 'slow run has', 'slow runs have')} a stable "
                f"orbit ({_radii(stable['rho'])}): "
                f"stable but slow, the run is too short (radius^{n_cyc} = "
                f"{stable['rho'].max() ** n_cyc:.2g} at the largest, over the run's {n_cyc} "
                "cycles)"
            )
        if len(unstable):
            lines.append(
                f"{name}: {_runs(len(unstable), 'slow run has', 'slow runs have')} a closed "
                f"but unstable orbit ({_radii(unstable['rho'])}): their error still falls, so "
                "they are not necessarily heading for that orbit; where they go is not checked"
            )
        if unknown:
            lines.append(
                f"{name}: {_runs(unknown, 'slow run has', 'slow runs have')} a closed orbit "
                "whose radius could not be computed"
            )
    mism = "".join(f"<li>{html.escape(_describe_row(r, axes))}</li>" for r in wrong[:40])
    more = f"<p>... and {len(wrong) - 40} more</p>" if len(wrong) > 40 else ""
    text = (
        _ul(lines)
        + _table_html(confusion(table))
        + (
            f"<p>Cells where the prediction and the class differ ({len(wrong)}):</p>"
            f"<ul>{mism}</ul>{more}"
            if wrong
            else "<p>No cell where they differ.</p>"
        )
    )
    return lines, text
