"""The paper's Section 4 jump, closed loop in MuJoCo (issue: VIIP jumping).

Targets checked from simulator truth through the one metrics function (analysis.jump),
on the default jump and on the jumps onto a floor moved +-20 mm unknown to the controller:
apex within 2 mm of z_lo + z_H; lift-off speed within 0.2 % of sqrt(2 g z_H) (Eq. 10-11);
landing depth within 3 mm (Eq. 12); no re-flight, no foot lift; settled within 0.5 s;
filtered peak GRF within 15 % of the touchdown spring's 1 + v^2/(g z_d); ZMP >= 3 mm inside
the support polygon; horizontal drift <= 5 mm. And the phase machine: detachment commanded
at z_lo, touchdown from the ankle force sensors, no COG block in the air.
"""

import math

import numpy as np
import pytest

from viip.cli import main
from viip.sim.scenarios import run_jump
from viip.log import load_log
from viip.model.loading import load_robot

#: a closed loop in MuJoCo: run on both tick paths (make test also runs it with VIIP_NO_CORE=1)
pytestmark = pytest.mark.closed_loop

G = 9.81


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.fixture(scope="module")
def default_jump(robot, tmp_path_factory):
    out = tmp_path_factory.mktemp("jump")
    res = run_jump(robot, out, plots=False, progress=False)
    return res, load_log(out)


def check_jump_targets(res, z_H=0.05):
    """The jump's targets, each derived from the paper's equations (see the module docstring)."""
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["took_off"]
    assert abs(m["apex_error_m"]) <= 2e-3
    v_plan = math.sqrt(2 * G * z_H)  # Eq. (10)-(11): the spring's energy becomes m g z_H
    assert m["planned_liftoff_velocity_mps"] == pytest.approx(v_plan, rel=1e-9)
    assert m["liftoff_velocity_mps"] == pytest.approx(v_plan, rel=0.002)
    assert abs(m["landing_depth_error_m"]) <= 3e-3
    assert m["reflight"] is False and m["foot_lift_after_touchdown"] is False
    assert m["settle_time_s"] is not None and m["settle_time_s"] <= 0.5
    # Eq. (12): 1 + v_td^2 / (g z_d) body weights, v_td the measured fall onto the real floor
    assert m["peak_grf_filtered_bw"] == pytest.approx(m["model_peak_grf_bw"], rel=0.15)
    assert m["zmp_margin_min_m"] >= 3e-3
    assert m["com_horizontal_drift_m"] <= 5e-3
    assert m["peak_torque_ratio"] <= 1.0 + 1e-9
    # settles at the landing height above the floor it landed on
    assert m["final_com_height_m"] == pytest.approx(0.22, abs=2e-3)


def test_default_jump_meets_the_targets(default_jump):
    res, log = default_jump
    check_jump_targets(res)
    v_plan = math.sqrt(2 * G * 0.05)
    # the flight is a real flight: ballistic time 2 v / g within 10 %
    assert res.metrics["flight_time_s"] == pytest.approx(2 * v_plan / G, rel=0.1)


def test_phase_switches_are_triggered_by_measured_state(default_jump):
    res, log = default_jump
    names = list(log.phase_names)
    ph = log.phase
    h = log.com[:, 2] - log.floor_z
    aerial = np.flatnonzero(ph == names.index("aerial"))
    liftoff = np.flatnonzero(ph == names.index("liftoff"))
    # detachment is commanded when the COG reaches z_lo (the controller's estimate equals truth here)
    assert h[liftoff[-1]] < 0.22 <= h[aerial[0]] + 1e-3
    # no aerial tick carries the COG block (Section 3: the COG is uncontrollable in the air)
    icog = list(log.residual_names).index("cog")
    assert np.all(np.isnan(log.residual[aerial, icog]))
    assert np.all(np.isfinite(log.residual[liftoff, icog]))
    # touchdown (landing phase) starts within 3 ms of the first true contact after the flight
    landing = np.flatnonzero(ph == names.index("landing"))
    contact = log.contact.any(axis=1)
    airborne = aerial[0] + np.flatnonzero(~contact[aerial[0]:])[0]
    flight_end = airborne + np.flatnonzero(contact[airborne:])[0]
    assert 0 <= landing[0] - flight_end <= 3
    # landing ends when the compression stops: the COG's vertical speed crosses zero there
    stand = np.flatnonzero(ph == names.index("stand"))
    assert log.com_vel[stand[0] - 1, 2] < 0.0 and abs(log.com_vel[stand[0], 2]) < 0.01


@pytest.mark.parametrize("offset", [-0.02, 0.02])
def test_unknown_ground_offset(robot, tmp_path, offset):
    """The floor moves at the apex, unknown to the controller: every jump target holds."""
    res = run_jump(robot, tmp_path, ground_offset=offset, plots=False, progress=False)
    check_jump_targets(res)
    # the touchdown spring was designed for the actual fall: faster onto a lower floor
    v_fall = math.sqrt(2 * G * (0.05 - offset))
    assert res.metrics["model_peak_grf_bw"] == pytest.approx(1 + v_fall ** 2 / (G * 0.05), rel=0.05)


def test_infeasible_jump_is_refused_before_the_run(tmp_path, capsys):
    rc = main(["jump", "--jump-height", "0.12", "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "--jump-height" in err[0] and "N m" in err[0] and "limit" in err[0]
    assert not (tmp_path / "r").exists()
