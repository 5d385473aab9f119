"""``viip bench``: how long one controller tick takes, beside the same task stack solved by
pink and mink; where viip's time goes; how fast the closed loop (controller + MuJoCo) runs.

What is timed, in one run on one machine (docs/benchmarks.md):

1. ``Controller.tick`` — Measurement in, Command out — per case of ``CASES`` (robot, phase):
   hoap1 standing, in the jump's lift-off and in its aerial phase (measurements recorded
   from the closed loop in MuJoCo), and Talos standing (``talos_reduced.urdf`` of the
   ``example-robot-data`` package, synthetic measurements of a standing robot);
2. one differential-IK step of pink and of mink (``PEERS``) on the same models and
   configurations with the same tasks (COM, both soles, torso orientation, posture) and
   their default QP set-up (daqp through qpsolvers): kinematics update + solve + integrate;
3. ``Robot.cog_jacobian(q, "left")`` (Eq. 42, with its own kinematics update) beside the same
   constrained COM Jacobian from plain pinocchio calls (full COM Jacobian, base eliminated
   through the support foot's 6-D constraint); both are checked to agree to 1e-8;
4. the closed-loop simulation speed of the default ``viip jump`` (``viip.sim.scenarios.run_jump``,
   logging on, no rendering): simulated seconds per wall second;
5. the primary tick split into stages: ``state.update``, ``scheme.step``, ``solve`` (the damped solve), rest.

Speed is measured here and never asserted anywhere. Times are per call, in µs, over many
calls after a warm-up, with the garbage collector off during the timed loops. The peers
and Talos need the ``bench`` extra (``pip install -e ".[bench]"``); without it their rows
say "not installed" and their keys are left out of the JSON.

Adding a row: register a setup function in ``CASES`` under ``(robot, phase)``; it returns a
``CaseSetup`` (a controller already in that phase and measurements recorded in it). A peer
is a class in ``PEERS`` built from an ``IkProblem`` with ``step(q)``.
"""

from __future__ import annotations

import gc
import json
import math
import os
import platform
import re
import stat
import sys
import tempfile
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np

#: (warm-up calls, timed calls): full run and --quick
SIZES = {"full": (500, 5000), "quick": (100, 500)}
#: closed-loop recording that supplies the measurements fed to the timed standing ticks
RECORD_S = 0.1
N_MEASUREMENTS = 50
STAND_HEIGHT = 0.22
#: Talos: standing COG height (its half-sitting posture has 0.877 m), sole half extents
TALOS_HEIGHT = 0.87
TALOS_SOLE_HALF_EXTENTS = (0.1, 0.065)
TALOS_URDF = "robots/talos_data/robots/talos_reduced.urdf"
TALOS_SRDF = "robots/talos_data/srdf/talos.srdf"
TALOS_FEET = {"left": "left_sole_link", "right": "right_sole_link"}
#: the tick stages of the breakdown, in the order the tick runs them
STAGES = ("state.update", "scheme.step", "solve", "rest")
PHASES = ("stand", "liftoff", "aerial")
JAC_TOL = 1e-8
#: ticks dropped at the end of a recorded jump phase (the switch to the next phase is near)
PHASE_TAIL = 5


def _progress(msg: str):
    print(f"bench: {msg}", file=sys.stderr, flush=True)


# -- cases --------------------------------------------------------------------------------------
@dataclass
class CaseSetup:
    """One row of the tick table.

    ctrl : an object with ``tick(Measurement) -> Command`` (a ``viip.Controller`` gets the
        stage breakdown as well), already reset and in the phase being timed
    measurements : the Measurements fed to the timed ticks, in turn (none of them makes the
        scheme leave the phase)
    robot : the ``viip.Robot`` (for the COG Jacobian rows and the peers)
    support : support foot for ``cog_jacobian``
    phase : the scheme phase the ticks must stay in (checked after timing), or None
    source : where the measurements come from (for the report)
    """

    robot: object
    ctrl: object
    measurements: list
    support: str = "left"
    phase: int | None = None
    source: str = ""

    def __post_init__(self):
        self.feed = _Stamped(self)


