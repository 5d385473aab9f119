"""The whole-body controller: blocks (:mod:`.blocks`), the tick plan (:mod:`.plan`), the
constraint stack (:mod:`.stack`), the damped solve (:mod:`.solve`, LAPACK in
:mod:`.lapack`), joint gains (:mod:`.gains`) and the controller's tick (:mod:`.controller`)."""

from .controller import Controller
from .gains import Gains
from .plan import TickPlan

__all__ = ["Controller", "Gains", "TickPlan"]
