"""The step's pictures: the MVIIP leg forces and lengths (legs.png) and the point-mass
snapshots (the paper's Fig. 10)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .plots import plot_series, save_figure, shade_phases
from .step import leg_indices, step_events, step_snapshot_ticks




def plot_legs(log: Mapping, path: str | os.PathLike, title: str | None = None) -> Path:
    """Leg forces f_K, f_S (N) and lengths l_K, l_S with ref l_K (and ref l_S) against time.

    Phases shaded; lift-off and touchdown (``step_events``) marked by vertical lines.
    """
    t = np.asarray(log["t"], dtype=float)
    f = np.asarray(log["leg_force"], dtype=float)
    ll = np.asarray(log["leg_length"], dtype=float)
    lr = np.asarray(log["leg_ref_length"], dtype=float) if "leg_ref_length" in log else np.full_like(ll, np.nan)
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    handles = shade_phases(axes, log, t)
    ax = axes[0]
    plot_series(ax, t, f[:, 0], "-", color="C1", lw=1.5, label="$f_K$")
    plot_series(ax, t, f[:, 1], "-", color="C0", lw=1.5, label="$f_S$")
    try:
        ax.axhline(float(log["mass"]) * float(log["g"]), color="0.4", ls=":", lw=1.0, label="$mg$")
    except (KeyError, TypeError, ValueError):
        pass
    ax.set_ylabel("leg force [N]")
    ax = axes[1]
    plot_series(ax, t, ll[:, 0], "-", color="C1", lw=1.5, label="$l_K$ (to the foot, also in the air)")
    plot_series(ax, t, ll[:, 1], "-", color="C0", lw=1.5, label="$l_S$")
    plot_series(ax, t, lr[:, 0], "--", color="C1", lw=1.2, label="ref $l_K$")
    plot_series(ax, t, lr[:, 1], "--", color="C0", lw=1.0, label="ref $l_S$")
    ax.set_ylabel("leg length [m]")
    ax.set_xlabel("time [s]")
    ev = step_events(log, getattr(log, "config", None) or {})
    for a in axes:
        for i, c in ((ev.liftoff, "C3"), (ev.touchdown, "C2")):
            if i is not None:
                a.axvline(t[i], color=c, lw=0.8, ls="-.")
        a.grid(True, lw=0.3, alpha=0.6)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    if handles:
        fig.legend(handles=handles, title="phase", loc="outside lower center", ncols=min(len(handles), 6), fontsize=8)
    if t.size:
        axes[0].set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1e-3)
    fig.suptitle(title if title is not None else "MVIIP legs: forces and lengths (lift-off -., red; touchdown -., green)")
    return save_figure(fig, path)


def plot_pointmass_snapshots(log: Mapping, path: str | os.PathLike, n: int = 8, title: str | None = None) -> Path:
    """The paper's Fig. 10 for the point-mass model: a mass on two telescopic legs at
    ``step_snapshot_ticks`` instants, in the frontal plane (y horizontal, z up).

    Leg K orange, leg S blue; a leg out of contact (foot in the air or unloaded) dashed;
    the COG path over the run as a thin grey line in every panel.
    """
    config = getattr(log, "config", None) or {}
    t = np.asarray(log["t"], dtype=float)
    com = np.asarray(log["com"], dtype=float)
    sole = np.asarray(log["sole_pos"], dtype=float)
    contact = np.asarray(log["contact"], dtype=bool)
    phase = np.asarray(log["phase"])
    names = [str(s) for s in np.atleast_1d(np.asarray(log["phase_names"]))] if "phase_names" in log else []
    iK, iS = leg_indices(config)
    ticks = step_snapshot_ticks(log, config, n)
    cols = min(4, len(ticks))
    rows = int(np.ceil(len(ticks) / cols))
    fig = Figure(figsize=(3.0 * cols, 3.2 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True)).ravel()
    ys = np.concatenate([com[:, 1], sole[:, :, 1].ravel()])
    ys = ys[np.isfinite(ys)]
    y0, y1 = (float(ys.min()), float(ys.max())) if ys.size else (-0.1, 0.1)
    pad = 0.03
    zmax = float(np.nanmax(com[:, 2])) if np.isfinite(com[:, 2]).any() else 0.25
    for ax, i in zip(axes, ticks):
        ax.axhline(0.0, color="k", lw=1.2)
        ax.plot(com[:, 1], com[:, 2], "-", color="0.75", lw=0.6)
        for k, c in ((iK, "C1"), (iS, "C0")):
            ls = "-" if contact[i, k] else "--"
            ax.plot([sole[i, k, 1], com[i, 1]], [sole[i, k, 2], com[i, 2]], ls, color=c, lw=2.0)
            ax.plot(sole[i, k, 1], sole[i, k, 2], "^" if contact[i, k] else "v", color=c, ms=7)
        ax.plot(com[i, 1], com[i, 2], "o", color="k", ms=12)
        ph = names[int(phase[i])] if 0 <= int(phase[i]) < len(names) else str(int(phase[i]))
        ax.set_title(f"t = {t[i]:.3f} s  ({ph})", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(y0 - pad, y1 + pad)
        ax.set_ylim(-0.01, zmax + 0.03)
        ax.grid(True, lw=0.3, alpha=0.5)
    for ax in axes[len(ticks):]:
        ax.set_visible(False)
    for ax in axes[(rows - 1) * cols:]:
        ax.set_xlabel("y [m]")
    for r in range(rows):
        axes[r * cols].set_ylabel("z [m]")
    fig.suptitle(title if title is not None else
                 "MVIIP step in place, point mass (Fig. 10): leg K orange, leg S blue, dashed = no contact")
    return save_figure(fig, path)
