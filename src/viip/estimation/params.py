"""What the base estimator is told and what it reports: ``EstimatorParams``, ``Estimate``,
``Flag`` (docs/estimation.md, "Filter noise parameters")."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntFlag

import numpy as np

from .ekf import CHI2_3_999

#: m/s/N: the creep compliance of a sole in viip's MuJoCo scenes (solref (0.01, 1), condim 3),
#: measured on hoap1: the support sole's slide velocity against its tangential load in single
#: support, 10 step runs (docs/estimation.md, "Foothold creep")
FOOTHOLD_CREEP_MUJOCO = 4.7e-4


class Flag(IntFlag):
    """Bits of ``Estimate.flags``."""

    CALIBRATING = 1       # the start-up calibration is running (the EKF has not started)
    CALIB_MOTION = 2      # the robot moved during the calibration (its average restarted)
    IMU_FAULT = 4         # a NaN / dropped IMU sample: propagated with the last good one
    ACC_SATURATED = 8     # an accelerometer axis at its range: its noise inflated
    SLIP_LEFT = 16        # the left foothold failed its chi^2 gate or moves: down-weighted
    SLIP_RIGHT = 32
    CONTACT_LEFT = 64     # the left foothold is in the filter this tick
    CONTACT_RIGHT = 128
    ANCHOR_LEFT = 256     # a new left foothold was anchored this tick
    ANCHOR_RIGHT = 512
    CONTACT_GLITCH = 1024  # an F/T reading that contradicts the debounced contact was ignored
    BAD_INPUT = 2048      # non-finite encoder or F/T values (the kinematics of the last tick kept)


SLIP = (Flag.SLIP_LEFT, Flag.SLIP_RIGHT)
CONTACT = (Flag.CONTACT_LEFT, Flag.CONTACT_RIGHT)
ANCHOR = (Flag.ANCHOR_LEFT, Flag.ANCHOR_RIGHT)


def flag_names(flags: int) -> list[str]:
    return [f.name for f in Flag if flags & f]


@dataclass
class EstimatorParams:
    """Noise and logic parameters (SI). ``from_sensor_model`` fills the sensor part from a
    ``viip.sim.sensors.SensorModel``; the rest are modelling choices (docs/estimation.md)."""

    gyro_noise: float = 0.014 * math.pi / 180      # rad/s/sqrt(Hz)
    gyro_bias_rw: float = 2.5e-6                   # rad/s^2/sqrt(Hz)
    gyro_bias_spread: float = 1.0 * math.pi / 180  # rad/s, prior without calibration
    acc_noise: float = 175e-6 * 9.80665            # m/s^2/sqrt(Hz)
    acc_bias_rw: float = 7e-5                      # m/s^3/sqrt(Hz)
    acc_bias_bound: float = 20e-3 * 9.80665        # m/s^2 per axis (uniform)
    acc_range: float = 16 * 9.80665                # m/s^2: |a_i| at or beyond = saturated
    encoder_std: float = 2.0 * math.pi / 2 ** 14 / math.sqrt(12.0)  # rad (quantization + noise)
    fk_std: float = 2e-4            # m: foot position model error (sole compliance, rolling)
    foothold_rw: float = 1e-4       # m/sqrt(s): random walk of a foothold in contact
    foothold_init_std: float = 2e-3  # m: extra uncertainty of a new foothold
    foothold_creep: float = FOOTHOLD_CREEP_MUJOCO  # m/s/N: creep compliance c_t, a foothold slides
    #                                 at -c_t f_t (MuJoCo's soft friction in viip's scenes; 0: off;
    #                                 a real sole's own; used when update() is given the forces)
    foothold_cop: bool = True       # the foothold is the sole point under the centre of pressure
    #                                 (used when update() is given the ankle moments), not the sole centre
    creep_rel_std: float = 0.2      # relative error of c_t (the measured creep's scatter)
    creep_support_time: float = 0.3  # s: a support over which that error persists
    ft_force_std: float = 0.5       # N per sample: the ankle F/T's tangential white noise
    touchdown_window: float = 0.06  # s after an anchoring: the sole settles (compliance, rocking)
    touchdown_window_flight: float = 0.1  # s, the same after a flight (no foothold in the window
    #                                 before): the impact compresses the soles and they rebound
    #                                 (MuJoCo, the jump's landing: 3.5 mm, back in ~55 ms)
    touchdown_fk_std: tuple = (3e-4, 2e-3)  # m (horizontal, vertical): sole position model error then
    touchdown_foot_speed: tuple = (5e-3, 0.05)  # m/s (horizontal, vertical): foothold motion then
    slip_speed: float = 0.5         # m/s: foothold velocity allowed while slipping
    slip_foot_speed: float = 0.15   # m/s: low-passed kinematic foot speed that counts as a slip
    slip_filter_tau: float = 0.02   # s
    gate: float = CHI2_3_999        # chi^2 gate on a foot's innovation (3 dof)
    fz_on: float | None = None      # N: contact above (default 0.15 m g)
    fz_off: float | None = None     # N: no contact below (default 0.05 m g)
    n_on: int = 3                   # ticks above fz_on before a foothold is anchored
    n_off: int = 2                  # ticks below fz_off before a foothold is dropped
    level_start: bool = True        # the robot starts with both soles flat on a level floor:
    #                                 its tilt from the leg kinematics, the whole accelerometer bias
    level_tilt_std: float = 5e-5    # rad: the soles' flatness on the floor then (MuJoCo: 17 urad rms,
    #                                 32 max; rubber soles on a real floor want ~1e-3; the encoders'
    #                                 part is added from their noise)
    calib_time: float = 0.5         # s of still samples averaged at the start (0: no calibration)
    calib_timeout: float = 1.5      # s: the filter starts then with what it has
    calib_min_time: float = 0.05    # s: the shortest average that is used (else the priors)
    calib_gyro_motion: float = 0.05  # rad/s from the running mean: motion during calibration
    calib_acc_motion: float = 1.0   # m/s^2 from the running mean: motion during calibration
    calib_acc_floor: float = 0.01   # m/s^2: accelerometer bias left by a not-quite-still calibration
    calib_gyro_floor: float = 2e-4  # rad/s: the same for the gyro bias
    v0_std: float = 5e-4            # m/s: velocity at the end of the calibration (still; hoap1 in
    #                                 MuJoCo, 30 stands: 0.22 / 0.09 / 0.08 mm/s RMS, 0.51 max)
    p0_std: float = 1e-3            # m: the base position guess
    yaw0_std: float = 2e-4          # rad: the given yaw
    imu_hold_acc_var: float = 1.0   # (m/s^2)^2/Hz added while a held IMU sample is used
    imu_hold_gyro_var: float = 1e-4  # (rad/s)^2/Hz
    sat_acc_std: float | None = None  # m/s^2/sqrt(Hz) added when saturated (default: acc_range)

    @classmethod
    def from_sensor_model(cls, model, **overrides) -> "EstimatorParams":
        step = model.encoder_step
        kw = dict(gyro_noise=model.gyro_noise_density, gyro_bias_rw=model.gyro_bias_rw,
                  gyro_bias_spread=model.gyro_bias_spread, acc_noise=model.acc_noise_density,
                  acc_bias_rw=model.acc_bias_rw, acc_bias_bound=model.acc_bias_bound,
                  acc_range=model.acc_range,
                  encoder_std=math.sqrt(step * step / 12.0 + model.encoder_noise ** 2),
                  ft_force_std=model.ft_noise_fraction * float(max(model.ft_full_scale[0:2])))
        # a filter needs some noise: floors well below any real sensor
        kw["gyro_noise"] = max(kw["gyro_noise"], 1e-5)
        kw["acc_noise"] = max(kw["acc_noise"], 1e-4)
        kw["gyro_bias_rw"] = max(kw["gyro_bias_rw"], 1e-7)
        kw["acc_bias_rw"] = max(kw["acc_bias_rw"], 1e-6)
        kw["gyro_bias_spread"] = max(kw["gyro_bias_spread"], 1e-4)
        kw["acc_bias_bound"] = max(kw["acc_bias_bound"], 1e-3)
        kw["encoder_std"] = max(kw["encoder_std"], 1e-6)
        kw.update(overrides)
        return cls(**kw)


@dataclass
class Estimate:
    """One tick's estimate (the same object, rewritten every tick: copy what must outlive it).

    base_pos (3) world; base_quat (4) x y z w (pinocchio's), world <- base; base_linvel (3)
    world; base_angvel (3) base frame; com_pos, com_vel (3) world; cov_diag (21) the filter's
    covariance diagonal (ekf.R_, V_, P_, D_, BG_, BA_ slices; IMU frame quantities);
    contact (2) the footholds in use; flags (int, ``Flag`` bits)."""

    t: float = 0.0
    base_pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_quat: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    base_linvel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_angvel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_rot: np.ndarray = field(default_factory=lambda: np.eye(3))
    com_pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    com_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    cov_diag: np.ndarray = field(default_factory=lambda: np.zeros(21))
    contact: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=bool))
    flags: int = 0

    def flag_names(self) -> list[str]:
        return flag_names(self.flags)
