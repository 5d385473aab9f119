"""How the bench times: calls timed one by one with the garbage collector off
(``time_calls``), the rows -- local calls and peer workers -- interleaved in rounds
(``time_interleaved``), statistics in µs (``stats_us``); and the timed rows beside the
tick table: the tick split into stages (``bench_breakdown``), the pinocchio calls of
``state.update``, ``Robot.cog_jacobian`` beside plain pinocchio.
"""

from __future__ import annotations

import gc
import sys
import time

import numpy as np

from .progress import progress
from .setups import CaseSetup, q_of_measurement

#: the tick stages of the breakdown, in the order the tick runs them: on the compiled
#: core, the blocks, the solve and the end of the tick are one call (Controller._run_fused,
#: Core.run); on the Python path the stage timed is the solve
STAGES = {"core": ("state.update", "scheme.step", "core.run", "rest"),
          "python": ("state.update", "scheme.step", "solve", "rest")}
JAC_TOL = 1e-8


def stats_us(ns) -> dict:
    us = np.asarray(ns, dtype=float) / 1e3
    return {"median": float(np.median(us)), "p90": float(np.percentile(us, 90)),
            "p99": float(np.percentile(us, 99))}


class _NoGC:
    def __enter__(self):
        gc.collect()
        self.was = gc.isenabled()
        gc.disable()

    def __exit__(self, *exc):
        if self.was:
            gc.enable()


def time_calls(fn, args_list, warmup: int, n: int) -> np.ndarray:
    """ns per ``fn(*args)`` for ``n`` calls cycling through ``args_list``, after ``warmup`` calls."""
    perf = time.perf_counter_ns
    k = len(args_list)
    for i in range(warmup):
        fn(*args_list[i % k])
    out = np.empty(n)
    with _NoGC():
        for i in range(n):
            a = args_list[i % k]
            t0 = perf()
            fn(*a)
            out[i] = perf() - t0
    return out


def local_timer(fn, args_list):
    """A row timed in this process: ``timer(warmup, n)`` -> ns per ``fn(*args)``."""
    return lambda warmup, n: time_calls(fn, args_list, warmup, n)


