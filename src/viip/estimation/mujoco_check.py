"""The estimator in open loop beside the controller, in MuJoCo (tests, docs).

The controller runs on the simulator's truth exactly as ``viip.experiments.run_stand`` /
``run_jump`` set it up (``MujocoSim``, ``Controller``, the schemes, the runner's tick order);
beside it the ``BaseEstimator`` reads a true IMU (MuJoCo ``gyro`` and ``accelerometer``
sensors at the ``imu`` site, added to a copy of the robot's MJCF text: the bundled file is not
touched), the joint encoders and the ankle F/T through a ``SensorSuite``, and is compared with
the truth. The IMU sample of a tick is the mean of the physics substeps of the period that
ends at it.

``imu_source="integrator"`` (default) takes the true specific force from the velocity change
MuJoCo integrates each substep, R^T (dv / h - g), and the true rate from the velocity it
integrates the orientation with (qvel after the substep): MuJoCo's ``accelerometer`` sensor
reports the explicit acceleration of ``mj_forward`` (qacc), while ``implicitfast`` advances
qvel with the implicit-damping-corrected one; through the stiff joint servos they differ by
0.3 m/s^2 on average during the lift-off (docs/estimation.md). ``imu_source="sensor"`` reads
the ``gyro`` / ``accelerometer`` sensors instead.

The jump is preceded by ``prefix`` s of standing (the ``StandScheme`` at the lift-off height)
for the estimator's start-up calibration: the default jump starts its stoop at t = 0.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from ..controller import Controller
from ..posture import standing_posture
from ..robot import BUNDLED, ROBOTS_DIR, Robot
from ..schemes.jump import JumpScheme
from ..schemes.stand import StandScheme
from ..sim.mujoco_sim import MujocoSim
from ..sim.sensors import SensorModel, SensorSuite, SensorTruth
from .estimator import BaseEstimator, EstimatorParams
from .lie import so3_log, yaw_of

IMU_SENSORS = '<sensor>\n    <gyro name="imu_gyro" site="imu"/>\n    <accelerometer name="imu_acc" site="imu"/>'


def robot_with_imu(name: str = "hoap1", folder=None) -> Robot:
    """The bundled robot from a copy of its MJCF with a gyro and an accelerometer at ``imu``."""
    rel, feet, sensors = BUNDLED[name]
    src = (ROBOTS_DIR / rel).read_text()
    if "<sensor>" not in src:
        raise ValueError(f"{rel}: no <sensor> block to extend")
    folder = Path(folder or tempfile.mkdtemp(prefix="viip-imu-"))
    path = folder / f"{name}_imu.xml"
    path.write_text(src.replace("<sensor>", IMU_SENSORS, 1))
    return Robot.from_mjcf(path, feet, sensor_frames=sensors, name=name)


@dataclass
class Trace:
    """Per-tick estimate and truth of one run (world frame unless said)."""

    t: np.ndarray
    phase: np.ndarray            # scheme phase index, -1 in the standing prefix
    phase_names: tuple
    contact_true: np.ndarray     # (N, 2) soles pressed (simulator)
    flags: np.ndarray
    calibrating: np.ndarray
    est: dict = field(default_factory=dict)    # base_pos, base_linvel, com_vel, base_rot, cov_diag
    true: dict = field(default_factory=dict)
    wall_per_tick: float = 0.0

    def errors(self) -> dict:
        e = {k: self.est[k] - self.true[k] for k in ("base_pos", "base_linvel", "com_vel")}
        e["rot"] = np.array([so3_log(a @ b.T) for a, b in zip(self.est["base_rot"], self.true["base_rot"])])
        e["yaw"] = np.array([_wrap(yaw_of(a) - yaw_of(b)) for a, b in zip(self.est["base_rot"], self.true["base_rot"])])
        return e


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def run(motion: str = "stand", seed: int = 0, model: SensorModel | None = None, *, duration=None, prefix=0.5,
        dt=0.001, params: EstimatorParams | None = None, robot: Robot | None = None, faults=(),
        imu_source: str = "integrator") -> Trace:
    """One closed loop of ``motion`` ("stand": run_stand's default 3 s at 0.22 m; "jump":
    ``prefix`` s standing, then run_jump's default jump) with the estimator beside it."""
    robot = robot or robot_with_imu()
    model = SensorModel.realistic() if model is None else model
    height = 0.22
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, height))
    ctrl = Controller(robot, StandScheme(height=height), dt=dt)
    if motion == "stand":
        total = 3.0 if duration is None else duration
        jump_at = None
    elif motion == "jump":
        jump = JumpScheme()
        total = prefix + (jump.stoop_time + 0.6 + 2 * (2 * jump.z_H / robot.gravity) ** 0.5 + 1.5
                          if duration is None else duration)
        jump_at = int(round(prefix / dt))
    else:
        raise ValueError(f"motion: got {motion!r}; must be 'stand' or 'jump'")
    m, d = sim.model, sim.data
    adr = {nm: m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, nm)] for nm in ("imu_gyro", "imu_acc")}
    ga, aa = adr["imu_gyro"], adr["imu_acc"]
    nsub = max(1, int(round(dt / m.opt.timestep)))
    suite = SensorSuite(model, robot, dt, seed)
    for f in faults:
        suite.add_fault(*f)
    imu_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "imu")
    if np.abs(m.site_pos[imu_site]).max() > 0 or abs(m.site_quat[imu_site][0] - 1) > 0:
        raise ValueError("the imu site must sit at the base origin, base-aligned (placement below)")
    import pinocchio as pin
    est = BaseEstimator(robot.model, robot.foot_frame_ids, pin.SE3.Identity(),
                        params or EstimatorParams.from_sensor_model(model))
    n_ticks = int(round(total / dt))
    T = Trace(t=np.zeros(n_ticks), phase=np.full(n_ticks, -1), phase_names=ctrl.scheme.phase_names,
              contact_true=np.zeros((n_ticks, 2), bool), flags=np.zeros(n_ticks, int),
              calibrating=np.zeros(n_ticks, bool))
    for dct in (T.est, T.true):
        for k, shp in (("base_pos", 3), ("base_linvel", 3), ("com_vel", 3), ("base_rot", (3, 3))):
            dct[k] = np.zeros((n_ticks,) + ((shp,) if isinstance(shp, int) else shp))
    T.est["cov_diag"] = np.zeros((n_ticks, 21))
    T.est["d2"] = np.zeros((n_ticks, 2))
    T.true["sole_pos"] = np.zeros((n_ticks, 2, 3))
    truth_out = {"com": np.zeros(3), "com_vel": np.zeros(3), "ang_mom": np.zeros(3), "grf": np.zeros(3),
                 "contact": np.zeros(2, bool), "sole_pos": np.zeros((2, 3)), "sole_yaw": np.zeros(2),
                 "torso_tilt": np.zeros(()), "floor_z": np.zeros(()), "tau": np.zeros(robot.n_joints),
                 "tau_clipped": np.zeros((), int)}
    tr = SensorTruth.zeros(robot.n_joints)
    gsum, asum = np.zeros(3), np.zeros(3)
    if imu_source not in ("integrator", "sensor"):
        raise ValueError(f"imu_source: got {imu_source!r}; must be 'integrator' or 'sensor'")
    from_sensor = imu_source == "sensor"
    mujoco.mj_forward(m, d)
    gsum[:] = d.sensordata[ga:ga + 3]
    asum[:] = d.sensordata[aa:aa + 3]
    h = m.opt.timestep
    qvel, xmat = d.qvel, d.xmat[sim.base_body]
    v0 = np.zeros(3)
    g_w = np.array(m.opt.gravity)
    import time
    wall = 0.0
    meas = sim.measure()
    ctrl.reset(meas)
    for k in range(n_ticks):
        if jump_at is not None and k == jump_at:
            ctrl.scheme = jump
            T.phase_names = jump.phase_names
            jump.reset(ctrl)  # the run_jump scheme, from the settled stand
        t = sim.time
        meas = sim.measure()
        cmd = ctrl.tick(meas)
        sim.apply(cmd)
        sim.truth(truth_out)
        # the sensors and the estimator
        tr.gyro[:] = gsum
        tr.acc[:] = asum
        tr.q[:] = meas.q_joints
        tr.v[:] = meas.v_joints
        tr.wrench[:] = meas.ankle_wrench
        r = suite.sample(tr)
        w0 = time.perf_counter()
        if k == 0:
            est.reset(r.q, r.acc, r.gyro, t, base_pos_guess=meas.base_pos, yaw=yaw_of(_R(meas.base_quat)))
            e = est.est
        else:
            e = est.update(t, r.q, r.v, r.gyro if r.imu_valid else None, r.acc if r.imu_valid else None,
                           (True, True), r.wrench[:, 2])
        wall += time.perf_counter() - w0
        T.t[k] = t
        T.phase[k] = ctrl.scheme.phase if (jump_at is not None and k >= jump_at) else -1
        T.contact_true[k] = truth_out["contact"]
        T.flags[k] = e.flags
        T.calibrating[k] = est.calibrating
        for nm, val in (("base_pos", e.base_pos), ("base_linvel", e.base_linvel), ("com_vel", e.com_vel),
                        ("base_rot", e.base_rot)):
            T.est[nm][k] = val
        T.est["cov_diag"][k] = e.cov_diag
        T.est["d2"][k] = est.d2
        T.true["sole_pos"][k] = truth_out["sole_pos"]
        T.true["base_pos"][k] = meas.base_pos
        T.true["base_linvel"][k] = meas.base_linvel
        T.true["com_vel"][k] = truth_out["com_vel"]
        T.true["base_rot"][k] = _R(meas.base_quat)
        # physics, substep by substep: the IMU sample of the next tick is their mean
        sim._xfrc_force[:] = sim.push_force
        gsum[:] = 0.0
        asum[:] = 0.0
        for _ in range(nsub):
            if from_sensor:
                mujoco.mj_step(m, d)
                gsum += d.sensordata[ga:ga + 3]
                asum += d.sensordata[aa:aa + 3]
            else:
                v0[:] = qvel[0:3]
                Rn = xmat.reshape(3, 3).copy()
                mujoco.mj_step(m, d)
                asum += Rn.T @ ((qvel[0:3] - v0) / h - g_w)
                gsum += qvel[3:6]
        gsum /= nsub
        asum /= nsub
    T.wall_per_tick = wall / n_ticks
    return T


