"""Sensor models for the harness: what a real humanoid's IMU, encoders and ankle F/T read.

Pure numpy, seeded (``numpy.random.Generator``), one sample per control tick ``dt``.
The models (docs/estimation.md, "Sensor models"):

- gyroscope (rad/s, IMU frame): truth + constant bias drawn per run (normal, ``gyro_bias_spread``)
  + bias random walk (density ``gyro_bias_rw``, rad/s^2/sqrt(Hz)) + white noise (density
  ``gyro_noise_density``, rad/s/sqrt(Hz): per-sample std = density / sqrt(dt)), clipped to the
  range;
- accelerometer (specific force, m/s^2, IMU frame): truth + initial bias drawn per run
  (uniform per axis in +-``acc_bias_bound``) + bias random walk + white noise, saturated at
  +-``acc_range`` (16 g by default);
- encoders (rad): truth + white noise, quantized to 2 pi / 2^bits (an N-bit absolute encoder);
  joint velocity either differentiated from the quantized angle (what a robot does) or truth +
  white noise;
- ankle force/torque (N, N m, sensor frame): truth + offset drawn per run (uniform per axis in
  +-``ft_offset_fraction`` x full scale) + white noise (std ``ft_noise_fraction`` x full scale).

``SensorModel.ideal()`` has every error at zero; ``SensorModel.realistic()`` is a BMI088-class
MEMS IMU, 14-bit absolute encoders and a small six-axis F/T sensor (numbers and sources in
docs/estimation.md). Faults for tests are injected with ``SensorSuite.add_fault``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..interface import Measurement

G0 = 9.80665  # standard gravity, m/s^2 (datasheet "g")
DEG = math.pi / 180.0

#: TOML sections -> {key in the file: SensorModel field}
_TOML_LAYOUT = {
    "gyro": {"noise_density": "gyro_noise_density", "bias_random_walk": "gyro_bias_rw",
             "bias_spread": "gyro_bias_spread", "range": "gyro_range"},
    "accelerometer": {"noise_density": "acc_noise_density", "bias_random_walk": "acc_bias_rw",
                      "bias_bound": "acc_bias_bound", "range": "acc_range"},
    "encoder": {"bits": "encoder_bits", "noise": "encoder_noise", "velocity": "joint_velocity",
                "velocity_noise": "joint_velocity_noise"},
    "force_torque": {"full_scale": "ft_full_scale", "noise_fraction": "ft_noise_fraction",
                     "offset_fraction": "ft_offset_fraction"},
}
_UNITS = {"gyro_noise_density": "rad/s/sqrt(Hz)", "gyro_bias_rw": "rad/s^2/sqrt(Hz)", "gyro_bias_spread": "rad/s, 1 sigma",
          "gyro_range": "rad/s", "acc_noise_density": "m/s^2/sqrt(Hz)", "acc_bias_rw": "m/s^3/sqrt(Hz)",
          "acc_bias_bound": "m/s^2, per axis", "acc_range": "m/s^2", "encoder_bits": "0 = not quantized",
          "encoder_noise": "rad, 1 sigma", "joint_velocity": '"differentiate" or "noisy"',
          "joint_velocity_noise": "rad/s, 1 sigma (\"noisy\")", "ft_full_scale": "N N N Nm Nm Nm",
          "ft_noise_fraction": "1 sigma, of full scale", "ft_offset_fraction": "bound, of full scale"}
_VELOCITY_MODES = ("differentiate", "noisy")


@dataclass
class SensorModel:
    """Parameters of every sensor (SI units; see the module docstring for the models)."""

    name: str = "custom"
    gyro_noise_density: float = 0.0
    gyro_bias_rw: float = 0.0
    gyro_bias_spread: float = 0.0
    gyro_range: float = 2000.0 * DEG
    acc_noise_density: float = 0.0
    acc_bias_rw: float = 0.0
    acc_bias_bound: float = 0.0
    acc_range: float = 16.0 * G0
    encoder_bits: int = 0
    encoder_noise: float = 0.0
    joint_velocity: str = "noisy"
    joint_velocity_noise: float = 0.0
    ft_full_scale: tuple = (100.0, 100.0, 200.0, 5.0, 5.0, 5.0)
    ft_noise_fraction: float = 0.0
    ft_offset_fraction: float = 0.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if f.name in ("name", "joint_velocity", "ft_full_scale", "encoder_bits"):
                continue
            val = getattr(self, f.name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) or val < 0:
                raise ValueError(f"sensor model {f.name}: got {val!r}; must be a finite number >= 0")
            setattr(self, f.name, float(val))
        if isinstance(self.encoder_bits, bool) or not isinstance(self.encoder_bits, int) or not 0 <= self.encoder_bits <= 32:
            raise ValueError(f"sensor model encoder_bits: got {self.encoder_bits!r}; must be an integer in [0, 32]")
        if self.joint_velocity not in _VELOCITY_MODES:
            raise ValueError(f"sensor model joint_velocity: got {self.joint_velocity!r}; must be one of {_VELOCITY_MODES}")
        fs = tuple(float(x) for x in self.ft_full_scale)
        if len(fs) != 6 or not all(math.isfinite(x) and x > 0 for x in fs):
            raise ValueError(f"sensor model ft_full_scale: got {self.ft_full_scale!r}; must be 6 finite numbers > 0")
        self.ft_full_scale = fs
        if self.acc_range <= 0 or self.gyro_range <= 0:
            raise ValueError("sensor model acc_range, gyro_range: must be > 0")

    # -- presets ---------------------------------------------------------------------------
    @classmethod
    def ideal(cls) -> "SensorModel":
        """No noise, no bias, no quantization (the simulator's truth, through the same code)."""
        return cls(name="ideal")

    @classmethod
    def realistic(cls) -> "SensorModel":
        """A Bosch BMI088-class MEMS IMU, 14-bit absolute encoders, a small six-axis F/T sensor.

        IMU (BMI088 data sheet BST-BMI088-DS001; docs/estimation.md): gyro noise density
        0.014 deg/s/sqrt(Hz), zero-rate offset +-1 deg/s (taken as the 1-sigma spread),
        bias instability 3 deg/h (the data sheet's 2 deg/h raised to the brief's floor),
        modelled as the rate random walk whose Allan deviation reaches it at 100 s;
        accelerometer noise density 175 ug/sqrt(Hz), zero-g offset +-20 mg, saturation 16 g.
        Encoders: 14 bits over 2 pi (3.8e-4 rad a count), 1e-4 rad noise, velocity by
        differencing. F/T: noise 0.5 % and offset up to 1 % of full scale
        (100, 100, 200 N; 5, 5, 5 N m)."""
        tau = 100.0  # s: where the rate random walk's Allan deviation equals the bias instability
        return cls(
            name="BMI088-class IMU, 14-bit encoders, 0.5 % F/T",
            gyro_noise_density=0.014 * DEG,
            gyro_bias_rw=(3.0 * DEG / 3600.0) / math.sqrt(tau / 3.0),
            gyro_bias_spread=1.0 * DEG,
            gyro_range=2000.0 * DEG,
            acc_noise_density=175e-6 * G0,
            acc_bias_rw=(40e-6 * G0) / math.sqrt(tau / 3.0),
            acc_bias_bound=20e-3 * G0,
            acc_range=16.0 * G0,
            encoder_bits=14,
            encoder_noise=1e-4,
            joint_velocity="differentiate",
            ft_noise_fraction=0.005,
            ft_offset_fraction=0.01,
        )

    @classmethod
    def load(cls, spec) -> "SensorModel":
        """``"ideal"``, ``"realistic"`` or the path of a TOML file (a ``SensorModel`` passes)."""
        if isinstance(spec, SensorModel):
            return spec
        if spec in ("ideal", "realistic"):
            return getattr(cls, spec)()
        path = Path(str(spec))
        if path.suffix.lower() != ".toml" or not path.is_file():
            raise ParameterError(f"sensor model: got {str(spec)!r}; must be 'ideal', 'realistic' or an existing .toml file")
        try:
            return cls.from_toml(path)
        except (ValueError, tomllib.TOMLDecodeError) as exc:
            raise ParameterError(f"sensor model: {path}: {exc}") from None

    # -- TOML ------------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path) -> "SensorModel":
        """Read a model from a TOML file (layout: docs/estimation.md; unknown keys refused)."""
        with open(path, "rb") as f:
            return cls.from_toml_dict(tomllib.load(f), source=str(path))

    @classmethod
    def from_toml_text(cls, text: str) -> "SensorModel":
        return cls.from_toml_dict(tomllib.loads(text), source="<text>")

    @classmethod
    def from_toml_dict(cls, data: dict, source: str = "<dict>") -> "SensorModel":
        kw = {}
        for key, val in data.items():
            if key == "name":
                kw["name"] = str(val)
            elif key in _TOML_LAYOUT:
                if not isinstance(val, dict):
                    raise ValueError(f"{source}: '{key}' must be a table ([{key}])")
                for sub, v in val.items():
                    if sub not in _TOML_LAYOUT[key]:
                        raise ValueError(f"{source}: unknown key '{key}.{sub}'; known: "
                                         f"{', '.join(key + '.' + k for k in _TOML_LAYOUT[key])}")
                    kw[_TOML_LAYOUT[key][sub]] = tuple(v) if isinstance(v, list) else v
            else:
                raise ValueError(f"{source}: unknown key '{key}'; known: name, {', '.join(_TOML_LAYOUT)}")
        return cls(**kw)

    def to_toml(self) -> str:
        """The model as TOML text (what ``from_toml`` reads back; floats written exactly)."""
        lines = [f'name = "{self.name}"']
        for section, keys in _TOML_LAYOUT.items():
            lines += ["", f"[{section}]"]
            for key, attr in keys.items():
                val = getattr(self, attr)
                if isinstance(val, str):
                    txt = f'"{val}"'
                elif isinstance(val, tuple):
                    txt = "[" + ", ".join(repr(float(x)) for x in val) + "]"
                else:
                    txt = repr(val)
                lines.append(f"{key} = {txt}  # {_UNITS[attr]}")
        return "\n".join(lines) + "\n"

    def write_toml(self, path) -> Path:
        path = Path(path)
        path.write_text(self.to_toml())
        return path

    @property
    def encoder_step(self) -> float:
        """Quantization step of the encoders, rad (0 when not quantized)."""
        return 2.0 * math.pi / 2 ** self.encoder_bits if self.encoder_bits else 0.0


@dataclass
class SensorTruth:
    """What the sensors see: true gyro (rad/s) and specific force (m/s^2) in the IMU frame,
    joint angles q and velocities v (robot joint order), ankle wrenches (2, 6) [left, right]."""

    gyro: np.ndarray
    acc: np.ndarray
    q: np.ndarray
    v: np.ndarray | None
    wrench: np.ndarray

    @classmethod
    def zeros(cls, n_joints: int) -> "SensorTruth":
        return cls(np.zeros(3), np.zeros(3), np.zeros(n_joints), np.zeros(n_joints), np.zeros((2, 6)))


@dataclass
class SensorReadings:
    """One sample of every sensor. ``imu_valid`` is False for a dropped IMU sample (the gyro
    and accelerometer arrays then hold NaN). The same object is rewritten every tick."""

    gyro: np.ndarray
    acc: np.ndarray
    q: np.ndarray
    v: np.ndarray
    wrench: np.ndarray
    imu_valid: bool = True
    t: float = 0.0


@dataclass
class Fault:
    """An injected fault on ticks [start, start + count): ``kind`` is

    - ``"imu_nan"``: the gyro and accelerometer read NaN;
    - ``"imu_drop"``: the sample is missing (``imu_valid`` False, arrays NaN);
    - ``"acc_saturation"``: the accelerometer range drops to ``value`` m/s^2 (clips impacts);
    - ``"ft_spike"``: ``value`` (a (2, 6) array) is added to the ankle wrenches.
    """

    kind: str
    start: int
    count: int = 1
    value: object = None

    KINDS = ("imu_nan", "imu_drop", "acc_saturation", "ft_spike")

    def __post_init__(self):
        if self.kind not in self.KINDS:
            raise ValueError(f"fault kind: got {self.kind!r}; must be one of {self.KINDS}")
        if self.count < 1 or self.start < 0:
            raise ValueError("fault: start must be >= 0 and count >= 1")


class SensorSuite:
    """Samples every sensor once per control tick.

    Parameters
    ----------
    model : SensorModel
    robot_dims : int (number of joints) or an object with ``n_joints`` (a ``Robot``)
    dt : float — control period, s (the white-noise densities are sampled at 1/dt)
    seed : int — seeds the constant biases, the offsets and every noise sample

    ``sample(truth)`` returns the suite's ``SensorReadings`` (rewritten in place each call:
    copy what must outlive the tick). Per-run draws: ``gyro_bias0``, ``acc_bias0``,
    ``ft_offset``; the current biases: ``gyro_bias``, ``acc_bias``.
    """

    def __init__(self, model: SensorModel, robot_dims, dt: float, seed: int = 0):
        n = int(getattr(robot_dims, "n_joints", robot_dims))
        if n < 0:
            raise ValueError(f"robot_dims: got {robot_dims!r}; must give the number of joints")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: got {dt}; must be finite and > 0")
        self.model, self.n, self.dt = model, n, float(dt)
        self.rng = np.random.default_rng(seed)
        m = model
        fs = np.asarray(m.ft_full_scale)
        # per-run draws (always drawn, so a seed gives the same noise whatever the model)
        self.gyro_bias0 = m.gyro_bias_spread * self.rng.standard_normal(3)
        self.acc_bias0 = m.acc_bias_bound * self.rng.uniform(-1.0, 1.0, 3)
        self.ft_offset = m.ft_offset_fraction * fs * self.rng.uniform(-1.0, 1.0, (2, 6))
        self.gyro_bias = self.gyro_bias0.copy()
        self.acc_bias = self.acc_bias0.copy()
        # per-sample standard deviations, laid out as the noise buffer
        sq = math.sqrt(dt)
        self._w = np.zeros(12 + 2 * n + 12)
        self._sig = np.concatenate([
            np.full(3, m.gyro_noise_density / sq), np.full(3, m.acc_noise_density / sq),
            np.full(3, m.gyro_bias_rw * sq), np.full(3, m.acc_bias_rw * sq),
            np.full(n, m.encoder_noise), np.full(n, m.joint_velocity_noise),
            np.tile(m.ft_noise_fraction * fs, 2)])
        w = self._w
        self._n_g, self._n_a, self._n_bg, self._n_ba = w[0:3], w[3:6], w[6:9], w[9:12]
        self._n_q, self._n_v = w[12:12 + n], w[12 + n:12 + 2 * n]
        self._n_ft = w[12 + 2 * n:].reshape(2, 6)
        self.step = m.encoder_step
        self.readings = SensorReadings(np.zeros(3), np.zeros(3), np.zeros(n), np.zeros(n), np.zeros((2, 6)))
        self._q_prev = None  # the last encoder reading (differentiated velocity), from the first tick
        self._q_prev_buf = np.zeros(n)
        self.faults: list[Fault] = []
        self.tick = 0
        self._twin = self._twin_truth = None
        self._twin_keep: tuple = ()
        self._twin_diff = False

    def bind(self, truth) -> bool:
        """Sample ``truth`` (a ``SensorTruth`` whose arrays are rewritten in place) with the
        compiled twin (``viip.sim._harness.Sensors``) where it is built: the same numbers to
        the bit (tests/test_sensors.py). A suite with faults, its first differentiated tick,
        any other truth and a bias or offset array replaced after ``bind`` take the Python
        reference; the model's constants are read here, once. Returns whether it is bound."""
        from .harness import COMPILED
        if not COMPILED or truth.v is None:
            return False
        from . import _harness
        m, r = self.model, self.readings
        arrays = {"w": self._w, "sig": self._sig, "gyro_bias": self.gyro_bias, "acc_bias": self.acc_bias,
                  "ft_offset": self.ft_offset, "truth_gyro": truth.gyro, "truth_acc": truth.acc, "truth_q": truth.q,
                  "truth_v": truth.v, "truth_wrench": truth.wrench, "gyro": r.gyro, "acc": r.acc, "q": r.q, "v": r.v,
                  "wrench": r.wrench, "q_prev": self._q_prev_buf}
        consts = {"n": self.n, "differentiate": m.joint_velocity == "differentiate", "gyro_range": m.gyro_range,
                  "acc_range": m.acc_range, "step": self.step, "dt": self.dt,
                  "bit_generator": self.rng.bit_generator}
        self._twin, self._twin_truth = _harness.Sensors(arrays, consts), truth
        self._twin_diff = consts["differentiate"]  # its first tick is the reference's (the last reading)
        self._twin_keep = (self.gyro_bias, self.acc_bias, self.ft_offset, self.rng)
        return True

    def add_fault(self, kind: str, start: int, count: int = 1, value=None) -> Fault:
        f = Fault(kind, start, count, value)
        self.faults.append(f)
        return f

    def sample(self, truth) -> SensorReadings:
        """One sample of every sensor from ``truth`` (a ``SensorTruth`` or anything with its
        attributes: gyro, acc, q, v, wrench): the compiled twin's for the bound truth (``bind``),
        else the Python reference's (``sample_reference``)."""
        k = self._twin_keep  # the arrays and the generator the twin reads and writes, still the suite's
        if self._twin is not None and truth is self._twin_truth and not self.faults \
                and (self._q_prev is not None or not self._twin_diff) \
                and k[0] is self.gyro_bias and k[1] is self.acc_bias and k[2] is self.ft_offset and k[3] is self.rng:
            self._twin.sample()  # draws the noise from self.rng as the reference does
            r = self.readings
            r.imu_valid = True
            r.t = self.tick * self.dt
            self.tick += 1
            return r
        return self.sample_reference(truth)

    def sample_reference(self, truth) -> SensorReadings:
        """``sample``'s Python reference (numpy, in place)."""
        m, r, k = self.model, self.readings, self.tick
        self.rng.standard_normal(out=self._w)
        self._w *= self._sig
        # IMU: biases walk, then bias + noise, then range
        self.gyro_bias += self._n_bg
        self.acc_bias += self._n_ba
        np.add(truth.gyro, self.gyro_bias, out=r.gyro)
        r.gyro += self._n_g
        np.clip(r.gyro, -m.gyro_range, m.gyro_range, out=r.gyro)
        np.add(truth.acc, self.acc_bias, out=r.acc)
        r.acc += self._n_a
        acc_range = m.acc_range
        r.imu_valid = True
        spike = None
        if self.faults:
            for f in self.faults:
                if f.start <= k < f.start + f.count:
                    if f.kind == "acc_saturation":
                        acc_range = min(acc_range, float(f.value))
                    elif f.kind == "ft_spike":
                        spike = f.value
                    elif f.kind == "imu_drop":
                        r.imu_valid = False
                        r.gyro.fill(math.nan)
                        r.acc.fill(math.nan)
                    else:  # imu_nan
                        r.gyro.fill(math.nan)
                        r.acc.fill(math.nan)
        np.clip(r.acc, -acc_range, acc_range, out=r.acc)
        # encoders: noise, then quantization; velocity by differencing or noisy truth
        np.add(truth.q, self._n_q, out=r.q)
        if self.step > 0:
            r.q /= self.step
            np.round(r.q, out=r.q)
            r.q *= self.step
        if m.joint_velocity == "differentiate":
            if self._q_prev is None:
                self._q_prev = self._q_prev_buf
                self._q_prev[:] = r.q
            np.subtract(r.q, self._q_prev, out=r.v)
            r.v /= self.dt
            self._q_prev[:] = r.q
        else:
            if truth.v is None:
                raise ValueError("sensor truth: v is needed for joint_velocity = 'noisy'")
            np.add(truth.v, self._n_v, out=r.v)
        # force/torque
        np.add(truth.wrench, self.ft_offset, out=r.wrench)
        r.wrench += self._n_ft
        if spike is not None:
            r.wrench += spike
        r.t = k * self.dt
        self.tick += 1
        return r


class RobotSensors:
    """What the controller of a real robot is given: the harness's true measurement through
    the sensor models (``SensorSuite``) -- trunk IMU, encoders, ankle F/T -- and no base state.

    Called as ``sensing(measurement)`` like ``viip.sim.sensing.NoisyTruth``: ``measurement``
    comes from ``MujocoSim(..., imu=True).measure()``; the result's base fields are None (the
    controller's ``StateEstimator`` makes them) and a dropped IMU sample is None too. Its
    sensor arrays are the suite's readings, rewritten in place every tick.

    ``sense(sim)`` is the runner's call: ``self(sim.measure())``, or on the compiled harness
    the same numbers with no Measurement of the truth in between (``Harness.measure_truth``
    writes the truth straight into the suite's bound ``SensorTruth``).
    """

    def __init__(self, model: SensorModel, robot, dt: float, seed: int = 0, faults=()):
        self.suite = SensorSuite(model, robot, dt, seed)
        for f in faults:  # (kind, start tick, count, value): SensorSuite.add_fault
            self.suite.add_fault(*f)
        self._truth = SensorTruth.zeros(robot.n_joints)
        self.suite.bind(self._truth)
        self._twin = None  # the compiled harness whose measure_truth fills self._truth

    def __call__(self, m):
        if m.imu_gyro is None or m.imu_acc is None:
            raise ValueError("RobotSensors: the measurement has no IMU sample; make the harness with MujocoSim(robot, imu=True)")
        tr = self._truth
        tr.gyro[:] = m.imu_gyro
        tr.acc[:] = m.imu_acc
        tr.q[:] = m.q_joints
        tr.v[:] = m.v_joints
        tr.wrench[:] = m.ankle_wrench
        r = self.suite.sample(tr)
        m.q_joints, m.v_joints, m.ankle_wrench = r.q, r.v, r.wrench
        if r.imu_valid:
            m.imu_gyro, m.imu_acc = r.gyro, r.acc
        else:
            m.imu_gyro = m.imu_acc = None
        m.base_pos = m.base_quat = m.base_linvel = m.base_angvel = None
        return m

    def sense(self, sim) -> Measurement:
        """What the controller is given now from ``sim`` (a ``MujocoSim``): ``__call__`` on its
        measurement, the same numbers to the bit (tests/test_estimation_loop.py)."""
        twin = sim.twin
        if twin is None or not sim.imu:
            return self(sim.measure())
        if twin is not self._twin:
            tr = self._truth
            twin.bind_sensor_truth({"gyro": tr.gyro, "acc": tr.acc, "q": tr.q, "v": tr.v, "wrench": tr.wrench})
            self._twin = twin
        t = twin.measure_truth()
        r = self.suite.sample(self._truth)
        g, a = (r.gyro, r.acc) if r.imu_valid else (None, None)
        return Measurement(t, r.q, r.v, None, None, None, None, r.wrench, g, a)


def allan_deviation(x: np.ndarray, dt: float, taus) -> np.ndarray:
    """Overlapping Allan deviation of a rate signal ``x`` (samples every ``dt``) at ``taus``."""
    x = np.asarray(x, float)
    theta = np.concatenate([[0.0], np.cumsum(x) * dt])
    out = []
    for tau in taus:
        m = int(round(tau / dt))
        d = theta[2 * m:] - 2 * theta[m:-m] + theta[:-2 * m]
        out.append(math.sqrt(np.mean(d * d) / (2.0 * (m * dt) ** 2)))
    return np.array(out)


__all__ = ["RobotSensors", "SensorModel", "SensorSuite", "SensorTruth", "SensorReadings", "Fault", "allan_deviation", "G0", "DEG"]