class _Stamped:
    """The case's measurements in turn as ``(m,)`` argument tuples, each taken one control
    period after the last (the controller refuses time that does not advance): indexing
    picks ``measurements[i % len]`` and stamps it; only the time changes."""

    def __init__(self, case):
        self.case, self.t = case, None

    def __len__(self):
        return len(self.case.measurements)

    def __getitem__(self, i):
        ctrl, ms = self.case.ctrl, self.case.measurements
        self.t = (ctrl.state.t if self.t is None else self.t) + ctrl.dt
        m = ms[i % len(ms)]
        m.t = self.t
        return (m,)


def _closed_loop(ctrl, sim, n_ticks: int, keep=None) -> list:
    """Run the closed loop (as sim/runner.run does, without the log) for ``n_ticks``;
    return the measurements of the ticks for which ``keep(ctrl)`` is true after the tick."""
    ms = []
    for _ in range(n_ticks):
        m = sim.measure()
        sim.apply(ctrl.tick(m))
        if keep is None or keep(ctrl):
            ms.append(m)
        sim.step(ctrl.dt)
    return ms


def _spread(ms: list, n_keep: int) -> list:
    """``n_keep`` evenly spaced items of ``ms``."""
    idx = np.unique(np.linspace(0, len(ms) - 1, min(n_keep, len(ms))).round().astype(int))
    return [ms[i] for i in idx]


def _hoap1():
    from .model.robot import load_robot
    return load_robot("hoap1")


def setup_hoap1_stand() -> CaseSetup:
    """hoap1 standing (StandScheme at 0.22 m), as ``viip stand`` sets it up; 50 measurements
    evenly spaced over 0.1 s of closed loop in MuJoCo."""
    from .wbc.controller import Controller
    from .model.posture import standing_posture
    from .schemes.stand import StandScheme
    from .sim.harness import MujocoSim

    robot = _hoap1()
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, STAND_HEIGHT))
    ctrl = Controller(robot, StandScheme(height=STAND_HEIGHT), dt=0.001)
    ctrl.reset(sim.measure())
    ms = _closed_loop(ctrl, sim, int(round(RECORD_S / ctrl.dt)))
    return CaseSetup(robot=robot, ctrl=ctrl, measurements=_spread(ms, N_MEASUREMENTS), support="left",
                     phase=0, source=f"MuJoCo closed loop, {RECORD_S:g} s")


def _jump_loop(robot):
    """A fresh default ``viip jump`` set-up (as experiments.run_jump builds it)."""
    from .wbc.controller import Controller
    from .model.posture import standing_posture
    from .schemes.jump import JumpScheme
    from .sim.harness import MujocoSim

    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    ctrl = Controller(robot, JumpScheme(), dt=0.001)
    ctrl.reset(sim.measure())
    return ctrl, sim