def _R(qxyzw):
    x, y, z, w = (float(a) for a in qxyzw)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def phase_masks(T: Trace, touchdown_window: float = 0.05) -> dict:
    """Boolean masks over the ticks after the calibration: 'stand' (prefix or stand run and
    the final stand), 'stoop', 'liftoff', 'flight' (no sole pressed), 'landing' (the
    ``touchdown_window`` s after the first pressed tick after a flight), 'contact' (a sole
    pressed, the landing window excluded)."""
    run = ~T.calibrating
    dt = float(np.median(np.diff(T.t))) if len(T.t) > 1 else 1e-3
    airborne = ~T.contact_true.any(axis=1)
    landing = np.zeros_like(airborne)
    for i in np.flatnonzero(airborne[:-1] & ~airborne[1:]) + 1:
        landing[i:i + int(round(touchdown_window / dt))] = True
    landing &= ~airborne
    names = T.phase_names
    ph = T.phase
    out = {"flight": run & airborne, "landing": run & landing, "contact": run & ~airborne & ~landing}
    if "stoop" in names:
        out["stand"] = run & ((ph == -1) | (ph == names.index("stand"))) & ~landing & ~airborne
        out["stoop"] = run & (ph == names.index("stoop"))
        out["liftoff"] = run & (ph == names.index("liftoff")) & ~airborne
    else:
        out["stand"] = run & ~airborne
    return out


