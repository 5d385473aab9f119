"""Talos and Unitree G1 (example-robot-data, as shipped) under their derived profiles:
standing, a push, the paper's jump scaled (or the largest the limits allow) and the step,
as ``viip stand|jump|step --robot FILE`` runs them. docs/robots.md has the numbers.

Skipped when example-robot-data is not installed.
"""

import math
import sys
from pathlib import Path

import pytest

from viip.feasibility import check_jump, default_jump_design
from viip.model.profile import load_with_profile
from viip.sim.scenarios import run_jump, run_stand, run_step
from viip.sim.trials import margins_missed, trial_limit, tried_default_jump

pytestmark = pytest.mark.closed_loop


def _erd() -> Path | None:
    for base in [Path(p) for p in sys.path if p]:
        cand = base / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if cand.is_dir():
            return cand
    return None


ERD = _erd()
FILES = {"talos": "talos_data/robots/talos_reduced.urdf", "g1": "g1_description/urdf/g1_29dof_rev_1_0.urdf"}
#: robots the issue does not name, tried in their own tests: (file, load_with_profile options)
OTHERS = {"icub": ("icub_description/robots/icub_reduced.urdf", {"sole_size": (0.12, 0.05)})}
needs_erd = pytest.mark.skipif(ERD is None, reason="example-robot-data not installed")
ROBOTS = [pytest.param(k, marks=needs_erd) for k in FILES]
_loaded = {}


def _robot(name):
    if name not in _loaded:
        path, options = OTHERS[name] if name in OTHERS else (FILES[name], {})
        _loaded[name] = load_with_profile(ERD / path, **options)
    return _loaded[name]


def _stand(robot, out, **kw):
    prof = robot.profile
    return run_stand(robot, out, height=prof.standing_height, gains=prof.joint_gains("contact"),
                     tasks=prof.task_gains(), plots=False, progress=False, **kw)


@pytest.mark.parametrize("name", ROBOTS)
def test_stands_at_its_height(name, tmp_path):
    """1 s at the standing height: within 1 mm, both soles down, the ZMP inside."""
    res = _stand(_robot(name), tmp_path, duration=1.0)
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["com_height_error_final_m"] < 1e-3
    assert m["foot_lifted"] is False
    assert m["zmp_margin_min_m"] > 0.0


@pytest.mark.parametrize("name", ROBOTS)
def test_recovers_from_a_scaled_push(name, tmp_path):
    """0.3 N s x (mass / 6 kg) sideways: back within 1 mm of the height 2 s later, no foot lift."""
    robot = _robot(name)
    push = 0.3 * robot.mass / 6.0
    res = _stand(robot, tmp_path, duration=2.25, push=push, push_time=0.2, push_dir="+y")
    m = res.metrics
    assert m["verdict"] == "pass", m["targets"]
    assert m["max_com_horizontal_excursion_m"] > 1e-3  # the push moved it


def _scaled_jump(robot, out):
    """The CLI's default jump: the profile's heights, or where the limits refuse them the
    searched design with the largest jump they allow (``default_jump_design``), tried first
    and, where it does not land, the largest that does (``viip.sim.trials``)."""
    prof, J = robot.profile, robot.profile.jump
    timing = {"stoop_time": J["stoop_time"], "stand_omega": J["stand_omega"]}
    kw = dict(gains=prof.joint_gains("contact"), aerial_gains=prof.joint_gains("aerial"), tasks=prof.task_gains())
    D = tried_default_jump(robot, default_jump_design(robot), kw | {"scheme_kwargs": timing})
    plan = check_jump(robot, D["liftoff_height"], D["stoop_depth"], D["jump_height"], D["landing_depth"],
                      D["landing_height"])
    if trial_limit(D) is not None:
        plan["trial"] = trial_limit(D)
    res = run_jump(robot, out, liftoff_height=D["liftoff_height"], stoop_depth=D["stoop_depth"],
                   jump_height=D["jump_height"], landing_depth=D["landing_depth"], landing_height=D["landing_height"],
                   plots=False, progress=False, config_extra={"plan": plan},
                   scheme_kwargs=timing | {"landing_omega": D["landing_omega"]}, **kw)
    return D, plan, res