def setup_hoap1_jump(phase_name: str) -> CaseSetup:
    """hoap1 in a phase of the default jump. A first closed-loop run records every
    measurement taken in the phase; a second, identical (deterministic) run stops in the
    middle of the phase, so its controller is in that phase for the timed ticks. The last
    ``PHASE_TAIL`` measurements of the phase (the switch to the next one is due there) are
    not used."""
    robot = _hoap1()
    ctrl, sim = _jump_loop(robot)
    sch = ctrl.scheme
    phase = sch.phase_names.index(phase_name)
    unloaded = sch.airborne_force_ratio * robot.mass * robot.gravity
    limit = int(round(3.0 / ctrl.dt))
    inside, first, ticks = [], None, 0
    for k in range(limit):
        m = sim.measure()
        sim.apply(ctrl.tick(m))
        if sch.phase == phase:
            first = k if first is None else first
            ticks += 1
            # in the air only the ticks with the soles unloaded (touchdown detection is armed
            # then: a loaded sole would end the phase when the timed ticks cycle back to it)
            if phase_name != "aerial" or ctrl.state.fz.sum() < unloaded:
                inside.append((k, m))
        elif first is not None:
            break
        sim.step(ctrl.dt)
    if len(inside) <= PHASE_TAIL + 1:
        raise RuntimeError(f"bench: the default jump spent {len(inside)} usable ticks in '{phase_name}'")
    kept = inside[:-PHASE_TAIL]
    ctrl, sim = _jump_loop(robot)
    _closed_loop(ctrl, sim, kept[len(kept) // 2][0] + 1)  # stop in the middle of the phase
    if ctrl.scheme.phase != phase:
        raise RuntimeError(f"bench: the repeated jump is not in '{phase_name}' (not deterministic?)")
    return CaseSetup(robot=robot, ctrl=ctrl, measurements=_spread([m for _, m in kept], N_MEASUREMENTS),
                     support="left", phase=phase,
                     source=f"MuJoCo closed loop of the default jump, {ticks} ticks in the phase")


def talos_paths() -> tuple[Path, Path] | None:
    """(URDF, SRDF) of Talos from the ``example-robot-data`` package (a cmeel wheel: the
    files sit under ``site-packages/cmeel.prefix/share``), or None."""
    for base in [Path(p) for p in sys.path if p]:
        cand = base / "cmeel.prefix" / "share" / "example-robot-data"
        if (cand / TALOS_URDF).is_file():
            return cand / TALOS_URDF, cand / TALOS_SRDF
    try:
        from example_robot_data import getModelPath  # older wheels ship a module
        root = Path(getModelPath(TALOS_URDF))
        return root / TALOS_URDF, root / TALOS_SRDF
    except Exception:
        return None


def load_talos():
    """Talos (talos_reduced.urdf, nv = 38) as a viip Robot, feet at its sole frames, and
    its SRDF half-sitting configuration (knees bent), or None without example-robot-data."""
    paths = talos_paths()
    if paths is None:
        return None
    import pinocchio as pin

    from .model.robot import Robot
    urdf, srdf = paths
    robot = Robot.from_urdf(urdf, TALOS_FEET, name="talos", sole_half_extents=TALOS_SOLE_HALF_EXTENTS)
    pin.loadReferenceConfigurations(robot.model, str(srdf), False)
    return robot, robot.model.referenceConfigurations["half_sitting"].copy()


def synthetic_standing(robot, q, n: int, seed: int = 0) -> list:
    """``n`` Measurements of a robot standing still at configuration ``q`` on a flat floor:
    small encoder, velocity and force noise; each sole carries half the weight at its
    centre (sensors at the sole frames)."""
    from .interface import Measurement
    rng = np.random.default_rng(seed)
    mg = robot.mass * robot.gravity
    out = []
    for k in range(n):
        w = np.zeros((2, 6))
        w[:, 2] = 0.5 * mg * (1.0 + 0.01 * rng.standard_normal(2))
        w[:, 3:5] = 0.2 * rng.standard_normal((2, 2))
        out.append(Measurement(
            t=0.001 * k,
            q_joints=np.clip(q[7:] + 1e-4 * rng.standard_normal(robot.n_joints), robot.lower, robot.upper),
            v_joints=1e-3 * rng.standard_normal(robot.n_joints), base_pos=q[0:3].copy(),
            base_quat=q[3:7].copy(), base_linvel=1e-3 * rng.standard_normal(3),
            base_angvel=1e-3 * rng.standard_normal(3), ankle_wrench=w))
    return out


def setup_talos_stand() -> CaseSetup | None:
    """Talos standing (StandScheme at 0.87 m) on synthetic measurements (no simulator)."""
    loaded = load_talos()
    if loaded is None:
        return None
    from .wbc.controller import Controller
    from .model.posture import standing_posture
    from .schemes.stand import StandScheme
    robot, seed = loaded
    q = standing_posture(robot, TALOS_HEIGHT, seed=seed)
    ms = synthetic_standing(robot, q, N_MEASUREMENTS)
    ctrl = Controller(robot, StandScheme(height=TALOS_HEIGHT), dt=0.001)
    ctrl.reset(ms[0])
    return CaseSetup(robot=robot, ctrl=ctrl, measurements=ms, support="left", phase=0,
                     source="synthetic standing measurements")


#: (robot, phase) -> setup function returning a CaseSetup (or None: the robot is not
#: installed). The first entry is the primary case (breakdown, COG Jacobian).
CASES: dict[tuple[str, str], Callable[[], CaseSetup | None]] = {
    ("hoap1", "stand"): setup_hoap1_stand,
    ("hoap1", "liftoff"): partial(setup_hoap1_jump, "liftoff"),
    ("hoap1", "aerial"): partial(setup_hoap1_jump, "aerial"),
    ("talos", "stand"): setup_talos_stand,
}


# -- peers: the same task stack, solved by pink and by mink -------------------------------------
@dataclass
class IkProblem:
    """What every solver is asked to do on one robot: from each configuration in turn, one
    differential-IK step toward COM = its standing position, both soles = their standing
    poses, torso (floating-base body) orientation = upright as standing, posture = standing.

    q : pinocchio configurations (the standing case's measurements)
    """

    robot: object
    qs: list
    base_frame: str
    dt: float = 0.001
    mj_model: object = None
    mj_feet: dict = field(default_factory=dict)
    mj_feet_type: str = "site"


def _base_body_frame(model) -> str:
    import pinocchio as pin
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == 1:
            return f.name
    raise ValueError("no body frame on the floating base")


def talos_mujoco_model(urdf: Path):
    """Talos in MuJoCo from the same URDF: meshes dropped (only kinematics and inertia
    matter for IK), static links kept as bodies (the soles), a free joint at the root."""
    import mujoco
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", Path(urdf).read_text(), flags=re.S)
    spec = mujoco.MjSpec.from_string(text)
    spec.compiler.fusestatic = False
    spec.worldbody.first_body().add_freejoint()
    return spec.compile()


def ik_problem(case: CaseSetup, mj_model=None, mj_feet=None, mj_feet_type="site") -> IkProblem:
    """The peers' problem on a standing case: its robot and its measured configurations."""
    robot = case.robot
    qs = [_q_of(robot, m) for m in case.measurements]
    return IkProblem(robot=robot, qs=qs, base_frame=_base_body_frame(robot.model), mj_model=mj_model,
                     mj_feet=mj_feet or {}, mj_feet_type=mj_feet_type)


class PinkStep:
    """pink: ``Configuration.update(q)`` (forward kinematics + frame placements), ``solve_ik``
    with solver="daqp" and pink's default limits (configuration + velocity), ``integrate``."""

    name = "pink"

    def __init__(self, prob: IkProblem):
        import pink
        from pink.tasks import ComTask, FrameTask, PostureTask
        robot = prob.robot
        model = robot.model
        q0 = prob.qs[0]
        self.dt = prob.dt
        self.conf = pink.Configuration(model, model.createData(), q0)
        feet = [FrameTask(robot.foot_frames[s], position_cost=1.0, orientation_cost=1.0) for s in ("left", "right")]
        torso = FrameTask(prob.base_frame, position_cost=0.0, orientation_cost=1.0)
        com = ComTask(cost=1.0)
        posture = PostureTask(cost=1e-2)
        for t in feet + [torso]:
            t.set_target_from_configuration(self.conf)
        com.set_target_from_configuration(self.conf)
        posture.set_target_from_configuration(self.conf)
        self.tasks = [com, *feet, torso, posture]
        self._solve = pink.solve_ik

    def step(self, q):
        conf = self.conf
        conf.update(q)
        v = self._solve(conf, self.tasks, self.dt, solver="daqp")
        return conf.integrate(v, self.dt)


class MinkStep:
    """mink: ``Configuration.update(q)`` (mj_kinematics + mj_comPos), ``solve_ik`` with
    solver="daqp" and mink's default limit (configuration), ``integrate``."""

    name = "mink"

    def __init__(self, prob: IkProblem):
        import mink
        import mujoco

        from .model.conventions import StateConverter
        model = prob.mj_model
        robot = prob.robot
        conv = StateConverter(model, robot.model)
        self.qs_mj = []
        for q in prob.qs:
            qpos = np.zeros(model.nq)
            self.qs_mj.append(conv.q_pin_to_mj(q, qpos))
        self.dt = prob.dt
        self.conf = mink.Configuration(model, self.qs_mj[0])
        base = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.jnt_bodyid[0])
        feet = [mink.FrameTask(prob.mj_feet[s], prob.mj_feet_type, position_cost=1.0, orientation_cost=1.0)
                for s in ("left", "right")]
        torso = mink.FrameTask(base, "body", position_cost=0.0, orientation_cost=1.0)
        com = mink.ComTask(cost=1.0)
        posture = mink.PostureTask(model, cost=1e-2)
        for t in feet + [torso, posture]:
            t.set_target_from_configuration(self.conf)
        com.set_target(self.conf.data.subtree_com[1].copy())
        self.tasks = [com, *feet, torso, posture]
        self._solve = mink.solve_ik

    def step(self, qpos):
        conf = self.conf
        conf.update(qpos)
        v = self._solve(conf, self.tasks, self.dt, solver="daqp")
        return conf.integrate(v, self.dt)


#: peer name -> (step class, the PyPI package it needs)
PEERS = {"pink": (PinkStep, "pin-pink"), "mink": (MinkStep, "mink")}


def _peer_available(name: str) -> bool:
    import importlib.util
    mod = {"pink": "pink", "mink": "mink"}[name]
    return importlib.util.find_spec(mod) is not None and importlib.util.find_spec("daqp") is not None


# -- timing helpers -----------------------------------------------------------------------------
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


def bench_tick(case: CaseSetup, warmup: int, n: int) -> dict:
    ns = time_calls(case.ctrl.tick, case.feed, warmup, n)
    _check_case(case)
    return stats_us(ns)


def _check_case(case: CaseSetup):
    """After timing: the command is finite and the scheme is still in the timed phase."""
    cmd = case.ctrl.tick(*case.feed[0])
    if not (np.all(np.isfinite(cmd.theta_ref)) and np.all(np.isfinite(cmd.tau_ff))):
        _progress("WARNING: the timed controller produced a non-finite command")
    if case.phase is not None and getattr(case.ctrl.scheme, "phase", case.phase) != case.phase:
        _progress(f"WARNING: the timed controller left its phase ({case.ctrl.scheme.phase} != {case.phase})")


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


def bench_breakdown(case: CaseSetup, warmup: int, n: int) -> tuple[dict, float, float]:
    """Median µs of each stage of ``Controller.tick`` (STAGES); 'rest' = whole tick minus the
    three timed stages (clipping, integration of theta_ref, feed-forward torque, Python glue),
    less the timing wrappers' own overhead.

    The stages are timed by wrapping the bound methods the tick calls (instance attributes,
    removed afterwards), so the breakdown follows ``Controller.tick`` as it is written.
    Returns (stage medians, median of the whole wrapped tick, wrapper overhead), µs."""
    ctrl = case.ctrl
    acc = {s: 0 for s in STAGES[:3]}
    from .wbc import controller as controller_module
    targets = ((ctrl.state, "update", "state.update"), (ctrl.scheme, "step", "scheme.step"),
               (controller_module, "damped_solve", "solve"))
    overhead = _wrapper_overhead_ns()
    undo = []
    try:
        for obj, attr, key in targets:
            undo.append(_wrap(obj, attr, acc, key))
        ms = case.feed
        k = len(ms)
        perf = time.perf_counter_ns
        for i in range(warmup):
            ctrl.tick(*ms[i % k])
        rec = {s: np.empty(n) for s in STAGES}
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
                rec["rest"][i] = t - sum(acc.values()) - len(acc) * overhead
    finally:
        for u in reversed(undo):
            u()
    out = {s: float(np.median(rec[s])) / 1e3 for s in STAGES}
    out["rest"] = max(out["rest"], 1e-3)  # a stage that takes no measurable time still shows as > 0
    return out, float(np.median(tot)) / 1e3, overhead / 1e3


def bench_kinematics_pass(case: CaseSetup, warmup: int, n: int) -> dict:
    """The pinocchio calls of state.update alone (joint Jacobians, COM Jacobian, frame
    placements, the two sole Jacobians)."""
    import pinocchio as pin
    robot = case.robot
    model = robot.model
    data = model.createData()
    qs = [(_q_of(robot, m),) for m in case.measurements]
    fids = [robot.foot_frame_ids[s] for s in ("left", "right")]
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def kin(q):
        pin.computeJointJacobians(model, data, q)
        pin.jacobianCenterOfMass(model, data, False)
        pin.updateFramePlacements(model, data)
        pin.getFrameJacobian(model, data, fids[0], lwa)
        pin.getFrameJacobian(model, data, fids[1], lwa)

    return stats_us(time_calls(kin, qs, warmup, n))


def _q_of(robot, m) -> np.ndarray:
    q = np.empty(robot.nq)
    q[0:3] = m.base_pos
    q[3:7] = m.base_quat
    q[7:] = m.q_joints
    return q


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
    qs = [_q_of(robot, m) for m in case.measurements]
    # check (not timed): same matrix
    err = max(float(np.max(np.abs(robot.cog_jacobian(q, side) - plain_pinocchio_constrained_jcom(model, data, q, fid))))
              for q in qs)
    if not err <= JAC_TOL:
        _progress(f"WARNING: cog_jacobian and the plain-pinocchio constrained COM Jacobian differ by {err:.3e} "
                  f"(> {JAC_TOL:g})")
    viip_ns = time_calls(lambda q: robot.cog_jacobian(q, side), [(q,) for q in qs], warmup, n)
    pin_ns = time_calls(lambda q: plain_pinocchio_constrained_jcom(model, data, q, fid), [(q,) for q in qs], warmup, n)
    a, b = stats_us(viip_ns), stats_us(pin_ns)
    return {"viip": a, "pinocchio": b, "ratio": a["median"] / b["median"], "max_abs_diff": err}


def bench_jump_realtime(robot) -> dict:
    """The default ``viip jump`` (run_jump: controller + MuJoCo + the full log, no plots, no
    rendering) into a temporary folder: the runner's real-time factor."""
    from .sim.scenarios import run_jump
    with tempfile.TemporaryDirectory(prefix="viip-bench-") as tmp:
        res = run_jump(robot, Path(tmp) / "jump", plots=False, progress=False)
    rtf = res.metrics.get("realtime_factor")
    return {"realtime_factor": float(rtf) if rtf is not None else math.nan,
            "status": f"{res.status} ({res.reason})", "sim_time_s": res.sim_time_s}


# -- machine ------------------------------------------------------------------------------------
def _version(dist: str) -> str | None:
    from importlib import metadata
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info() -> dict:
    import mujoco
    import pinocchio as pin

    from . import core as _core

    from . import __version__
    cpu = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cpu = cpu or platform.processor() or platform.machine() or "unknown"
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count() or 1
    info = {"cpu": cpu, "cores": int(usable), "python": platform.python_version(), "numpy": np.__version__,
            "pinocchio": pin.__version__, "mujoco": mujoco.__version__, "viip": __version__,
            "tick_path": _core.status()}
    for key, dist in (("pin-pink", "pin-pink"), ("mink", "mink"), ("qpsolvers", "qpsolvers"), ("daqp", "daqp"),
                      ("example-robot-data", "example-robot-data")):
        v = _version(dist)
        if v is not None:
            info[key] = v
    return info


# -- report -------------------------------------------------------------------------------------
def _row(label, s):
    return f"  {label:46s} {s['median']:9.2f} {s['p90']:9.2f} {s['p99']:9.2f}"


def format_report(res: dict, sizes: tuple[int, int]) -> str:
    mach = res["machine"]
    warm, n = sizes
    rounds = res.get("timing_rounds", 1)
    peers = ", ".join(f"{k} {mach[k]}" for k in ("pin-pink", "mink", "qpsolvers", "daqp") if k in mach)
    L = [f"viip bench — {mach['cpu']}, {mach['cores']} cores; python {mach['python']}, numpy {mach['numpy']}, "
         f"pinocchio {mach['pinocchio']}, mujoco {mach['mujoco']}, viip {mach['viip']}"
         + (f"; {peers}" if peers else ""),
         f"  tick path: {mach.get('tick_path', 'unknown')}",
         f"  ({n} timed calls after {warm} warm-up calls each, the rows interleaved in {rounds} rounds; "
         "µs per call)",
         "",
         f"  {'':46s} {'median':>9s} {'p90':>9s} {'p99':>9s}"]
    for robot, phases in res["viip_tick_us"].items():
        for phase, s in phases.items():
            L.append(_row(f"viip Controller.tick  {robot} / {phase}", s))
    for peer in PEERS:
        for robot, s in res.get(f"{peer}_step_us", {}).items():
            L.append(_row(f"{peer} IK step (update+solve+integrate)  {robot}", s))
    for peer, why in res.get("peers_missing", {}).items():
        L.append(f"  {peer:46s} {why}")
    for robot, why in res.get("robots_missing", {}).items():
        L.append(f"  {robot:46s} {why}")
    for peer in PEERS:
        r = res.get(f"ratio_{peer}_over_viip")
        if r is not None:
            L.append(f"  {peer + ' step / viip tick (hoap1 stand, medians)':46s} {r:9.2f}")
        for robot, r in res.get(f"ratio_{peer}_over_viip_by_robot", {}).items():
            if robot != "hoap1":
                L.append(f"  {peer + f' step / viip tick ({robot} stand, medians)':46s} {r:9.2f}")
    L.append("")
    L.append(_row("  pinocchio calls of state.update", res["kinematics_pass_us"]))
    L.append(_row('Robot.cog_jacobian(q, "left")  (Eq. 42)', res["cog_jacobian_us"]))
    L.append(_row("plain pinocchio constrained COM Jacobian", res["pinocchio_constrained_jcom_us"]))
    L.append(f"  {'cog_jacobian / plain pinocchio (median)':46s} {res['cog_jacobian_ratio']:9.2f}"
             f"   (max |diff| {res['cog_jacobian_max_abs_diff']:.1e})")
    L.append("")
    bd = res["tick_breakdown_us"]
    tot = sum(bd.values())
    L.append(f"  tick breakdown ({res['primary_case']}; medians; sum {tot:.1f} µs, "
             f"whole tick with stage timers {res['tick_breakdown_total_us']:.1f} µs)")
    for s in STAGES:
        L.append(f"    {s:44s} {bd[s]:9.2f}   {100 * bd[s] / tot:5.1f} %")
    L.append("")
    L.append(f"  closed-loop default jump ({res['jump_sim_time_s']:.2f} s simulated, controller + MuJoCo + log, "
             f"no rendering): {res['realtime_factor_jump']:.1f}x real time  [{res['jump_status']}]")
    return "\n".join(L)


def _check_json_path(path: str) -> Path:
    """--json: a regular file or a new one (never a folder, a FIFO, a device), which can be
    written atomically (checked by creating and removing its temp file)."""
    from .files import probe_atomic
    if not path:
        raise _bad_input("--json: got ''; give a file path to write the numbers to")
    p = Path(path)
    try:
        st = p.stat() if p.exists() else None
        if st is not None and not stat.S_ISREG(st.st_mode):
            raise _bad_input(f"--json: '{p}' is not a regular file (a folder, a FIFO, a device); give a file path")
        probe_atomic(p)
    except OSError as exc:
        raise _bad_input(f"--json: cannot write '{p}' ({exc.strerror or exc}); give a writable file path") from None
    return p


def _bad_input(msg):
    from .errors import BadInput
    return BadInput(msg)


#: the timed calls of every row are taken in this many interleaved rounds (a VM's speed
#: drifts over seconds: interleaving keeps the rows of one run comparable)
ROUNDS = {"full": 5, "quick": 1}


def time_interleaved(items: dict, warmup: int, n: int, rounds: int) -> dict:
    """{key: ns per call} for ``items`` = {key: (fn, args_list)}: each item is warmed up,
    then timed ``n`` calls in all, in ``rounds`` rounds that visit every item in turn."""
    for fn, args in items.values():
        time_calls(fn, args, warmup, 1)
    per = max(1, n // rounds)
    out = {key: [] for key in items}
    for r in range(rounds):
        m = n - per * (rounds - 1) if r == rounds - 1 else per
        for key, (fn, args) in items.items():
            out[key].append(time_calls(fn, args, min(warmup, 50), m))
    return {key: np.concatenate(v) for key, v in out.items()}


def run_bench(quick: bool = False) -> dict:
    size = "quick" if quick else "full"
    warm, n = SIZES[size]
    res: dict = {"viip_tick_us": {}}
    cases: dict[tuple[str, str], CaseSetup] = {}
    robots_missing: dict = {}
    for (robot, phase), setup in CASES.items():
        _progress(f"{robot} / {phase}: setting up")
        case = setup()
        if case is None:
            robots_missing[robot] = "not installed (pip install example-robot-data, the [bench] extra)"
            continue
        cases[(robot, phase)] = case
    # peers, on every robot's standing case (same model, same configurations)
    problems = {}
    for (robot, phase), case in cases.items():
        if phase != "stand":
            continue
        if robot == "hoap1":
            import mujoco
            mj = mujoco.MjModel.from_xml_path(str(case.robot.mjcf_path))
            problems[robot] = ik_problem(case, mj, dict(case.robot.foot_frames), "site")
        elif robot == "talos":
            problems[robot] = ik_problem(case, talos_mujoco_model(talos_paths()[0]), dict(TALOS_FEET), "body")
    peers_missing = {}
    steps = {}
    for peer, (cls, dist) in PEERS.items():
        if not _peer_available(peer):
            peers_missing[peer] = f"not installed (pip install {dist} qpsolvers daqp, the [bench] extra)"
            continue
        for robot, prob in problems.items():
            _progress(f"{peer} on {robot}: setting up")
            steps[(peer, robot)] = cls(prob)
    # every row timed in the same interleaved rounds
    items = {("viip", key): (c.ctrl.tick, c.feed) for key, c in cases.items()}
    for (peer, robot), step in steps.items():
        qs = step.qs_mj if hasattr(step, "qs_mj") else problems[robot].qs
        items[(peer, robot)] = (step.step, [(q,) for q in qs])
    rounds = ROUNDS[size]
    _progress(f"timing {len(items)} rows: {n} calls each after {warm} warm-up, in {rounds} interleaved rounds")
    timed = time_interleaved(items, warm, n, rounds)
    for key, case in cases.items():
        robot, phase = key
        res["viip_tick_us"].setdefault(robot, {})[phase] = stats_us(timed[("viip", key)])
        _check_case(case)
    for (peer, robot) in steps:
        res.setdefault(f"{peer}_step_us", {})[robot] = stats_us(timed[(peer, robot)])
    for peer in PEERS:
        by_robot = {r: res[f"{peer}_step_us"][r]["median"] / res["viip_tick_us"][r]["stand"]["median"]
                    for r in res.get(f"{peer}_step_us", {})}
        if "hoap1" in by_robot:
            res[f"ratio_{peer}_over_viip"] = by_robot["hoap1"]
        if by_robot:
            res[f"ratio_{peer}_over_viip_by_robot"] = by_robot
    if peers_missing:
        res["peers_missing"] = peers_missing
    if robots_missing:
        res["robots_missing"] = robots_missing
    (robot, phase), case = next(iter(cases.items()))
    _progress(f"{robot} / {phase}: tick breakdown over {n} ticks")
    bd, bd_total, overhead = bench_breakdown(case, warm, n)
    res["tick_breakdown_us"] = bd
    res["tick_breakdown_total_us"] = bd_total
    res["stage_timer_overhead_us"] = overhead
    res["primary_case"] = f"{robot} / {phase}"
    _progress("pinocchio calls of state.update")
    res["kinematics_pass_us"] = bench_kinematics_pass(case, warm, n)
    _progress(f"cog_jacobian vs plain pinocchio ({n} calls each)")
    cj = bench_cog_jacobian(case, warm, n)
    res["cog_jacobian_us"] = cj["viip"]
    res["pinocchio_constrained_jcom_us"] = cj["pinocchio"]
    res["cog_jacobian_ratio"] = cj["ratio"]
    res["cog_jacobian_max_abs_diff"] = cj["max_abs_diff"]
    _progress("closed-loop default jump (no rendering)")
    jump = bench_jump_realtime(case.robot)
    if jump["status"].split()[0] != "ok":
        _progress(f"WARNING: the closed-loop jump did not complete: {jump['status']}")
    res["realtime_factor_jump"] = jump["realtime_factor"]
    res["jump_status"] = jump["status"]
    res["jump_sim_time_s"] = jump["sim_time_s"]
    res["measurement_sources"] = {f"{r} / {p}": c.source for (r, p), c in cases.items()}
    res["timed_calls"] = n
    res["warmup_calls"] = warm
    res["timing_rounds"] = rounds
    res["quick"] = bool(quick)
    res["machine"] = machine_info()
    res["report"] = format_report(res, (warm, n))
    return res


def main(args) -> int:
    """``viip bench [--quick] [--json FILE]`` (args: an argparse Namespace)."""
    quick = bool(getattr(args, "quick", False))
    json_path = getattr(args, "json", None)
    jp = _check_json_path(json_path) if json_path is not None else None
    res = run_bench(quick)
    print(res.pop("report"))
    if jp is not None:
        from .files import atomic_write
        try:
            atomic_write(jp, lambda fh: fh.write(json.dumps(res, indent=2, sort_keys=True) + "\n"), binary=False)
        except OSError as exc:
            raise _bad_input(f"--json: cannot write '{jp}' ({exc.strerror or exc}); give a writable file path") from None
        _progress(f"wrote {jp}")
    return 0
