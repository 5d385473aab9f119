"""Reactive MVIIP steps and walking on the whole hoap1 in MuJoCo (docs/step.md, "Reactive
steps" and "Walking"), scored from simulator truth (``viip.analysis.stepping``, ``walk``).

Stand, 10 ms pushes at the torso 1 s in: a push standing can stop takes no step (<= 1.5 N s
sideways, <= 1.2 N s fore-aft) and up to 1.0 N s sideways no sole unloads; 3.0 N s forward
and backward end standing after steps (the COG within 2 mm of its reference over the final
soles 2 s after the last touchdown, no sole sliding 5 mm, every landing within 10 mm of
the point chosen), where the same stand without steps falls; so do 3.0 N s at 45 and 135 deg
(the free right leg steps in front of / behind the loaded left sole). Walk: 10 steps of 0.03 m
with every target of the walk's verdict; a 1.5 N s push in the fifth step's single
support is absorbed. A jump whose stand after the landing is pushed forward steps.
"""

import math
import json

import numpy as np
import pytest

from viip.cli import main
from viip.log import load_log
from viip.model.loading import load_robot
from viip.sim.scenarios import run_jump, run_stand, run_walk

pytestmark = pytest.mark.closed_loop


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def _stand(robot, path, push, direction, max_steps=4, duration=3.5):
    res = run_stand(robot, path, push=push, push_dir=direction, duration=duration, max_steps=max_steps,
                    plots=False, progress=False)
    return res, load_log(path)


@pytest.mark.parametrize("push, direction", [(1.5, "+y"), (1.5, "-y"), (1.2, "+x"), (1.2, "-x"), (1.2, "45")])
def test_no_needless_steps(robot, tmp_path, push, direction):
    res, log = _stand(robot, tmp_path, push, direction, duration=2.0)
    assert res.status == "ok", res.reason
    assert res.metrics["steps_taken"] == 0 and not np.any(log.step_decision == 1.0) and not log.config["step_log"]


@pytest.mark.parametrize("seed", [1, 4])
def test_velocity_noise_starts_no_step_when_the_decision_is_confirmed(robot, tmp_path, seed):
    """0.1 m/s of white noise on the measured base velocity puts the capture point 15 mm
    (1 sigma) off on single ticks: deciding on the first tick outside, a 2 s stand takes
    steps (4-6 in 3 s, docs/step.md); with confirm = 2 ms (the capture point outside on
    three ticks in a row) it takes none, and a 3.0 N s forward push is still caught."""
    from viip.schemes.reactive import ReactiveStepping

    def stand(path, push, confirm):
        return run_stand(robot, path, push=push, push_dir="+x", duration=2.0, base_vel_noise=0.1 if not push else 0.0,
                         seed=seed, max_steps=4, plots=False, progress=False,
                         stepping=ReactiveStepping(4, confirm=confirm))

    eager = stand(tmp_path / "eager", 0.0, 0.0)
    assert eager.metrics["steps_taken"] >= 1  # the noise alone starts steps
    calm = stand(tmp_path / "calm", 0.0, 0.002)
    assert calm.status == "ok" and calm.metrics["steps_taken"] == 0, calm.metrics
    pushed = stand(tmp_path / "pushed", 3.0, 0.002)
    assert pushed.status == "ok" and pushed.metrics["steps_taken"] >= 1, pushed.reason


@pytest.mark.parametrize("direction", ["+y", "-y"])
def test_a_small_sideways_push_keeps_both_soles_loaded(robot, tmp_path, direction):
    """1.0 N s: no sole unloads or rises (5 ms under 1 % of the weight or 1 mm up). Without
    steps (the full polygon, the stiffer law) the far sole rises 1.3 mm for 74 ms."""
    res, _ = _stand(robot, tmp_path, 1.0, direction, duration=2.0)
    assert res.status == "ok" and res.metrics["foot_lifted"] is False and res.metrics["steps_taken"] == 0