@needs_erd
def test_talos_jumps_half_its_scaled_height_from_a_deeper_liftoff(tmp_path):
    """The scaled 0.199 m needs 2.3x the knee's 7 rad/s at the scaled lift-off height. From a
    lower lift-off (a more bent knee: more COG speed per knee speed) the limits allow more
    than half of it; that jump lands in its one trial and in the run with every target met,
    and the run nears the knee speed limit that refused the scaled one."""
    robot = _robot("talos")
    J = robot.profile.jump
    D, plan, res = _scaled_jump(robot, tmp_path)
    assert D["refused"] is not None and "rad/s at leg_left_4_joint" in str(D["refused"])
    assert D["trials"].simulated == 1 and D["trials"].trials[0]["ok"]
    assert D["jump_height"] >= 0.5 * J["jump_height"]
    assert D["liftoff_height"] < J["liftoff_height"]
    assert D["landing_height"] < D["liftoff_height"]
    m = res.metrics
    assert m["verdict"] == "pass", {k: v for k, v in m["targets"].items() if not v["ok"]}
    assert m["limits_used"]["liftoff_speed"]["joint"] == "leg_left_4_joint"
    assert m["limits_used"]["liftoff_speed"]["run_peak"] >= 0.8
    assert m["apex_error_m"] == pytest.approx(0.0, abs=2e-3)
    assert m["settle_time_s"] < 0.8  # the raised landing frequency's budget: half of what the 1 s leaves


@needs_erd
def test_g1_jumps_the_largest_design_that_lands_in_its_trials(tmp_path):
    """G1's limits allow the full scaled 0.155 m from 0.661 m (the knee speed binds above
    it), but its zero-momentum squat leans the upper body and the 35 N m waist pitch
    saturates while the lift-off straightens it: that trial faults (docs/robots.md). The
    trials find the largest design that lands with their margin, more than half the scaled
    height; the larger one they refuse saturates the waist pitch, and so nearly does the run."""
    robot = _robot("g1")
    H = robot.profile.jump["jump_height"]
    D, plan, res = _scaled_jump(robot, tmp_path)
    assert D["refused"] is not None and "rad/s at left_knee_joint" in str(D["refused"])
    first = D["trials"].trials[0]
    assert not first["ok"] and first["design"]["jump_height"] == pytest.approx(H)
    assert D["landed"] and D["jump_height"] >= 0.5 * H
    above = D["trial_refusal"]
    assert above is not None and above["design"]["jump_height"] > D["jump_height"]
    assert plan["trial"]["joint"] == "waist_pitch_joint"
    m = res.metrics
    assert m["verdict"] == "pass", {k: v for k, v in m["targets"].items() if not v["ok"]}
    assert m["limits_used"]["trial"]["joint"] == "waist_pitch_joint"
    assert m["limits_used"]["trial"]["run_peak"] >= 0.8
    assert _margins_missed(m, D, robot) == {}


def _margins_missed(m, D, robot):
    """What the run misses of the trials' margin (it is the trial that chose it: nothing)."""
    import numpy as np
    return margins_missed(m, D["jump_height"], float(np.min(robot.sole_half_extents)))


@pytest.mark.parametrize("name", ROBOTS)
def test_steps_in_place(name, tmp_path):
    """The step of the profile (design scaled, increment from the stance geometry): kick,
    swing with clearance >= 2.5 % of the standing COG height, land, settle within 1 s."""
    robot = _robot(name)
    prof, P = robot.profile, robot.profile.step
    res = run_step(robot, tmp_path, increment=P["increment"], stance=P["stance"], height=P["height"],
                   gains=prof.joint_gains("step"), tasks=prof.task_gains(), design_kwargs=prof.step_design,
                   plots=False, progress=False)
    m = res.metrics
    assert m["verdict"] == "pass", {k: v for k, v in m["targets"].items() if not v["ok"]}
    assert m["swing_clearance_m"] >= 0.025 * prof.standing_height
    assert math.isfinite(m["settle_time_s"])


