"""Multiple VIIP (MVIIP) model control (Sugihara & Nakamura, Section 5).

* :mod:`.law`          the per-leg telescopic impedance, Eq. (25)-(29), (34)
* :mod:`.designs`      the impedance designs I-III, Eq. (30)-(33)
* :mod:`.stance`       the stance geometry in the vertical plane of the feet
* :mod:`.step_design`  the parameters of a step in place (:class:`StepDesign`)
* :mod:`.swing`        the swing foot's trajectory
* :mod:`.stepper`      the phase machine of a step (:class:`MviipStepper`)
"""

from .designs import kick_stiffness, speed_over_peak, stay_standing_impedance, touchdown_stiffness
from .law import LegImpedance, centripetal_force, com_accel, kick_force, leg_geometry, support_force
from .stance import (StanceFrame, StanceMode, kick_rise_window, stance_frame, stance_linearization, stance_point,
                     static_leg_forces)
from .step_design import SUPPORT_LAWS, StepDesign
from .stepper import KICK, LANDING, SETTLE, STAND, STEP_PHASES, SWING, MviipStepper, StepCommand
from .swing import hermite, swing_target

__all__ = ["kick_stiffness", "speed_over_peak", "stay_standing_impedance", "touchdown_stiffness", "LegImpedance",
           "centripetal_force", "com_accel", "kick_force", "leg_geometry", "support_force", "StanceFrame",
           "StanceMode", "kick_rise_window", "stance_frame", "stance_linearization", "stance_point",
           "static_leg_forces", "SUPPORT_LAWS", "StepDesign", "KICK", "LANDING", "SETTLE", "STAND",
           "STEP_PHASES", "SWING", "MviipStepper", "StepCommand", "hermite", "swing_target"]
