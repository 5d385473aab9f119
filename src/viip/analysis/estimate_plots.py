"""Estimate vs truth: base height, base velocity, COG velocity, phases shaded (matplotlib
``Figure``, no pyplot: safe in any thread and headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

_COLORS = {"contact": "#eef5ee", "flight": "#fbe0e0", "landing": "#f3e6f7"}


def _spans(mask, t):
    """(t_start, t_end) of the runs of True in ``mask``."""
    m = np.asarray(mask, bool).astype(int)
    edges = np.flatnonzero(np.diff(np.r_[0, m, 0]))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
    return [(t[a], t[b - 1] + dt) for a, b in zip(edges[::2], edges[1::2])]


def plot_estimate(t, est: dict, true: dict, out_path, *, phases: dict | None = None, title="viip base estimate",
                  sigma: dict | None = None):
    """Write a figure of estimate vs truth.

    ``est`` / ``true``: dicts with ``base_pos`` (N, 3), ``base_linvel`` (N, 3), ``com_vel``
    (N, 3); ``phases``: {name: (N,) bool} shaded in every panel; ``sigma``: optional
    {"base_linvel": (N, 3)} 1-sigma of the estimate, drawn as a band on the error panel."""
    from matplotlib.figure import Figure

    t = np.asarray(t, float)
    fig = Figure(figsize=(11, 10), constrained_layout=True)
    axs = fig.subplots(5, 1, sharex=True)
    e_v = est["base_linvel"] - true["base_linvel"]
    panels = [
        (axs[0], "base height (m)", [(est["base_pos"][:, 2], true["base_pos"][:, 2], "z")]),
        (axs[1], "base velocity (m/s)", [(est["base_linvel"][:, i], true["base_linvel"][:, i], "xyz"[i]) for i in range(3)]),
        (axs[2], "COG velocity (m/s)", [(est["com_vel"][:, i], true["com_vel"][:, i], "xyz"[i]) for i in range(3)]),
    ]
    cols = ("tab:blue", "tab:orange", "tab:green")
    for ax, label, curves in panels:
        for (e, tr, name), c in zip(curves, cols):
            ax.plot(t, tr, color=c, lw=2.2, alpha=0.35, label=f"{name} truth")
            ax.plot(t, e, color=c, lw=0.8, label=f"{name} estimate")
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=7, ncol=6)
    ax = axs[3]
    for i, c in enumerate(cols):
        ax.plot(t, e_v[:, i] * 1e3, color=c, lw=0.8, label="xyz"[i])
        if sigma is not None and "base_linvel" in sigma:
            s = sigma["base_linvel"][:, i] * 1e3
            ax.fill_between(t, -2 * s, 2 * s, color=c, alpha=0.1, lw=0)
    ax.set_ylabel("base velocity error (mm/s)")
    lim = np.nanpercentile(np.abs(e_v[np.isfinite(e_v).all(1)]) * 1e3, 99.5) * 1.5 if np.isfinite(e_v).any() else 1
    ax.set_ylim(-lim, lim)
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    ax = axs[4]
    ax.plot(t, (est["base_pos"][:, 2] - true["base_pos"][:, 2]) * 1e3, color="k", lw=0.8, label="height error")
    ax.set_ylabel("height error (mm)")
    ax.set_xlabel("t (s)")
    for a in axs:
        a.grid(alpha=0.3)
        for name, mask in (phases or {}).items():
            for t0, t1 in _spans(mask, t):
                a.axvspan(t0, t1, color=_COLORS.get(name, "#f0f0f0"), lw=0, zorder=0)
    if phases:
        from matplotlib.patches import Patch
        fig.legend(handles=[Patch(color=_COLORS.get(n, "#f0f0f0"), label=n) for n in phases], loc="outside lower center",
                   ncol=len(phases), fontsize=8)
    fig.suptitle(title)
    from ..files import save_figure_atomic
    out_path = Path(out_path)
    save_figure_atomic(fig, out_path, 110)  # next to the final name, never through a symlink
    return out_path


def plot_estimate_log(log, out_path, title=None):
    """``plot_estimate`` of a run log with the estimator's fields (``viip.log.ESTIMATE_FIELDS``),
    the truth's phases shaded, +-2 sigma of the filter's velocity on the error panel."""
    from .estimate import phase_masks, truth_in_estimate_frame

    est = {"base_pos": np.asarray(log["base_pos_est"]), "base_linvel": np.asarray(log["base_vel_est"]),
           "com_vel": np.asarray(log["com_vel_est"])}
    t = truth_in_estimate_frame(log)
    true = {"base_pos": t["base_pos"], "base_linvel": t["base_vel"], "com_vel": t["com_vel"]}
    # the estimator's z = 0 is the soles' height at its start: drawn against the truth's
    est["base_pos"] = est["base_pos"] - (est["base_pos"][0] - true["base_pos"][0])
    sig = {"base_linvel": np.sqrt(np.maximum(np.asarray(log["est_cov"])[:, 3:6], 0))}
    cfg = getattr(log, "config", {}) or {}
    title = title or f"viip {cfg.get('motion', 'run')} ({cfg.get('robot', 'robot')}): base estimate vs truth " \
                     f"({cfg.get('sensor_model', 'sensors')}, seed {cfg.get('seed', 0)})"
    return plot_estimate(log["t"], est, true, out_path, phases=phase_masks(log), title=title, sigma=sig)
