"""The metrics of runs that step, on made-up logs whose answers are known: what counts as a
step, a lift, a slide, a re-lift; the verdict rows."""

import numpy as np
import pytest

from viip.analysis.stepping import capture_points, sole_slip, step_table, stepping_metrics
from viip.analysis.verdict import stepped_stand_targets, walk_targets
from viip.analysis.walk import relift_or_scuff

N = 1000


def _log():
    t = np.arange(N) * 1e-3
    sole = np.zeros((N, 2, 3))
    sole[:, 0, 1], sole[:, 1, 1] = 0.039, -0.039
    com = np.zeros((N, 3))
    com[:, 2] = 0.22
    return {"t": t, "sole_pos": sole, "contact": np.ones((N, 2), bool), "floor_z": np.zeros(N),
            "com": com, "com_vel": np.zeros((N, 3)), "sole_fz": np.full((N, 2), 29.4), "mass": 6.0, "g": 9.81,
            "sole_half_extents": np.array([0.0475, 0.031]), "sole_yaw": np.zeros((N, 2)),
            "swing_leg": np.full(N, np.nan), "landing_target": np.full((N, 2), np.nan)}


def test_a_step_and_a_lift():
    log = _log()
    # the controller steps the left leg from tick 300: its sole leaves 310-460, lands 0.1 m ahead
    log["swing_leg"][300:460] = 0.0
    log["landing_target"][300:460] = (0.105, 0.039)
    log["contact"][310:460, 0] = False
    log["sole_pos"][310:460, 0, 2] = 0.01
    log["sole_pos"][460:, 0, 0] = 0.1
    # the right sole leaves the floor for 20 ms at 700 without a step: a lift
    log["contact"][700:720, 1] = False
    rows = step_table(log)
    assert [(r["leg"], r["step"]) for r in rows] == [("left", True), ("right", False)]
    m = stepping_metrics(log, {})
    assert m["steps_taken"] == 1 and m["sole_lifts"] == 1
    s = m["steps"][0]
    assert s["swing_time_s"] == pytest.approx(0.150) and s["clearance_m"] == pytest.approx(0.01)
    assert s["landing_error_m"] == pytest.approx(0.005) and m["last_touchdown_s"] == pytest.approx(0.46)


def test_a_sole_rolling_on_its_edge_is_no_swing():
    log = _log()
    log["sole_pos"][100:400, 1, 2] = 0.003  # its centre up 3 mm, still touching
    assert step_table(log) == []


def test_slip_is_measured_while_down():
    log = _log()
    log["sole_pos"][200:300, 1, 0] = np.linspace(0.0, 0.004, 100)
    assert sole_slip(log) == pytest.approx(0.004)
    log["contact"][300:310, 1] = False  # lifted and put down elsewhere: a new stretch
    log["sole_pos"][310:, 1, 0] = 0.05
    assert sole_slip(log) == pytest.approx(0.004)


def test_relift_outside_a_step_and_a_scuff_inside_one():
    log = _log()
    log["swing_leg"][300:460] = 0.0
    log["contact"][310:460, 0] = False
    assert relift_or_scuff(log) is False
    log["contact"][380:390, 0] = True  # touched the floor in the middle of its swing
    assert relift_or_scuff(log) is True
    log = _log()
    log["contact"][600:606, 1] = False  # 6 ms off while no step of it was decided
    assert relift_or_scuff(log) is True


def test_a_landing_on_the_heel_is_no_relift():
    """After its step the left sole carries 30 N with its centre 1.05 mm up for 40 ms (on its
    heel, as hoap1's walk on the estimator sets it down): on the floor; unloaded, a relift."""
    log = _log()
    log["swing_leg"][300:460] = 0.0
    log["contact"][310:460, 0] = False
    log["sole_pos"][460:500, 0, 2] = 1.05e-3
    assert relift_or_scuff(log) is False
    log["sole_fz"][470:480, 0] = 0.0
    assert relift_or_scuff(log) is True


def test_capture_point_of_the_truth():
    log = _log()
    log["com_vel"][:, 0] = 0.3
    assert capture_points(log)[0] == pytest.approx((0.3 / np.sqrt(9.81 / 0.22), 0.0))


def test_verdict_rows_of_a_stand_that_stepped_and_of_a_walk():
    m = {"final_com_error_m": 0.0015, "sole_slip_max_m": 0.002, "landing_error_max_m": 0.008}
    rows = stepped_stand_targets(m, {})
    assert all(r["ok"] for r in rows.values()) and set(rows) == {"final_com_error_m", "sole_slip_max_m",
                                                                "landing_error_max_m"}
    rows = stepped_stand_targets({**m, "final_com_error_m": 0.003}, {})
    assert rows["final_com_error_m"]["ok"] is False
    w = {"steps_taken": 11, "relift_or_scuff": False, "max_step_time_s": 0.3, "end_error_m": 0.004, **m}
    assert all(r["ok"] for r in walk_targets(w, {"steps": 10}).values())
    assert walk_targets({**w, "steps_taken": 10}, {"steps": 10})["steps_taken"]["ok"] is False
    assert walk_targets({**w, "max_step_time_s": 0.61}, {"steps": 10})["max_step_time_s"]["ok"] is False


def test_a_point_the_controller_chose_on_the_estimate_is_scored_where_it_is():
    """On a run with the estimator the controller's world is the estimator's: x = y = 0 and
    heading 0 at the base where it started. A landing point or a walk's end it chose is put
    into the simulator's world by that start (config ``truth_start_heading``, ``_pos``);
    without them (the ideal estimator) the worlds are one."""
    from viip.analysis.estimate import controller_xy_in_truth

    cfg = {"truth_start_heading": np.pi / 2, "truth_start_pos": [1.0, 2.0]}
    assert np.allclose(controller_xy_in_truth([1.0, 0.0], cfg), [1.0, 3.0])  # turned 90 deg, then moved
    pts = np.array([[0.0, 0.0], [0.0, 1.0]])
    assert np.allclose(controller_xy_in_truth(pts, cfg), [[1.0, 2.0], [0.0, 2.0]])
    assert np.array_equal(controller_xy_in_truth(pts, {}), pts)
