"""Sensor models (viip.sim.sensors): noise densities, bias statistics, quantization,
saturation, F/T noise and offsets, faults, the TOML format and the presets in the docs."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from viip.sim.sensors import DEG, G0, SensorModel, SensorSuite, SensorTruth, allan_deviation

DOCS = Path(__file__).resolve().parents[1] / "docs" / "estimation.md"


def _samples(model, n, dt=1e-3, seed=0, n_joints=2, truth=None):
    suite = SensorSuite(model, n_joints, dt, seed)
    tr = truth or SensorTruth.zeros(n_joints)
    out = {k: np.zeros((n, 3)) for k in ("gyro", "acc")}
    out["wrench"] = np.zeros((n, 2, 6))
    out["q"] = np.zeros((n, n_joints))
    out["v"] = np.zeros((n, n_joints))
    for i in range(n):
        r = suite.sample(tr)
        out["gyro"][i], out["acc"][i], out["wrench"][i], out["q"][i], out["v"][i] = r.gyro, r.acc, r.wrench, r.q, r.v
    return suite, out


def test_white_noise_densities():
    """Per-sample std = density / sqrt(dt) (within 3 % over 3 x 20000 samples) and the Allan
    deviation of white noise, density / sqrt(tau), at tau = 10 and 50 ms (within 10 %)."""
    dt = 1e-3
    m = SensorModel(gyro_noise_density=0.014 * DEG, acc_noise_density=175e-6 * G0)
    _, s = _samples(m, 20000, dt)
    for key, dens in (("gyro", m.gyro_noise_density), ("acc", m.acc_noise_density)):
        assert np.std(s[key]) == pytest.approx(dens / math.sqrt(dt), rel=0.03)
        for tau in (0.01, 0.05):
            ad = np.mean([allan_deviation(s[key][:, i], dt, [tau])[0] for i in range(3)])
            assert ad == pytest.approx(dens / math.sqrt(tau), rel=0.10)


def test_bias_random_walk_allan():
    """A rate random walk K has Allan deviation K sqrt(tau / 3) (within 20 % at tau = 2 s,
    three axes, 200 s at 100 Hz)."""
    dt = 0.01
    K = 1e-3
    m = SensorModel(gyro_bias_rw=K, acc_bias_rw=K)
    _, s = _samples(m, 20000, dt, seed=3)
    for key in ("gyro", "acc"):
        ad = np.mean([allan_deviation(s[key][:, i], dt, [2.0])[0] for i in range(3)])
        assert ad == pytest.approx(K * math.sqrt(2.0 / 3.0), rel=0.2)


def test_per_run_biases_and_offsets():
    """Over 400 seeds: the gyro's constant bias is normal with the spread (std within 10 %),
    the accelerometer's initial bias and the F/T offsets are uniform within their bounds
    (none outside, std = bound / sqrt(3) within 10 %)."""
    m = SensorModel.realistic()
    g, a, o = [], [], []
    for seed in range(400):
        s = SensorSuite(m, 3, 1e-3, seed)
        g.append(s.gyro_bias0)
        a.append(s.acc_bias0)
        o.append(s.ft_offset)
    g, a, o = np.array(g), np.array(a), np.array(o)
    assert np.std(g) == pytest.approx(m.gyro_bias_spread, rel=0.1)
    assert np.abs(a).max() <= m.acc_bias_bound
    assert np.std(a) == pytest.approx(m.acc_bias_bound / math.sqrt(3), rel=0.1)
    bound = m.ft_offset_fraction * np.asarray(m.ft_full_scale)
    assert (np.abs(o) <= bound).all()
    assert np.std(o / bound, axis=(0, 1)) == pytest.approx(np.full(6, 1 / math.sqrt(3)), rel=0.1)


def test_ft_noise_fraction_of_full_scale():
    m = SensorModel(ft_noise_fraction=0.005)
    _, s = _samples(m, 8000)
    fs = np.asarray(m.ft_full_scale)
    assert np.std(s["wrench"], axis=0) == pytest.approx(np.tile(0.005 * fs, (2, 1)), rel=0.05)


def test_encoder_quantization_and_differentiated_velocity():
    """14 bits over 2 pi: readings are multiples of 2 pi / 2^14, within half a step of the truth;
    the velocity is the difference of two quantized readings over dt."""
    m = SensorModel(encoder_bits=14, joint_velocity="differentiate")
    step = 2 * math.pi / 2 ** 14
    assert m.encoder_step == pytest.approx(step)
    dt = 1e-3
    suite = SensorSuite(m, 3, dt, 0)
    tr = SensorTruth.zeros(3)
    prev = None
    for k in range(200):
        tr.q[:] = (0.3 + 0.5 * k * dt, -1.2 + 2e-5 * k, 0.0)
        r = suite.sample(tr)
        assert np.allclose(r.q / step, np.round(r.q / step), atol=1e-9)
        assert np.abs(r.q - tr.q).max() <= step / 2 + 1e-12
        if prev is not None:
            assert np.allclose(r.v, (r.q - prev) / dt)
        prev = r.q.copy()


def test_accelerometer_saturation():
    m = SensorModel()  # default range 16 g
    assert m.acc_range == pytest.approx(16 * G0)
    suite = SensorSuite(m, 0, 1e-3, 0)
    tr = SensorTruth.zeros(0)
    tr.acc[:] = (200.0, -300.0, 9.81)
    r = suite.sample(tr)
    assert r.acc.tolist() == [16 * G0, -16 * G0, 9.81]


def test_faults():
    suite = SensorSuite(SensorModel.ideal(), 2, 1e-3, 0)
    suite.add_fault("imu_nan", 1)
    suite.add_fault("imu_drop", 2)
    suite.add_fault("acc_saturation", 3, value=2 * G0)
    spike = np.zeros((2, 6))
    spike[0, 2] = 80.0
    suite.add_fault("ft_spike", 4, value=spike)
    tr = SensorTruth.zeros(2)
    tr.acc[:] = (0.0, 0.0, 40.0)
    r = [(lambda x: (x.gyro.copy(), x.acc.copy(), x.wrench.copy(), x.imu_valid))(suite.sample(tr)) for _ in range(5)]
    assert np.isnan(r[1][0]).all() and np.isnan(r[1][1]).all() and r[1][3]
    assert not r[2][3] and np.isnan(r[2][1]).all()
    assert r[3][1][2] == pytest.approx(2 * G0) and r[4][1][2] == pytest.approx(40.0)
    assert r[4][2][0, 2] == 80.0 and r[3][2][0, 2] == 0.0
    with pytest.raises(ValueError, match="fault kind"):
        suite.add_fault("gremlin", 0)


def test_realistic_meets_the_floors():
    """The realistic preset is at least as noisy as the brief asks."""
    m = SensorModel.realistic()
    assert m.gyro_noise_density >= 0.01 * DEG
    assert m.gyro_bias_rw * math.sqrt(100 / 3) >= 3 * DEG / 3600 * 0.999  # bias instability >= 3 deg/h
    assert m.acc_noise_density >= 150e-6 * G0
    assert m.acc_bias_bound >= 20e-3 * G0 * 0.999
    assert m.encoder_bits == 14
    assert m.ft_noise_fraction >= 0.005 and m.ft_offset_fraction >= 0.01
    assert m.acc_range == pytest.approx(16 * G0)


@pytest.mark.parametrize("preset", [SensorModel.ideal, SensorModel.realistic])
def test_toml_round_trip(preset, tmp_path):
    m = preset()
    path = m.write_toml(tmp_path / "s.toml")
    assert SensorModel.from_toml(path) == m


def test_toml_unknown_key_refused():
    text = SensorModel.realistic().to_toml()
    with pytest.raises(ValueError, match="gyro.noise_densty"):
        SensorModel.from_toml_text(text.replace("noise_density", "noise_densty", 1))
    with pytest.raises(ValueError, match="'magnetometer'"):
        SensorModel.from_toml_text(text + "\n[magnetometer]\nnoise = 1.0\n")
    with pytest.raises(ValueError, match="must be a finite number"):
        SensorModel.from_toml_text('[gyro]\nnoise_density = -1.0\n')


def test_docs_presets_are_the_code_presets():
    """docs/estimation.md ships both presets as TOML: they read back as the code's."""
    blocks = re.findall(r"```toml\n(.*?)```", DOCS.read_text(), re.S)
    models = [SensorModel.from_toml_text(b) for b in blocks]
    assert SensorModel.ideal() in models
    assert SensorModel.realistic() in models


