"""The base estimator's row of ``viip bench``: the cost of one ``update`` of the Python
reference (``BaseEstimator``) and of its compiled twin (``CompiledEstimator``), on a robot
over the synthetic run (stand, sway, push, flight, landing, settle; 2.4 s at 1 kHz) sampled
once through the realistic sensor model. ``calib_time = 0``: every tick runs the filter (the
calibration's ticks are cheaper and would flatter the median). Each call is timed alone."""

from __future__ import annotations

import time

import numpy as np

from .timing import stats_us


def readings(robot, run, seed: int = 0) -> list:
    """Per tick: (t, q, v, gyro, acc, contact, fz), sampled once (arrays owned per tick)."""
    from ..sim.sensors import SensorModel, SensorSuite, SensorTruth

    suite = SensorSuite(SensorModel.realistic(), robot, run.dt, seed)
    tr = SensorTruth.zeros(robot.n_joints)
    out = []
    for i in range(len(run.t)):
        tr.gyro[:], tr.acc[:] = run.gyro[i], run.acc[i]
        tr.q[:], tr.v[:] = run.q_joints[i], run.v_joints[i]
        tr.wrench[:] = 0.0
        tr.wrench[:, 2] = run.fz[i]
        r = suite.sample(tr)
        out.append((float(run.t[i]), r.q.copy(), r.v.copy(), r.gyro.copy(), r.acc.copy(), (True, True),
                    r.wrench[:, 2].copy()))
    return out


def time_updates(est, ticks, repeats: int) -> np.ndarray:
    """Nanoseconds per update, every update of ``repeats`` runs (reset before each)."""
    pc = time.perf_counter_ns
    out = []
    for _ in range(repeats):
        t, q, _, g, a, _, _ = ticks[0]
        est.reset(q, a, g, t)
        upd = est.update
        for tick in ticks[1:]:
            t0 = pc()
            upd(*tick)
            out.append(pc() - t0)
    return np.array(out, dtype=float)


def bench_estimator(robot, repeats: int = 3, seed: int = 0) -> dict:
    """{"python": stats, "compiled": stats (when built), "updates": n} in µs per update."""
    from ..estimation import BaseEstimator, EstimatorParams
    from ..estimation import compiled as C
    from ..estimation.synthetic import make_run
    from ..model.posture import standing_posture
    from ..sim.sensors import SensorModel

    run = make_run(robot.model, robot.foot_frame_ids, standing_posture(robot, 0.20))
    ticks = readings(robot, run, seed)
    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), calib_time=0.0)
    rows = [("python", BaseEstimator, 1)]
    if C.AVAILABLE:
        rows.append(("compiled", C.CompiledEstimator, repeats))
    out = {"updates": len(ticks) - 1, "compiled_status": C.status()}
    for name, cls, reps in rows:
        out[name] = stats_us(time_updates(cls(robot.model, robot.foot_frame_ids, robot.imu_placement, par),
                                          ticks, reps))
    return out
