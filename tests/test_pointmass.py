"""Closed-loop MVIIP step on the paper's point-mass model (Section 5, Fig. 9-10).

The targets of the step issue: the kick emerges within 0.3 s of the increment; swing
clearance >= 5 mm; the supporting foot never leaves the floor (f_S > 0 throughout); a
touchdown without re-flight; the COG height constant within 1 mm over the last 0.5 s
and settled within 1 s of touchdown. Measured facts (docs/step.md): with the paper's
0.02 m increment every target but the 0.3 s kick is met for k in [1780, 1810] N/m and
the lift-off then takes 0.63-0.76 s (no k can do better and still stay standing); with
0.012 m every target is met for k in [3.88, 5.02] kN/m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from viip.analysis.step import STEP_KEYS, step_events, step_metrics
from viip.log import load_log, validate_arrays
from viip.laws.mviip import StepDesign, kick_rise_window
from viip.sim.pointmass import run_pointmass_step, simulate_pointmass_step

CFG = {"increment_time": 0.1, "support_side": "right", "model": "pointmass"}
DT = 5e-4  # the event times agree to 1e-5 s between 0.1 and 1 ms (test_dt_independence)

M, G_ = 6.0, 9.81
P_G0, P_S, P_K = np.array([0.0, 0.0, 0.2]), np.array([0.0, -0.05, 0.0]), np.array([0.0, 0.05, 0.0])

#: regression data: numbers only a run of this implementation gives (recorded from it, not
#: derived); a change that moves them on purpose updates them here, with the reason
REGRESSION = {
    "liftoff_time_s (0.02 m, default k)": (0.6, 0.75),
    "liftoff_time_s (0.012 m) below": 0.25,
    "final_com_height_m (S reading, fast swing)": 0.2205,
}


def rise_window(increment):
    """Design I's rise window, computed here from the circles of Fig. 9: leg S keeps its
    length (a circle about the S foot), leg K detaches at its length + increment; h_lo is
    where the two circles meet, h_top the top of S (both above the start)."""
    D = float(P_K[1] - P_S[1])
    l_S = float(np.linalg.norm(P_G0 - P_S))
    r_K = float(np.linalg.norm(P_G0 - P_K)) + increment
    a = (l_S ** 2 - r_K ** 2 + D ** 2) / (2 * D)  # along +y from the S foot
    return math.sqrt(l_S ** 2 - a ** 2) - P_G0[2], l_S - P_G0[2]


def eq30(h, increment):
    """Eq. (30): k = 2 m g h / (ref l_K - min l_K)^2, the stroke being the increment."""
    return 2 * M * G_ * h / increment ** 2


def _run(dt=DT, hold=False, duration=2.0, **kw):
    sim = simulate_pointmass_step(StepDesign(**kw), dt=dt, hold=hold, duration=duration)
    log = sim.to_log(CFG)
    return sim, log, step_metrics(log, CFG)


def _target_failures(sim, log, m) -> list[str]:
    """The issue's closed-loop targets that a run misses (empty: all met)."""
    fails = []
    if sim.status != "ok":
        fails.append(f"status {sim.status}")
    if not m["kick_liftoff"]:
        fails.append("no lift-off")
    elif m["liftoff_time_s"] > 0.3:
        fails.append("kick later than 0.3 s")
    if not (m["swing_clearance_m"] or 0.0) >= 0.005:
        fails.append("clearance")
    f_S = np.asarray(log["leg_force"])[:, 1]
    if m["support_foot_lifted"] or not np.all(f_S > 0.0) or not np.all(log["contact"][:, 1]):
        fails.append("support foot lifted")
    if m["touchdown_time_s"] is None or m["reflight"]:
        fails.append("touchdown / re-flight")
    if m["com_height_spread_last_0p5s_m"] is None or m["com_height_spread_last_0p5s_m"] > 1e-3:
        fails.append("height not constant over the last 0.5 s")
    if m["settle_time_s"] is None or m["settle_time_s"] > 1.0:
        fails.append("not settled within 1 s of touchdown")
    return fails


