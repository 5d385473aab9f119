"""What the stepping decision and the step planning cost per controller tick (a study, not
a test): the same stand, the same build, with ``max_steps`` 0 and 4.

    PYTHONPATH=src .venv/bin/python bench/bench_stepping.py [--ticks 3000] [--repeat 5]

Each case is a closed loop of hoap1 in MuJoCo; only ``Controller.tick`` is timed
(perf_counter around it), so the physics, the log and the sensing are left out. Cases:

* ``quiet``: standing 3 s, no push (with steps allowed the scheme computes the capture
  point and tests it against the capture region every tick: the decision's cost);
* ``pushed``: a 1.5 N s push forward at 1 s, which both stand without a step (the
  decision only);
* ``stepped``: a 2.5 N s push forward at 1 s with steps allowed (one reactive step: the
  kick, the swing with its landing point replanned every 10 ms; the ticks of the step are
  reported apart; without steps this push falls).

Prints the median and the mean tick (us) per case and the difference stepping makes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src"))

import numpy as np  # noqa: E402

from viip.model.loading import load_robot  # noqa: E402
from viip.model.posture import standing_posture  # noqa: E402
from viip.schemes.stand import StandScheme  # noqa: E402
from viip.sim.harness import MujocoSim  # noqa: E402
from viip.sim.runner import Push  # noqa: E402
from viip.wbc.controller import Controller  # noqa: E402


def timed_loop(robot, max_steps: int, ticks: int, push: float = 0.0):
    """(tick times in s, per tick whether the scheme was stepping)."""
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    scheme = StandScheme(height=0.22, max_steps=max_steps)
    ctrl = Controller(robot, scheme, dt=0.001)
    ctrl.reset(sim.measure())
    p = Push(push, 1.0, "+x") if push > 0 else None
    times = np.empty(ticks)
    stepping = np.zeros(ticks, dtype=bool)
    clock = time.perf_counter
    for k in range(ticks):
        t = sim.time
        m = sim.measure()
        t0 = clock()
        cmd = ctrl.tick(m)
        times[k] = clock() - t0
        stepping[k] = scheme.stepping is not None and scheme.stepping.active
        sim.apply(cmd)
        if p is not None:
            sim.push_force[:] = p.force(t)
        sim.step(0.001)
    return times, stepping


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    robot = load_robot("hoap1")
    from viip import core
    print(f"tick path: {'compiled core' if core.AVAILABLE else 'Python'} ({core.status()})")
    res = {}
    for case, push, modes in (("quiet", 0.0, (0, 4)), ("pushed", 1.5, (0, 4)), ("stepped", 2.5, (4,))):
        for ms in modes:
            meds, means, step_meds = [], [], []
            for _ in range(args.repeat):
                tt, st = timed_loop(robot, ms, args.ticks, push)
                tt = tt[100:] * 1e6  # the first ticks warm caches up
                st = st[100:]
                meds.append(float(np.median(tt)))
                means.append(float(np.mean(tt)))
                if st.any():
                    step_meds.append(float(np.median(tt[st])))
            res[case, ms] = (statistics.median(meds), statistics.median(means),
                             statistics.median(step_meds) if step_meds else None)
            med, mean, sm = res[case, ms]
            extra = f"; the ticks of the step: median {sm:.2f} us" if sm is not None else ""
            print(f"{case:7s} max_steps {ms}: tick median {med:.2f} us, mean {mean:.2f} us{extra}", flush=True)
        if (case, 0) in res:
            d_med = res[case, 4][0] - res[case, 0][0]
            d_mean = res[case, 4][1] - res[case, 0][1]
            print(f"{case:7s} the decision adds: median {d_med:+.2f} us, mean {d_mean:+.2f} us a tick", flush=True)
    sm = res["stepped", 4][2]
    if sm is not None:
        print(f"a tick of a step against a standing tick without steps: {sm - res['quiet', 0][0]:+.2f} us "
              f"(median); over the whole pushed run: {res['stepped', 4][1] - res['quiet', 0][1]:+.2f} us (mean)")


if __name__ == "__main__":
    main()
