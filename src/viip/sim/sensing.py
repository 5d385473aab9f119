"""What the controller is given of the base state in simulation: the simulator's truth,
optionally with white noise on the velocities and a pure delay (:class:`NoisyTruth`).

This is not an estimator: it is a stand-in for one, for robustness tests of the laws."""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from ..errors import ParameterError
from ..interface import Measurement


class NoisyTruth:
    """Turns the true state into what the robot measures: ideal by default, optional
    Gaussian noise on the base velocity / joint velocity and a pure delay."""

    def __init__(self, dt: float, base_vel_noise: float = 0.0, joint_vel_noise: float = 0.0,
                 delay: float = 0.0, seed: int = 0):
        for name, val in (("base velocity noise", base_vel_noise), ("joint velocity noise", joint_vel_noise),
                          ("sensing delay", delay)):
            if not (np.isfinite(val) and val >= 0):
                raise ParameterError(f"{name}: got {val}; must be finite and >= 0")
        self.base_vel_noise = float(base_vel_noise)
        self.joint_vel_noise = float(joint_vel_noise)
        self.dt = float(dt)
        self.delay_ticks = int(round(delay / dt))
        self.rng = np.random.default_rng(seed)
        self._buf: deque = deque(maxlen=self.delay_ticks + 1)

    @property
    def ideal(self) -> bool:
        """No noise and no delay: every measurement passes unchanged."""
        return self.base_vel_noise == 0.0 and self.joint_vel_noise == 0.0 and self.delay_ticks == 0

    def sense(self, sim) -> Measurement:
        """The runner's call: ``sim``'s measurement (a ``MujocoSim``) through this."""
        return self(sim.measure())

    def __call__(self, m: Measurement) -> Measurement:
        if self.base_vel_noise > 0:
            m.base_linvel = m.base_linvel + self.rng.normal(0.0, self.base_vel_noise, 3)
        if self.joint_vel_noise > 0:
            m.v_joints = m.v_joints + self.rng.normal(0.0, self.joint_vel_noise, m.v_joints.shape)
        if self.delay_ticks == 0:
            return m
        buf = self._buf
        if not buf:  # before the start the robot was at rest where it starts, sampled every dt
            buf.extend(replace(m, t=m.t - k * self.dt) for k in range(self.delay_ticks, 0, -1))
        elif m.t == buf[-1].t:  # the same instant sampled again: the newest sample of it
            buf.pop()
        buf.append(m)
        return buf[0]
