"""Metrics computed from a run log: one function per motion, picked by ``config["motion"]``.

Every number a plot, a test or metrics.json shows comes from these functions, so they
cannot disagree. Metric dicts are JSON-ready: Python floats/ints/bools, and None where a
metric is undefined (absent field, no contact tick, run too short, never recovered). The
key set of a motion is fixed: absent optional fields give None, not a missing key.

A new motion registers its metrics function in :data:`MOTION_METRICS`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import ParameterError
from .jump import jump_metrics
from .stand import stand_metrics
from .step import step_metrics
from .walk import walk_metrics

#: motion name -> metrics function; the runner and `viip metrics` pick by config["motion"]
MOTION_METRICS = {"stand": stand_metrics, "jump": jump_metrics, "step": step_metrics, "walk": walk_metrics}


def compute_metrics(log: Mapping, config: Mapping | None = None) -> dict[str, Any]:
    """Dispatch on ``config["motion"]`` (defaults to log.config) to the motion's metrics."""
    if config is None:
        config = getattr(log, "config", None) or {}
    motion = config.get("motion")
    if motion not in MOTION_METRICS:
        raise ParameterError(f"compute_metrics: unknown motion {motion!r}; known: {', '.join(MOTION_METRICS)}")
    return MOTION_METRICS[motion](log, config)
