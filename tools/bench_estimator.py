"""The base estimator's cost per update: Python (BaseEstimator) against the compiled twin
(CompiledEstimator), on a robot over the synthetic run of tests/test_estimation.py.

    PYTHONPATH=src python tools/bench_estimator.py [--robot hoap1] [--repeats 5] [--seed 0]

The run (stand, sway, push, flight, landing, settle; 2.4 s at 1 kHz) is sampled once through
the realistic sensor model (noise, biases, quantized encoders); every update of both
estimators gets the same readings. ``calib_time = 0``: every tick runs the filter (the
calibration's ticks are cheaper and would flatter the median). Each call is timed alone
(``time.perf_counter_ns`` around ``update``; the timer's own cost, printed, is included).
Prints median, p99 and mean per update for each, then where the compiled update's time goes
(``Estimator.profile``: each stage's median over repeated runs on a copy of the estimator
at a two-foot stance tick, in C++ without the Python call).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np


def time_updates(est, ticks, repeats: int) -> np.ndarray:
    """Microseconds per update (viip.bench.estimator's timer)."""
    from viip.bench.estimator import time_updates as ns

    return ns(est, ticks, repeats) / 1e3


def timer_overhead() -> float:
    pc = time.perf_counter_ns
    d = []
    for _ in range(20000):
        t0 = pc()
        d.append(pc() - t0)
    return float(np.median(d)) / 1e3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="hoap1")
    ap.add_argument("--repeats", type=int, default=5, help="runs of the compiled estimator (Python: 1 + repeats // 3)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from viip import load_robot
    from viip.estimation import BaseEstimator, EstimatorParams
    from viip.estimation import compiled as C
    from viip.estimation.synthetic import make_run
    from viip.model.posture import standing_posture
    from viip.sim.sensors import SensorModel

    robot = load_robot(args.robot)
    run = make_run(robot.model, robot.foot_frame_ids, standing_posture(robot, 0.20))
    from viip.bench.estimator import readings

    ticks = readings(robot, run, args.seed)
    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), calib_time=0.0)
    print(f"robot {args.robot}: {robot.n_joints} joints; synthetic run {len(ticks) - 1} updates; "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; timer {timer_overhead():.3f} us")
    rows = [("python", BaseEstimator, 1 + args.repeats // 3)]
    if C.AVAILABLE:
        rows.append(("compiled", C.CompiledEstimator, args.repeats))
    else:
        print(f"compiled: {C.status()}")
    res = {}
    for name, cls, reps in rows:
        est = cls(robot.model, robot.foot_frame_ids, None, par)
        us = time_updates(est, ticks, reps)
        res[name] = us
        print(f"{name:9s} median {np.median(us):8.2f} us   p99 {np.percentile(us, 99):8.2f} us   "
              f"mean {us.mean():8.2f} us   ({len(us)} updates)")
    if "compiled" in res:
        print(f"speed-up (median) {np.median(res['python']) / np.median(res['compiled']):.0f}x")
        est = C.CompiledEstimator(robot.model, robot.foot_frame_ids, None, par)
        t, q, _, g, a, _, _ = ticks[0]
        est.reset(q, a, g, t)
        i = int(np.flatnonzero(run.phase == 1)[len(np.flatnonzero(run.phase == 1)) // 2])  # mid-sway, both feet
        for tick in ticks[1:i]:
            est.update(*tick)
        _, q, v, g, a, c, fz = ticks[i]
        prof = est._c.profile(q, v, g, a, c, fz, run.dt, 20000)
        print("compiled, per stage (median ns, C++):",
              ", ".join(f"{k} {v:.0f}" for k, v in prof.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
