"""MuJoCo harness: physics, what the robot's sensors would read, and the simulator's truth.

The controller never sees this module: it gets a ``Measurement`` (``measure``) and returns a
``Command`` (``apply``). The truth (``truth``) is for logging and scoring only.

The joint servo is realized inside MuJoCo's actuators, so its damping is implicit in the
``implicitfast`` integrator: each actuator is an affine ``general`` actuator with
gain 1 and bias [0, -kp, -kd], driven with ctrl = kp theta_ref + kd theta_dot_ref + tau_ff, i.e.

    tau = kp (theta_ref - theta) + kd (theta_dot_ref - theta_dot) + tau_ff,

clipped to the actuator force range (the joint torque limit).

The per-tick work -- ``measure``, ``apply``, ``step`` and the closed loop's log row with the
truth (``twin.record_step``, viip.sim.runner) -- has a compiled twin on MuJoCo's C API
(``viip.sim._harness``, src/viip/sim/_harness.cpp) that computes the same numbers, to the
bit, from the indices built here; the Python methods below are the reference
(tests/test_harness_compiled.py holds the two equal). ``MujocoSim(compiled=False)``, or
``VIIP_NO_CORE=1`` in the environment, takes the Python path.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from .. import core as _core
from ..errors import ParameterError, SimError
from ..interface import Command, Measurement
from ..model.conventions import StateConverter
from ..model.robot import SIDES, Robot
from .physics import physics_setting

#: MuJoCo's force/torque sensor reports the force the parent exerts on the child (the leg on
#: the foot); the Measurement convention is the reverse (ground reaction seen at the sensor),
#: so the sign is flipped. Checked by tests/test_harness.py (standing: sum f_z = m g).
_FT_SIGN = -1.0

try:
    from . import _harness
    _IMPORT_ERROR = ""
except ImportError as exc:  # not built (no compiler, no MuJoCo headers)
    _harness = None
    _IMPORT_ERROR = str(exc)

#: the compiled twin is built for the libmujoco that runs (the header it was compiled
#: against is the library's version), and not switched off (VIIP_NO_CORE)
COMPILED = (_harness is not None and not _core.DISABLED
            and _harness.header_version() == _harness.library_version() == mujoco.mj_version())


def compiled_status() -> str:
    """One line for reports: which path the harness's per-tick work takes and why."""
    if COMPILED:
        return "compiled (viip.sim._harness, MuJoCo's C API)"
    if _harness is None:
        return f"Python (viip.sim._harness not built: {_IMPORT_ERROR})"
    if _core.DISABLED:
        return "Python (VIIP_NO_CORE is set)"
    return (f"Python (viip.sim._harness was built against MuJoCo {_harness.header_version()}, "
            f"this is {mujoco.mj_version()})")


def _as_slice(ids: np.ndarray):
    """``ids`` as an equivalent slice when they are evenly spaced and increasing (indexing
    with it gives a view, which a tick can read or write without a gather), else ``ids``."""
    ids = np.asarray(ids, dtype=int)
    if len(ids) == 0:
        return ids
    step = int(ids[1] - ids[0]) if len(ids) > 1 else 1
    if step > 0 and np.array_equal(ids, np.arange(ids[0], ids[-1] + 1, step)):
        return slice(int(ids[0]), int(ids[-1]) + 1, step)
    return ids


