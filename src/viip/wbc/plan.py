"""The tick plan: what a motion scheme decides each tick, for the controller to apply.

``scheme.step(state) -> TickPlan``: the scheme fills one preallocated plan and returns it;
the controller applies it (gains, weights, active blocks and their targets, the desired
ground wrench for the feed-forward) and never hands the scheme anything but the state.
The plan is made once per controller, from its block table.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..model.robot import SIDES
from .gains import Gains


class TickPlan:
    """One tick's decisions (every array preallocated; the scheme writes in place).

    Attributes
    ----------
    phase : int
        The scheme's phase id (an index into its ``phase_names``), logged per tick.
    active : tuple[str, ...]
        The active blocks (Eq. (24): the phase is the active set).
    support : (1,) int64 array
        The support sole of the contact blocks: 0 left, 1 right (Eq. (39)-(42)).
    targets : dict[str, object]
        Each block's target (``Block.new_target``): SRV, sole poses, attitude, posture, gains.
    gains : Gains
        The joint PD gains for this tick (the controller writes them into the command
        when the object changes).
    force_ref : (3,) array
        The ground force the feed-forward realises (N, world): ``m (ref p_G'' + g)``.
    zmp_ref : (2,) array
        Where it acts (m, world); NaN: at the sole centres.
    ff_soles : (2,) bool array
        [left, right]: the soles that carry the feed-forward wrench; none in the air.
    fz_ref : float
        The referential vertical force of Eq. (8) (N), NaN where undefined (logged).
    com_ref : (3,) array
        The COG reference (m), NaN where undefined (logged).
    log : dict[str, array]
        Scheme-specific per-tick values for the run log (``Scheme.log_fields``).
    """

    def __init__(self, blocks, gains: Gains):
        self.phase = 0
        self.active: tuple[str, ...] = ()
        self.support = np.zeros(1, dtype=np.int64)
        self.targets = {b.name: b.new_target() for b in blocks}
        self.gains = gains
        self.force_ref = np.zeros(3)
        self.zmp_ref = np.full(2, np.nan)
        self.ff_soles = np.zeros(2, dtype=bool)
        self.fz_ref = math.nan
        self.com_ref = np.full(3, np.nan)
        self.log: dict[str, np.ndarray] = {}
        self.weights: dict[str, float] = {}
        self.weights_version = 0

    def set_support(self, side: str) -> None:
        """The support sole of the contact blocks ('left' or 'right')."""
        self.support[0] = SIDES.index(side)

    def set_weight(self, name: str, w: float) -> None:
        """The row weight of block ``name`` from now on (diagonal of E, > 0)."""
        if self.weights.get(name) == w:
            return  # unchanged (a scheme may set it every tick)
        w = float(w)
        if not (math.isfinite(w) and w > 0.0):
            raise ParameterError(f"task weight of {name!r}: got {w!r}; must be finite and > 0")
        if name not in self.targets:
            raise ParameterError(f"task weight: got block {name!r}; blocks are {', '.join(self.targets)}")
        if self.weights.get(name) != w:
            self.weights[name] = w
            self.weights_version += 1

    def set_feedforward(self, force, zmp, soles) -> None:
        """The desired ground wrench: ``force`` (N, world) at ``zmp`` (m; NaN: the sole
        centres), carried by ``soles`` (a sequence of 'left'/'right'; empty in the air)."""
        self.force_ref[:] = force
        self.zmp_ref[:] = zmp
        self.ff_soles[0] = "left" in soles
        self.ff_soles[1] = "right" in soles
