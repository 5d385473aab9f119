"""Model error: the simulated robot made to differ from the robot the controller uses.

The controller plans with its own model (``Robot``: pinocchio, the nominal masses); the
simulator can be given a different robot, so robustness to model error can be measured
(and swept). ``SimModelError`` changes the simulator's copy of the scene only:

* ``mass_scale`` s: every body's mass and rotational inertia times s (the mass
  distribution, hence the COG's place in every posture, unchanged; the weight the legs
  carry is s times the controller's);
* ``friction`` mu: the sliding friction coefficient of every floor contact (every geom's
  first friction coefficient, so neither MuJoCo's maximum rule nor a geom's priority
  picks another; the scene's default is 1.0);
* ``com_offset`` (dx, dy, dz): the whole robot's COG displaced by that much in the root
  body's frame, by moving the root body's (the trunk's) mass centre by M / m_root times it.

Each field validates itself (``ParameterError`` naming it, its value and the range).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from ..errors import ParameterError

#: the ranges a model error may take (beyond them the robot is another robot, not an error of it)
MASS_SCALE_RANGE = (0.5, 2.0)
FRICTION_RANGE = (0.05, 2.0)
COM_OFFSET_MAX = 0.05  # m, per component


@dataclass(frozen=True)
class SimModelError:
    """How the simulated robot differs from the controller's (the identity by default)."""

    mass_scale: float = 1.0
    friction: float | None = None
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        lo, hi = MASS_SCALE_RANGE
        if not (isinstance(self.mass_scale, (int, float)) and math.isfinite(self.mass_scale)
                and lo <= self.mass_scale <= hi):
            raise ParameterError(f"sim mass scale: got {self.mass_scale!r}; must be a finite number "
                                 f"from {lo:g} to {hi:g}")
        lo, hi = FRICTION_RANGE
        if self.friction is not None and not (isinstance(self.friction, (int, float))
                                              and math.isfinite(self.friction) and lo <= self.friction <= hi):
            raise ParameterError(f"sim friction: got {self.friction!r}; must be a finite number from {lo:g} to {hi:g}")
        off = tuple(self.com_offset)
        if len(off) != 3 or not all(isinstance(x, (int, float)) and math.isfinite(x) and abs(x) <= COM_OFFSET_MAX
                                    for x in off):
            raise ParameterError(f"sim COG offset: got {self.com_offset!r}; must be three finite numbers "
                                 f"(dx, dy, dz, m), each within -{COM_OFFSET_MAX:g} ... {COM_OFFSET_MAX:g}")
        object.__setattr__(self, "com_offset", tuple(float(x) for x in off))

    @property
    def identity(self) -> bool:
        """No error at all: the simulated robot is the controller's."""
        return self.mass_scale == 1.0 and self.friction is None and not any(self.com_offset)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["com_offset"] = list(self.com_offset)
        return d

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, root_body: int) -> None:
        """Change ``model`` (the simulator's own copy of the scene) in place; ``data`` is its
        MjData (for MuJoCo's constants that depend on the masses, recomputed here)."""
        if self.identity:
            return
        s = float(self.mass_scale)
        if s != 1.0:
            model.body_mass[:] *= s
            model.body_inertia[:] *= s
        if self.friction is not None:
            model.geom_friction[:, 0] = self.friction
        d = np.asarray(self.com_offset, dtype=float)
        if d.any():
            m_root = float(model.body_mass[root_body])
            if not m_root > 0:
                raise ParameterError(f"sim COG offset: the root body of the scene has no mass ({m_root:g} kg) "
                                     "to move the COG with")
            total = float(np.sum(model.body_mass))
            model.body_ipos[root_body] += d * (total / m_root)
        mujoco.mj_setConst(model, data)
