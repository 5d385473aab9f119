"""Where a reactive MVIIP step puts its foot, and with which leg.

A step is decided when the capture point (:mod:`.capture`) has left what standing can
stop. During the swing the supporting sole S holds the ZMP at the point of its sole
nearest the capture point (the most the ankle can brake), so the capture point at the
touchdown, ``T`` s later, is ``p_Z + (xi - p_Z) e^(omega T)`` (:func:`predict_capture_point`).
The foot of leg K is put ``offset`` beyond it (the capture point then lies inside the new
sole, between its centre and S) -- if the leg can reach it:

* **reach**: the landing centre, in S's frame (x along S's heading, y' across it towards
  K's side), must lie in ``x in [-back, forward]``, ``y' in [narrow, wide]``
  (:class:`StepReach`). ``narrow`` keeps the soles apart (their width plus ``gap``); a
  landing point nearer S's line is moved out to it -- except where the sole is clear
  ahead of or behind S (``|x| >= clear_length``) and the capture point lies within S's
  width or towards K (:func:`wants_near`, a push at 45/135 deg towards the loaded sole):
  there ``y'`` may go down to ``clear_narrow``. No crossover: K never lands on the far
  side of S, the swing leg's hip roll range does not reach past the other leg with the
  body over it (docs/step.md measures what that costs sideways).
* **the leg**: each leg is tried as K with the other as S; the one whose landing, after
  the reach clip, leaves the capture point deepest inside the new support polygon wins
  (a loaded leg first pays the kick's time; a leg towards which the capture point runs
  would need S's ZMP on the far side, so its capture point runs away fast and it loses by
  itself).

Frames: world xy (m), yaw about z (rad). Plain floats; nothing here allocates an array.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from ...errors import ParameterError
from ..checks import nonnegative, positive
from .capture import CaptureRegion


@dataclass
class StepReach:
    """Where leg K's sole centre may land, in the supporting sole's frame (m), and the
    swing's timing used to predict the capture point at touchdown (s).

    forward, back   the landing centre at most this far ahead of / behind S's centre
    narrow, wide    its distance across S's heading, towards K's side (narrow: the soles'
                    width plus a gap, so they never overlap)
    offset          the sole centre is put this far beyond the predicted capture point
    margin          the ZMP margin (m) of the polygons the capture point is tested in
    depth           how deep in the new polygon the capture point should end up; a
                    landing point the reach moved that holds it less deep is searched for
    clear_narrow    the distance across S's heading at least, for a sole that lands clear
                    ahead of or behind S (its centre ``2 half_x + narrow - 2 half_y`` or
                    more along it: the soles cannot overlap, whatever the distance across)
    """

    forward: float = 0.16
    back: float = 0.15
    narrow: float = 0.070
    wide: float = 0.15
    offset: float = 0.010
    margin: float = 0.004
    depth: float = 0.010
    clear_narrow: float = 0.020

    def __post_init__(self):
        for k in ("forward", "back", "narrow", "wide"):
            setattr(self, k, positive(f"step reach {k}", getattr(self, k), "m"))
        self.offset = nonnegative("step reach offset", self.offset, "m")
        self.depth = nonnegative("step reach depth", self.depth, "m")
        self.margin = nonnegative("step reach margin", self.margin, "m")
        self.clear_narrow = nonnegative("step reach clear_narrow", self.clear_narrow, "m")
        if self.clear_narrow > self.narrow:
            raise ParameterError(f"step reach clear_narrow: got {self.clear_narrow!r} m; must be <= narrow = {self.narrow!r} m")
        if not self.wide > self.narrow:
            raise ParameterError(f"step reach wide: got {self.wide!r} m; must be > narrow = {self.narrow!r} m")

    def as_dict(self) -> dict:
        return asdict(self)

    def scaled(self, s: float) -> "StepReach":
        """The same reach for a robot ``s`` times hoap1's size (every length times s)."""
        return StepReach(**{k: v * s for k, v in self.as_dict().items()})


def sole_rectangle(cx: float, cy: float, yaw: float, half) -> list:
    """The corners (CCW, m) of a sole of half extents ``half`` centred at (cx, cy)."""
    c, s = math.cos(yaw), math.sin(yaw)
    a, b = float(half[0]), float(half[1])
    return [(cx + c * la - s * lb, cy + s * la + c * lb) for la, lb in ((a, -b), (a, b), (-a, b), (-a, -b))]


def _hull(points: list) -> list:
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def nearest_in_region(region: CaptureRegion, x: float, y: float) -> tuple[float, float]:
    """The point of a convex region nearest (x, y) (itself when inside): the projection on
    the violated edge lines, repeated (two passes reach a corner of a convex polygon)."""
    for _ in range(3):
        worst = None
        for nx, ny, c in region.edges:
            s = nx * x + ny * y - c
            if s < 0.0 and (worst is None or s < worst[0]):
                worst = (s, nx, ny)
        if worst is None:
            return x, y
        s, nx, ny = worst
        x, y = x - s * nx, y - s * ny
    return x, y


