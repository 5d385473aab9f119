"""StateEstimator's Measurement: its base arrays are the estimate's (no copies), on both
filters, through reset and update."""

from __future__ import annotations

import numpy as np

from viip import load_robot
from viip.estimation import EstimatorParams
from viip.estimation import compiled as C
from viip.estimation.base_state import StateEstimator
from viip.model.posture import standing_posture
from viip.sim.harness import MujocoSim
from viip.sim.sensors import RobotSensors, SensorModel

#: the Estimate's arrays
ARRAYS = ("base_pos", "base_quat", "base_rot", "base_linvel", "base_angvel", "com_pos", "com_vel", "cov_diag",
          "contact")


def test_out_is_the_estimates_arrays_on_both_filters():
    """``out``'s base arrays are the Estimate's (no copy): both filters rewrite them in place,
    through reset and update, and never rebind them."""
    robot = load_robot("hoap1")
    sim = MujocoSim(robot, imu=True)
    sim.set_state(standing_posture(robot, 0.22))
    sens = RobotSensors(SensorModel.realistic(), robot, 0.001, seed=2)
    params = EstimatorParams(calib_time=0.0)  # the filter from the reset
    for compiled in (False, True) if C.AVAILABLE else (False,):
        est = StateEstimator(robot, params, compiled=compiled)
        e = est.estimate
        ids = {n: id(getattr(e, n)) for n in ARRAYS}
        for _ in range(2):  # reset twice: nothing rebound
            est.reset(sens(sim.measure()))
            for _ in range(12):
                sim.step(0.001)
                est(sens(sim.measure()))
        assert not est.calibrating and est.filter.est is e
        assert {n: id(getattr(e, n)) for n in ARRAYS} == ids
        assert est.out.base_pos is e.base_pos and est.out.base_quat is e.base_quat
        assert est.out.base_linvel is e.base_linvel and est.out.base_angvel is e.base_angvel
        assert np.isfinite(e.base_pos).all() and e.base_pos[2] > 0.1
