"""Closed-loop standing in MuJoCo: the targets of `viip stand` (foundation issue, Section 8).

Metrics come from the simulator's truth through the one metrics function
(viip.analysis.metrics.stand_metrics), the same numbers metrics.json reports.

- standing still: 2 s after start the COG is within 1 mm of the commanded height and of
  the support centre;
- a 0.3 N s push at the torso, sideways and fore-aft: no fall, no foot lifts, the measured
  ZMP stays inside the support polygon, the COG is back within 1 mm 2 s after the push.
"""

import json

import numpy as np
import pytest

from viip.analysis.stand import stand_errors
from viip.log import load_log
from viip.sim.scenarios import run_stand
from viip.model.loading import load_robot

#: a closed loop in MuJoCo: run on both tick paths (make test also runs it with VIIP_NO_CORE=1)
pytestmark = pytest.mark.closed_loop


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def test_stands_still_at_the_commanded_height(robot, tmp_path):
    res = run_stand(robot, tmp_path, height=0.22, duration=2.05, plots=False, progress=False)
    assert res.status == "ok", res.reason
    log = load_log(tmp_path)
    horiz, vert = stand_errors(log, log.config)
    i2 = np.searchsorted(log.t, 2.0)
    assert vert[i2] < 1e-3, vert[i2]
    assert horiz[i2] < 1e-3, horiz[i2]
    assert not res.metrics["foot_lifted"]
    # metrics.json on disk says the same
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "ok"
    assert m["com_height_error_final_m"] == pytest.approx(vert[-1])


@pytest.mark.parametrize("direction", ["+y", "-x"])
def test_push_rejection(robot, tmp_path, direction):
    res = run_stand(robot, tmp_path, height=0.22, duration=3.05, push=0.3, push_time=1.0,
                    push_dir=direction, plots=False, progress=False)
    m = res.metrics
    assert res.status == "ok", res.reason
    assert not m["foot_lifted"]
    assert m["zmp_margin_min_m"] > 0.0
    assert m["com_error_2s_after_push_m"] < 1e-3
    # the push did move the robot (the test can fail if pushes were not applied)
    assert m["max_com_horizontal_excursion_m"] > 5e-4


def test_residuals_are_logged_per_block(robot, tmp_path):
    run_stand(robot, tmp_path, duration=0.2, plots=False, progress=False)
    log = load_log(tmp_path)
    names = list(log.residual_names)
    assert {"cog", "foot_rel", "attitude"} <= set(names)
    active = np.isfinite(log.residual[-1])
    assert active[names.index("cog")] and not active[names.index("foot_left_base")]
    # the contact stack is feasible: the COG block is met closely
    assert np.nanmax(log.residual[:, names.index("cog")]) < 1e-3
