"""Every error viip raises for a user to read, under one base: :class:`ViipError`.

Each message is one line naming the parameter (or option, file, field), the value it got
and what is allowed. The classes that were ``ValueError`` subclasses stay so, so that
``except ValueError`` keeps working; the command line turns any ``ViipError`` into one
line on stderr and exit code 2 (:class:`BadInput` there).
"""

from __future__ import annotations


class ViipError(Exception):
    """Base of every user-facing viip error."""


class ParameterError(ViipError, ValueError):
    """A parameter of a law, a design, a scheme or a solver is out of its range."""


class RobotModelError(ViipError, ValueError):
    """A robot description that cannot be used (does not parse, lacks a free root, feet...)."""


class PostureError(ViipError, ValueError):
    """No configuration satisfies the requested posture within the joint limits."""


class InfeasibleMotion(ViipError, ValueError):
    """The requested motion exceeds a limit of the robot; ``param`` names the option."""

    def __init__(self, message, param=None):
        super().__init__(message)
        self.param = param


class SimError(ViipError, ValueError):
    """The simulator cannot be set up for this robot (missing geoms, sensors, actuators)."""


class NonFiniteInputError(ViipError, FloatingPointError, ValueError):
    """A NaN or inf in an active constraint row J_i or v_i (or an overflow of its scaled norm)."""


class LogFormatError(ViipError, ValueError):
    """A run folder or log file that viip cannot read (not a run log, broken schema, bad JSON)."""


class RenderError(ViipError, RuntimeError):
    """Headless rendering is not available (no working OpenGL backend)."""


class BadInput(ViipError):
    """A user error on the command line: printed as one line, exit code 2."""


class MeasurementError(ViipError, ValueError):
    """A measurement the controller refuses (viip.guard): ``field`` names it (``q_joints``,
    ``t``, ...). Not a FloatingPointError: a bad sensor is not a diverged controller."""

    def __init__(self, message, field=None):
        super().__init__(message)
        self.field = field


class CommandError(ViipError, FloatingPointError, ValueError):
    """The controller computed a non-finite command from a good measurement (a diverged solve)."""