@pytest.fixture(scope="module")
def default_run():
    return _run()


def test_default_paper_scenario_meets_every_target_but_the_03s_kick(default_run):
    sim, log, m = default_run
    assert set(m) == set(STEP_KEYS)
    assert _target_failures(sim, log, m) == ["kick later than 0.3 s"]
    # the kick emerges from the impedance alone (when: regression data)
    lo, hi = REGRESSION["liftoff_time_s (0.02 m, default k)"]
    assert lo < m["liftoff_time_s"] < hi
    assert m["swing_clearance_m"] == pytest.approx(0.01, abs=1e-9)
    assert m["settle_time_s"] < 0.5
    assert m["final_com_height_m"] == pytest.approx(0.20, abs=1e-5)
    assert m["com_final_offset_m"] < 1e-5  # back above the start, between the feet
    assert m["min_leg_force_bw_S"] > 0.15
    assert m["support_length_drift_m"] < 1e-9  # Eq. (26) with the centripetal term
    dv = sim.stepper.design_values
    h_lo, h_top = rise_window(0.02)
    assert dv["h_lo"] == pytest.approx(h_lo, abs=1e-12) and dv["h_top"] == pytest.approx(h_top, abs=1e-12)
    assert dv["h"] == pytest.approx(0.5 * (h_lo + h_top), abs=1e-12)  # the window's middle (default)
    assert dv["k_kick"] == pytest.approx(eq30(dv["h"], 0.02), rel=1e-12)  # the paper: "about 1.8 kN/m"


def test_default_events_are_located_exactly(default_run):
    sim, log, m = default_run
    ev = sim.stepper.events
    st = sim.stepper
    # lift-off: leg K's spring spent, l_K = ref l_K of the kick (bisected to 1e-9 s)
    t = np.asarray(log["t"])
    i = step_events(log, CFG).liftoff
    assert t[i - 1] <= ev["liftoff"] <= t[i]
    assert log["leg_force"][i - 1, 0] > 0.0 and log["leg_force"][i, 0] == 0.0
    assert log["leg_length"][i - 1, 0] <= st.design_values["l_ref_kick"]
    # the COG comes back towards K, the foot lands where it left, then the COG stops at
    # the landing stance (Eq. 32 with the energy-equivalent speed)
    j = step_events(log, CFG).touchdown
    np.testing.assert_allclose(log["sole_pos"][j, 0], [0.0, 0.05, 0.0], atol=1e-12)
    assert np.min(log["leg_length"][j:, 0]) == pytest.approx(st.design_values["l_land"], abs=1e-6)
    # the phases in order, by name
    names = list(log["phase_names"])
    seq = [names[p] for p, _ in zip(*np.unique(log["phase"], return_index=True))]
    assert seq == ["stand", "kick", "swing", "landing", "settle"]
    assert np.all(np.diff(log["phase"]) >= 0)


def test_log_is_the_foundation_schema_without_body_fields(default_run):
    sim, log, _ = default_run
    arrays = {k: np.asarray(log[k]) for k in log}
    validate_arrays(arrays, where="pointmass")
    for absent in ("q", "tau", "tau_clipped", "sole_yaw", "torso_tilt", "ang_mom", "residual"):
        assert absent not in log
    n = log.n_ticks
    for f in ("leg_force", "leg_length", "leg_ref_length"):
        assert log[f].shape == (n, 2)
    assert np.all(log["com"][:, 0] == 0.0) and np.all(np.isnan(log["com_ref"]))
    # the ZMP is the centre of pressure of the two point feet: between them, on S in swing
    zmp = log["zmp"]
    assert np.all((zmp[:, 1] >= -0.05 - 1e-12) & (zmp[:, 1] <= 0.05 + 1e-12))
    swing = log["phase"] == 2
    np.testing.assert_allclose(zmp[swing, 1], -0.05, atol=1e-12)
    # grf is the sum of the leg forces: on average it carries the weight
    assert np.mean(log["grf"][:, 2]) == pytest.approx(6.0 * 9.81, rel=2e-3)


