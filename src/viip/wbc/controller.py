"""The contact-phase invariant whole-body controller (Sugihara & Nakamura, Section 3, Fig. 4).

One tick, one direction:

    Measurement -> RobotState (one kinematics pass)
                -> scheme.step(state) -> TickPlan: the phase machine and the VIIP / ZMP /
                   MVIIP laws decide the active blocks, their targets, the gains and the
                   desired ground wrench; the scheme never touches the controller
                -> the plan applied: gains, weights, active set, each active block writes
                   its rows (Eq. (20), (24), (39)-(42))
                -> damped_solve: weighted minimum norm, singularity-robust (Eq. (22)-(23))
                -> theta_ref integrates theta_dot_ref (inside joint limits), feed-forward
                   torque realizing the desired ground force, PD gains
                -> Command

The controller's structure never changes with the phase; only the active set of blocks,
the impedance and the gains do.

Every measurement is checked at the interface (``viip.guard``) and every command leaves
finite and within the joint limits; what a refused measurement does is the
``fault_policy``: raise a MeasurementError, or hold the last good posture (latched until
``reset``). docs/controller-interface.md.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import CommandError, MeasurementError, ParameterError
from ..guard import RULES, MeasurementGuard, MeasurementRules
from ..interface import Command, Measurement
from ..model.robot import Robot
from ..state import REFUSED, RobotState
from .blocks import default_blocks
from .gains import Gains
from .plan import TickPlan
from .solve import DEFAULT_DAMPING_FLOOR, DEFAULT_DAMPING_GAIN, check_damping, damped_solve, workspace
from .stack import ConstraintStack

_clip = np._core.umath.clip if hasattr(np, "_core") and hasattr(np._core.umath, "clip") else np.clip
_add, _multiply, _subtract, _matmul = np.add, np.multiply, np.subtract, np.matmul
_isfinite = math.isfinite

#: what a refused measurement does: raise MeasurementError, or hold the last good posture
FAULT_POLICIES = ("raise", "hold")


class _SetWriters:
    """How one active set's blocks are written: a handle of the compiled ones, the rest in
    Python; ``fused``: the set's solve workspace when the core runs the whole rest of the
    tick (every block compiled: ``core.run``), else None."""

    __slots__ = ("native", "python", "entry", "fused")

    def __init__(self, native, python, entry, fused):
        self.native = native      # handle of core.block_set, or None
        self.python = python      # [(block, J view, v view)]
        self.entry = entry        # the stack's ActiveSet
        self.fused = fused        # viip.wbc.solve.Workspace with a compiled solve, or None


class Controller:
    """Whole-body controller driven by a motion scheme.

    Where the scheme's next step is compiled (its ``compiled_tick``, the jump's contact
    phases) and the last tick's set ran in the core, an ordinary tick is one core call
    (``Core.tick``: the update, the step, the blocks, the solve, the end); ``one_call =
    False`` keeps the separate calls. The results are the same to the bit.

    Parameters
    ----------
    robot : Robot
    scheme : a motion scheme (``viip.schemes``): ``phase_names``, ``reset(state, plan, dt)``,
        ``step(state) -> TickPlan``; optionally ``compiled_tick``, the core whose ``jump`` is
        its next ordinary step (``viip.schemes.base.Scheme``)
    dt : float
        Control period, s (default 1 ms).
    gains : Gains
        The joint PD gains the plan starts with (default :class:`Gains`).
    core : bool or None
        The compiled core (True), the Python path (False), or the core if available.
    blocks : list of Block, optional
        The block table (default :func:`viip.wbc.blocks.default_blocks`).
    fault_policy : "raise" or "hold"
        A refused measurement (or a non-finite solve) raises (MeasurementError,
        CommandError), or the controller holds the last good posture: theta_ref held,
        theta_dot_ref = 0 (the servo's kd damps), the last good tau_ff, the gains as they
        were; ``fault`` and ``Command.info["fault"]`` say why. Latched until ``reset``.
    rules : MeasurementRules
        The bounds a measurement must keep (default ``viip.guard.RULES``).
    watchdog : float, optional
        A sample more than this many seconds after the last good one is stale (default
        ``rules.watchdog_periods`` control periods).
    estimator : viip.estimation.StateEstimator, optional
        The base state from the robot's sensors (IMU, encoders, F/T): every measurement
        passes through it first and its base fields are not read. While it calibrates at
        the start the controller holds the posture it was reset in (``calibrating``); the
        scheme starts when the calibration ends. Without one, the measurement's base fields
        are the base state (the simulator's truth or an external estimator).
    """

    #: an ordinary tick in one core call where the scheme's step is compiled (Core.tick)
    one_call = True

    def __init__(self, robot: Robot, scheme, dt: float = 0.001, gains: Gains | None = None,
                 core: bool | None = None, blocks=None, fault_policy: str = "raise",
                 rules: MeasurementRules = RULES, watchdog: float | None = None, estimator=None):
        if not (math.isfinite(dt) and dt > 0):
            raise ParameterError(f"control period dt: got {dt}; must be finite and > 0 s")
        if fault_policy not in FAULT_POLICIES:
            raise ParameterError(f"fault_policy: got {fault_policy!r}; must be one of {', '.join(FAULT_POLICIES)}")
        if watchdog is not None and not (math.isfinite(watchdog) and watchdog > 0):
            raise ParameterError(f"watchdog: got {watchdog} s; must be finite and > 0")
        self.robot = robot
        self.dt = float(dt)
        self.gains = gains or Gains()
        self.scheme = scheme
        self.fault_policy = fault_policy
        #: why the controller holds (fault_policy "hold"), None while it does not; ``fault_time``
        #: is the time of the last good sample before it
        self.fault = None
        self.fault_time = math.nan
        n = self.n = robot.n_joints
        self.guard = MeasurementGuard(robot, self.dt, rules, watchdog)
        self.state = RobotState(robot, core=core, guard=self.guard)
        #: the compiled core (viip.core) when it serves this robot, else None (Python path)
        self.core = self.state.core
        # the command (preallocated)
        self.theta_ref = np.zeros(n)
        self.theta_dot_ref = np.zeros(n)
        self.tau_ff = np.zeros(n)
        self.kp = np.zeros(n)
        self.kd = np.zeros(n)
        self.command = Command(self.theta_ref, self.theta_dot_ref, self.tau_ff, self.kp, self.kd)
        self.blocks = list(blocks) if blocks is not None else default_blocks(robot, self.theta_ref)
        self.stack = ConstraintStack(n, {b.name: b.rows for b in self.blocks}, joint_weights=np.ones(n))
        for b in self.blocks:
            b.init_rows(self.stack.J(b.name))
            if b.weight != 1.0:
                self.stack.set_task_weight(b.name, float(b.weight))
        self.plan = TickPlan(self.blocks, self.gains)
        self.damping_floor = DEFAULT_DAMPING_FLOOR
        self.damping_gain = DEFAULT_DAMPING_GAIN
        self.tick_count = 0
        self.estimator = estimator
        self._scheme_started = False
        self._calib_tau = None     # the calibration hold's feed-forward
        #: the last solve (viip.wbc.solve.Workspace: damping, residuals), None before the first
        self.solution = None
        self._w6 = np.zeros(6)     # one sole's wrench, then both soles' (feed-forward)
        self._w12 = np.zeros(12)
        self._jtw = np.zeros(n)    # J^T w
        self._dtheta = np.zeros(n)
        self._lo = np.array(robot.lower, dtype=float)
        self._hi = np.array(robot.upper, dtype=float)
        self._vlim = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit, 1e3).astype(float)
        self._neg_vlim = -self._vlim
        lim = np.asarray(robot.torque_limit, dtype=float)
        self._tlim = np.where(np.isfinite(lim) & (lim > 0), lim, np.inf)  # a limit <= 0 means none
        self._neg_tlim = -self._tlim
        self._tau_hold = np.zeros(n)  # the last good tau_ff, which a hold keeps
        self._gains_applied = None
        self._weights_applied = -1
        self._writers: dict[tuple, _SetWriters] = {}
        self._last_active = None   # the plan's last active tuple and its writers
        self._last_writers = None
        self._twin_ids: dict[str, int] = {}
        self._armed = None         # the set whose next tick may be one core call (Core.tick)
        if self.core is not None:
            self._bind_core()

    def _bind_core(self):
        """Tell the compiled core the stack, the plan's buffers, the command and every block
        that has a compiled twin (its writer, rows and target buffers)."""
        from .. import core as core_mod
        core, S, plan = self.core, self.stack, self.plan
        core.bind_stack(S.rows_array)
        core.bind_plan({"support": plan.support, "ff_soles": plan.ff_soles, "force_ref": plan.force_ref,
                        "zmp_ref": plan.zmp_ref})
        core.bind_command({"theta_ref": self.theta_ref, "theta_dot_ref": self.theta_dot_ref, "tau_ff": self.tau_ff,
                           "lower": self._lo, "upper": self._hi, "vlim": self._vlim,
                           "tau_limit": self._tlim, "tau_hold": self._tau_hold})
        for b in self.blocks:
            if b.twin is not None and b.twin in core_mod.WRITERS:
                self._twin_ids[b.name] = core.bind_block(b.twin, S.first_row(b.name), b.rows,
                                                         b.twin_buffers(plan.targets[b.name], plan))

    # -- set-up ----------------------------------------------------------------------------
    def reset(self, m: Measurement):
        """Start from the measured state: theta_ref = measured joints (inside the limits);
        the scheme resets; a held fault is cleared. A refused ``m`` raises MeasurementError
        whatever the fault policy. With an estimator: the estimator starts its calibration,
        the scheme starts after it."""
        self.guard.restart()
        if self.estimator is not None:
            m = self.estimator.reset(m)
        st = self.state.update(m, True)
        _clip(np.asarray(m.q_joints, dtype=float), self._lo, self._hi, out=self.theta_ref)
        self.theta_dot_ref[:] = 0.0
        self.tau_ff[:] = 0.0
        self._tau_hold[:] = 0.0
        self.fault = None
        self.fault_time = math.nan
        self.command.info.pop("fault", None)
        self.tick_count = 0
        self._calib_tau = None
        self._armed = None
        self._start_scheme(st)
        self._scheme_started = not self.calibrating

    @property
    def calibrating(self) -> bool:
        """True while the estimator calibrates: the controller holds the robot still."""
        return self.estimator is not None and self.estimator.calibrating

    def _start_scheme(self, st: RobotState):
        self.theta_dot_ref[:] = 0.0
        self.plan.gains = self.gains
        self.scheme.reset(st, self.plan, self.dt)
        self._apply_settings(self.plan)

    def _apply_settings(self, plan: TickPlan):
        """Gains and weights, when the plan changed them."""
        if plan.gains is not self._gains_applied:
            plan.gains.fill(self.robot, self.kp, self.kd)
            if not (np.all(self.kp >= 0) and np.all(self.kd >= 0) and np.all(np.isfinite(self.kp + self.kd))):
                raise ParameterError(f"gains: {plan.gains.as_dict()}; every gain must be finite and >= 0")
            self._gains_applied = plan.gains
        if plan.weights_version != self._weights_applied:
            for name, w in plan.weights.items():
                self.stack.set_task_weight(name, w)
            self._weights_applied = plan.weights_version

    def _set_writers(self, active: tuple) -> _SetWriters:
        w = self._writers.get(active)
        if w is None:
            S = self.stack
            entry = S.set_active(active)
            names = entry.names
            by_name = {b.name: b for b in self.blocks}
            native_ids = [self._twin_ids[nm] for nm in names if nm in self._twin_ids]
            python = [(by_name[nm], S.J(nm), S.v(nm)) for nm in names if nm not in self._twin_ids]
            handle = self.core.block_set(native_ids) if (self.core is not None and native_ids) else None
            fused = None
            if handle is not None and not python:  # all compiled: the core writes, solves and finishes
                fused = workspace(S, entry, core=True)
                if fused.native is not None:
                    self.core.attach_solver(handle, fused.native)
                else:
                    fused = None
            w = self._writers[active] = _SetWriters(handle, python, entry, fused)
        self._last_active, self._last_writers = active, w
        return w

    # -- the tick --------------------------------------------------------------------------
    def tick(self, m: Measurement) -> Command:
        """Measurement in, joint command out (docs/controller-interface.md)."""
        if self.fault is not None:  # latched: hold until reset
            self.tick_count += 1
            return self.command
        try:  # free unless it raises; one frame: the tick's cost is in its calls
            if self.estimator is not None:
                m = self.estimator(m)
            st = None
            w = self._armed  # the last tick's compiled set, while the scheme's next step is compiled too
            if w is not None and getattr(self.scheme, "compiled_tick", None) is self.core:
                plan, S, e = self.plan, self.stack, w.entry
                df, dg = self.damping_floor, self.damping_gain
                if plan.active is self._last_active and S.active_set is e and plan.gains is self._gains_applied \
                        and plan.weights_version == self._weights_applied and e.weights_version == S.weights_version \
                        and df >= 0.0 and dg >= 0.0 and _isfinite(df + dg):
                    # as below, in one call: the update, the scheme's step (Core.jump), the blocks, the solve
                    try:
                        st = self.state
                        lam = self.core.tick(m, st, plan, st.floor_z, w.native, df, dg, e.unit_scale, self.dt)
                    except REFUSED as exc:
                        st.refused(m, exc)
                    if lam != -10.0:
                        return self._ran(w, lam, df, dg)
                    # st updated; the scheme declined its compiled step: its Python goes on from here
            self._armed = None
            if st is None:
                st = self.state.update(m, True)
            if not self._scheme_started:
                if self.estimator.calibrating:
                    return self._calibration_hold(st)
                self._start_scheme(st)   # the calibration ended: the scheme starts from here
                self._scheme_started = True
            plan = self.scheme.step(st)
            if plan.gains is not self._gains_applied or plan.weights_version != self._weights_applied:
                self._apply_settings(plan)
            active = plan.active
            self.stack.set_active(active)
            w = self._last_writers if active is self._last_active else self._set_writers(active)
            if w.fused is not None:  # the same steps as below, compiled, in one call
                return self._run_fused(w)
            if w.native is not None:
                self.core.write_blocks(w.native)
            for block, J, v in w.python:
                block.write(st, plan, J, v)
            self.solution = damped_solve(self.stack, self.theta_dot_ref, damping_floor=self.damping_floor,
                                         damping_gain=self.damping_gain, core=self.core is not None)
            if self.core is not None:  # the same steps as below, compiled
                if not self.core.finish(self.dt):
                    raise CommandError(self._bad_command())
                self.tick_count += 1
                return self.command
            qd, tau = self.theta_dot_ref, self.tau_ff
            _clip(qd, self._neg_vlim, self._vlim, out=qd)
            self._feedforward(st, plan)
            _clip(tau, self._neg_tlim, self._tlim, out=tau)
            if not (_isfinite(sum(qd.tolist())) and _isfinite(sum(tau.tolist()))):  # clipped: no overflow
                raise CommandError(self._bad_command())
            theta = self.theta_ref
            _add(theta, _multiply(qd, self.dt, out=self._dtheta), out=theta)
            _clip(theta, self._lo, self._hi, out=theta)
            self._tau_hold[:] = tau
            self.tick_count += 1
            return self.command
        except (MeasurementError, FloatingPointError) as exc:
            if self.fault_policy == "raise":
                raise
            return self._hold(exc)

    def _run_fused(self, w: _SetWriters) -> Command:
        """The blocks, the damped solve and the end of the tick in the core (``core.run``);
        where the compiled solve stops (a non-finite row, damping off, a refused
        factorization) the Python path goes on from the written blocks."""
        e, S = w.entry, self.stack
        if e.weights_version != S.weights_version:
            e.refresh_scale(S)
        df, dg = self.damping_floor, self.damping_gain
        if not (df >= 0.0 and dg >= 0.0 and _isfinite(df + dg)):
            check_damping("damping_floor", df)
            check_damping("damping_gain", dg)
        return self._ran(w, self.core.run(w.native, df, dg, e.unit_scale, self.dt), df, dg)

    def _ran(self, w: _SetWriters, lam: float, df: float, dg: float) -> Command:
        """The end of the tick after ``core.run`` (or ``core.tick``) returned ``lam`` on the
        set ``w``; a tick solved in the core arms the next one's single call."""
        ws = self.solution = w.fused
        if lam >= 0.0:
            ws.solved(lam, self.theta_dot_ref)
            self.tick_count += 1
            self._armed = w if self.one_call else None
            return self.command
        S = self.stack
        if lam == -3.0:  # solved, but the command is not finite
            ws.solved(ws.native.damping, self.theta_dot_ref)
            raise CommandError(self._bad_command())
        self.solution = damped_solve(S, self.theta_dot_ref, damping_floor=df, damping_gain=dg, core=True)
        if not self.core.finish(self.dt):
            raise CommandError(self._bad_command())
        self.tick_count += 1
        return self.command

    def _calibration_hold(self, st: RobotState) -> Command:
        """Still during the calibration: the joints held where reset found them and a
        constant feed-forward, the robot's weight shared by the sole centres at the first
        hold tick. Constant, so that the hold does not feed the sensors' noise (the tilt
        from a moving accelerometer average) back into the robot it is calibrating on."""
        if self._calib_tau is None:
            self.plan.set_feedforward((0.0, 0.0, self.robot.mass * self.robot.gravity), (math.nan, math.nan),
                                      ("left", "right"))
            self.theta_dot_ref[:] = 0.0
            if self.core is not None:
                if not self.core.finish(self.dt):
                    raise CommandError(self._bad_command())
            else:
                self._feedforward(st, self.plan)
                _clip(self.tau_ff, self._neg_tlim, self._tlim, out=self.tau_ff)
            self._calib_tau = self.tau_ff.copy()
        self.tau_ff[:] = self._calib_tau
        self._tau_hold[:] = self._calib_tau
        self.tick_count += 1
        return self.command

    def _hold(self, exc) -> Command:
        """The damped hold of the last good posture (theta_ref is the last good one: a
        refused tick never moves it)."""
        self.fault = " ".join(str(exc).split())
        self.fault_time = self.state.t
        self.theta_dot_ref.fill(0.0)
        self.tau_ff[:] = self._tau_hold
        self.command.info["fault"] = self.fault
        self.tick_count += 1
        return self.command

    def _bad_command(self) -> str:
        for name, a in (("theta_dot_ref", self.theta_dot_ref), ("tau_ff", self.tau_ff)):
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                k = int(bad[0])
                return (f"command {name}[{k}] ({self.robot.joint_names[k]}): got {a[k]} at t = {self.state.t:.4f} s "
                        "from a good measurement; the solve diverged")
        return f"command: not finite at t = {self.state.t:.4f} s"

    @property
    def residual_array(self) -> np.ndarray:
        """(n_blocks,) ‖J_i θ̇ − v_i‖ of the last solve in block order, NaN where inactive."""
        if self.solution is None:
            return np.full(len(self.stack.block_names), np.nan)
        return self.solution.residual_array()

    def _feedforward(self, st: RobotState, plan: TickPlan):
        """tau_ff = g(q) - sum_i J_i^T F_i: the plan's ground force at its ZMP, split between
        the soles it names. The soles' wrenches (force, moment about the sole centre; world
        axes) are written into one 12-vector, so both feet cost one product with ``Jj_feet``."""
        tau = self.tau_ff
        left, right = plan.ff_soles.tolist()
        if not (left or right):  # in the air every body falls alike: no joint torque holds gravity
            tau.fill(0.0)
            return
        fx, fy, fz = plan.force_ref.tolist()
        zx, zy = plan.zmp_ref.tolist()
        has_zmp = math.isfinite(zx)
        w = self._w12
        if left != right:
            side = "left" if left else "right"
            px, py, _ = st.foot_pos[side].tolist()
            cx, cy = (zx - px, zy - py) if has_zmp else (0.0, 0.0)
            w6 = self._w6
            w6[:] = _wrench_at(fx, fy, fz, cx, cy)
            _matmul(w6, st.Jj_foot[side], out=self._jtw)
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
        w[:6] = _wrench_at(fx * sl, fy * sl, fz * sl, cx, cy)
        w[6:] = _wrench_at(fx * sr, fy * sr, fz * sr, cx, cy)
        _matmul(w, st.Jj_feet, out=self._jtw)
        _subtract(st.gravity_torque, self._jtw, out=tau)


def _wrench_at(fx, fy, fz, ox, oy):
    """Wrench (force, moment about the sole centre) of force f applied at sole centre +
    (ox, oy, 0), as a 6-tuple of floats."""
    return (fx, fy, fz, oy * fz, -ox * fz, ox * fy - oy * fx)
