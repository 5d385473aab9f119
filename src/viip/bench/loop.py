"""The closed loop in the bench: how fast the default ``viip jump`` simulates (controller,
MuJoCo, the full per-tick log; no plots, no rendering) and where one control period's time
goes.

:func:`jump_realtime` is the runner's own ``realtime_factor`` (simulated seconds per wall
second of the loop, saving excluded) on either harness path. :func:`period_breakdown`
times the parts of the compiled period by wrapping each call the runner makes (the
wrappers' own cost is measured and taken out): ``measure``, ``Controller.tick``, the
command's check and ``apply``, the log row (the controller's side, the truth, the checks),
the physics steps, and the rest (the runner's own Python).
"""

from __future__ import annotations

import math
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

import numpy as np

#: the parts of one control period, in the order the runner runs them
PERIOD_PARTS = ("measure", "tick", "apply", "log row + truth + checks", "physics steps", "rest")


def _sensing(estimator: str) -> dict:
    """run_jump's keywords for ``estimator``: "ideal" (the simulator's truth) or "ekf" with
    the realistic sensors, seed 0 (the motion commands' default)."""
    if estimator == "ideal":
        return {}
    from ..sim.sensors import SensorModel
    return {"estimator": estimator, "sensor_model": SensorModel.realistic(), "seed": 0}


def jump_realtime(robot, compiled: bool | None = None, physics_dt: float | None = None, physics="model",
                  estimator="ideal") -> dict:
    """The default jump (``viip.sim.scenarios.run_jump``) into a temporary folder, on the
    compiled harness (True), the Python one (False) or the default (None); on the
    simulator's truth (``estimator`` "ideal") or on the estimator ("ekf")."""
    from ..sim import scenarios
    from ..sim.harness import MujocoSim

    with _sim_class(lambda *a, **k: MujocoSim(*a, **{**k, "compiled": compiled})), \
            tempfile.TemporaryDirectory(prefix="viip-bench-") as tmp:
        res = scenarios.run_jump(robot, Path(tmp) / "jump", plots=False, progress=False, physics_dt=physics_dt,
                                 physics=physics, **_sensing(estimator))
    rtf = res.metrics.get("realtime_factor")
    return {"realtime_factor": float(rtf) if rtf is not None else math.nan,
            "status": f"{res.status} ({res.reason})", "sim_time_s": res.sim_time_s}


@contextmanager
def _sim_class(factory):
    from ..sim import scenarios
    with mock.patch.object(scenarios, "MujocoSim", factory):
        yield


class _TimedTwin:
    """The compiled harness with its calls timed: ``rows`` gets one dict per control period
    (from one ``measure`` or ``measure_truth`` to the next: the part -> ns, and ``period``);
    period and record_step are split into the apply, the row and the physics steps."""

    def __init__(self, twin, rows):
        self._tw, self.rows = twin, rows
        self._start = None
        self.now = {}

    def __getattr__(self, name):
        return getattr(self._tw, name)

    def _timed(self, key, fn, *a):
        perf = time.perf_counter_ns
        t0 = perf()
        r = fn(*a)
        self.now[key] = self.now.get(key, 0) + perf() - t0
        return r

    def _next_period(self):
        t = time.perf_counter_ns()
        if self._start is not None:  # the period that ends here
            self.now["period"] = t - self._start
            self.rows.append(self.now)
        self._start, self.now = t, {}

    def measure(self):
        self._next_period()
        return self._timed("measure", self._tw.measure)

    def measure_truth(self):  # the sensor models' sensing (RobotSensors.sense): the period's first call too
        self._next_period()
        return self._timed("measure", self._tw.measure_truth)

    def apply_checked(self):
        return self._timed("apply", self._tw.apply_checked)

    def period(self, i, t, phase, fz_ref, fault, residual, nstep):
        if not self.apply_checked():
            return 4
        return self.record_step(i, t, phase, fz_ref, fault, residual, nstep)

    def record_step(self, i, t, phase, fz_ref, fault, residual, nstep):
        code = self._timed("log row + truth + checks", self._tw.record, i, t, phase, fz_ref, fault, residual)
        if code == 0:
            self._timed("physics steps", self._tw.step, nstep)
        return code


def _wrapper_cost_ns(n: int = 20000) -> float:
    """What one timing wrapper adds outside what it records."""
    class Nothing:
        def f(self):
            return None
    w = _TimedTwin(Nothing(), [])
    perf = time.perf_counter_ns
    d = np.empty(n)
    for i in range(n):
        w.now = {}
        t0 = perf()
        w._timed("x", w._tw.f)
        d[i] = perf() - t0 - w.now["x"]
    return float(np.median(d))


def period_breakdown(robot, physics_dt: float | None = None, physics="model", estimator="ideal") -> dict:
    """µs per control period of each of ``PERIOD_PARTS`` over the default jump on the
    compiled harness ({} if it is not built): medians over the periods (a period the
    scheduler interrupts does not move them), 'rest' the median of each period's wall time
    less its timed parts and the wrappers' cost; with the instrumented run's real-time
    factor (wall-clock, every period counted). The periods run from the runner's reference
    loop (``runner.COMPILED_LOOP`` off): most of its 'rest' is the Python that the compiled
    loop (``Harness.periods``) does not run."""
    from ..sim.harness import COMPILED, MujocoSim
    from ..wbc.controller import Controller
    if not COMPILED:
        return {}
    rows: list = []
    twins = []

    def timed_sim(*a, **k):
        sim = MujocoSim(*a, **k)
        sim.twin = _TimedTwin(sim.twin, rows)
        twins.append(sim.twin)
        return sim

    tick = Controller.tick

    def timed_tick(self, m):
        return twins[-1]._timed("tick", tick, self, m)

    from ..sim import runner, scenarios
    # each part timed from the runner's own loop (its reference, one period at a time), not
    # from the compiled one (Harness.periods), which calls them where no wrapper sees them
    with _sim_class(timed_sim), mock.patch.object(Controller, "tick", timed_tick), \
            mock.patch.object(runner, "COMPILED_LOOP", False), tempfile.TemporaryDirectory(prefix="viip-bench-") as tmp:
        res = scenarios.run_jump(robot, Path(tmp) / "jump", plots=False, progress=False, physics_dt=physics_dt,
                                 physics=physics, **_sensing(estimator))
    rows = [r for r in rows if all(k in r for k in PERIOD_PARTS[:-1])]  # the loop's full periods
    cost = _wrapper_cost_ns()
    parts = {k: np.array([r[k] for r in rows], dtype=float) for k in (*PERIOD_PARTS[:-1], "period")}
    rest = parts["period"] - sum(parts[k] for k in PERIOD_PARTS[:-1]) - 5 * cost
    out = {k: float(np.median(v)) / 1e3 for k, v in parts.items()}
    out["rest"] = float(np.median(rest)) / 1e3
    out["periods"] = len(rows)
    out["realtime_factor_instrumented"] = float(res.metrics["realtime_factor"])
    return out
