"""`viip jump` and `viip step` on the command line: a table of bad inputs (each option:
NaN, negative, out of range; the options that depend on each other), each one line and
exit 2 before anything is simulated or written; and one short successful run per motion
command, read back from its folder."""

import json

import pytest

from viip.cli import main

from test_cli import assert_bad


@pytest.fixture
def no_sim(monkeypatch):
    """Fail the test if a simulation would be set up (a bad input is refused before)."""
    from viip.sim import harness

    def boom(*a, **k):
        raise AssertionError("the simulator was set up")
    monkeypatch.setattr(harness.MujocoSim, "__init__", boom)


JUMP_OPTIONS = ("--liftoff-height", "--stoop-depth", "--jump-height", "--landing-depth", "--landing-height",
                "--duration")


@pytest.mark.parametrize("opt", JUMP_OPTIONS)
@pytest.mark.parametrize("value", ["nan", "-0.01", "inf", "abc"])
def test_jump_bad_numbers(capsys, tmp_path, no_sim, opt, value):
    assert_bad(capsys, ["jump", opt, value, "--out", str(tmp_path / "r")], opt, value)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("argv, opt, value", [
    (["--stoop-depth", "0.22"], "--stoop-depth", "0.22"),                          # stoop = lift-off height
    (["--stoop-depth", "0.3"], "--stoop-depth", "0.3"),                            # below the floor
    (["--liftoff-height", "0.04", "--stoop-depth", "0.05"], "--stoop-depth", "0.05"),
    (["--ground-offset", "0.3"], "--ground-offset", "0.3"),                        # out of its range
    (["--ground-offset", "0.06"], "--ground-offset", "0.06"),                      # into the soles at the apex
    (["--ground-offset", "nan"], "--ground-offset", "nan"),
    (["--jump-height", "0.12"], "--jump-height", "0.12"),                          # over the knee torque
    (["--liftoff-height", "0.5"], "--liftoff-height", "0.5"),                      # no posture reaches it
    (["--dt", "0.0007"], "--dt", "0.0007"),
])
def test_jump_inconsistent_or_infeasible(capsys, tmp_path, argv, opt, value):
    assert_bad(capsys, ["jump", *argv, "--out", str(tmp_path / "r")], opt, value)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("value", ["-0.08", "0.08", "-0.3"])
