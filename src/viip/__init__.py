"""viip: Variable Impedant Inverted Pendulum model control (Sugihara & Nakamura).

Entry points:

- ``viip.load_robot(name_or_path)`` -> ``Robot`` (pinocchio model, feet, COG Jacobian Eq. 42)
- ``viip.Controller(robot, scheme)`` with ``tick(Measurement) -> Command`` (schemes:
  ``viip.schemes.StandScheme``, ``JumpScheme``, ``StepScheme``)
- ``viip.load_log(run_dir)`` -> the arrays, config and metrics of a saved run
"""

import os as _os

# Headless rendering by default: MuJoCo reads MUJOCO_GL once, when it is first imported.
# viip.render.ensure_backend() checks it works and falls back to OSMesa (docs: README).
if "MUJOCO_GL" not in _os.environ:
    _os.environ["MUJOCO_GL"] = "egl"
    _os.environ["VIIP_DEFAULT_GL"] = "1"

__version__ = "0.1.0"

from .errors import MeasurementError, RobotModelError, ViipError  # noqa: E402
from .interface import Command, Measurement  # noqa: E402
from .log import load_log  # noqa: E402
from .model.loading import load_robot
from .model.robot import Robot  # noqa: E402
from .wbc.controller import Controller  # noqa: E402

__all__ = ["Robot", "RobotModelError", "ViipError", "MeasurementError", "load_robot", "Controller", "Measurement",
           "Command", "load_log", "__version__"]