@dataclass
class StepChoice:
    """A planned step: the swing leg K, the landing sole centre and yaw (world), the
    capture point predicted at the touchdown, and how deep it lies in the new polygon
    (m, negative: outside, the step cannot stop the COG by itself); ``near``: the landing
    may come nearer S's line (:func:`wants_near`), for the step's replanning too."""

    kick: str
    support: str
    landing: tuple
    yaw: float
    xi_touchdown: tuple
    depth: float
    clipped: bool
    near: bool = False


def landing_point(xt, zmp, support_xy, support_yaw: float, side: float, half, reach: StepReach,
                  nominal=None, yaw_K: float | None = None, near: bool = False) -> tuple[float, float, bool]:
    """The landing centre (x, y) for leg K on the ``side`` (+1: K left of S, -1: right)
    of the supporting sole at ``support_xy`` / ``support_yaw`` for the capture point ``xt``
    predicted at the touchdown (with the ZMP near ``zmp`` meanwhile), and whether the
    reach changed it.

    The sole goes ``reach.offset`` beyond ``xt`` (away from ``zmp``), in the reach; when
    that leaves the capture point less than ``reach.depth`` inside the new polygon (a
    capture point across S's line, which K cannot reach), the reachable point holding it
    deepest is taken instead (a grid over the reach, the nearer one on a tie).
    ``near`` (a capture point near S's line, :func:`wants_near`): when the reach's rectangle
    holds it less than ``reach.depth`` deep, a sole clear ahead of or behind S may land
    nearer S's line, down to ``reach.clear_narrow``, where that holds it deeper. ``nominal`` (x, y): a planned landing point kept when the step from it
    still holds the capture point (a walk's footstep), else moved towards the capture point."""
    sx, sy = float(support_xy[0]), float(support_xy[1])
    yaw_K = support_yaw if yaw_K is None else yaw_K
    cx, cy = _beyond(xt, zmp, reach.offset)
    if nominal is not None:
        cx, cy = _towards_capture(nominal, (cx, cy), xt, sx, sy, support_yaw, half, reach)
    c, s = math.cos(support_yaw), math.sin(support_yaw)
    # into S's frame: a along the heading, b across it towards K's side
    a = c * (cx - sx) + s * (cy - sy)
    b = side * (-s * (cx - sx) + c * (cy - sy))
    a2, b2 = clip_to_reach(a, b, reach, half)
    clipped = (a2 != a) or (b2 != b)

    def world(aa, bb):
        bx = side * bb
        return sx + c * aa - s * bx, sy + s * aa + c * bx

    px, py = world(a2, b2)
    if clipped and nominal is None:
        S_rect = sole_rectangle(sx, sy, support_yaw, half)
        x0, y0 = px, py

        def score(qx, qy):  # (the search's value: depth up to reach.depth, the nearer on a tie; depth)
            d = CaptureRegion(_hull(S_rect + sole_rectangle(qx, qy, yaw_K, half)), reach.margin).depth(*xt)
            return min(d, reach.depth) - 1e-3 * math.hypot(qx - x0, qy - y0), d

        best, d_best = score(px, py)
        if d_best < reach.depth:
            best -= 1e-9
            for aa, bb in _reach_grid(reach, half, near=False):
                qx, qy = world(aa, bb)
                v, d = score(qx, qy)
                if v > best:
                    best, d_best, px, py = v, d, qx, qy
        if near and d_best < reach.depth:
            an, bn = clip_to_reach(a, b, reach, half, near=True)
            for aa, bb in ([(an, bn)] if bn < reach.narrow else []) + list(_reach_grid(reach, half, near=True)):
                qx, qy = world(aa, bb)
                v, d = score(qx, qy)
                if v > best:
                    best, d_best, px, py = v, d, qx, qy
    return px, py, clipped


def _beyond(xt, zmp, offset: float) -> tuple[float, float]:
    """The point ``offset`` beyond the capture point ``xt``, away from ``zmp``."""
    dx, dy = xt[0] - float(zmp[0]), xt[1] - float(zmp[1])
    n = math.hypot(dx, dy)
    if n <= 1e-9:
        return xt[0], xt[1]
    return xt[0] + offset * dx / n, xt[1] + offset * dy / n


def wants_near(xt, zmp, support_xy, support_yaw: float, side: float, half, reach: StepReach) -> bool:
    """Whether the point beyond the capture point ``xt`` lies across S's heading between
    ``reach.narrow`` on K's side and S's outer edge (``half[1]`` on the far side): a push
    towards S's side and ahead or behind (45 deg, 135 deg), which only a sole landing in front
    of or behind S, nearer its line, can hold. Beyond S's outer edge no landing of K holds it
    and none nearer S's line is tried."""
    cx, cy = _beyond(xt, zmp, reach.offset)
    c, s = math.cos(support_yaw), math.sin(support_yaw)
    b = side * (-s * (cx - float(support_xy[0])) + c * (cy - float(support_xy[1])))
    return -float(half[1]) < b < reach.narrow