def test_the_ground_offset_range(capsys, tmp_path, value):
    """Beyond what hoap1 survives (+-0.07 m, docs/robustness.md) --ground-offset is refused
    by its range, whatever jump height or landing depth would follow."""
    argv = ["jump", "--ground-offset", value, "--jump-height", "0.1", "--landing-depth", "0.07", "--check-only"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"--ground-offset: got {value} m; must be within -0.07 … 0.07 m" in err, err


@pytest.mark.parametrize("model", ["robot", "pointmass"])
@pytest.mark.parametrize("opt, value", [
    ("--increment", "nan"), ("--increment", "-0.01"), ("--increment", "0"),
    ("--stance", "nan"), ("--stance", "-0.1"), ("--height", "nan"), ("--height", "-0.2"),
    ("--duration", "0"), ("--duration", "nan"), ("--increment-leg", "X"), ("--model", "talos"),
])
def test_step_bad_inputs(capsys, tmp_path, model, opt, value):
    argv = ["step", opt, value] if opt == "--model" else ["step", "--model", model, opt, value]
    assert_bad(capsys, [*argv, "--out", str(tmp_path / "s")], opt)
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("argv, opt", [
    (["--step-length", "0.2"], "--step-length"),                    # beyond +-0.05 m
    (["--step-length", "nan"], "--step-length"),
    (["--height", "0.5"], "--height"),                              # no posture with the feet so apart
    (["--model", "pointmass", "--step-length", "0.03"], "--step-length"),
    (["--model", "pointmass", "--video"], "--video"),
    (["--model", "pointmass", "--physics", "fast"], "--physics"),       # no MuJoCo: refused, not ignored
    (["--model", "pointmass", "--physics-dt", "0.0005"], "--physics-dt"),
])
def test_step_inconsistent(capsys, tmp_path, argv, opt):
    assert_bad(capsys, ["step", *argv, "--out", str(tmp_path / "s")], opt)
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("argv, opt", [
    (["stand", "--estimator", "ideal", "--sensor-model", "realistic"], "--sensor-model"),  # read by ekf only
    (["stand", "--base-vel-noise", "0.05"], "--base-vel-noise"),             # the default is ekf
    (["jump", "--estimator", "ekf", "--sensor-model", "nope.toml"], "--sensor-model"),
    (["jump", "--estimator", "kalman"], "--estimator"),
    (["stand", "--estimator", "ekf", "--base-vel-noise", "0.05"], "--base-vel-noise"),
    (["step", "--model", "pointmass", "--estimator", "ekf"], "--estimator"),
    (["step", "--seed", "-1"], "--seed"),
])
def test_sensing_options_refused(capsys, tmp_path, no_sim, argv, opt):
    assert_bad(capsys, [*argv, "--out", str(tmp_path / "s")], opt)
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("argv, estimator", [
    ([], "ekf"), (["--estimator", "ideal"], "ideal"), (["--estimator", "ideal", "--base-vel-noise", "0.05"], "ideal"),
    (["--base-vel-noise", "0"], "ekf"), (["--sensor-model", "ideal"], "ekf"),
])
def test_the_default_estimator(argv, estimator):
    """ekf with the realistic sensors; the simulator's truth only with --estimator ideal."""
    from viip.cli.commands import sensing_options
    from viip.cli.parser import build_parser

    opts = sensing_options(build_parser().parse_args(["stand", *argv]))
    assert opts["estimator"] == estimator
    if estimator == "ekf":
        from viip.sim.sensors import SensorModel

        want = SensorModel.ideal() if "--sensor-model" in argv else SensorModel.realistic()
        assert opts["sensor_model"] == want


def test_sensor_model_file_errors_are_one_line(capsys, tmp_path, no_sim):
    bad = tmp_path / "imu.toml"
    bad.write_text("[gyro]\nnoise_density = -1.0\n")
    line = assert_bad(capsys, ["stand", "--estimator", "ekf", "--sensor-model", str(bad), "--out",
                               str(tmp_path / "s")], "--sensor-model", "gyro_noise_density")
    assert "-1.0" in line
    bad.write_text("[gyro]\nwobble = 1\n")
    assert_bad(capsys, ["stand", "--estimator", "ekf", "--sensor-model", str(bad), "--out", str(tmp_path / "s")],
               "--sensor-model", "gyro.wobble")


def _ran(capsys, tmp_path, argv, files):
    out = tmp_path / "run"
    rc = main([*argv, "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "ok"
    for f in files:
        assert (out / f).is_file(), f
    return metrics, text


def test_stand_runs(capsys, tmp_path):
    m, text = _ran(capsys, tmp_path, ["stand", "--duration", "0.5", "--quiet"],
                   ("log.npz", "config.json", "loci.png"))
    assert m["com_height_error_final_m"] < 1e-3 and "stand: ok" in text


def test_jump_runs(capsys, tmp_path):
    m, text = _ran(capsys, tmp_path, ["jump", "--quiet"], ("log.npz", "grf.png", "loci.png", "snapshots.png"))
    assert abs(m["apex_error_m"]) <= 2e-3 and "jump: ok" in text


def test_jump_runs_on_the_estimator(capsys, tmp_path):
    """--estimator ekf: the realistic sensors, the estimate in the log and estimate.png, the
    estimate's errors printed with the verdict."""
    m, text = _ran(capsys, tmp_path, ["jump", "--estimator", "ekf", "--seed", "4", "--quiet"],
                   ("log.npz", "estimate.png", "grf.png"))
    assert m["verdict"] == "pass" and "estimate: base velocity error RMS" in text
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["estimator"] == "ekf" and cfg["seed"] == 4 and cfg["sensor_model"].startswith("BMI088")
    # viip plot redraws estimate.png too, next to its name: a symlink there is replaced, not followed
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    (tmp_path / "run" / "estimate.png").unlink()
    (tmp_path / "run" / "estimate.png").symlink_to(victim)
    assert main(["plot", str(tmp_path / "run")]) == 0
    assert "estimate.png" in capsys.readouterr().out
    assert victim.read_text() == "keep" and not (tmp_path / "run" / "estimate.png").is_symlink()


@pytest.mark.parametrize("model", ["robot", "pointmass"])
def test_step_runs(capsys, tmp_path, model):
    # hoap1 steps the paper's 0.02 m: its kick, like the point mass's, lifts off 0.7 s after the increment
    duration = "2.0" if model == "robot" else "1.2"
    m, text = _ran(capsys, tmp_path, ["step", "--model", model, "--duration", duration], ("log.npz", "legs.png"))
    assert m["kick_liftoff"] and m["touchdown_time_s"] is not None and "step" in text
