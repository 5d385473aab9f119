"""Motion schemes: phase machines that return a plan each tick (:mod:`.base`).

* :class:`StandScheme`  standing impedance III and ZMP manipulation
* :class:`JumpScheme`   the paper's Section 4 jump (stoop, lift-off, flight, landing, stand)
* :class:`StepScheme`   the paper's Section 5 MVIIP step on the whole robot
"""

from .base import Scheme, TaskGains
from .jump import JumpScheme
from .stand import StandScheme
from .step import StepScheme

__all__ = ["Scheme", "TaskGains", "StandScheme", "JumpScheme", "StepScheme"]
