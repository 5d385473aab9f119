"""The MVIIP step on the whole hoap1 in MuJoCo (issue: stepping, hoap1 part; docs/step.md).

Right leg S, left leg K, feet 0.10 m apart, COG 0.20 m high, centred, at rest; the kick
spring's neutral length raised by the paper's 0.02 m at 0.1 s (the SRV blended over 50 ms, so
that the kick keeps its energy: docs/step.md). Targets, from simulator truth through
``viip.analysis.step.step_metrics``: lift-off (within 0.8 s of the increment at 0.02 m, as on
the point mass; within 0.3 s at 0.012 m with the 20 ms blend it used before); swing
clearance >= 5 mm; S never leaves the floor; no re-flight; the COG height constant within
1 mm over the last 0.5 s and settled within 1 s of touchdown; the ZMP inside the support
polygon; with a 0.03 m step length the robot ends standing on the new stance.
"""

import numpy as np
import pytest

from viip.cli import main
from viip.sim.scenarios import run_step
from viip.log import load_log
from viip.laws.mviip import STEP_PHASES as PHASES
from viip.model.loading import load_robot

#: a closed loop in MuJoCo: run on both tick paths (make test also runs it with VIIP_NO_CORE=1)
pytestmark = pytest.mark.closed_loop


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.fixture(scope="module")
def default_step(robot, tmp_path_factory):
    out = tmp_path_factory.mktemp("step")
    res = run_step(robot, out, plots=False, progress=False)
    return res, load_log(out)


@pytest.fixture(scope="module")
def short_increment(robot, tmp_path_factory):
    out = tmp_path_factory.mktemp("step012")
    return run_step(robot, out, increment=0.012, srv_tau=0.02, plots=False, progress=False)


@pytest.fixture(scope="module")
def long_step(robot, tmp_path_factory):
    out = tmp_path_factory.mktemp("step_fwd")
    res = run_step(robot, out, step_length=0.03, duration=3.0, plots=False, progress=False)
    return res, load_log(out)


def _targets(res, liftoff_s=0.8):
    m = res.metrics
    assert res.status == "ok", res.reason
    assert m["kick_liftoff"] is True
    assert m["liftoff_time_s"] <= liftoff_s
    assert m["swing_clearance_m"] >= 5e-3
    assert m["support_foot_lifted"] is False
    assert m["touchdown_time_s"] is not None and m["reflight"] is False
    assert m["com_height_spread_last_0p5s_m"] <= 1e-3
    assert m["settle_time_s"] is not None and m["settle_time_s"] <= 1.0
    assert m["zmp_margin_min_m"] > 0.0
    assert abs(m["final_com_height_m"] - 0.20) <= 2e-3


def test_default_step_meets_the_targets(default_step):
    """The paper's 0.02 m increment: it lifts off (today's controller did not within 2 s with
    the 20 ms SRV blend: the COG stopped at y = -36.5 mm of the -43.2 mm needed)."""
    res, _ = default_step
    _targets(res)
    assert res.metrics["liftoff_time_s"] >= 0.5  # the 0.02 m window: the COG rises to 0.1 mm below S's top
    assert res.metrics["com_final_offset_m"] <= 3e-3  # a step in place


def test_smaller_increment_kicks_within_0p3_s(short_increment):
    _targets(short_increment, liftoff_s=0.3)


def test_0p02_m_with_the_20_ms_blend_does_not_lift_off(robot, tmp_path):
    """The difference named in docs/step.md: the 20 ms blend pulls the SRV towards the lagging
    measured COG velocity and bleeds the kick's energy; at 0.02 m the foot never leaves."""
    res = run_step(robot, tmp_path, srv_tau=0.02, duration=1.2, plots=False, progress=False)
    assert res.status == "ok" and res.metrics["kick_liftoff"] is False


def test_log_has_the_leg_fields_and_the_kick_emerges(default_step):
    res, log = default_step
    n = log.t.shape[0]
    for k in ("leg_force", "leg_length", "leg_ref_length"):
        assert log[k].shape == (n, 2), k
    ph = np.asarray(log.phase)
    f = log.leg_force
    i_kick, i_swing, i_land = (PHASES.index(p) for p in ("kick", "swing", "landing"))
    # the kick: ref l_K = l_K + increment at the increment, no scripted foot motion before lift-off
    k0 = int(np.flatnonzero(ph == i_kick)[0])
    assert log.leg_ref_length[k0, 0] - log.leg_length[k0, 0] == pytest.approx(0.02, abs=1e-4)
    assert np.all(np.abs(log.sole_pos[:k0 + 1, 0, 2] - log.sole_pos[0, 0, 2]) < 1e-3)
    # leg K's force reaches zero at the switch to the swing, and is zero throughout it
    sw = ph == i_swing
    assert sw.any() and np.all(f[sw, 0] == 0.0)
    assert np.all(np.isnan(log.leg_ref_length[sw, 0]))
    # after the touchdown leg K is loaded again (the sensor-latched contact)
    assert np.nanmax(f[ph == i_land, 0]) > 0.5 * res.scheme.m * 9.81
    cfg = log.config
    assert cfg["support_side"] == "right" and cfg["kick_side"] == "left"
    assert cfg["events"]["touchdown"] is not None
    assert cfg["scheme"]["design"]["support_law"] == "centripetal+pid"


def test_forward_step_ends_on_the_new_stance(long_step):
    res, log = long_step
    _targets(res)
    soles = log.sole_pos[-1]
    assert soles[0, 0] - log.sole_pos[0, 0, 0] >= 0.02  # K landed forward (target 0.03)
    mid = soles[:, :2].mean(axis=0)
    assert np.linalg.norm(log.com[-1, :2] - mid) <= 5e-3
    assert np.all(np.abs(log.sole_pos[:, 1, :2] - log.sole_pos[0, 1, :2]) < 2e-3)  # S did not slide


def test_cli_step_hoap1_writes_its_folder(tmp_path, capsys):
    out = tmp_path / "s"
    rc = main(["step", "--model", "robot", "--duration", "2.0", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    for f in ("log.npz", "config.json", "metrics.json", "legs.png", "loci.png", "snapshots.png"):
        assert (out / f).is_file(), f
    log = load_log(out)
    assert log.config["model"] == "robot" and log.config["increment"] == 0.02
    assert "zmp_margin_min_m" in log.metrics


def test_cli_step_hoap1_bad_input(tmp_path, capsys):
    rc = main(["step", "--model", "robot", "--step-length", "0.2", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--step-length" in err[0]
    assert not (tmp_path / "s").exists()


def test_both_soles_stay_flat_after_the_landing(robot, tmp_path):
    """From the touchdown on leg K's sole is held at its pose relative to S's sole at the
    touchdown: the two soles move as one. Held at a pose fixed in the world instead, S's sole
    was free to roll under the body: it rolled onto its inner edge, -116 mrad by 3 s, its
    centre 3.2 mm up, lifted at ~2.7 s. Now the roll stays under 2 mrad (tolerance: the
    centre within 0.5 mm of its height at the touchdown, S never lifted, on a 3 s run)."""
    res = run_step(robot, tmp_path / "s", duration=3.0, plots=False, progress=False)
    log = load_log(tmp_path / "s")
    m = res.metrics
    assert m["support_foot_lifted"] is False and m["verdict"] == "pass"
    td = int(np.searchsorted(log.t, m["touchdown_time_s"] + log.config["increment_time"] - 1e-9))
    z = np.asarray(log.sole_pos)[:, 1, 2]
    assert np.abs(z[td:] - z[td]).max() < 0.5e-3
