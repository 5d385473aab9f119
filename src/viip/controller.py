"""The contact-phase invariant whole-body controller (Section 3, Fig. 4).

One tick, one direction (STYLE.md):

    Measurement -> RobotState (one kinematics pass)
                -> scheme.step: phase machine, VIIP / ZMP laws, writes the active
                   constraint blocks [(name, J_i, v_i)] and the desired contact wrench
                -> resolver: weighted minimum norm, singularity-robust (Eq. 22-23)
                -> theta_ref integrates theta_dot_ref (inside joint limits),
                   feed-forward torque realizing the desired ground force, PD gains
                -> Command

The controller structure never changes with the phase; only the active set of blocks,
the impedance and the gains do.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .constraints import BlockWriter, leg_joint_indices
from .interface import Command, Measurement
from .resolver import ConstraintStack
from .robot import SIDES, Robot
from .state import RobotState


class Gains:
    """Joint PD gains by joint group (N m/rad, N m s/rad)."""

    def __init__(self, kp_leg=60.0, kd_leg=1.0, kp_arm=20.0, kd_arm=0.4, kp_ankle=None, kd_ankle=None):
        self.kp_leg, self.kd_leg = float(kp_leg), float(kd_leg)
        self.kp_arm, self.kd_arm = float(kp_arm), float(kd_arm)
        self.kp_ankle = self.kp_leg if kp_ankle is None else float(kp_ankle)
        self.kd_ankle = self.kd_leg if kd_ankle is None else float(kd_ankle)
        for k, v in vars(self).items():
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"gain {k}: got {v}; must be finite and >= 0")

    def as_dict(self):
        return dict(vars(self))


class Controller:
    """Whole-body controller driven by a motion scheme.

    Parameters
    ----------
    robot : Robot
    scheme : a motion scheme (``viip.schemes``) with ``phase_names``, ``reset(ctrl)``,
        ``step(ctrl)``
    dt : float
        Control period, s (default 1 ms).
    """

    #: constraint blocks every scheme may use: name -> rows (posture rows set per robot)
    def __init__(self, robot: Robot, scheme, dt: float = 0.001, gains: Gains | None = None,
                 core: bool | None = None):
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"control period dt: got {dt}; must be finite and > 0 s")
        self.robot = robot
        self.dt = float(dt)
        self.gains = gains or Gains()
        n = robot.n_joints
        self.n = n
        self.state = RobotState(robot, core=core)
        #: the compiled core (viip.core) when it serves this robot, else None (Python path)
        self.core = self.state.core
        self.blocks = BlockWriter(robot)
        self.legs = leg_joint_indices(robot)
        leg_all = np.union1d(self.legs["left"], self.legs["right"])
        self.upper_body = np.setdiff1d(np.arange(n), leg_all)
        self.ankle_joints = np.array([self.legs[s][-2:] for s in SIDES]).ravel()
        nu = len(self.upper_body)
        block_rows = {
            "foot_rel": 6,      # second sole relative to the support sole (double support)
            "cog": 3,           # Eq. (20): COG SRV
            "attitude": 3,      # torso (base) orientation
            "ang_mom": 3,       # centroidal angular momentum
            "upper_posture": nu,  # arms etc. to a nominal posture
            "foot_left_base": 6,  # in the air / swing: each sole relative to the base
            "foot_right_base": 6,
        }
        if nu == 0:
            del block_rows["upper_posture"]
        w = np.ones(n)
        self.stack = ConstraintStack(n, block_rows, joint_weights=w, core=core)
        # joint references and command (preallocated)
        self.theta_ref = np.zeros(n)
        self.theta_dot_ref = np.zeros(n)
        self.tau_ff = np.zeros(n)
        self.kp = np.zeros(n)
        self.kd = np.zeros(n)
        self.command = Command(self.theta_ref, self.theta_dot_ref, self.tau_ff, self.kp, self.kd)
        self.scheme = scheme
        # desired ground wrench for the feed-forward (set by the scheme each tick)
        self.force_ref = np.zeros(3)
        self.zmp_ref = np.full(2, np.nan)
        self.fz_ref = np.nan
        self.com_ref = np.full(3, np.nan)
        self.ff_feet: tuple[str, ...] = ()
        self.Ag = None
        self.tick_count = 0
        self._w6 = np.zeros(6)      # one sole's wrench, then both soles' (feed-forward)
        self._w12 = np.zeros(12)
        self._jtw = np.zeros(n)     # J^T w
        self._dtheta = np.zeros(n)
        self._lo = np.array(robot.lower, dtype=float)
        self._hi = np.array(robot.upper, dtype=float)
        self._vlim = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit, 1e3).astype(float)
        self._neg_vlim = -self._vlim
        self.set_gains(self.gains)
        if self.core is not None:
            S = self.stack
            self.core.bind_stack(S.rows_array, {name: (S.first_row(name), S.rows(name)) for name in S.block_names})
            self.core.bind_command({
                "theta_ref": self.theta_ref, "theta_dot_ref": self.theta_dot_ref, "tau_ff": self.tau_ff,
                "lower": self._lo, "upper": self._hi, "vlim": self._vlim, "force_ref": self.force_ref,
                "zmp_ref": self.zmp_ref})

    # -- set-up ----------------------------------------------------------------------------
    def set_gains(self, gains: Gains):
        self.gains = gains
        self.kp[:] = gains.kp_leg
        self.kd[:] = gains.kd_leg
        self.kp[self.ankle_joints] = gains.kp_ankle
        self.kd[self.ankle_joints] = gains.kd_ankle
        self.kp[self.upper_body] = gains.kp_arm
        self.kd[self.upper_body] = gains.kd_arm

    def reset(self, m: Measurement):
        """Start from the measured state: theta_ref = measured joints."""
        self.state.update(m)
        self.theta_ref[:] = m.q_joints
        self.theta_dot_ref[:] = 0.0
        self.tick_count = 0
        self.scheme.reset(self)

    # -- the tick --------------------------------------------------------------------------
    def tick(self, m: Measurement) -> Command:
        """Measurement in, joint command out (docs/controller-interface.md)."""
        st = self.state.update(m)
        self.scheme.step(self)
        qd = self.stack.solve(out=self.theta_dot_ref)
        core = self.core
        if core is not None:  # the same steps as below, compiled
            core.finish(self.dt, _ff_mode(self.ff_feet))
            self.tick_count += 1
            return self.command
        _clip(qd, self._neg_vlim, self._vlim, out=qd)
        theta = self.theta_ref
        _add(theta, _multiply(qd, self.dt, out=self._dtheta), out=theta)
        _clip(theta, self._lo, self._hi, out=theta)
        self._feedforward(st)
        self.tick_count += 1
        return self.command

    def compute_centroidal_map(self):
        """Centroidal momentum matrix A_g (6 x nv) at the current q (a second pass; only
        schemes that use the angular-momentum block call it)."""
        if self.core is not None:
            self.core.centroidal_map()
            self.Ag = self.state.Ag
        else:
            self.Ag = pin.computeCentroidalMap(self.robot.model, self.state.data, self.state.q)
        return self.Ag

    def _feedforward(self, st: RobotState):
        """tau_ff = g(q) - sum_i J_i^T F_i: the desired ground force at the referential ZMP,
        split between the soles in ``ff_feet`` (joint part; cf. the issue's prototype).

        The soles' wrenches (force, moment about the sole centre; world axes) are written
        into one 12-vector, so both feet cost one product with ``st.Jj_feet``."""
        tau = self.tau_ff
        feet = self.ff_feet
        if not feet:  # in the air every body falls alike: no joint torque holds gravity
            tau.fill(0.0)
            return
        fx, fy, fz = self.force_ref.tolist()
        zx, zy = self.zmp_ref.tolist()
        has_zmp = math.isfinite(zx)
        if len(feet) == 1:
            side = feet[0]
            px, py, _ = st.foot_pos[side].tolist()
            cx, cy = (zx - px, zy - py) if has_zmp else (0.0, 0.0)
            w = self._w6
            w[:] = _wrench_at(fx, fy, fz, cx, cy)
            _matmul(w, st.Jj_foot[side], out=self._jtw)
            _subtract(st.gravity_torque, self._jtw, out=tau)
            return
        plx, ply, _ = st.foot_pos["left"].tolist()
        prx, pry, _ = st.foot_pos["right"].tolist()
        dx, dy = prx - plx, pry - ply
        L2 = dx * dx + dy * dy
        if L2 < 1e-12 or not has_zmp:
            s = 0.5
        else:  # where the ZMP lies between the soles, in [0, 1]
            s = min(max(((zx - plx) * dx + (zy - ply) * dy) / L2, 0.0), 1.0)
        cx, cy = (zx - (plx + s * dx), zy - (ply + s * dy)) if has_zmp else (0.0, 0.0)
        sl, sr = 1.0 - s, s
        w = self._w12
        w[:6] = _wrench_at(fx * sl, fy * sl, fz * sl, cx, cy)
        w[6:] = _wrench_at(fx * sr, fy * sr, fz * sr, cx, cy)
        _matmul(w, st.Jj_feet, out=self._jtw)
        _subtract(st.gravity_torque, self._jtw, out=tau)


#: the soles that carry the feed-forward wrench -> the core's code for them
_FF_MODES = {(): 0, ("left",): 1, ("right",): 2, ("left", "right"): 3, ("right", "left"): 3}

def _ff_mode(feet) -> int:
    """The core's code for ``ff_feet`` (a tuple of sole names, any sequence accepted)."""
    mode = _FF_MODES.get(feet) if type(feet) is tuple else None
    if mode is None:
        mode = _FF_MODES.get(tuple(feet))
        if mode is None:
            raise ValueError(f"ff_feet: got {feet!r}; must name the soles in contact, from 'left', 'right'")
    return mode


_clip = np._core.umath.clip if hasattr(np, "_core") and hasattr(np._core.umath, "clip") else np.clip
_add, _multiply, _subtract, _matmul = np.add, np.multiply, np.subtract, np.matmul


def _wrench_at(fx, fy, fz, ox, oy):
    """Wrench (force, moment about the sole centre) of force f applied at sole centre +
    (ox, oy, 0), as a 6-tuple of floats."""
    return (fx, fy, fz, oy * fz, -ox * fz, ox * fy - oy * fx)