class MujocoSim:
    """A robot (``Robot`` built from an MJCF) in MuJoCo with a movable floor.

    Parameters
    ----------
    robot : Robot (from an MJCF file that also holds a ``floor`` mocap body)
    physics_dt : float, optional — MuJoCo timestep (default: the preset's, else the model's,
        0.5 ms for hoap1)
    physics : str — a preset of ``viip.sim.physics.PHYSICS`` ("model": the scene's options;
        "fast": 1 ms, CG, tolerance 1e-6); ``physics_dt`` overrides its timestep
    imu : bool — ``measure`` gives the trunk IMU, averaged over the period's substeps
    compiled : bool or None — the compiled twin of the per-tick work (True: required),
        the Python reference (False), or the twin where it is built (None, the default)

    ``twin`` is the compiled twin (``viip.sim._harness.Harness``) or None. ``push_force``
    and the IMU arrays are written in place (the twin reads the same arrays).
    """

    def __init__(self, robot: Robot, physics_dt: float | None = None, imu: bool = False,
                 compiled: bool | None = None, physics: str = "model"):
        if robot.scene is None:
            raise SimError(f"robot '{robot.name}': the MuJoCo harness needs the robot's scene; load it with "
                           "viip.load_robot")
        self.robot = robot
        self.model = copy.copy(robot.scene.model)  # its own (the harness writes gains and the timestep)
        physics_setting(physics).apply(self.model.opt)
        if physics_dt is not None:
            if not (np.isfinite(physics_dt) and 0 < physics_dt <= 0.001):
                raise ParameterError(f"physics timestep: got {physics_dt} s; must be in (0, 0.001] s")
            self.model.opt.timestep = physics_dt
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.conv = StateConverter(m, robot.model)
        name2id = lambda kind, name: mujoco.mj_name2id(m, kind, name)  # noqa: E731
        # actuators in the controller's joint order
        act = []
        for j in robot.joint_names:
            jid = name2id(mujoco.mjtObj.mjOBJ_JOINT, j)
            ids = [a for a in range(m.nu) if m.actuator_trnid[a, 0] == jid]
            if not ids:
                raise SimError(f"joint '{j}' has no actuator in the scene of '{robot.source}'")
            act.append(ids[0])
        self.act = np.array(act, dtype=int)
        m.actuator_gainprm[self.act, 0] = 1.0
        m.actuator_biasprm[self.act, :3] = 0.0
        self.tau_limit = m.actuator_forcerange[self.act, 1].copy()
        # bodies, geoms, sensors
        self.base_body = m.jnt_bodyid[0]
        self.floor_body = name2id(mujoco.mjtObj.mjOBJ_BODY, "floor")
        if self.floor_body < 0 or m.body_mocapid[self.floor_body] < 0:
            raise SimError(f"the scene of '{robot.source}' needs a mocap body named 'floor' carrying the floor geom")
        self.floor_mocap = m.body_mocapid[self.floor_body]
        self.floor_geoms = set(np.flatnonzero(m.geom_bodyid == self.floor_body).tolist())
        self.sole_geom = {}
        self.ft_adr = {}
        for side in SIDES:
            prefix = side[0]
            gid = name2id(mujoco.mjtObj.mjOBJ_GEOM, f"{prefix}_sole")
            if gid < 0:
                raise SimError(f"the scene of '{robot.source}': no sole geom named '{prefix}_sole'")
            self.sole_geom[side] = gid
            fs = name2id(mujoco.mjtObj.mjOBJ_SENSOR, f"{prefix}_ankle_force")
            ts = name2id(mujoco.mjtObj.mjOBJ_SENSOR, f"{prefix}_ankle_torque")
            if fs < 0 or ts < 0:
                raise SimError(f"the scene of '{robot.source}': ankle sensors '{prefix}_ankle_force/torque' missing")
            self.ft_adr[side] = (m.sensor_adr[fs], m.sensor_adr[ts])
        self._sole_gids = {self.sole_geom[s]: k for k, s in enumerate(SIDES)}
        self.sole_site = [name2id(mujoco.mjtObj.mjOBJ_SITE, robot.foot_frames[s]) for s in SIDES]
        self.push_force = np.zeros(3)
        #: with ``imu``, ``measure`` gives the trunk IMU too (``step`` then averages it over the
        #: physics substeps of the period, as a sensor sampled at the control rate would)
        self.imu = bool(imu)
        self._imu_gyro = np.zeros(3)
        self._imu_acc = np.zeros(3)
        self._build_tick_views()
        if self.imu:
            self._imu_rest()
        if compiled and not COMPILED:
            raise SimError(f"compiled=True: the compiled harness is not available ({compiled_status()})")
        self.twin = self._make_twin() if (COMPILED if compiled is None else compiled) else None

    def _make_twin(self):
        """The compiled twin, told every index and constant the Python methods use."""
        c = self.conv
        spec = {"n": self.robot.n_joints, "meas_q_idx": self._meas_q_idx, "meas_v_idx": self._meas_v_idx,
                "ft_idx": self._ft_idx.ravel(), "act": self.act, "q_pin_idx": self._q_pin_idx,
                "sole_site": self.sole_site, "sole_geom": [self.sole_geom[s] for s in SIDES],
                "floor_geoms": sorted(self.floor_geoms), "base_body": int(self.base_body),
                "floor_mocap": int(self.floor_mocap), "ft_sign": _FT_SIGN, "tau_clip": self._tau_clip,
                "push_force": self.push_force, "imu": self.imu, "imu_gyro": self._imu_gyro,
                "imu_acc": self._imu_acc}
        assert c.nq_pin == len(self._q_pin_idx)
        return _harness.Harness(self.model, self.data, spec, Measurement)

    def _build_tick_views(self):
        """Index arrays, scratch and views into MjData / MjModel read or written every tick.

        MjData's arrays are fixed buffers (the efc and contact arrays aside), so the views stay
        valid for the life of ``data``; building them once keeps the tick free of set-up work
        and of the attribute lookups that create a new numpy view each time."""
        d, c = self.data, self.conv
        n = self.robot.n_joints
        # measure(): one gather per source array (base position, quaternion xyzw, joints)
        self._meas_q_idx = np.concatenate([[0, 1, 2, 4, 5, 6, 3], c.mj_q_idx])
        self._meas_v_idx = np.concatenate([np.arange(6), c.mj_v_idx])
        self._ft_idx = np.array([np.r_[fa:fa + 3, ta:ta + 3] for fa, ta in (self.ft_adr[s] for s in SIDES)])  # (2, 6)
        # truth(): the pinocchio configuration as one gather, the copies of StateConverter.q_mj_to_pin
        # (a free flyer and 1-DOF joints, which StateConverter enforces, fill every entry)
        self._q_pin_idx = np.empty(c.nq_pin, dtype=int)
        self._q_pin_idx[:7] = (0, 1, 2, 4, 5, 6, 3)
        self._q_pin_idx[c.pin_q_idx] = c.mj_q_idx
        self._act_sl = _as_slice(self.act)
        self._kp_set = None  # the gains last written into actuator_biasprm (lists: a cheap compare)
        self._kd_set = None
        self._tmp_buf = np.zeros(n)
        self._ctrl = d.ctrl[self._act_sl]  # a view when the actuators are evenly spaced, else a copy
        self._ctrl_is_view = isinstance(self._act_sl, slice)
        self._tau_clip = self.tau_limit - 1e-9
        self._abs_buf = np.zeros(n)
        self._clip_buf = np.zeros(n, dtype=bool)
        self._cf = np.zeros(6)  # one contact's force, mj_contactForce's output
        self._qpos, self._qvel, self._sensordata = d.qpos, d.qvel, d.sensordata
        self._site_xmat = [d.site_xmat[sid] for sid in self.sole_site]
        sites = _as_slice(np.array(self.sole_site))
        self._sole_xpos = d.site_xpos[sites] if isinstance(sites, slice) else None
        self._subtree_com = d.subtree_com[self.base_body]
        self._subtree_linvel = d.subtree_linvel[self.base_body]
        self._subtree_angmom = d.subtree_angmom[self.base_body]
        self._base_xmat = d.xmat[self.base_body]
        self._floor_pos = d.mocap_pos[self.floor_mocap]
        self._actuator_force = d.actuator_force[self._act_sl] if isinstance(self._act_sl, slice) else None
        self._xfrc_force = d.xfrc_applied[self.base_body, :3]

    @property
    def time(self) -> float:
        return float(self.data.time)

    # -- state ---------------------------------------------------------------------------------
    def set_state(self, q: np.ndarray, v: np.ndarray | None = None, floor_z: float = 0.0):
        """Place the robot at pinocchio configuration q (velocity v) and the floor at floor_z."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        self.conv.q_pin_to_mj(q, d.qpos)
        if v is not None:
            self.conv.v_pin_to_mj(q, v, d.qvel)
        self.set_floor(floor_z)
        mujoco.mj_forward(self.model, d)
        if self.imu:
            self._imu_rest()

    def set_floor(self, z: float):
        self.data.mocap_pos[self.floor_mocap, 2] = z

    @property
    def floor_z(self) -> float:
        return float(self.data.mocap_pos[self.floor_mocap, 2])

    # -- sensing -------------------------------------------------------------------------------
    def measure(self) -> Measurement:
        """What the robot's sensors read now (the base from the simulator's truth; see
        ``viip.sim.sensing.NoisyTruth`` for noise and delay).

        Every array of the Measurement is its own (an estimator may keep old ones): the base
        and joint entries are views of one fresh gather per MuJoCo array (qpos, qvel,
        sensordata), three numpy calls instead of one per field. The compiled twin fills
        the same numbers into arrays of their own."""
        if self.twin is not None:
            return self.twin.measure()
        q = self._qpos[self._meas_q_idx]   # base xyz, quaternion xyzw, joints
        v = self._qvel[self._meas_v_idx]   # base linear (world), angular (base frame), joints
        w = np.multiply(self._sensordata[self._ft_idx], _FT_SIGN)  # [left, right] x (force, moment)
        return Measurement(
            t=self.data.time,
            q_joints=q[7:],
            v_joints=v[6:],
            base_pos=q[0:3],
            base_quat=q[3:7],
            base_linvel=v[0:3],   # MuJoCo free joint: world frame
            base_angvel=v[3:6],   # MuJoCo free joint: base frame
            ankle_wrench=w,
            imu_gyro=self._imu_gyro.copy() if self.imu else None,
            imu_acc=self._imu_acc.copy() if self.imu else None,
        )

    def measure_call(self):
        """A callable of no argument that is ``self.measure``: on the compiled harness its own
        ``measure``, with no Python frame around it, where ``measure`` is MujocoSim's own (not
        overridden by a subclass or patched)."""
        if self.twin is not None and type(self).measure is _OWN_MEASURE:
            return self.twin.measure
        return self.measure

    # -- actuation -----------------------------------------------------------------------------
    def apply(self, cmd: Command):
        """Write the command into the actuators: gains into actuator_biasprm when they change
        (compared as lists, which is what ``np.array_equal`` decides at a tenth of its cost),
        ctrl = kp theta_ref + kd theta_dot_ref + tau_ff straight into MjData's ctrl."""
        if self.twin is not None:
            self.twin.apply(cmd)
            return
        kp, kd = cmd.kp, cmd.kd
        kp_list, kd_list = kp.tolist(), kd.tolist()
        if kp_list != self._kp_set or kd_list != self._kd_set:
            bias, a = self.model.actuator_biasprm, self._act_sl
            bias[a, 1] = -kp
            bias[a, 2] = -kd
            self._kp_set, self._kd_set = kp_list, kd_list
        u, tmp = self._ctrl, self._tmp_buf
        np.multiply(kp, cmd.theta_ref, out=u)
        u += np.multiply(kd, cmd.theta_dot_ref, out=tmp)
        u += cmd.tau_ff
        if not self._ctrl_is_view:
            self.data.ctrl[self._act_sl] = u

    def substeps(self, duration: float) -> int:
        """The physics steps of ``duration`` (at least one)."""
        return max(1, int(round(duration / self.model.opt.timestep)))

    def step(self, duration: float):
        """Advance the physics by ``duration`` (a whole number of timesteps)."""
        n = self.substeps(duration)
        if self.twin is not None:
            self.twin.step(n)
            return
        self._xfrc_force[:] = self.push_force
        if not self.imu:
            mujoco.mj_step(self.model, self.data, nstep=n)
            return
        # the IMU sample: the mean over the substeps of the true angular velocity and specific
        # force R^T (dv/h - g) of the base, from the velocity change MuJoCo integrates (its
        # accelerometer sensor reports the explicit acceleration, which implicitfast's damping
        # correction makes differ by ~0.3 m/s^2 at the lift-off: docs/estimation.md)
        m, d = self.model, self.data
        h, qvel, xmat, g = m.opt.timestep, d.qvel, self._base_xmat, m.opt.gravity
        gyro, acc = self._imu_gyro, self._imu_acc
        gyro[:] = 0.0
        acc[:] = 0.0
        v0 = np.empty(3)
        for _ in range(n):
            v0[:] = qvel[0:3]
            R = xmat.reshape(3, 3).copy()
            mujoco.mj_step(m, d)
            acc += R.T @ ((qvel[0:3] - v0) / h - g)
            gyro += qvel[3:6]
        gyro /= n
        acc /= n

    def _imu_rest(self):
        """The IMU sample at rest at the current state: no rotation, specific force -R^T g."""
        self._imu_gyro[:] = self.data.qvel[3:6]
        self._imu_acc[:] = -self._base_xmat.reshape(3, 3).T @ self.model.opt.gravity

    # -- truth ----------------------------------------------------------------------------------
    def truth(self, out: dict, row=...):
        """Write the simulator's truth into ``out[name][row]`` for each truth field.

        ``out`` maps field names to arrays: preallocated per-field arrays (the default
        ``row=...`` fills them whole) or the buffers of a ``RunLog`` with ``row`` the tick's
        row, so a closed loop writes the truth straight into its log. ``zmp_true`` and ``q``
        (the pinocchio configuration) are written when ``out`` has them.
        Returns the id of a geom other than the soles that presses on the floor, else -1."""
        mujoco.mj_subtreeVel(self.model, self.data)
        out["com"][row] = self._subtree_com
        out["com_vel"][row] = self._subtree_linvel
        out["ang_mom"][row] = self._subtree_angmom
        grf, cop, pressed, bad, sole_fz = self._floor_contacts()
        out["grf"][row] = grf
        out["contact"][row] = pressed
        if "sole_fz" in out:
            out["sole_fz"][row] = sole_fz
        if "zmp_true" in out:
            out["zmp_true"][row] = cop
        out["sole_pos"][row] = self._sole_xpos if self._sole_xpos is not None else self.data.site_xpos[self.sole_site]
        out["sole_yaw"][row] = self._sole_yaw()
        zb = float(self._base_xmat[8])  # the base z axis' world z component
        out["torso_tilt"][row] = math.acos(min(max(zb, -1.0), 1.0))
        out["floor_z"][row] = self._floor_pos[2]
        tau = self._actuator_force if self._actuator_force is not None else self.data.actuator_force[self.act]
        out["tau"][row] = tau
        out["tau_clipped"][row] = self._n_clipped(tau)
        if "q" in out:
            out["q"][row] = self._qpos[self._q_pin_idx]
        if "base_vel" in out:
            out["base_vel"][row] = self.data.qvel[0:3]  # free joint: world frame
        return bad

    def _floor_contacts(self):
        """The floor contacts: (grf, cop, pressed, bad, sole_fz).

        grf: total force of the floor on the robot (world); cop: its centre of pressure over
        the contacts pushing up (NaN without one); pressed: [left, right] sole with a positive
        normal force; bad: the id of another geom with a positive normal force, else -1;
        sole_fz: [left, right] the floor's vertical force on each sole box (N).
        The contacts are read once as Python lists and summed as Python floats: a numpy call
        per contact field would cost more than the arithmetic on a few contacts (8 standing)."""
        d = self.data
        ncon = d.ncon
        if not ncon:
            return (0.0, 0.0, 0.0), math.nan, (False, False), -1, (0.0, 0.0)
        m, con, cf, floor, soles = self.model, d.contact, self._cf, self.floor_geoms, self._sole_gids
        contact_force = mujoco.mj_contactForce
        pressed = [False, False]
        sole_fz = [0.0, 0.0]
        bad = -1
        gx = gy = gz = cop_x = cop_y = fz_sum = 0.0
        for i, g1, g2, r, p in zip(range(ncon), con.geom1.tolist(), con.geom2.tolist(),
                                   con.frame.tolist(), con.pos.tolist()):
            if g1 in floor:
                other, flip = g2, False
            elif g2 in floor:
                other, flip = g1, True
            else:
                continue
            contact_force(m, d, i, cf)
            c0, c1, c2, _, _, _ = cf.tolist()
            # contact frame rows: normal first; force of geom1 on geom2 in that frame
            r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
            fx = r0 * c0 + r3 * c1 + r6 * c2
            fy = r1 * c0 + r4 * c1 + r7 * c2
            fz = r2 * c0 + r5 * c1 + r8 * c2
            if flip:  # the floor is geom2: the force on the robot is the opposite
                fx, fy, fz = -fx, -fy, -fz
            gx += fx
            gy += fy
            gz += fz
            if fz > 0:
                fz_sum += fz
                cop_x += fz * p[0]
                cop_y += fz * p[1]
            k = soles.get(other)
            if k is not None:
                sole_fz[k] += fz
            if c0 > 0:
                if k is None:
                    bad = other
                else:
                    pressed[k] = True
        cop = (cop_x / fz_sum, cop_y / fz_sum) if fz_sum > 0 else math.nan
        return (gx, gy, gz), cop, pressed, bad, sole_fz

    def _sole_yaw(self):
        """[left, right] sole yaw from the sites' rotation matrices (row-major: R[1, 0], R[0, 0])."""
        R0, R1 = self._site_xmat
        return math.atan2(R0[3], R0[0]), math.atan2(R1[3], R1[0])

    def _n_clipped(self, tau: np.ndarray) -> int:
        """How many joints sit at their torque limit (within 1e-9), in preallocated scratch."""
        np.abs(tau, out=self._abs_buf)
        np.greater_equal(self._abs_buf, self._tau_clip, out=self._clip_buf)
        return np.count_nonzero(self._clip_buf)

    def bad_contact_name(self, gid: int) -> str:
        name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, gid)
        if name:
            return name
        body = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, self.model.geom_bodyid[gid])
        return f"a geom of body '{body}'"


_OWN_MEASURE = MujocoSim.measure  # MujocoSim.measure_call: whether a subclass or a patch replaced it
