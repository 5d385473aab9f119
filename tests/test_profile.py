"""Robot profiles (viip.model.profile): hoap1 keeps its tuned numbers, the scaling rules
give them back at hoap1's own size, and a profile written as TOML reads back the same."""

import math
import sys
from pathlib import Path

import pytest

from viip.laws.mviip.step_design import StepDesign
from viip.model.loading import load_robot
from viip.model.profile import (HOAP1_STEP, HOAP1_STEP_DESIGN, HOAP1_TASKS, derive_profile, load_profile,
                                load_with_profile, scaled_step_design, scaled_tasks, stance_omega, stand_stiffness,
                                step_increment, to_toml, SCALED_INCREMENT)
from viip.schemes.base import TaskGains

G = 9.81


def _erd() -> Path | None:
    for base in [Path(p) for p in sys.path if p]:
        cand = base / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if cand.is_dir():
            return cand
    return None


ERD = _erd()


def test_hoap1_keeps_its_tuned_numbers():
    prof = derive_profile(load_robot("hoap1"))
    assert prof.scale == 1.0 and prof.standing_height == 0.22
    assert prof.task_gains().as_dict() == TaskGains().as_dict()
    # the design run_step uses on hoap1: StepDesign's defaults with the centripetal+pid law
    assert StepDesign(increment=0.012, **prof.step_design) == StepDesign(increment=0.012,
                                                                          support_law="centripetal+pid")
    assert prof.step == HOAP1_STEP


def test_the_rules_give_hoap1_back_at_its_own_size():
    assert scaled_tasks(1.0, 1.0) == HOAP1_TASKS
    d = scaled_step_design(6.0, G, 1.0, HOAP1_STEP["height"], HOAP1_STEP["stance"])
    assert d["k_stand"] == pytest.approx(HOAP1_STEP_DESIGN["k_stand"], rel=1e-9)
    assert {k: v for k, v in d.items() if k != "k_stand"} == {k: v for k, v in HOAP1_STEP_DESIGN.items()
                                                              if k != "k_stand"}
    # the other robots keep the share hoap1's 0.012 m had; hoap1 itself steps the paper's 0.02 m
    frac = SCALED_INCREMENT / step_increment(HOAP1_STEP["height"], HOAP1_STEP["stance"], 1.0)
    assert frac == pytest.approx(0.522, abs=1e-3) and HOAP1_STEP["increment"] == 0.02


def test_scaling_rules():
    """Rates 1/sqrt(s); attitude and posture weights s^2; momentum weight 1/(mu s)^2; the
    stance stiffness of a geometrically similar robot scales as a stiffness, mass / s."""
    s, mu = 4.0, 15.0
    t = scaled_tasks(s, mu)
    assert t["k_attitude"] == pytest.approx(HOAP1_TASKS["k_attitude"] / 2.0)
    assert t["w_attitude"] == pytest.approx(16.0) and t["w_posture"] == pytest.approx(16.0)
    assert t["w_ang_mom"] == pytest.approx(HOAP1_TASKS["w_ang_mom"] / 3600.0)
    w = stance_omega(6.0, G, 4000.0, 0.2, 0.1)
    k = stand_stiffness(6.0 * mu, G, 0.2 * s, 0.1 * s, w / math.sqrt(s))
    assert k == pytest.approx(4000.0 * mu / s, rel=1e-9)
    assert stance_omega(6.0 * mu, G, k, 0.2 * s, 0.1 * s) == pytest.approx(w / math.sqrt(s), rel=1e-9)


@pytest.mark.skipif(ERD is None, reason="example-robot-data not installed")
def test_a_written_profile_reads_back(tmp_path):
    robot = load_with_profile(ERD / "talos_data/robots/talos_reduced.urdf")
    prof = robot.profile
    assert prof.feet == {"left": "left_sole_link", "right": "right_sole_link"}  # the file's names
    path = tmp_path / "talos.viip.toml"
    path.write_text(to_toml(prof))
    back = load_profile(path)
    for key in ("jump", "step", "tasks", "step_design", "feet"):
        assert getattr(back, key) == getattr(prof, key), key
    edited = path.read_text().replace(f"clearance = {prof.step_design['clearance']!r}", "clearance = 0.03")
    path.write_text(edited)
    again = load_with_profile(path)
    assert again.profile.step_design["clearance"] == 0.03
    assert again.profile.step_design["k_stand"] == pytest.approx(prof.step_design["k_stand"])


@pytest.mark.skipif(ERD is None, reason="example-robot-data not installed")
def test_the_standing_height_is_one_the_robot_stands_at():
    """Bug: romeo_laas_small's seed posture puts its COG 0.7484 m above the soles, off their
    midpoint; centred, with the pelvis upright, the posture search reaches 0.747 m at most,
    so every default `viip stand` on it was refused ("reachable: about 0.695 to 0.747 m").
    The profile's standing height is the highest reachable one, within 2 mm of the edge."""
    from viip.errors import PostureError
    from viip.model.posture import standing_posture
    robot = load_robot(str(ERD / "romeo_description/urdf/romeo_laas_small.urdf"), sole_size=(0.22, 0.12))
    with pytest.raises(PostureError):
        standing_posture(robot, robot.standing_height)
    h = derive_profile(robot).standing_height
    standing_posture(robot, h)
    assert robot.standing_height - 0.005 < h < robot.standing_height
    with pytest.raises(PostureError):
        standing_posture(robot, h + 0.002)