def time_interleaved(timers: dict, warmup: int, n: int, rounds: int) -> dict:
    """{key: ns per call} for ``timers`` = {key: timer(warmup, n) -> ns array} (a
    :func:`local_timer` or a peer worker's): each row is warmed up, then timed ``n``
    calls in all, in ``rounds`` rounds that visit every row in turn."""
    for timer in timers.values():
        timer(warmup, 1)
    per = max(1, n // rounds)
    out = {key: [] for key in timers}
    for r in range(rounds):
        m = n - per * (rounds - 1) if r == rounds - 1 else per
        for key, timer in timers.items():
            out[key].append(np.asarray(timer(min(warmup, 50), m), dtype=float))
    return {key: np.concatenate(v) for key, v in out.items()}


def bench_tick(case: CaseSetup, warmup: int, n: int) -> dict:
    ns = time_calls(case.ctrl.tick, case.feed, warmup, n)
    check_case(case)
    return stats_us(ns)


def check_case(case: CaseSetup):
    """After timing: the command is finite and the scheme is still in the timed phase."""
    cmd = case.ctrl.tick(*case.feed[0])
    if not (np.all(np.isfinite(cmd.theta_ref)) and np.all(np.isfinite(cmd.tau_ff))):
        progress("WARNING: the timed controller produced a non-finite command")
    if case.phase is not None and getattr(case.ctrl.scheme, "phase", case.phase) != case.phase:
        progress(f"WARNING: the timed controller left its phase ({case.ctrl.scheme.phase} != {case.phase})")


def _wrap(obj, attr, acc, key):
    """Install a timing wrapper of ``obj.attr``; returns a function that removes it.

    The wrapper is an instance attribute; for classes with ``__slots__`` it goes on the class
    for the duration instead."""
    perf = time.perf_counter_ns
    f = getattr(obj, attr)

    def timed(*a, **k):
        t0 = perf()
        r = f(*a, **k)
        acc[key] += perf() - t0
        return r

    if isinstance(obj, type(sys)):  # a module's function: put it back afterwards
        setattr(obj, attr, timed)
        return lambda: setattr(obj, attr, f)
    try:
        setattr(obj, attr, timed)
        return lambda: delattr(obj, attr)
    except AttributeError:
        pass
    cls = type(obj)
    own = cls.__dict__.get(attr)
    unbound = getattr(cls, attr)

    def timed_cls(self, *a, **k):
        t0 = perf()
        r = unbound(self, *a, **k)
        acc[key] += perf() - t0
        return r

    setattr(cls, attr, timed_cls)

    def undo():
        if own is None:
            delattr(cls, attr)
        else:
            setattr(cls, attr, own)
    return undo


def _wrapper_overhead_ns(n=20000) -> float:
    """Median time a stage wrapper adds outside what it records (lands in 'rest')."""
    class O:
        def f(self):
            return None
    o = O()
    acc = {"x": 0}
    _wrap(o, "f", acc, "x")
    perf = time.perf_counter_ns
    d = np.empty(n)
    with _NoGC():
        for i in range(n):
            acc["x"] = 0
            t0 = perf()
            o.f()
            d[i] = (perf() - t0) - acc["x"]
    return float(np.median(d))


class _TimedTwin:
    """Stands in for the compiled core where a scheme or its law calls it (``horizontal``,
    ``contact``), timing each call into ``acc[key]``."""

    def __init__(self, core, acc, key):
        self._core, self._acc, self._key = core, acc, key

    def horizontal(self, *a):
        perf = time.perf_counter_ns
        t0 = perf()
        r = self._core.horizontal(*a)
        self._acc[self._key] += perf() - t0
        return r

    def contact(self, *a):
        perf = time.perf_counter_ns
        t0 = perf()
        r = self._core.contact(*a)
        self._acc[self._key] += perf() - t0
        return r


def _scheme_laws(scheme) -> list:
    """The scheme's horizontal laws (viip.laws.zmp.HorizontalLaw, bound to the core)."""
    from ..laws.zmp import HorizontalLaw
    return [v for v in vars(scheme).values() if isinstance(v, HorizontalLaw)]


def bench_breakdown(case: CaseSetup, warmup: int, n: int) -> tuple[dict, float, float, dict]:
    """Median µs of each stage of ``Controller.tick`` (``STAGES``): 'rest' = the whole tick
    minus the timed stages (the tick's own Python: the plan's settings, the active set,
    the calls), less the timing wrappers' own overhead. On the compiled core the scheme's
    calls into it (the contact tick, the horizontal law) are timed as well: ``scheme.step``
    is then split into those and the scheme's Python.

    The stages are timed by wrapping the bound methods the tick calls (instance attributes,
    removed afterwards), so the breakdown follows ``Controller.tick`` as it is written.
    Returns (stage medians, median of the whole wrapped tick, wrapper overhead, the
    split of scheme.step), µs."""
    ctrl = case.ctrl
    from ..wbc import controller as controller_module
    path = "core" if ctrl.core is not None else "python"
    stages = STAGES[path]
    acc = {s: 0 for s in stages[:3]}
    acc["scheme: core calls"] = 0
    if path == "core":
        targets = ((ctrl.state, "update", "state.update"), (ctrl.scheme, "step", "scheme.step"),
                   (ctrl, "_run_fused", "core.run"))
    else:
        targets = ((ctrl.state, "update", "state.update"), (ctrl.scheme, "step", "scheme.step"),
                   (controller_module, "damped_solve", "solve"))
    overhead = _wrapper_overhead_ns()
    laws = _scheme_laws(ctrl.scheme) if path == "core" else []
    contact_twin = getattr(ctrl.scheme, "contact_twin", None) if path == "core" else None
    undo = []
    try:
        for obj, attr, key in targets:
            undo.append(_wrap(obj, attr, acc, key))
        for law in laws:
            law.bind(_TimedTwin(ctrl.core, acc, "scheme: core calls"))
        if contact_twin is not None:
            ctrl.scheme.contact_twin = _TimedTwin(contact_twin, acc, "scheme: core calls")
        ms = case.feed
        k = len(ms)
        perf = time.perf_counter_ns
        for i in range(warmup):
            ctrl.tick(*ms[i % k])
        rec = {s: np.empty(n) for s in (*stages, "scheme: core calls")}
        tot = np.empty(n)
        with _NoGC():
            for i in range(n):
                for s in acc:
                    acc[s] = 0
                a = ms[i % k]
                t0 = perf()
                ctrl.tick(*a)
                t = perf() - t0
                tot[i] = t
                for s in acc:
                    rec[s][i] = acc[s]
                rec[stages[3]][i] = t - sum(acc[s] for s in stages[:3]) - len(targets) * overhead
    finally:
        for u in reversed(undo):
            u()
        for law in laws:
            law.bind(ctrl.core)
        if contact_twin is not None:
            ctrl.scheme.contact_twin = contact_twin
    out = {s: float(np.median(rec[s])) / 1e3 for s in stages}
    out["rest"] = max(out["rest"], 1e-3)  # a stage that takes no measurable time still shows as > 0
    split = {}
    if laws:
        calls = float(np.median(rec["scheme: core calls"])) / 1e3
        py = float(np.median(rec["scheme.step"] - rec["scheme: core calls"])) / 1e3 - overhead / 1e3
        split = {"scheme: its Python (laws, phase logic, plan)": py, "scheme: its calls into the core": calls}
    return out, float(np.median(tot)) / 1e3, overhead / 1e3, split


def bench_core_parts(case: CaseSetup, warmup: int, n: int) -> dict:
    """The compiled pieces of one tick, each called alone on the case's last state (µs,
    medians; each includes its own crossing): Core.update, the blocks of the active set,
    the solve, the end of the tick, Core.run (the three in one call), the scheme's contact
    tick where it has one (Core.contact) and a call that does nothing (the crossing
    alone). {} on the Python path."""
    ctrl = case.ctrl
    core = ctrl.core
    if core is None:
        return {}
    ctrl.tick(*case.feed[0])
    w = ctrl._set_writers(ctrl.plan.active)
    if w.fused is None:
        return {}
    m = case.measurements[0]
    saved = (ctrl.theta_ref.copy(), ctrl.tau_ff.copy(), ctrl.theta_dot_ref.copy())
    floor, gain, unit, dt = ctrl.damping_floor, ctrl.damping_gain, w.entry.unit_scale, ctrl.dt
    solver, theta_dot = w.fused.native, ctrl.theta_dot_ref
    rows = {"Core.update (state, guard)": (core.update, (m, ctrl.state.floor_z, False)),
            "Core.write_blocks": (core.write_blocks, (w.native,)),
            "Solver.solve": (solver.solve, (floor, gain, unit, theta_dot)),
            "Core.finish": (core.finish, (dt,)),
            "Core.run (blocks + solve + finish)": (core.run, (w.native, floor, gain, unit, dt)),
            "a call that does nothing (Core.nq)": (lambda: core.nq, ())}
    scheme = ctrl.scheme
    if getattr(scheme, "contact_twin", None) is not None:  # the scheme's contact tick (it integrates the SRV)
        imp = scheme.impedance
        rows["Core.contact (the scheme's contact tick)"] = (core.contact,
                                                             (ctrl.state.floor_z, imp.z_ref, imp.zd_ref, imp.K_Pz))
        saved_srv = scheme.srv.v.copy()
    out = {}
    try:
        for label, (fn, args) in rows.items():
            out[label] = stats_us(time_calls(fn, [args], warmup, n))["median"]
            ctrl.theta_ref[:], ctrl.tau_ff[:], ctrl.theta_dot_ref[:] = saved
    finally:
        ctrl.theta_ref[:], ctrl.tau_ff[:], ctrl.theta_dot_ref[:] = saved
        if getattr(scheme, "contact_twin", None) is not None:
            scheme.srv.v[:] = saved_srv
    return out


def bench_kinematics_pass(case: CaseSetup, warmup: int, n: int) -> dict:
    """The pinocchio calls of state.update alone (joint Jacobians, COM Jacobian, frame
    placements, the two sole Jacobians)."""
    import pinocchio as pin
    robot = case.robot
    model = robot.model
    data = model.createData()
    qs = [(q_of_measurement(robot, m),) for m in case.measurements]
    fids = [robot.foot_frame_ids[s] for s in ("left", "right")]
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def kin(q):
        pin.computeJointJacobians(model, data, q)
        pin.jacobianCenterOfMass(model, data, False)
        pin.updateFramePlacements(model, data)
        pin.getFrameJacobian(model, data, fids[0], lwa)
        pin.getFrameJacobian(model, data, fids[1], lwa)

    return stats_us(time_calls(kin, qs, warmup, n))

def plain_pinocchio_constrained_jcom(model, data, q, fid):
    """Constrained COM Jacobian from plain pinocchio calls: full COM Jacobian, base velocity
    eliminated through the support foot's 6-D constraint J_F,b v_b + J_F,j theta_dot = 0."""
    import pinocchio as pin
    Jc = pin.jacobianCenterOfMass(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    JF = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
    return Jc[:, 6:] - Jc[:, :6] @ np.linalg.solve(JF[:, :6], JF[:, 6:])


def bench_cog_jacobian(case: CaseSetup, warmup: int, n: int) -> dict:
    robot, side = case.robot, case.support
    model = robot.model
    data = model.createData()
    fid = robot.foot_frame_ids[side]
    qs = [q_of_measurement(robot, m) for m in case.measurements]
    # check (not timed): same matrix
    err = max(float(np.max(np.abs(robot.cog_jacobian(q, side) - plain_pinocchio_constrained_jcom(model, data, q, fid))))
              for q in qs)
    if not err <= JAC_TOL:
        progress(f"WARNING: cog_jacobian and the plain-pinocchio constrained COM Jacobian differ by {err:.3e} "
                  f"(> {JAC_TOL:g})")
    viip_ns = time_calls(lambda q: robot.cog_jacobian(q, side), [(q,) for q in qs], warmup, n)
    pin_ns = time_calls(lambda q: plain_pinocchio_constrained_jcom(model, data, q, fid), [(q,) for q in qs], warmup, n)
    a, b = stats_us(viip_ns), stats_us(pin_ns)
    return {"viip": a, "pinocchio": b, "ratio": a["median"] / b["median"], "max_abs_diff": err}
