"""Pictures of runs that step: the footprints seen from above, and the instants to show.

``draw_footprints(ax, log)`` draws, in the floor plane, every place a sole stood (its
rectangle where it touched down, numbered in order, left blue and right red), the COG's
path, the capture point's path (truth, ``stepping.capture_points``) and the landing
points the controller chose (crosses); ``plot_loci`` adds it beside the time panels of a
run that stepped. ``stepping_snapshot_times(log)`` picks the start, the push, each step's
lift-off and touchdown and the end.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.patches import Polygon

from ..laws.mviip.footstep import sole_rectangle
from .stepping import capture_points, step_table

_SIDE_COLOUR = {"left": "C0", "right": "C3"}


def stepped(log: Mapping) -> bool:
    """The run took a step (a sole left the floor for 5 ms and came down elsewhere), or
    it is a run that could (it logged the stepping decision)."""
    return "landing_target" in log or bool(step_table(log))


def draw_footprints(ax, log: Mapping) -> None:
    """Footprints, COG, capture point and chosen landing points in the x-y plane (m)."""
    sole = np.asarray(log["sole_pos"], dtype=float)
    yaw = np.asarray(log["sole_yaw"], dtype=float) if "sole_yaw" in log else np.zeros(sole.shape[:2])
    half = np.asarray(log["sole_half_extents"], dtype=float)
    prints = [(side, sole[0, k, :2], yaw[0, k]) for k, side in enumerate(("left", "right"))]
    t = np.asarray(log["t"], dtype=float)
    rows = step_table(log)
    for r in rows:
        if r["landed"] is not None:
            k = 0 if r["leg"] == "left" else 1
            i = int(np.searchsorted(t, r["touchdown_s"] - 1e-9))
            prints.append((r["leg"], np.asarray(r["landed"]), yaw[min(i, len(t) - 1), k]))
    for n, (side, c, y) in enumerate(prints):
        corners = sole_rectangle(float(c[0]), float(c[1]), float(y), half)
        ax.add_patch(Polygon(corners, closed=True, fill=n >= 2, alpha=0.25 if n >= 2 else 1.0, lw=1.2,
                             edgecolor=_SIDE_COLOUR[side], facecolor=_SIDE_COLOUR[side]))
        if n >= 2:
            ax.annotate(str(n - 1), (float(c[0]), float(c[1])), ha="center", va="center", fontsize=7)
    com = np.asarray(log["com"], dtype=float)
    ax.plot(com[:, 0], com[:, 1], "-", color="k", lw=1.2, label="CoG")
    xi = capture_points(log)
    ax.plot(xi[:, 0], xi[:, 1], ":", color="C2", lw=1.0, label="capture point")
    for r in rows:
        if r["target"] is not None:
            ax.plot(*r["target"], "x", color=_SIDE_COLOUR[r["leg"]], ms=7, mew=1.5)
    ax.plot([], [], "x", color="0.3", label="chosen landing point")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.legend(loc="best", fontsize=7, frameon=False)
    ax.set_title("footprints (left blue, right red; filled: where a step landed)", fontsize=8)


def stepping_snapshot_times(log: Mapping, n: int = 8) -> list[float]:
    """Up to ``n`` instants: the start, the push (``config.push_time``), each step's lift-off
    and touchdown, the end; evenly spread ones fill the gaps of a run with few steps."""
    t = np.asarray(log["t"], dtype=float)
    cfg = getattr(log, "config", None) or {}
    picks = [float(t[0]), float(t[-1])]
    if float(cfg.get("push") or 0.0) > 0.0:
        picks.append(float(cfg.get("push_time", t[0])))
    for r in step_table(log):
        picks.append(r["liftoff_s"])
        if r["touchdown_s"] is not None:
            picks.append(r["touchdown_s"])
    picks = sorted(set(min(max(p, float(t[0])), float(t[-1])) for p in picks))
    if len(picks) > n:  # keep the first and last, thin the rest evenly
        keep = np.linspace(0, len(picks) - 1, n).round().astype(int)
        picks = [picks[i] for i in sorted(set(keep.tolist()))]
    for x in np.linspace(float(t[0]), float(t[-1]), n + 2)[1:-1]:
        if len(picks) >= n:
            break
        if min(abs(x - p) for p in picks) > 0.05:
            picks.append(float(x))
    return sorted(picks)
