"""Metrics and plots on synthetic logs with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viip.log import RunLog, load_log, schema_fields, write_metrics
from viip.analysis import metrics as MET
from viip.analysis import series as M
from viip.analysis import stand as ST

# --------------------------------------------------------------------------------------
# synthetic stand run
# --------------------------------------------------------------------------------------
DT = 1e-3
HEIGHT = 0.20          # CoM height above the floor the controller holds
FLOOR = 0.015          # floor is not at z = 0: heights must be taken above it
HALF = (0.06, 0.03)    # sole half length, half width
SOLES = ((0.01, 0.05), (0.01, -0.05))   # left, right sole centres: support centre (0.01, 0)
T_PUSH = 1.0
E0_X, TAU_X = 0.02, 0.5     # horizontal error after the push: E0_X exp(-(t - T_PUSH)/TAU_X)
E0_Z, TAU_Z = 0.004, 0.2    # vertical error (CoM dips)
NU = 4
TAU_LIMIT = np.array([2.0, 2.0, 4.0, 0.0])   # a zero limit is skipped


def stand_run(duration=4.0, push=True, gap_ticks=0, gap_start=2.0, e0_z=E0_Z, tau_z=TAU_Z) -> RunLog:
    n = int(round(duration / DT)) + 1
    rl = RunLog(schema_fields(nu=NU, include=("tau", "tau_clipped", "sole_yaw", "torso_tilt")), capacity_hint=n)
    centre = np.mean(SOLES, axis=0)
    for k in range(n):
        i = rl.next()
        t = k * DT
        s = t - T_PUSH
        ex = E0_X * math.exp(-s / TAU_X) if (push and s >= 0) else 0.0
        ez = e0_z * math.exp(-s / tau_z) if (push and s >= 0) else 0.0
        rl["t"][i] = t
        rl["phase"][i] = 0 if t < T_PUSH else 1
        rl["com"][i] = (centre[0] + ex, centre[1], FLOOR + HEIGHT - ez)
        rl["com_vel"][i] = (-ex / TAU_X, 0.0, ez / tau_z)
        rl["com_ref"][i] = (centre[0], centre[1], FLOOR + HEIGHT)
        rl["zmp"][i] = (centre[0] + 0.01, 0.0)          # margin: min(0.06 - 0.01, 0.08) = 0.05
        rl["zmp_ref"][i] = (centre[0], 0.0)
        rl["grf"][i] = (0.0, 0.0, 6.0 * 9.81)
        rl["contact"][i] = (True, True)
        rl["floor_z"][i] = FLOOR
        rl["sole_pos"][i] = ((*SOLES[0], FLOOR), (*SOLES[1], FLOOR))
        rl["sole_yaw"][i] = (0.0, 0.0)
        rl["fz_ref"][i] = 6.0 * 9.81
        rl["torso_tilt"][i] = 0.03 * math.exp(-abs(s) / 0.1)   # peak 0.03 rad at the push
        rl["tau"][i] = (0.5, -1.5 * (t < 0.5), 1.0, 9.0)        # peak ratio 1.5/2 = 0.75
        rl["tau_clipped"][i] = 2 if 0.1 <= t < 0.11 else 0      # 10 ticks x 2 joints
    if gap_ticks:
        k0 = int(round(gap_start / DT))
        rl["contact"][k0:k0 + gap_ticks, 0] = False
    return rl


def extra():
    return {"phase_names": np.array(["stand", "pushed"]), "sole_half_extents": np.array(HALF),
            "mass": 6.0, "g": 9.81, "tau_limit": TAU_LIMIT}


CONFIG = {"motion": "stand", "height": HEIGHT, "push": 3.0, "push_time": T_PUSH}


@pytest.fixture(scope="module")
def pushed_log():
    return stand_run().to_log(extra(), config=CONFIG)


# --------------------------------------------------------------------------------------
# generic helpers
# --------------------------------------------------------------------------------------


def test_intervals_and_first_time():
    m = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1], bool)
    assert M.intervals(m).tolist() == [[1, 3], [5, 6], [7, 9]]
    assert M.intervals(np.zeros(4, bool)).shape == (0, 2)
    assert M.intervals(np.ones(3, bool)).tolist() == [[0, 3]]
    t = np.arange(9) * 0.5
    assert M.first_time(m, t) == 0.5
    assert M.first_time(np.zeros(9, bool), t) is None
    assert M.interval_durations(m, t).tolist() == [1.0, 0.5, 1.0]  # last run reaches the end: + dt


def test_off_for_at_least():
    t = np.arange(100) * DT
    on = np.ones(100, bool)
    on[10:13] = False                          # 3 ms
    assert not M.off_for_at_least(on, t, 0.005)
    on[50:55] = False                          # exactly 5 ms counts
    assert M.off_for_at_least(on, t, 0.005)
    on = np.ones(100, bool)
    on[95:] = False                            # 5 ticks at the end = 5 ms
    assert M.off_for_at_least(on, t, 0.005)
    assert not M.off_for_at_least(np.ones(100, bool), t, 0.005)


def test_moving_average():
    x = np.ones(100) * 3.0
    assert np.allclose(M.moving_average(x, 0.02, DT), 3.0)
    x[40:45] = np.nan                          # NaN left out
    y = M.moving_average(x, 0.02, DT)
    assert np.allclose(y, 3.0)
    step = (np.arange(100) >= 50).astype(float)
    y = M.moving_average(step, 0.011, DT)      # 11-sample centred window
    assert y[50] == pytest.approx(6 / 11) and y[44] == 0.0 and y[56] == 1.0
    assert np.isnan(M.moving_average(np.full(5, np.nan), 0.002, DT)).all()
    assert M.moving_average(np.ones((10, 3)), 0.003, DT).shape == (10, 3)


def test_phase_intervals():
    assert M.phase_intervals({"phase": np.array([0, 0, 1, 1, 1, 0])}) == [(0, 0, 2), (1, 2, 5), (0, 5, 6)]
    assert M.phase_intervals({}) == []


# --------------------------------------------------------------------------------------
# support polygon and ZMP margin
# --------------------------------------------------------------------------------------


def test_support_polygon_at(pushed_log):
    poly = M.support_polygon_at(pushed_log, 0)
    assert np.allclose(poly.min(axis=0), [0.01 - 0.06, -0.08])
    assert np.allclose(poly.max(axis=0), [0.01 + 0.06, 0.08])
    d = dict(pushed_log)
    d["contact"] = np.array(pushed_log["contact"])
    d["contact"][0] = (True, False)
    one = M.support_polygon_at(d, 0)
    assert one.shape == (4, 2) and np.allclose(one.min(axis=0), [-0.05, 0.02])
    d["contact"][0] = (False, False)
    assert M.support_polygon_at(d, 0).shape == (0, 2)


def test_zmp_margin_known_points(pushed_log):
    assert M.zmp_margin_min(pushed_log) == pytest.approx(0.05)
    d = dict(pushed_log)
    zmp = np.array(pushed_log["zmp"])
    zmp[100] = (0.01 + 0.058, 0.02)            # 2 mm inside the front edge
    zmp[200] = (np.nan, np.nan)                # no measurement: ignored
    d["zmp"] = zmp
    assert M.zmp_margin_min(d) == pytest.approx(0.002)
    zmp[300] = (0.01 + 0.07, 0.0)              # 1 cm in front of the front edge
    contact = np.array(pushed_log["contact"])
    contact[400] = False                       # flight tick: its (bogus) zmp is ignored
    zmp[400] = (1.0, 1.0)
    d["contact"] = contact
    assert M.zmp_margin_min(d) == pytest.approx(-0.01)
    mask = np.zeros(len(zmp), bool)
    mask[100] = True
    assert M.zmp_margin_min(d, mask) == pytest.approx(0.002)
    assert math.isnan(M.zmp_margin_min(d, np.zeros(len(zmp), bool)))
    m = M.zmp_margins(d)
    assert np.isnan(m[[200, 400]]).all() and m[0] == pytest.approx(0.05)


def test_true_zmp_margin_at_a_liftoff_keeps_the_soles_of_its_window(pushed_log):
    """Bug kept as a test: the true ZMP is averaged over 5 ms; at a lift-off where the left
    sole leaves 2 ticks before the right, the average (mostly the pressure between the soles
    of the ticks before) was measured against the right sole alone and read as outside it. The polygon of an
    averaged ZMP holds every sole in contact during its window."""
    d = dict(pushed_log)
    n = len(d["t"])
    k = 1000
    contact = np.array(d["contact"])
    contact[k:k + 2, 0] = False            # left off first, 2 ticks before the right
    contact[k + 2:, :] = False             # then in the air
    cop = np.tile(np.mean(SOLES, axis=0), (n, 1))   # pressure centred between the soles ...
    cop[k:k + 2] = SOLES[1]                          # ... then on the right sole alone
    cop[k + 2:] = np.nan
    grf = np.array(d["grf"])
    grf[k:k + 2] *= 0.1                    # the right sole unloading as it leaves
    grf[k + 2:] = 0.0
    d.update(contact=contact, zmp_true=cop, grf=grf)
    raw = M.zmp_margins(d, source="true_raw")
    assert raw[k] == pytest.approx(0.03)             # instantaneous: the right sole's centre
    m = M.zmp_margins(d)
    assert np.nanmin(m) > 0.0
    # the margin of the tick before the lift-off is the two soles' polygon's (the centre is
    # 0.06 from its front edge), not the right sole's (0.03 from its side edges)
    assert m[k - 1] == pytest.approx(0.06)
    # a ZMP that really leaves the soles is still seen: 1 cm past the right sole's outer edge
    cop[k:k + 2] = (SOLES[1][0], SOLES[1][1] - HALF[1] - 0.01)
    cop[: k] = cop[k]
    assert np.nanmin(M.zmp_margins(d)) == pytest.approx(-0.01, abs=1e-9)


# --------------------------------------------------------------------------------------
# stand metrics
# --------------------------------------------------------------------------------------


def test_stand_metrics_pushed(pushed_log):
    m = ST.stand_metrics(pushed_log)
    assert set(m) == set(ST.STAND_KEYS) | set(ST.STAND_PUSH_KEYS)
    t_end = 4.0 - T_PUSH
    assert m["com_xy_error_final_m"] == pytest.approx(E0_X * math.exp(-t_end / TAU_X), rel=1e-9)
    assert m["com_height_error_final_m"] == pytest.approx(E0_Z * math.exp(-t_end / TAU_Z), rel=1e-6, abs=1e-12)
    assert m["zmp_margin_min_m"] == pytest.approx(0.05)
    assert m["max_com_horizontal_excursion_m"] == pytest.approx(E0_X)
    assert m["foot_lifted"] is False
    assert m["max_torso_tilt_rad"] == pytest.approx(0.03)
    assert m["tau_clip_ticks"] == 20
    assert m["peak_torque_ratio"] == pytest.approx(0.75)
    # the slower (horizontal) error crosses 1 mm at tau ln(e0 / 1 mm)
    t_rec = TAU_X * math.log(E0_X / 1e-3)
    assert m["recovered_time_after_push_s"] == pytest.approx(t_rec, abs=1.01 * DT)
    assert m["com_error_2s_after_push_m"] == pytest.approx(E0_X * math.exp(-2.0 / TAU_X), rel=1e-6)
    assert all(isinstance(v, (float, int, bool)) or v is None for v in m.values())


def test_recovery_time_follows_the_slower_error():
    # now the vertical error is the slower one: 0.8 ln(10 mm / 1 mm) = 1.84 s > 1.50 s
    m = ST.stand_metrics(stand_run(e0_z=0.01, tau_z=0.8).to_log(extra()), CONFIG)
    assert m["recovered_time_after_push_s"] == pytest.approx(0.8 * math.log(10), abs=1.01 * DT)


def test_stand_metrics_not_recovered_and_short_run():
    m = ST.stand_metrics(stand_run(duration=2.0).to_log(extra()), CONFIG)
    assert m["recovered_time_after_push_s"] is None   # still 2.7 mm off at the end
    assert m["com_error_2s_after_push_m"] is None     # run ends at push_time + 1 s
    m = ST.stand_metrics(stand_run(duration=3.0).to_log(extra()), CONFIG)
    assert m["com_error_2s_after_push_m"] == pytest.approx(E0_X * math.exp(-2.0 / TAU_X), rel=1e-6)


def test_stand_metrics_no_push():
    m = ST.stand_metrics(stand_run(duration=1.0, push=False).to_log(extra()), {"height": HEIGHT, "push": 0})
    assert set(m) == set(ST.STAND_KEYS)
    assert m["com_xy_error_final_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["com_height_error_final_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["max_com_horizontal_excursion_m"] == 0.0


def test_foot_lifted_3ms_vs_6ms():
    cfg = {"height": HEIGHT}
    m3 = ST.stand_metrics(stand_run(duration=3.0, push=False, gap_ticks=3).to_log(extra()), cfg)
    m6 = ST.stand_metrics(stand_run(duration=3.0, push=False, gap_ticks=6).to_log(extra()), cfg)
    assert m3["foot_lifted"] is False and m6["foot_lifted"] is True


def test_stand_metrics_without_body_fields():
    rl = stand_run(duration=0.5, push=False)
    log = rl.to_log(extra())
    d = {k: log[k] for k in log if k not in ("tau", "tau_limit", "tau_clipped", "sole_yaw", "torso_tilt")}
    m = ST.stand_metrics(d, {"height": HEIGHT})
    assert m["max_torso_tilt_rad"] is None and m["tau_clip_ticks"] is None and m["peak_torque_ratio"] is None
    assert m["zmp_margin_min_m"] == pytest.approx(0.05)


def test_stand_metrics_config_errors(pushed_log):
    with pytest.raises(ValueError, match="'height'"):
        ST.stand_metrics(pushed_log, {"push": 0})
    with pytest.raises(ValueError, match="'push_time'"):
        ST.stand_metrics(pushed_log, {"height": HEIGHT, "push": 1.0})
    with pytest.raises(ValueError, match="unknown motion"):
        MET.compute_metrics(pushed_log, {"motion": "cartwheel"})
    assert MET.compute_metrics(pushed_log) == ST.stand_metrics(pushed_log, CONFIG)


def test_metrics_json_round_trip(tmp_path):
    rl = stand_run(duration=1.5)
    rl.save(tmp_path, extra=extra())
    m = ST.stand_metrics(load_log(tmp_path), CONFIG)
    write_metrics(tmp_path, m, status="ok")
    back = load_log(tmp_path).metrics
    assert back.pop("status") == "ok" and back.pop("reason") == ""
    assert back == m  # None survives as null


# --------------------------------------------------------------------------------------
# plots
# --------------------------------------------------------------------------------------

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _is_png(p):
    b = p.read_bytes()
    return len(b) > 1000 and b.startswith(PNG_MAGIC)


def test_plots_write_png(tmp_path, pushed_log):
    from viip.analysis.plots import plot_grf, plot_loci

    p = plot_loci(pushed_log, tmp_path / "plots" / "loci.png", title="stand, push 3 N s")
    assert _is_png(p)
    model = {"m g": 1.0, "landing peak": (1.0, 1.1, 2.5), "flight": [(0.2, 0.3, 0.0), (0.6, 0.7, 0.0)]}
    p = plot_grf(pushed_log, tmp_path / "grf.png", model=model)
    assert _is_png(p)


def test_plots_tolerate_nan_and_absent_fields(tmp_path):
    from viip.analysis.plots import plot_grf, plot_loci

    log = stand_run(duration=0.6).to_log(extra())
    d = {k: np.array(log[k]) if np.ndim(log[k]) else log[k] for k in log}
    d["contact"][100:200] = False                # flight: no support band, no zmp
    d["zmp"][100:200] = np.nan
    d["zmp_ref"][100:200] = np.nan
    d["com_ref"][:] = np.nan                     # all-NaN series is skipped
    d["grf"][150:160] = np.nan
    d["fz_ref"][100:200] = np.nan
    d["phase"][300:] = 7                          # phase id without a name
    assert _is_png(plot_loci(d, tmp_path / "a.png"))
    assert _is_png(plot_grf(d, tmp_path / "b.png"))
    minimal = {k: d[k] for k in ("t", "com", "grf")}   # no phases, floor, soles, mass
    assert _is_png(plot_loci(minimal, tmp_path / "c.png"))
    assert _is_png(plot_grf(minimal, tmp_path / "d.png"))


def test_plot_unwritable_path(tmp_path, pushed_log):
    from viip.analysis.plots import plot_loci

    (tmp_path / "f").write_text("x")
    with pytest.raises(OSError) as e:
        plot_loci(pushed_log, tmp_path / "f" / "loci.png")
    assert str(tmp_path / "f") in str(e.value)
