"""The estimator path's per-tick Python around MuJoCo (a study, docs/benchmarks.md): what the
runner and the controller do each tick on the estimator besides the physics, the tick's laws
and solve, and the filter's compiled update -- the sensor models' sample of the harness's
truth, the estimator's wrapper and the estimate's log row -- on hoap1 standing in MuJoCo
(realistic sensors, seed 0; the simulator is not stepped, the measurement's time is).

    PYTHONPATH=src .venv/bin/python bench/bench_sensing.py [--calls 20000] [--repeats 7]

Prints one JSON line: µs per call, the best of ``--repeats`` rounds of ``--calls`` calls, of
``sense`` (the sensors of one tick: ``RobotSensors.sense(sim)``, or its call on
``sim.measure()`` in a tree without it) and ``chain`` (sense, ``StateEstimator.__call__``,
``StateEstimator.log``). Run it from two trees alternately for an A/B.
"""

from __future__ import annotations

import argparse
import json
import timeit

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    if a.calls < 1 or a.repeats < 1:
        raise SystemExit("--calls, --repeats: must be >= 1")
    from viip.estimation.base_state import StateEstimator
    from viip.log import SCHEMA
    from viip.model.loading import load_robot
    from viip.model.posture import standing_posture
    from viip.sim.harness import MujocoSim
    from viip.sim.sensors import RobotSensors, SensorModel

    robot = load_robot("hoap1")
    sim = MujocoSim(robot, imu=True)
    sim.set_state(standing_posture(robot, 0.22))
    sensors = RobotSensors(SensorModel.realistic(), robot, 0.001, seed=0)
    sense = getattr(sensors, "sense", None) or (lambda s: sensors(s.measure()))
    est = StateEstimator(robot, sensor_model=SensorModel.realistic())
    est.reset(sense(sim))
    names = ("base_pos_est", "base_quat_est", "base_vel_est", "com_vel_est", "est_cov", "est_cov_rv", "est_flags")
    B = {k: np.zeros((8, *SCHEMA[k].shape), dtype=np.int64 if SCHEMA[k].kind == "i" else float) for k in names}
    clock = [0.0]

    def chain():
        m = sense(sim)
        clock[0] += 1e-3
        m.t = clock[0]  # the filter's time moves on; the truth stands still
        est(m)
        est.log(B, 3)

    def best(fn) -> float:
        return min(timeit.repeat(fn, number=a.calls, repeat=a.repeats)) / a.calls * 1e6

    print(json.dumps({"sense": best(lambda: sense(sim)), "chain": best(chain)}))


if __name__ == "__main__":
    main()