@pytest.mark.parametrize("velocity", ["differentiate", "noisy"])
@pytest.mark.parametrize("preset", ["realistic", "ideal"])
def test_the_compiled_sample_is_the_reference(preset, velocity):
    """viip.sim._harness.Sensors (SensorSuite.bind) against SensorSuite.sample_reference on
    the same seed and the same truth, 400 ticks: every reading and both biases equal to the
    bit, also past the gyro's and the accelerometer's ranges and with a NaN in the truth."""
    from viip.sim.harness import COMPILED
    if not COMPILED:
        pytest.skip("the compiled harness is not built")
    import dataclasses
    model = dataclasses.replace(getattr(SensorModel, preset)(), joint_velocity=velocity)
    n, rng = 12, np.random.default_rng(4)
    twin, ref = SensorSuite(model, n, 1e-3, seed=7), SensorSuite(model, n, 1e-3, seed=7)
    truth = SensorTruth.zeros(n)
    assert twin.bind(truth)
    calls = []
    reference = SensorSuite.sample_reference

    def counted(self, tr):
        calls.append(self is twin)
        return reference(self, tr)
    for i in range(400):
        truth.gyro[:] = rng.normal(0.0, 2.0, 3) * (100.0 if i % 50 == 7 else 1.0)   # past 2000 deg/s now and then
        truth.acc[:] = rng.normal(0.0, 30.0, 3) * (10.0 if i % 50 == 9 else 1.0)    # past 16 g
        truth.q[:] = rng.uniform(-2.0, 2.0, n)
        truth.v[:] = rng.normal(0.0, 3.0, n)
        truth.wrench[:] = rng.normal(0.0, 20.0, (2, 6))
        if i == 300:
            truth.q[3] = math.nan
        a = SensorTruth(truth.gyro.copy(), truth.acc.copy(), truth.q.copy(), truth.v.copy(), truth.wrench.copy())
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(SensorSuite, "sample_reference", counted)
            r1 = twin.sample(truth)
        r2 = ref.sample(a)
        for name in ("gyro", "acc", "q", "v", "wrench"):
            assert np.array_equal(getattr(r1, name), getattr(r2, name), equal_nan=True), (i, name)
        assert r1.t == r2.t and r1.imu_valid == r2.imu_valid
    assert np.array_equal(twin.gyro_bias, ref.gyro_bias) and np.array_equal(twin.acc_bias, ref.acc_bias)
    assert calls == ([True] if velocity == "differentiate" else [])  # the first differentiated tick only
    assert twin.rng.bit_generator.state == ref.rng.bit_generator.state  # the twin drew from the suite's generator
    twin.rng = np.random.default_rng(7)  # a generator replaced after bind: the reference draws from it
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(SensorSuite, "sample_reference", counted)
        twin.sample(truth)
    assert calls[-1] is True
