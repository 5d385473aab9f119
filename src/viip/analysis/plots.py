"""Plots of a run log (headless: figures are drawn with the Agg canvas, no pyplot).

Every plotted derived quantity (support extents, moving averages, phase spans) comes
from ``viip.analysis.series`` so plots agree with metrics.json. Absent optional fields
and NaN segments are skipped, not fatal.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
import matplotlib

from ..files import ensure_dir, save_figure_atomic
from . import series as _m

DPI = 120

_COG = "C0"
_ZMP = "C3"
_ZMP_REF = "C2"


def _phase_colours():
    return list(matplotlib.colormaps["Pastel1"].colors) + list(matplotlib.colormaps["Pastel2"].colors)


def _phase_names(log: Mapping) -> list[str]:
    if "phase_names" not in log:
        return []
    return [str(s) for s in np.atleast_1d(np.asarray(log["phase_names"]))]


def shade_phases(axes, log: Mapping, t: np.ndarray) -> list[Patch]:
    """Shade each phase run on every axis (colour by phase id); returns legend handles."""
    runs = _m.phase_intervals(log)
    if not runs or t.size == 0:
        return []
    names = _phase_names(log)
    colours = _phase_colours()
    seen: dict[int, Patch] = {}
    for pid, a, b in runs:
        t0 = t[a]
        t1 = t[b] if b < t.size else t[-1]
        c = colours[pid % len(colours)]
        for ax in axes:
            ax.axvspan(t0, t1, color=c, alpha=0.4, lw=0, zorder=0)
        if pid not in seen:
            label = names[pid] if 0 <= pid < len(names) else f"phase {pid}"
            seen[pid] = Patch(facecolor=c, alpha=0.4, label=label)
    return [seen[k] for k in sorted(seen)]


def plot_series(ax, t, y, *args, **kw) -> None:
    """Plot unless y is all NaN (NaN gaps break the line)."""
    y = np.asarray(y, dtype=float)
    if y.size and np.isfinite(y).any():
        ax.plot(t, y, *args, **kw)


def save_figure(fig: Figure, path) -> Path:
    path = Path(path)
    ensure_dir(path.parent, what="plot")
    save_figure_atomic(fig, path, DPI)
    fig.clear()
    return path


def _get(log: Mapping, name: str):
    return np.asarray(log[name]) if name in log else None


def plot_loci(log: Mapping, path: str | os.PathLike, title: str | None = None) -> Path:
    """CoG and ZMP loci against time (Sugihara & Nakamura, Fig. 7); writes a PNG.

    A run that stepped (``footprints.stepped``) also gets its footprints seen from above
    (``footprints.draw_footprints``). Panels x, y, z. x/y: CoG (truth) solid, CoG reference dashed, measured ZMP, ZMP
    reference, and the support polygon's extent along the axis as a grey band. z: CoG
    height above the floor (truth solid, reference dashed) and floor_z. Phases shaded.
    """
    t = np.asarray(log["t"], dtype=float)
    n = t.size
    com = np.asarray(log["com"], dtype=float)
    com_ref = _get(log, "com_ref")
    zmp = _get(log, "zmp")
    zmp_ref = _get(log, "zmp_ref")
    floor = _get(log, "floor_z")
    ext = None
    if n and all(k in log for k in ("sole_pos", "contact", "sole_half_extents")):
        ext = _m.support_extents(log)

    from .footprints import draw_footprints, stepped
    top = n > 0 and "sole_pos" in log and stepped(log)
    fig = Figure(figsize=(16, 8) if top else (10, 8), layout="constrained")
    if top:  # a run that stepped: its footprints seen from above, beside the time panels
        gs = fig.add_gridspec(3, 2, width_ratios=(1.6, 1.0))
        axes = [fig.add_subplot(gs[0, 0])]
        axes += [fig.add_subplot(gs[k, 0], sharex=axes[0]) for k in (1, 2)]
        axes = np.array(axes)
        draw_footprints(fig.add_subplot(gs[:, 1]), log)
    else:
        axes = fig.subplots(3, 1, sharex=True)
    handles = shade_phases(axes, log, t)
    for k, (ax, axis) in enumerate(zip(axes[:2], "xy")):
        if ext is not None:
            lo, hi = ext[:, k, 0], ext[:, k, 1]
            ok = np.isfinite(lo) & np.isfinite(hi)
            if ok.any():
                ax.fill_between(t, np.where(ok, lo, 0.0), np.where(ok, hi, 0.0), where=ok,
                                color="0.45", alpha=0.3, lw=0, label="support region extent", zorder=1)
        plot_series(ax, t, com[:, k], "-", color=_COG, lw=1.6, label="CoG", zorder=4)
        if com_ref is not None:
            plot_series(ax, t, com_ref[:, k], "--", color=_COG, lw=1.2, label="CoG ref", zorder=4)
        if zmp is not None:
            plot_series(ax, t, zmp[:, k], "-", color=_ZMP, lw=0.8, label="ZMP (measured)", zorder=3)
        if zmp_ref is not None:
            plot_series(ax, t, zmp_ref[:, k], "--", color=_ZMP_REF, lw=1.0, label="ZMP ref", zorder=3)
        ax.set_ylabel(f"{axis} [m]")
    ax = axes[2]
    fz = floor if floor is not None else np.zeros(n)
    plot_series(ax, t, com[:, 2] - fz, "-", color=_COG, lw=1.6, label="CoG height above floor")
    if com_ref is not None:
        plot_series(ax, t, com_ref[:, 2] - fz, "--", color=_COG, lw=1.2, label="CoG ref height above floor")
    if floor is not None:
        plot_series(ax, t, floor, ":", color="k", lw=1.0, label="floor z")
    ax.set_ylabel("z [m]")
    ax.set_xlabel("time [s]")
    for a in axes:
        a.grid(True, lw=0.3, alpha=0.6)
    for a in (axes[0], axes[2]):  # the y panel has the same entries as the x panel
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    if handles:
        fig.legend(handles=handles, title="phase", loc="outside lower center", ncols=min(len(handles), 6), fontsize=8)
    if n:
        axes[0].set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1e-3)
    fig.suptitle(title if title is not None else "CoG / ZMP loci")
    return save_figure(fig, path)


def _model_items(model: Mapping | None):
    """Normalise a model dict: label -> value | (t0, t1, value) | list of (t0, t1, value)."""
    for label, spec in (model or {}).items():
        if np.isscalar(spec):
            yield label, [(None, None, float(spec))]
        else:
            segs = [spec] if (len(spec) == 3 and np.isscalar(spec[0])) else list(spec)
            yield label, [(float(a), float(b), float(v)) for a, b, v in segs]


def plot_grf(log: Mapping, path: str | os.PathLike, model: Mapping | None = None,
             title: str | None = None, window_s: float = 0.02) -> Path:
    """Vertical ground reaction force in body weights (grf_z / (m g)); writes a PNG.

    Raw (thin) and a ``window_s`` (20 ms) centred moving average (bold); ``fz_ref``
    dotted if logged. ``model`` adds predictions, in body weights: label -> value (a
    dashed horizontal line), (t0, t1, value) (a segment) or a list of such segments.
    Without ``mass``/``g`` in the log the force is plotted in newtons.
    """
    t = np.asarray(log["t"], dtype=float)
    fz = np.asarray(log["grf"], dtype=float)[:, 2] if "grf" in log else np.full(t.size, np.nan)
    try:
        weight = float(log["mass"]) * abs(float(log["g"]))
    except (KeyError, TypeError, ValueError):
        weight = float("nan")
    scaled = np.isfinite(weight) and weight > 0
    s = weight if scaled else 1.0
    unit = "body weights" if scaled else "N"

    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.subplots()
    handles = shade_phases([ax], log, t)
    plot_series(ax, t, fz / s, "-", color="0.45", lw=0.6, alpha=0.7, label="GRF z (raw)")
    if t.size > 1:
        dt = float(np.median(np.diff(t)))
        if dt > 0:
            plot_series(ax, t, _m.moving_average(fz, window_s, dt) / s, "-", color="C0", lw=1.8,
                  label=f"GRF z ({window_s * 1e3:.0f} ms average)")
    if "fz_ref" in log:
        plot_series(ax, t, np.asarray(log["fz_ref"], dtype=float) / s, ":", color="C1", lw=1.4, label="fz ref")
    for j, (label, segs) in enumerate(_model_items(model)):
        c = f"C{(j + 2) % 10}"
        for k, (a, b, v) in enumerate(segs):
            lab = label if k == 0 else None
            if a is None:
                ax.axhline(v, ls="--", color=c, lw=1.2, label=lab)
            else:
                ax.hlines(v, a, b, linestyles="--", colors=c, lw=1.6, label=lab)
    return finish_grf_figure(fig, ax, handles, t, unit, title if title is not None else
                             "vertical ground reaction force", path)


def finish_grf_figure(fig, ax, handles, t, unit, title, path) -> Path:
    """Labels, legends, limits and saving shared by the GRF plots."""
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"vertical GRF [{unit}]")
    ax.grid(True, lw=0.3, alpha=0.6)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    if handles:
        fig.legend(handles=handles, title="phase", loc="outside lower center", ncols=min(len(handles), 6), fontsize=8)
    if t.size:
        ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1e-3)
    fig.suptitle(title)
    return save_figure(fig, path)