@needs_erd
def test_the_walks_ranges_scale_with_the_robot(capsys):
    """--step-width and --step-length are bounded by hoap1's 0.2 m and 0.05 m times the
    robot's scale: 0.3 m apart is refused on hoap1 and taken on Talos (scale 3.6)."""
    from viip.cli import main
    talos = ["--robot", str(ERD / FILES["talos"]), "--feet", "left_sole_link,right_sole_link"]
    assert main(["walk", "--step-width", "0.3", "--check-only"]) == 2
    assert "--step-width: got 0.3 m; must be > 0 and <= 0.2 m" in capsys.readouterr().err
    assert main(["walk", *talos, "--step-width", "0.3", "--step-length", "0.1", "--check-only"]) == 0
    assert main(["walk", *talos, "--step-length", "0.2", "--check-only"]) == 2
    assert "--step-length: got 0.2 m; must be within -0.1" in capsys.readouterr().err


@needs_erd
def test_icub_jumps_with_the_design_its_trials_find(tmp_path, capsys):
    """A humanoid the limits' design fails on (iCub: its 30 N m knees; the 0.031 m jump takes
    off 17 % slow and re-flies): ``viip jump`` without a design tries it, searches, and runs
    a design that lands within the trials' margin (docs/jump.md, "Trials")."""
    import json

    from viip.cli import main
    icub = ["--robot", str(ERD / OTHERS["icub"][0]), "--sole-size", "0.12,0.05"]
    out = tmp_path / "jump"
    assert main(["jump", *icub, "--out", str(out), "--no-plots", "--quiet"]) == 0
    trials = json.loads((out / "config.json").read_text())["design_trials"]
    assert not trials[0]["ok"] and trials[-1]["ok"] and len(trials) > 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["verdict"] == "pass" and _margins_missed(m, {"jump_height": trials[-1]["design"]["jump_height"]},
                                                      _robot("icub")) == {}
    assert "does not land in its trial" in capsys.readouterr().out


@needs_erd
def test_an_upside_down_ankle_sensor_reads_the_load_along_the_sole():
    """iCub's ankle F/T frames point z down (sole <- sensor: diag(1, -1, -1)): the estimator
    takes the forces in the sole frames and the contact load along the sole's normal, so on
    the floor each sole carries a positive share and together most of the weight (all but
    the feet below the sensors and the robot's sag in the 0.2 s it is left unheld); the raw
    sensor z read minus that."""
    import numpy as np

    from viip.estimation.base_state import StateEstimator
    from viip.model.posture import standing_posture
    from viip.sim.harness import MujocoSim

    robot = _robot("icub")
    est = StateEstimator(robot)
    assert est._R_fs is not None and np.allclose(np.abs(np.diagonal(est._R_fs, axis1=1, axis2=2)), 1.0)
    sim = MujocoSim(robot, imu=True)
    sim.set_state(standing_posture(robot, robot.profile.standing_height))
    for _ in range(200):  # settle onto the floor
        sim.step(0.001)
    m = sim.measure()
    est.reset(m)
    est(m)
    weight = robot.mass * robot.gravity
    assert (m.ankle_wrench[:, 2] < 0).all()  # the sensor's own z, pointing down
    for k in range(2):
        assert np.allclose(est._force[k], est._R_fs[k] @ m.ankle_wrench[k, :3], rtol=0, atol=1e-12)
    assert (est._fz > 0.25 * weight).all() and 0.7 < est._fz.sum() / weight < 1.0, est._fz


@needs_erd
def test_icub_stands_on_the_estimator(tmp_path):
    """iCub on the EKF and realistic sensors (1.5 s, no steps): with the load read along the
    sole (above) the footholds hold the estimate; with the raw sensor z the filter had no
    contact, dead-reckoned on the IMU and the robot fell at 1.5 s (height drift -20 mm). Its
    base frame faces back from its feet (heading pi): the estimate is scored in its own
    frame (``truth_in_estimate_frame``), where before its NEES was 0 % inside."""
    res = _stand(_robot("icub"), tmp_path, duration=1.5, estimator="ekf", max_steps=0)
    assert res.status == "ok" and res.metrics["verdict"] == "pass", res.reason
    e = res.metrics["estimate"]
    assert e["base_vel_err_rms"]["contact"] < 0.01 and abs(e["height_drift_m"]) < 0.002
    assert e["horizontal_drift_m"] < 0.005 and abs(e["yaw_drift_rad"]) < 0.01
    assert e["nees_inside_95"] > 0.9