def test_the_capture_point_is_logged_from_the_measured_state(robot, tmp_path):
    """The logged capture point is p + p'/omega, omega = sqrt(g / h), of the COG the
    controller measured; with ideal sensing that is the truth's to 0.2 mm (the truth's COG
    velocity is MuJoCo's subtree velocity at the start of the last 0.5 ms physics substep:
    a COG accelerating at a m/s^2 differs by a 0.5 ms / omega, 0.1 mm at 1.4 m/s^2)."""
    res, log = _stand(robot, tmp_path, 1.0, "+y", duration=1.3)
    h = log.com[:, 2] - log.floor_z
    xi = log.com[:, :2] + log.com_vel[:, :2] / np.sqrt(9.81 / h)[:, None]
    calm = (log.t < 1.0) | (log.t > 1.1)  # not while the push's 400 N acts
    assert np.nanmax(np.abs(log.capture_point - xi)[log.t < 1.0]) < 1e-5  # standing still
    assert np.nanmax(np.abs(log.capture_point - xi)[calm]) < 2e-4


@pytest.fixture(scope="module", params=[0.0, 180.0])
def stepped(robot, request, tmp_path_factory):
    d = tmp_path_factory.mktemp("stepped")
    res, log = _stand(robot, d, 3.0, str(request.param))
    return request.param, res, log


def test_a_large_fore_aft_push_is_caught_by_a_step(stepped):
    direction, res, log = stepped
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["steps_taken"] >= 1 and m["verdict"] == "pass", m["targets"]
    assert m["final_com_error_m"] <= 2e-3 and m["sole_slip_max_m"] <= 5e-3 and m["landing_error_max_m"] <= 0.010
    first = m["steps"][0]
    # the step lands on the side of the push, the swing lifts the sole and is short
    assert math.copysign(1.0, first["landed"][0] - 0.01) == math.copysign(1.0, math.cos(math.radians(direction)))
    assert first["clearance_m"] >= 5e-3 and first["swing_time_s"] <= 0.25
    # the decision is logged: stepping with that leg towards the landing point chosen
    k = 0 if first["leg"] == "left" else 1
    assert np.any((log.step_decision == 1.0) & (log.swing_leg == k))


@pytest.mark.parametrize("direction", [45.0, 135.0])
def test_a_diagonal_push_is_caught_by_a_step_in_front_of_or_behind_the_loaded_sole(robot, tmp_path, direction):
    """3.0 N s at 45 / 135 deg loads the left sole; the free right leg lands ahead of / behind
    it, nearer its line than the soles' width (StepReach.clear_narrow, docs/step.md) and
    catches it in one step: standing at the end, the COG within 2 mm of its reference 2 s
    after the touchdown (measured 0.35 / 0.25 mm), no sole sliding 5 mm (4.1 / 4.6 mm), the
    landing within 10 mm of the point chosen (4.0 / 8.8 mm). Before, the right leg's first
    step left the capture point 3-5 mm outside and it fell."""
    res, log = _stand(robot, tmp_path, 3.0, str(direction))
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["verdict"] == "pass", m["targets"]
    assert m["steps_taken"] >= 1
    assert m["final_com_error_m"] <= 2e-3 and m["sole_slip_max_m"] <= 5e-3 and m["landing_error_max_m"] <= 0.010
    first, plan = m["steps"][0], log.config["step_log"][0]
    assert first["leg"] == "right" and plan["support"] == "left" and plan["near"]
    ahead = math.copysign(1.0, math.cos(math.radians(direction)))
    left_sole = np.asarray(log.sole_pos)[0, 0, :2]
    # clear of the left sole along x and nearer its line than the soles' width plus the gap
    assert (first["landed"][0] - left_sole[0]) * ahead >= 0.10 and left_sole[1] - first["landed"][1] < 0.07


def test_without_steps_the_same_push_falls(robot, tmp_path):
    res, _ = _stand(robot, tmp_path, 3.0, "0", max_steps=0)
    assert res.status == "fell"


@pytest.fixture(scope="module")
def walk(robot, tmp_path_factory):
    d = tmp_path_factory.mktemp("walk")
    return run_walk(robot, d, steps=10, step_length=0.03, plots=False, progress=False), d


def test_walk_meets_its_targets(walk):
    res, d = walk
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["verdict"] == "pass", m["targets"]
    assert m["steps_taken"] == 11 and m["relift_or_scuff"] is False and m["max_step_time_s"] <= 0.6
    assert m["end_error_m"] <= 5e-3 and m["com_travel_m"] == pytest.approx(0.30, abs=5e-3)


