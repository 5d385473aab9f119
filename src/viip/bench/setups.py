"""The cases of the tick table: a controller already in the phase to time, and the
measurements recorded in it (hoap1 standing, in the jump's lift-off and in its aerial
phase, from the closed loop in MuJoCo; Talos standing, on synthetic measurements).

``CASES`` maps ``(robot, phase)`` to a set-up function returning a :class:`CaseSetup` (or
None: the robot is not installed).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np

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
#: hoap1's phases in the tick table (standing, the jump's lift-off and aerial phases, and standing
#: with reactive steps allowed)
TIMED_PHASES = ("stand", "liftoff", "aerial", "stand_steps")
#: ticks dropped at the end of a recorded jump phase (the switch to the next phase is near)
PHASE_TAIL = 5


def q_of_measurement(robot, m) -> np.ndarray:
    """The pinocchio configuration (base position, base quaternion, joints) of a Measurement."""
    q = np.empty(robot.nq)
    q[0:3] = m.base_pos
    q[3:7] = m.base_quat
    q[7:] = m.q_joints
    return q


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
    from ..model.loading import load_robot
    return load_robot("hoap1")


def setup_hoap1_stand(max_steps: int = 0) -> CaseSetup:
    """hoap1 standing (StandScheme at 0.22 m), as ``viip stand`` sets it up; 50 measurements
    evenly spaced over 0.1 s of closed loop in MuJoCo. ``max_steps`` > 0: with reactive
    steps allowed (``viip stand --max-steps N``): standing quietly, the decision runs every
    tick (capture point, region test) and never steps -- the row beside the stand's is the
    decision's cost (docs/step.md)."""
    from ..wbc.controller import Controller
    from ..model.posture import standing_posture
    from ..schemes.stand import StandScheme
    from ..sim.harness import MujocoSim

    robot = _hoap1()
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, STAND_HEIGHT))
    ctrl = Controller(robot, StandScheme(height=STAND_HEIGHT, max_steps=max_steps), dt=0.001)
    ctrl.reset(sim.measure())
    ms = _closed_loop(ctrl, sim, int(round(RECORD_S / ctrl.dt)))
    return CaseSetup(robot=robot, ctrl=ctrl, measurements=_spread(ms, N_MEASUREMENTS), support="left",
                     phase=0, source=f"MuJoCo closed loop, {RECORD_S:g} s")


def jump_loop(robot):
    """A fresh default ``viip jump`` set-up, as ``viip.sim.scenarios.run_jump`` builds it:
    ``(ctrl, sim)``, the controller reset on the robot standing at 0.22 m in MuJoCo."""
    from ..wbc.controller import Controller
    from ..model.posture import standing_posture
    from ..schemes.jump import JumpScheme
    from ..sim.harness import MujocoSim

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
    ctrl, sim = jump_loop(robot)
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
    ctrl, sim = jump_loop(robot)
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

    from ..model.robot import Robot
    urdf, srdf = paths
    robot = Robot.from_urdf(urdf, TALOS_FEET, name="talos", sole_half_extents=TALOS_SOLE_HALF_EXTENTS)
    pin.loadReferenceConfigurations(robot.model, str(srdf), False)
    return robot, robot.model.referenceConfigurations["half_sitting"].copy()


def synthetic_standing(robot, q, n: int, seed: int = 0) -> list:
    """``n`` Measurements of a robot standing still at configuration ``q`` on a flat floor:
    small encoder, velocity and force noise; each sole carries half the weight at its
    centre (sensors at the sole frames)."""
    from ..interface import Measurement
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
    from ..wbc.controller import Controller
    from ..model.posture import standing_posture
    from ..schemes.stand import StandScheme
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
    ("hoap1", "stand_steps"): partial(setup_hoap1_stand, 4),
}