def clip_to_reach(a: float, b: float, reach: StepReach, half, near: bool = False) -> tuple[float, float]:
    """The reachable point nearest (a, b) (S's frame: ``a`` along its heading, ``b`` across
    towards K's side): ``a`` in [-back, forward], ``b`` in [narrow, wide]; with ``near``
    also ``b`` down to ``clear_narrow`` where the sole is clear ahead or behind
    (``|a| >= clear_length``)."""
    a2 = min(max(a, -reach.back), reach.forward)
    b2 = min(max(b, reach.narrow), reach.wide)
    if not near or b >= reach.narrow or reach.clear_narrow >= reach.narrow:
        return a2, b2
    L = clear_length(reach, half)
    bc = min(max(b, reach.clear_narrow), reach.wide)
    if abs(a2) >= L:
        return a2, bc
    best = (a2, b2)
    for ac in (L, -L):
        if -reach.back <= ac <= reach.forward and (ac - a) ** 2 + (bc - b) ** 2 < (best[0] - a) ** 2 + (best[1] - b) ** 2:
            best = (ac, bc)
    return best


def _reach_grid(reach: StepReach, half, near: bool):
    """The grid's points (a, b) in S's frame: ``near=False`` over the reach's rectangle
    (``b`` from ``narrow``), ``near=True`` the points ``b`` in [clear_narrow, narrow) of a sole
    clear ahead of or behind S (``|a| >= clear_length``)."""
    L = clear_length(reach, half)
    b_lo, b_hi = (reach.clear_narrow, reach.narrow) if near else (reach.narrow, reach.wide)
    for i in range(GRID[0]):
        aa = -reach.back + (reach.forward + reach.back) * i / (GRID[0] - 1)
        if near and abs(aa) < L:
            continue
        for j in range(GRID[1] - 1 if near else GRID[1]):
            yield aa, b_lo + (b_hi - b_lo) * j / (GRID[1] - 1)


def clear_length(reach: StepReach, half) -> float:
    """How far along S's heading (m) K's sole centre must be to be clear ahead of or behind
    S's sole (the soles' length plus the gap ``narrow`` leaves across)."""
    return 2.0 * float(half[0]) + reach.narrow - 2.0 * float(half[1])


#: the grid (along S's heading x across it) searched for a landing point that holds the
#: capture point when the point beyond it is out of reach
GRID = (9, 5)


def _towards_capture(nominal, capture, xt, sx, sy, yaw, half, reach):
    """The nominal landing point if the polygon it makes with S holds the predicted capture
    point ``xt`` (with the margin), else the point on the way to ``capture`` where it first
    does (bisection on the segment)."""
    def holds(px, py):
        poly = _hull(sole_rectangle(sx, sy, yaw, half) + sole_rectangle(px, py, yaw, half))
        return len(poly) >= 3 and CaptureRegion(poly, reach.margin).depth(xt[0], xt[1]) >= 0.0

    nx, ny = float(nominal[0]), float(nominal[1])
    if holds(nx, ny):
        return nx, ny
    lo, hi = 0.0, 1.0
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        if holds(nx + mid * (capture[0] - nx), ny + mid * (capture[1] - ny)):
            hi = mid
        else:
            lo = mid
    return nx + hi * (capture[0] - nx), ny + hi * (capture[1] - ny)


def capture_depth(xt, support_xy, support_yaw: float, landing_xy, landing_yaw: float, half,
                  margin: float) -> float:
    """How deep (m) the capture point ``xt`` lies inside the double-support polygon of the
    two soles (negative: outside)."""
    poly = _hull(sole_rectangle(support_xy[0], support_xy[1], support_yaw, half)
                 + sole_rectangle(landing_xy[0], landing_xy[1], landing_yaw, half))
    return CaptureRegion(poly, margin).depth(xt[0], xt[1])


def choose_step(predict, feet: dict, yaws: dict, half, reach: StepReach, heading: float | None = None) -> StepChoice:
    """The step that stops the COG best: each leg tried as K, the deepest capture wins.

    ``predict(kick, support) -> (xt, zmp)``: the capture point predicted at that step's
    touchdown and where S holds the ZMP meanwhile. ``feet``, ``yaws``: {"left", "right"} ->
    sole centre (x, y) and yaw (world). The landing yaw is ``heading`` (default: K's own)."""
    best = None
    for kick, support, side in (("left", "right", 1.0), ("right", "left", -1.0)):
        yaw_K = yaws[kick] if heading is None else heading
        xt, zmp = predict(kick, support)
        near = wants_near(xt, zmp, feet[support], yaws[support], side, half, reach)
        lx, ly, clipped = landing_point(xt, zmp, feet[support], yaws[support], side, half, reach, yaw_K=yaw_K,
                                        near=near)
        depth = capture_depth(xt, feet[support], yaws[support], (lx, ly), yaw_K, half, reach.margin)
        choice = StepChoice(kick, support, (lx, ly), yaw_K, xt, depth, clipped, near)
        if best is None or depth > best.depth:
            best = choice
    return best