def test_run_writes_the_run_folder(tmp_path):
    res = run_pointmass_step(tmp_path / "run", duration=1.0, dt=1e-3)
    for name in ("log.npz", "config.json", "metrics.json", "legs.png", "loci.png", "snapshots.png"):
        assert (tmp_path / "run" / name).is_file(), name
    log = load_log(tmp_path / "run")
    assert log.config["motion"] == "step" and log.config["model"] == "pointmass"
    assert log.metrics["status"] == res.status == "ok"
    assert set(STEP_KEYS) <= set(log.metrics)
    assert log.metrics["kick_liftoff"] is True


def test_smaller_increment_meets_every_target():
    """An increment of 0.012 m lets leg K detach lower on the S circle (h_lo = 4.69 mm
    instead of 6.04 mm of the 6.16 mm to the top): the kick is fast and still stays short
    of the top."""
    sim, log, m = _run(increment=0.012)
    assert _target_failures(sim, log, m) == []
    assert m["liftoff_time_s"] < REGRESSION["liftoff_time_s (0.012 m) below"]


@pytest.mark.parametrize("increment", [0.02, 0.012])
def test_k_margin_is_eq30_at_the_ends_of_the_rise_window(increment):
    """Below Eq. (30) at h_lo the spring's energy runs out before leg K detaches; above it
    at h_top the COG goes over the top of leg S (Eq. (31)) and falls; inside, it lifts off
    and steps in place (the paper's 0.02 m leaves a window of under 2 %)."""
    h_lo, h_top = rise_window(increment)
    k_lo, k_top = eq30(h_lo, increment), eq30(h_top, increment)
    assert (k_top - k_lo) / k_lo < (0.02 if increment == 0.02 else 0.5)
    for k, expect in ((0.995 * k_lo, "no lift-off"), (1.005 * k_top, "status fell")):
        fails = _target_failures(*_run(increment=increment, k_kick=k))
        assert fails and fails[0] == expect, (k, fails)
    for frac in (0.1, 0.5, 0.9):
        sim, log, m = _run(increment=increment, k_kick=k_lo + frac * (k_top - k_lo))
        fails = _target_failures(sim, log, m)
        assert m["kick_liftoff"] and sim.status == "ok", (frac, fails)
        assert not m["support_foot_lifted"]


def test_rise_window_of_the_stepper_is_the_geometric_one():
    for inc in (0.005, 0.012, 0.02):
        np.testing.assert_allclose(kick_rise_window(P_G0, P_S, P_K, inc), rise_window(inc), atol=1e-12)


def test_preload_reading_kicks_fast_but_goes_over_the_peak():
    """The increment on top of the standing share (neutral length l_K + f_K/k + 0.02):
    lift-off within 0.3 s and f_S >= 0 for k of 1.4-1.7 kN/m, but the spring then stores
    ~4x m g (l_S - min h): the COG crosses over the S foot and falls outwards."""
    for k in (1400.0, 1700.0):
        sim, log, m = _run(kick_preload=True, k_kick=k)
        assert m["kick_liftoff"] and m["liftoff_time_s"] <= 0.31
        assert m["min_leg_force_bw_S"] >= 0.0
        assert sim.status == "fell" and log["com"][-1, 1] < -0.1  # beyond the S foot