def summary(T: Trace) -> dict:
    """RMS errors per phase (m/s, m, rad), height and yaw drift over the run after the
    calibration, and the Python cost per estimator tick."""
    e = T.errors()
    masks = phase_masks(T)
    out = {}
    for nm, msk in masks.items():
        if not msk.any():
            continue
        out[nm] = {"n": int(msk.sum()),
                   "base_vel_rms": float(np.sqrt((e["base_linvel"][msk] ** 2).sum(1).mean())),
                   "base_vel_max": float(np.abs(e["base_linvel"][msk]).max()),
                   "com_vel_rms": float(np.sqrt((e["com_vel"][msk] ** 2).sum(1).mean())),
                   "height_rms": float(np.sqrt((e["base_pos"][msk, 2] ** 2).mean())),
                   "tilt_rms": float(np.sqrt((e["rot"][msk, :2] ** 2).sum(1).mean()))}
    run = np.flatnonzero(~T.calibrating)
    i0, i1 = run[0], run[-1]
    out["height_drift"] = float(e["base_pos"][i1, 2] - e["base_pos"][i0, 2])
    out["yaw_drift"] = float(e["yaw"][i1] - e["yaw"][i0])
    out["horizontal_drift"] = float(np.linalg.norm(e["base_pos"][i1, :2] - e["base_pos"][i0, :2]))
    out["finite"] = bool(np.isfinite(T.est["base_pos"]).all() and np.isfinite(T.est["base_linvel"]).all())
    out["us_per_tick"] = T.wall_per_tick * 1e6
    return out
