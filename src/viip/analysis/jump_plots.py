"""The jump's picture of the ground force against the VIIP model (grf.png)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .jump import GRF_WINDOW_S, filtered_fz, jump_metrics, model_grf_curves, phase_mask, weight
from .plots import finish_grf_figure, plot_series, shade_phases


def plot_jump_grf(log: Mapping, path: str | os.PathLike, config: Mapping | None = None,
                  title: str | None = None) -> Path:
    """Vertical GRF of a jump in body weights, with the VIIP model's prediction; writes a PNG.

    Raw (thin) and 20 ms centred moving average (bold) of grf_z / (m g), ``fz_ref``
    dotted if logged, phases shaded; the model force along the logged COG height for
    lift-off (Eq. (8) with the Eq. (11) spring) and landing (Eq. (12) spring), see
    ``model_grf_curves``, and the model peaks (1 + 2 z_H / z_d at the stoop bottom,
    1 + v_td^2 / (g landing_depth) at maximum compression) as short dashed lines.
    """
    from matplotlib.figure import Figure

    if config is None:
        config = getattr(log, "config", None) or {}
    t = np.asarray(log["t"], dtype=float)
    fz = np.asarray(log["grf"], dtype=float)[:, 2]
    try:
        m, g = weight(log)
        s, unit = m * g, "body weights"
    except (KeyError, TypeError, ValueError):
        m = g = float("nan")
        s, unit = 1.0, "N"

    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.subplots()
    handles = shade_phases([ax], log, t)
    plot_series(ax, t, fz / s, "-", color="0.45", lw=0.6, alpha=0.7, label="GRF z (raw)")
    if t.size > 1:
        plot_series(ax, t, filtered_fz(log) / s, "-", color="C0", lw=1.8,
                 label=f"GRF z ({GRF_WINDOW_S * 1e3:.0f} ms average)")
    if "fz_ref" in log:
        plot_series(ax, t, np.asarray(log["fz_ref"], dtype=float) / s, ":", color="C1", lw=1.4, label="fz ref")
    if unit == "body weights":
        curves = model_grf_curves(log, config)
        colours = {"liftoff": "C2", "landing": "C3"}
        labels = {"liftoff": "model lift-off, Eq. (8) + (11)", "landing": "model landing, Eq. (12)"}
        for key, y in curves.items():
            plot_series(ax, t, y, "--", color=colours[key], lw=1.6, label=labels[key])
        try:
            met = jump_metrics(log, config)
        except (KeyError, TypeError, ValueError):
            met = {}
        for key, phase, colour in (("model_liftoff_grf_bw", "liftoff", "C2"), ("model_peak_grf_bw", "landing", "C3")):
            v = met.get(key)
            mask = phase_mask(log, (phase,))
            if v is not None and mask.any():
                idx = np.flatnonzero(mask)
                ax.hlines(v, t[idx[0]], t[idx[-1]], linestyles=(0, (1, 3)), colors=colour, lw=1.2,
                          label=f"model peak {phase}: {v:.2f}")
    return finish_grf_figure(fig, ax, handles, t, unit, title if title is not None else
                                "jump: vertical ground reaction force", path)