def test_increment_leg_S_reading():
    """The paper's literal text: raising S's length set-point by 0.02 m lifts leg K within
    10 ms (the rising COG stretches K past its neutral length), but the COG, centred and
    now on S alone, falls towards K; with the default swing it tips over K."""
    sim, log, m = _run(increment_leg="S")
    assert m["kick_liftoff"] and m["liftoff_time_s"] < 0.01
    assert sim.stepper.l_ref_S == pytest.approx(math.hypot(0.05, 0.2) + 0.02)
    assert sim.status == "fell" and log["com"][-1, 1] > 0.05  # past the K foot
    # a 60 ms swing catches it: it settles 2 cm higher, but S unloads after the touchdown
    sim, log, m = _run(increment_leg="S", swing_rise_time=0.03, swing_descent_time=0.03, clearance=0.006)
    assert sim.status == "ok"
    # it settles about the increment higher (regression data: where exactly)
    assert m["final_com_height_m"] == pytest.approx(REGRESSION["final_com_height_m (S reading, fast swing)"], abs=5e-4)
    assert m["support_foot_lifted"]  # (S, at its new length, leaves K the weight)


@pytest.mark.parametrize(
    "law, hold, dt, max_drift, status",
    [
        ("eq26", False, DT, None, "fell"),  # l_S grows without bound: > 5 cm
        ("centripetal", False, DT, 1e-9, "ok"),
        ("pid", False, DT, 5e-4, "ok"),
        ("centripetal", True, 1e-3, 1e-4, "ok"),  # law sampled at 1 ms, acceleration held
        ("centripetal+pid", True, 1e-3, 1e-5, "ok"),
    ],
)
def test_support_leg_drift(law, hold, dt, max_drift, status):
    sim, log, m = _run(support_law=law, hold=hold, dt=dt)
    assert sim.status == status
    lS = np.asarray(log["leg_length"])[:, 1]
    drift = np.max(np.abs(lS - lS[0]))
    if max_drift is None:
        assert drift > 0.05
    else:
        assert drift < max_drift
        assert _target_failures(sim, log, m) == ["kick later than 0.3 s"]


def test_literal_eq32_vertical_speed_is_too_soft():
    """Eq. (32) with the vertical COG speed (0.013 m/s here) gives k = 5.6 N/m: the leg
    cannot stop the COG falling from near the top of S, which tips over K."""
    sim, log, m = _run(landing_speed="vertical")
    assert sim.stepper.design_values["k_landing"] < 10.0
    assert sim.status == "fell"


def test_dt_independence():
    ev = []
    for dt in (1e-4, 1e-3):
        sim, _, _ = _run(dt=dt)
        ev.append(sim.stepper.events)
    assert ev[0]["liftoff"] == pytest.approx(ev[1]["liftoff"], abs=1e-5)
    assert ev[0]["touchdown"] == pytest.approx(ev[1]["touchdown"], abs=1e-3)  # decided at ticks


def test_support_left_mirrors():
    sim_r, log_r, m_r = _run(dt=1e-3)
    cfg = dict(CFG, support_side="left")
    sim = simulate_pointmass_step(StepDesign(), dt=1e-3, support="left")
    log = sim.to_log(cfg)
    m = step_metrics(log, cfg)
    for k in ("liftoff_time_s", "touchdown_time_s", "settle_time_s", "swing_clearance_m"):
        assert m[k] == pytest.approx(m_r[k], abs=1e-9)
    np.testing.assert_allclose(log["com"][:, 1], -log_r["com"][:, 1], atol=1e-12)


def test_bad_inputs():
    with pytest.raises(ValueError, match=r"stance: got -0.1 m"):
        simulate_pointmass_step(stance=-0.1)
    with pytest.raises(ValueError, match=r"dt: got 0.01 s; must be <= 1e-3 s"):
        simulate_pointmass_step(dt=0.01)
    with pytest.raises(ValueError, match=r"increment_time: got 3.0 s; must be < duration = 2.0 s"):
        simulate_pointmass_step(StepDesign(increment_time=3.0))
    with pytest.raises(ValueError, match=r"increment_leg: got 'X'"):
        run_pointmass_step(None, increment_leg="X")
    with pytest.raises(ValueError, match=r"support: got 'up'"):
        simulate_pointmass_step(support="up")
