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
    (["--ground-offset", "-0.05"], "--ground-offset", "-0.05"),
    (["--ground-offset", "nan"], "--ground-offset", "nan"),
    (["--jump-height", "0.12"], "--jump-height", "0.12"),                          # over the knee torque
    (["--liftoff-height", "0.5"], "--liftoff-height", "0.5"),                      # no posture reaches it
    (["--dt", "0.0007"], "--dt", "0.0007"),
])
def test_jump_inconsistent_or_infeasible(capsys, tmp_path, argv, opt, value):
    assert_bad(capsys, ["jump", *argv, "--out", str(tmp_path / "r")], opt, value)
    assert not (tmp_path / "r").exists()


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
])
def test_step_inconsistent(capsys, tmp_path, argv, opt):
    assert_bad(capsys, ["step", *argv, "--out", str(tmp_path / "s")], opt)
    assert not (tmp_path / "s").exists()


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


@pytest.mark.parametrize("model", ["robot", "pointmass"])
def test_step_runs(capsys, tmp_path, model):
    m, text = _ran(capsys, tmp_path, ["step", "--model", model, "--duration", "1.2"], ("log.npz", "legs.png"))
    assert m["kick_liftoff"] and m["touchdown_time_s"] is not None and "step" in text
