"""The footprints of a walk: N steps of length L along a path that turns at a constant rate.

The path starts at the midpoint of the two soles, along their mean heading ``yaw0``, and
turns by ``turn`` (rad, counter-clockwise positive) over its length ``N L``: its heading
at arc length ``s`` is ``yaw0 + turn s / (N L)`` and its point

    c(s) = c0 + (N L / turn) (sin psi(s) - sin yaw0, cos yaw0 - cos psi(s))   (c0 + s (cos, sin) yaw0 when turn = 0).

Step ``i`` (1..N) puts the swinging foot at arc length ``i L``, ``width / 2`` to its side
of the path, at the path's heading there (the feet alternate, the first one the foot on
the side the path turns to, the left one when it does not turn); a closing step puts the
other foot beside the last, at ``N L``, so that the walk ends with the feet side by side
and the midpoint of the soles -- the planned end point of the COG -- at ``c(N L)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ...errors import ParameterError


class Footprint(NamedTuple):
    """A planned step: the swing foot ``side``, its sole centre (x, y) (m, world) and yaw (rad)."""

    side: str
    x: float
    y: float
    yaw: float


def path_point(c0, yaw0: float, total: float, turn: float, s: float) -> tuple[float, float, float]:
    """The path's point (x, y) and heading at arc length ``s`` (m) (module docstring)."""
    if abs(turn) < 1e-9 or total <= 0.0:
        return c0[0] + s * math.cos(yaw0), c0[1] + s * math.sin(yaw0), yaw0
    psi = yaw0 + turn * s / total
    r = total / turn
    return c0[0] + r * (math.sin(psi) - math.sin(yaw0)), c0[1] + r * (math.cos(yaw0) - math.cos(psi)), psi


def plan_walk(left_xy, right_xy, yaw0: float, steps: int, length: float, width: float,
              turn: float = 0.0) -> tuple[list[Footprint], tuple[float, float, float]]:
    """The N + 1 footprints of a walk (N steps and the closing one) and the planned end
    point (x, y, heading) of the midpoint of the soles. ``length``, ``width`` in m (the
    step width is the distance of the soles across the path), ``turn`` in rad."""
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ParameterError(f"steps: got {steps!r}; must be an integer >= 1")
    if not math.isfinite(length):
        raise ParameterError(f"step length: got {length!r} m; must be finite")
    if not (math.isfinite(width) and width > 0.0):
        raise ParameterError(f"step width: got {width!r} m; must be finite and > 0")
    if not math.isfinite(turn):
        raise ParameterError(f"turn: got {turn!r} rad; must be finite")
    c0 = (0.5 * (float(left_xy[0]) + float(right_xy[0])), 0.5 * (float(left_xy[1]) + float(right_xy[1])))
    total = steps * length
    first = "right" if turn < 0.0 else "left"
    other = {"left": "right", "right": "left"}
    side = first
    out = []
    for i in range(1, steps + 1):
        out.append(_footprint(c0, yaw0, total, turn, i * length, side, width))
        side = other[side]
    out.append(_footprint(c0, yaw0, total, turn, total, side, width))  # the closing step
    return out, path_point(c0, yaw0, total, turn, total)


def _footprint(c0, yaw0, total, turn, s, side, width) -> Footprint:
    x, y, psi = path_point(c0, yaw0, total, turn, s)
    sign = 1.0 if side == "left" else -1.0
    return Footprint(side, x - sign * 0.5 * width * math.sin(psi), y + sign * 0.5 * width * math.cos(psi), psi)
