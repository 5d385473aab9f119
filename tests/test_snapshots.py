"""Snapshot sheet and video replayed from a log (headless rendering)."""

from __future__ import annotations

import numpy as np
import pytest

from viip.analysis import snapshots as S
from viip.log import RunLog, schema_fields

DT = 1e-3
RISE = 0.03   # the base moves up 3 cm over the log


@pytest.fixture(scope="module")
def stand_log():
    from viip.model.posture import standing_posture
    from viip.model.loading import load_robot

    robot = load_robot("hoap1")
    q0 = standing_posture(robot, 0.22)
    n = 201                                      # 0.2 s
    rl = RunLog(schema_fields(nq=robot.nq, include=("q",)), capacity_hint=n)
    for k in range(n):
        i = rl.next()
        t = k * DT
        q = q0.copy()
        q[2] += RISE * t / 0.2
        rl["t"][i] = t
        rl["phase"][i] = 0 if t < 0.1 else 1
        rl["q"][i] = q
        rl["floor_z"][i] = 0.0
        rl["contact"][i] = (True, True)
    extra = {"phase_names": np.array(["stand", "rise"]), "sole_half_extents": np.array(robot.sole_half_extents),
             "mass": robot.mass, "g": robot.gravity}
    return rl.to_log(extra, config={"motion": "stand", "robot": "hoap1"})


def test_snapshot_times_spread_evenly_without_jump_events(stand_log):
    ts = S.snapshot_times(stand_log, n=5)
    assert ts == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2], abs=1e-9)


def test_snapshot_times_include_the_jump_events():
    from test_jump_metrics import make

    log, jp = make()
    ts = np.array(S.snapshot_times(log, n=8))
    assert len(ts) == 8 and np.all(np.diff(ts) > 0)
    for name, t_ev in (("lift-off", jp.T2), ("apex", jp.T_apex), ("touchdown", jp.T_td),
                       ("max compression", jp.T3)):
        assert np.min(np.abs(ts - t_ev)) <= 1e-3 + 1e-9, name
    assert ts[0] == 0.0
    assert ts[-1] == pytest.approx(jp.T_td + jp.settle_time(), abs=2e-3)    # the settled instant
    ticks, labels = S.jump_snapshot_ticks(log, n=8)
    assert set(labels.values()) == set(S.EVENT_LABELS.values())
    # small n keeps the most important events
    assert len(S.snapshot_times(log, n=3)) == 3


def test_render_snapshots(stand_log, tmp_path):
    from PIL import Image

    p = S.render_snapshots(stand_log, tmp_path / "snap.png", times=[0.0, 0.1, 0.2], size=(160, 200))
    assert p.is_file()
    img = np.asarray(Image.open(p).convert("RGB"))
    assert img.shape[0] >= 200 and img.shape[1] >= 3 * 160
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200     # rendered frames, not a blank sheet


def test_render_snapshots_rejects_a_log_without_q(tmp_path):
    rl = RunLog(schema_fields(include=()), capacity_hint=2)
    for k in range(2):
        rl.append(t=k * DT, phase=0)
    log = rl.to_log({"phase_names": np.array(["stand"]), "sole_half_extents": np.array([0.05, 0.03]),
                     "mass": 1.0, "g": 9.81})
    with pytest.raises(ValueError, match="'q'"):
        S.render_snapshots(log, tmp_path / "x.png")


def test_render_video(stand_log, tmp_path, capsys):
    import imageio.v2 as imageio

    p = S.render_video(stand_log, tmp_path / "replay.mp4", fps=50, size=(240, 180))
    assert p.is_file() and p.stat().st_size > 1000
    assert "render_video" in capsys.readouterr().err          # progress on stderr
    reader = imageio.get_reader(p, format="FFMPEG")
    frames = [f for f in reader]                               # (list(reader) asks len(): inf)
    reader.close()
    assert len(frames) == 11                                   # 0.2 s at 50 fps, both ends
    assert frames[0].shape == (180, 240, 3)
    assert not np.array_equal(frames[0], frames[-1])          # the robot moved