def test_walk_keeps_its_height(walk):
    """Each step raises S's neutral length over the *stand height*, not over the length it
    has (a bug: raised over its own length, the COG climbed 10 mm a step and took off)."""
    res, d = walk
    log = load_log(d)
    h = log.com[:, 2] - log.floor_z
    assert np.max(np.abs(h - 0.22)) <= 0.02
    cfg = log.config
    assert cfg["steps"] == 10 and len(cfg["step_log"]) == 11  # the run's N, not the step records


@pytest.mark.parametrize("direction", ["+y", "-y"])
def test_walk_absorbs_a_push_in_the_fifth_steps_single_support(robot, tmp_path, direction):
    """1.5 N s sideways while the fifth step swings (towards the swing side, +y, and towards
    the stance side, -y): every step is taken and the walk ends on its end point."""
    res = run_walk(robot, tmp_path, push=1.5, push_time=1.15, push_dir=direction, plots=False, progress=False)
    log = load_log(tmp_path)
    fifth = log.config["step_log"][4]
    assert fifth["liftoff"] < 1.15 < fifth["touchdown"]  # the push came in its swing
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["steps_taken"] >= 11 and m["end_error_m"] <= 5e-3 and m["max_step_time_s"] <= 0.6


def test_jump_steps_after_a_push_on_its_landing(robot, tmp_path):
    """Pushed forward 2.5 N s 50 ms after the touchdown, the jump steps in its stand and
    stands (its sideways 1.5 N s needs no step: the landing spring's 2-3 m g brakes it)."""
    res = run_jump(robot, tmp_path, push=2.5, push_dir="0", push_after_touchdown=0.05, max_steps=4,
                   plots=False, progress=False)
    assert res.status == "ok", res.reason
    assert res.metrics["steps_taken"] >= 1 and res.metrics["landing_error_max_m"] <= 0.010


def test_the_walk_on_the_estimator_lands_where_it_aimed(capsys, tmp_path):
    """A 2-step walk on the EKF: its landing points are chosen in the estimator's world (the
    base 4.1 mm from the truth's origin in x at the start) and scored in the truth's through
    that start: 3.2-6.3 mm, the ideal estimator's 6.5 mm at most. Scored in the truth's world
    unmoved they read 6.5-10.4 mm (10 mm is the target)."""
    out = tmp_path / "w"
    assert main(["walk", "--steps", "2", "--estimator", "ekf", "--out", str(out), "--quiet", "--no-plots"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["verdict"] == "pass" and m["landing_error_max_m"] < 0.0075 and m["end_error_m"] < 0.002
    cfg = json.loads((out / "config.json").read_text())
    assert abs(cfg["truth_start_pos"][0]) > 0.002  # the offset the scoring removes is there


def test_cli_walk_and_stand_angles(capsys, tmp_path):
    out = tmp_path / "w"
    rc = main(["walk", "--steps", "2", "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0, text
    for f in ("log.npz", "config.json", "metrics.json", "loci.png", "snapshots.png"):
        assert (out / f).is_file(), f
    assert json.loads((out / "metrics.json").read_text())["verdict"] == "pass"
    rc = main(["stand", "--push", "0.5", "--push-dir", "-45", "--duration", "1.5", "--out", str(tmp_path / "s"),
               "--quiet"])
    cfg = json.loads((tmp_path / "s" / "config.json").read_text())
    assert cfg["push_dir"] == "-45" and cfg["max_steps"] == 4


@pytest.mark.parametrize("argv, opt, value", [
    (["walk", "--steps", "0"], "--steps", "0"), (["walk", "--steps", "x"], "--steps", "x"),
    (["walk", "--step-length", "0.2"], "--step-length", "0.2"), (["walk", "--turn", "nan"], "--turn", "nan"),
    (["walk", "--step-width", "-0.1"], "--step-width", "-0.1"), (["walk", "--step-width", "0.25"], "--step-width", "0.25"),
    (["walk", "--step-length", "-0.06"], "--step-length", "-0.06"), (["stand", "--max-steps", "-1"], "--max-steps", "-1"),
    (["stand", "--push-dir", "north"], "--push-dir", "north"), (["stand", "--push-dir", "inf"], "--push-dir", "inf"),
])
def test_bad_input_is_one_line(capsys, tmp_path, argv, opt, value):
    rc = main([*argv, "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and opt in err[0] and value in err[0] and "Traceback" not in err[0]
    assert not (tmp_path / "r").exists()
