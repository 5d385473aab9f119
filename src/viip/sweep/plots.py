"""A sweep's pictures: heatmap.png (two axes: the share of the cells that passed, and of
those that survived, per pair of values) and success.png (every axis: the pass and
survival rates per value, over the other axes and the seeds)."""

from __future__ import annotations

import numpy as np

from ..files import save_figure_atomic
from .table import by_value, tally, text


def _figure(*a, **k):
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    return plt, plt.figure(*a, **k)


def heatmap(spec, rows: dict, path) -> None:
    a, b = spec.plot_axes
    va, vb = spec.axes[a], spec.axes[b]
    plt, fig = _figure(figsize=(5.0 + 1.2 * len(vb), 1.2 + 0.45 * len(va)), layout="constrained")
    try:
        for k, what in enumerate(("passed", "survived")):
            ax = fig.add_subplot(1, 2, k + 1)
            grid = np.full((len(va), len(vb)), np.nan)
            notes = {}
            for i, x in enumerate(va):
                for j, y in enumerate(vb):
                    t = tally([(c, rows[c.id]) for c in spec.cells if c.id in rows and c.options.get(a) == x
                               and c.options.get(b) == y])
                    if t["ran"]:
                        grid[i, j] = t[what] / t["ran"]
                        notes[i, j] = f"{t[what]}/{t['ran']}"
                    elif t["refused"]:
                        notes[i, j] = "refused"
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0.0, vmax=1.0)
            for (i, j), s in notes.items():
                ax.text(j, i, s, ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(vb)), [text(v) for v in vb], rotation=45, fontsize=7)
            ax.set_yticks(range(len(va)), [text(v) for v in va], fontsize=7)
            ax.set_xlabel(b)
            ax.set_ylabel(a)
            ax.set_title(f"{what} (share of the cells that ran)", fontsize=9)
        fig.colorbar(im, ax=fig.axes, shrink=0.8)
        fig.suptitle(f"viip sweep: {spec.description or spec.path.name}", fontsize=10)
        save_figure_atomic(fig, path, dpi=110)
    finally:
        plt.close(fig)


def success(spec, rows: dict, path) -> None:
    axes = spec.plot_axes
    plt, fig = _figure(figsize=(4.2 * max(1, len(axes)), 3.2), layout="constrained")
    try:
        for k, axis in enumerate(axes):
            ax = fig.add_subplot(1, len(axes), k + 1)
            vals = spec.axes[axis]
            x = np.arange(len(vals))
            for what, style in (("passed", "o-"), ("survived", "s--")):
                y = []
                for _, pairs in by_value(spec, rows, axis):
                    t = tally(pairs)
                    y.append(t[what] / t["ran"] if t["ran"] else np.nan)
                ax.plot(x, y, style, label=what)
            ax.set_xticks(x, [text(v) for v in vals], rotation=45, fontsize=7)
            ax.set_ylim(-0.05, 1.05)
            ax.set_xlabel(axis)
            ax.set_ylabel("share of the cells that ran")
            ax.grid(alpha=0.3)
        if fig.axes:
            fig.axes[0].legend(fontsize=8)
        fig.suptitle(f"viip sweep: {spec.description or spec.path.name}", fontsize=10)
        save_figure_atomic(fig, path, dpi=110)
    finally:
        plt.close(fig)


def draw(folder, spec) -> list[str]:
    """Every picture the sweep's axes allow; returns the files written."""
    out = []
    if not spec.plot_axes:
        return out
    if len(spec.plot_axes) == 2:
        heatmap(spec, folder.rows, folder.path / "heatmap.png")
        out.append("heatmap.png")
    success(spec, folder.rows, folder.path / "success.png")
    out.append("success.png")
    return out
