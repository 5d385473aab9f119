"""Headless rendering works (EGL, else OSMesa) and draws the robot."""

import numpy as np

from viip.model.posture import standing_posture
from viip.render import FrameRenderer, ensure_backend
from viip.model.loading import load_robot
from viip.sim.harness import MujocoSim


def test_headless_frame_shows_the_robot():
    assert ensure_backend() in ("egl", "osmesa", "glfw", "glx")
    robot = load_robot("hoap1")
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    r = FrameRenderer(sim.model, 160, 120, camera="side")
    img = r.render(sim.data)
    r.close()
    assert img.shape == (120, 160, 3)
    # not a blank frame: the robot and the floor give many distinct colours
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50
