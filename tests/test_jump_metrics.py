"""Jump metrics on synthetic logs of an analytic point-mass jump with known answers.

The point mass follows the VIIP model exactly (Sugihara & Nakamura, Section 2.2):

    stoop    smooth (cosine) descent from z_lo to z_lo - z_d, then at rest
    liftoff  the Eq. (11) spring from rest at the stoop bottom, neutral at z_lo:
             h = z_lo - z_d cos(w t), w^2 = 2 g z_H / z_d^2; reaches z_lo at sqrt(2 g z_H)
    aerial   ballistic, no contact; the floor may drop by a ground offset at the apex
    landing  the Eq. (12) spring neutral at the touchdown height: h = h_td - D sin(w2 t),
             w2 = v_td / D, down to the maximum compression D below h_td
    stand    critically damped rise from rest to the landing height

sampled every 1 ms (the tick times do not fall on the events, so answers hold to one tick).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from viip.analysis import jump as J
from viip.analysis import jump_plots as JP
from viip.analysis.metrics import compute_metrics
from viip.log import RunLog, schema_fields

DT = 1e-3
G = 9.81
MASS = 6.0
Z_LO, Z_D, Z_H = 0.22, 0.05, 0.05
DEPTH = 0.04            # landing depth, on purpose != z_d
LAND_H = 0.21           # landing (standing) height
FLOOR = 0.01            # take-off floor height (not 0: heights are above the floor)
T_STOOP, T_REST = 0.5, 0.05
W_STAND = 12.0
HALF = (0.06, 0.03)
SOLES = ((0.0, 0.05), (0.0, -0.05))
DRIFT = (0.003, 0.004)  # com xy drifts linearly over the run: |drift| = 5 mm
TAU_LIMIT = np.array([2.0, 4.0])
NAMES = ("stoop", "liftoff", "aerial", "landing", "stand")


class Jump:
    """Event times and the continuous state of the analytic jump."""

    def __init__(self, offset=0.0):
        self.offset = offset
        self.w = math.sqrt(2 * G * Z_H) / Z_D                   # Eq. (11): K = w^2 = 2 g z_H / z_d^2
        self.v_lo = math.sqrt(2 * G * Z_H)
        self.T1 = T_STOOP + T_REST                              # liftoff phase starts
        self.T2 = self.T1 + math.pi / (2 * self.w)              # h = z_lo: lift-off
        self.T_apex = self.T2 + self.v_lo / G
        fall = Z_H - offset                                     # apex to the (moved) floor + z_lo
        self.v_td = math.sqrt(2 * G * fall)
        self.T_td = self.T_apex + math.sqrt(2 * fall / G)
        self.w2 = self.v_td / DEPTH                             # Eq. (12): K = (v_td / D)^2
        self.T3 = self.T_td + math.pi / (2 * self.w2)           # maximum compression
        self.h_min = Z_LO - DEPTH
        self.T_end = self.T3 + 1.5

    def floor(self, t):
        return FLOOR + (self.offset if t >= self.T_apex else 0.0)

    def state(self, t):
        """(phase name, h above the current floor, vz, fz, in contact)."""
        if t < self.T1:
            if t < T_STOOP:
                c = math.pi / T_STOOP
                h = Z_LO - Z_D * (1 - math.cos(c * t)) / 2
                vz = -Z_D * c * math.sin(c * t) / 2
                acc = -Z_D * c * c * math.cos(c * t) / 2
            else:
                h, vz, acc = Z_LO - Z_D, 0.0, 0.0
            return "stoop", h, vz, MASS * (G + acc), True
        if t < self.T2:
            s = t - self.T1
            h = Z_LO - Z_D * math.cos(self.w * s)
            return "liftoff", h, Z_D * self.w * math.sin(self.w * s), MASS * (G + self.w ** 2 * (Z_LO - h)), True
        if t < self.T_td:
            s = t - self.T2
            h = Z_LO + self.v_lo * s - G * s * s / 2 + FLOOR - self.floor(t)
            return "aerial", h, self.v_lo - G * s, 0.0, False
        if t < self.T3:
            s = t - self.T_td
            h = Z_LO - DEPTH * math.sin(self.w2 * s)
            return "landing", h, -self.v_td * math.cos(self.w2 * s), MASS * (G + self.w2 ** 2 * (Z_LO - h)), True
        u, w, e0 = t - self.T3, W_STAND, self.h_min - LAND_H
        ex = math.exp(-w * u)
        h = LAND_H + e0 * (1 + w * u) * ex
        vz = -e0 * w * w * u * ex
        acc = e0 * w * w * (w * u - 1) * ex
        return "stand", h, vz, MASS * (G + acc), True

    def settle_time(self):
        """Exact settle time after touchdown: last time the 2 mm / 0.02 m/s band is left."""
        u = np.linspace(0.0, 1.0, 1_000_001)
        e0, w = self.h_min - LAND_H, W_STAND
        ex = np.exp(-w * u)
        bad = (np.abs(e0 * (1 + w * u) * ex) >= 2e-3) | (np.abs(e0 * w * w * u * ex) >= 0.02)
        return self.T3 + u[np.flatnonzero(bad)[-1]] - self.T_td


def jump_log(offset=0.0, t_end=None, landing_zmp=(0.03, 0.0)) -> tuple[RunLog, Jump]:
    jp = Jump(offset)
    t_end = jp.T_end if t_end is None else t_end
    n = int(round(t_end / DT)) + 1
    rl = RunLog(schema_fields(nu=2, include=("tau", "tau_clipped", "sole_yaw")), capacity_hint=n)
    centre = np.mean(SOLES, axis=0)
    for k in range(n):
        t = k * DT
        name, h, vz, fz, touch = jp.state(t)
        fl = jp.floor(t)
        i = rl.next()
        b = rl.buf
        b["t"][i] = t
        b["phase"][i] = NAMES.index(name)
        b["com"][i] = (DRIFT[0] * t / jp.T_end, DRIFT[1] * t / jp.T_end, fl + h)
        b["com_vel"][i] = (DRIFT[0] / jp.T_end, DRIFT[1] / jp.T_end, vz)
        b["com_ref"][i] = np.nan
        b["grf"][i] = (0.0, 0.0, fz)
        b["contact"][i] = (touch, touch)
        b["floor_z"][i] = fl
        if touch:
            off = landing_zmp if name == "landing" else (0.01, 0.0)   # margins 0.03 / 0.05
            b["zmp"][i] = centre + off
            b["zmp_ref"][i] = centre
            b["fz_ref"][i] = fz
        b["sole_pos"][i] = ((*SOLES[0], fl), (*SOLES[1], fl))
        b["sole_yaw"][i] = (0.0, 0.0)
        b["tau"][i] = (1.0, -3.0 if name == "landing" else 0.5)        # peak ratio 3/4
        b["tau_clipped"][i] = 1 if 0.2 <= t < 0.207 - 1e-9 else 0      # 7 ticks
    return rl, jp


def config(offset=0.0):
    return {"motion": "jump", "liftoff_height": Z_LO, "stoop_depth": Z_D, "jump_height": Z_H,
            "landing_depth": DEPTH, "landing_height": LAND_H, "ground_offset": offset}


def extra():
    return {"phase_names": np.array(NAMES), "sole_half_extents": np.array(HALF), "mass": MASS, "g": G,
            "tau_limit": TAU_LIMIT}


def make(offset=0.0, **kw):
    rl, jp = jump_log(offset, **kw)
    return rl.to_log(extra(), config=config(offset)), jp


@pytest.fixture(scope="module")
def jump():
    return make()


@pytest.fixture(scope="module")
def metrics(jump):
    log, _ = jump
    return J.jump_metrics(log, config())


# --------------------------------------------------------------------------------------
# the nominal jump
# --------------------------------------------------------------------------------------


def test_key_set_is_fixed(metrics):
    assert tuple(metrics) == J.JUMP_KEYS
    assert metrics["took_off"] is True


def test_apex_and_liftoff(metrics):
    assert metrics["planned_apex_m"] == pytest.approx(Z_LO + Z_H, abs=1e-12)
    assert metrics["apex_m"] == pytest.approx(Z_LO + Z_H, abs=1e-5)        # sampled within 0.5 ms of the top
    assert abs(metrics["apex_error_m"]) < 1e-5
    v = math.sqrt(2 * G * Z_H)
    assert metrics["planned_liftoff_velocity_mps"] == pytest.approx(v, rel=1e-12)
    # first aerial tick is <= 1 ms after the lift-off instant: speed lower by <= g dt
    assert v - G * DT - 1e-9 <= metrics["liftoff_velocity_mps"] <= v + 1e-9


def test_flight_and_touchdown(metrics, jump):
    _, jp = jump
    v = math.sqrt(2 * G * Z_H)
    assert metrics["flight_time_s"] == pytest.approx(2 * v / G, abs=DT + 1e-9)
    assert metrics["touchdown_velocity_mps"] == pytest.approx(-v, abs=1e-3)      # signed: falling
    assert metrics["touchdown_sole_lag_s"] == 0.0
    assert metrics["min_com_after_touchdown_m"] == pytest.approx(Z_LO - DEPTH, abs=1e-5)
    # h_td is sampled <= 1 ms after the touchdown instant: up to v dt lower than z_lo
    assert -v * DT - 1e-5 <= metrics["landing_depth_error_m"] <= 1e-5


def test_grf_peaks(metrics):
    v = math.sqrt(2 * G * Z_H)
    model = 1 + v * v / (G * DEPTH)                                              # 1 + 2 z_H / D = 3.5
    assert metrics["model_peak_grf_bw"] == pytest.approx(model, abs=0.01)
    assert metrics["peak_grf_bw"] == pytest.approx(model, abs=0.01)              # the ideal spring
    assert 0.95 * model <= metrics["peak_grf_filtered_bw"] <= metrics["peak_grf_bw"] + 1e-12
    assert metrics["model_liftoff_grf_bw"] == pytest.approx(1 + 2 * Z_H / Z_D)   # 3
    # 20 ms average of 1 + 2 cos(w t) from the stoop bottom: 1 + 2 sin(0.01 w... )/(...) ~ 2.95
    assert 0.97 * 3.0 <= metrics["liftoff_peak_grf_filtered_bw"] <= 3.0


def test_landing_quality_and_settling(metrics, jump):
    _, jp = jump
    assert metrics["reflight"] is False
    assert metrics["foot_lift_after_touchdown"] is False
    assert metrics["settle_time_s"] == pytest.approx(jp.settle_time(), abs=2 * DT)
    assert metrics["final_com_height_m"] == pytest.approx(LAND_H, abs=1e-6)


def test_zmp_drift_torque(metrics, jump):
    log, jp = jump
    assert metrics["zmp_margin_min_m"] == pytest.approx(0.03, abs=1e-9)     # worst in the landing phase
    drift = math.hypot(*DRIFT) * log["t"][-1] / jp.T_end                    # the last tick is <= T_end
    assert metrics["com_horizontal_drift_m"] == pytest.approx(drift, abs=1e-12)
    assert metrics["peak_torque_ratio"] == pytest.approx(0.75)
    assert metrics["tau_clip_ticks"] == 7
    assert metrics["ground_offset_m"] == 0.0


def test_compute_metrics_dispatches_jump(jump):
    log, _ = jump
    assert compute_metrics(log) == J.jump_metrics(log, config())   # config from log.config


def test_events(jump):
    log, jp = jump
    ev = J.jump_events(log, config())
    t = log["t"]
    assert t[ev.stoop_bottom] == pytest.approx(jp.T1 - T_REST / 2, abs=T_REST / 2 + DT)   # at rest down there
    assert t[ev.aerial] == pytest.approx(jp.T2, abs=DT)
    assert t[ev.apex] == pytest.approx(jp.T_apex, abs=DT)
    assert t[ev.touchdown] == pytest.approx(jp.T_td, abs=DT)
    assert t[ev.max_compression] == pytest.approx(jp.T3, abs=DT)
    assert t[ev.settled] - t[ev.touchdown] == pytest.approx(jp.settle_time(), abs=2 * DT)


# --------------------------------------------------------------------------------------
# re-flight, lifted foot
# --------------------------------------------------------------------------------------


def _with_contact_gap(ticks, soles=(0, 1), at=None):
    rl, jp = jump_log()
    k0 = int(round(((jp.T3 + 0.5) if at is None else at) / DT))
    for s in soles:
        rl["contact"][k0:k0 + ticks, s] = False
    return J.jump_metrics(rl.to_log(extra(), config=config()), config())


def test_reflight_10ms_counts():
    m = _with_contact_gap(10)
    assert m["reflight"] is True and m["foot_lift_after_touchdown"] is True


def test_reflight_3ms_does_not_count():
    m = _with_contact_gap(3)
    assert m["reflight"] is False and m["foot_lift_after_touchdown"] is False


def test_one_sole_lifted_is_not_a_reflight():
    m = _with_contact_gap(10, soles=(1,))
    assert m["reflight"] is False and m["foot_lift_after_touchdown"] is True


def test_second_sole_landing_late_is_a_lag_not_a_lift():
    rl, jp = jump_log()
    k = int(math.ceil(jp.T_td / DT - 1e-9))          # touchdown tick
    rl["contact"][k:k + 6, 1] = False                # the right sole lands 6 ms after the left
    m = J.jump_metrics(rl.to_log(extra(), config=config()), config())
    assert m["touchdown_sole_lag_s"] == pytest.approx(0.006, abs=1e-9)
    assert m["foot_lift_after_touchdown"] is False and m["reflight"] is False


def test_contact_chatter_at_liftoff_is_not_the_flight():
    rl, jp = jump_log()
    a = int(math.ceil(jp.T2 / DT - 1e-9))            # first aerial tick = first airborne tick
    rl["contact"][a + 2:a + 5] = True                # 2 ms off, 3 ms on again, then the real flight
    log = rl.to_log(extra(), config=config())
    m = J.jump_metrics(log, config())
    ev = J.jump_events(log, config())
    assert ev.flight[0] == a + 5
    assert m["flight_time_s"] == pytest.approx(jp.T_td - (a + 5) * DT, abs=DT + 1e-9)
    assert log["t"][ev.touchdown] == pytest.approx(jp.T_td, abs=DT)


# --------------------------------------------------------------------------------------
# ground offset: the floor drops 2 cm at the apex
# --------------------------------------------------------------------------------------


def test_ground_offset():
    off = -0.02
    log, jp = make(off)
    m = J.jump_metrics(log, config(off))
    assert m["ground_offset_m"] == off
    assert m["apex_m"] == pytest.approx(Z_LO + Z_H, abs=1e-5)                # above the take-off floor
    v_td = math.sqrt(2 * G * (Z_H - off))                                   # fell z_H + 2 cm
    assert m["flight_time_s"] == pytest.approx(jp.T_td - jp.T2, abs=DT + 1e-9)
    assert m["flight_time_s"] > 2 * math.sqrt(2 * G * Z_H) / G + 0.01
    assert m["touchdown_velocity_mps"] == pytest.approx(-v_td, abs=1.5e-3)
    # landing heights above the touchdown floor
    assert m["min_com_after_touchdown_m"] == pytest.approx(Z_LO - DEPTH, abs=1e-5)
    assert -v_td * DT - 1e-5 <= m["landing_depth_error_m"] <= 1e-5
    assert m["model_peak_grf_bw"] == pytest.approx(1 + v_td ** 2 / (G * DEPTH), abs=0.015)
    assert m["peak_grf_bw"] == pytest.approx(1 + v_td ** 2 / (G * DEPTH), abs=0.015)
    assert m["final_com_height_m"] == pytest.approx(LAND_H, abs=1e-6)
    assert m["settle_time_s"] is not None and m["zmp_margin_min_m"] == pytest.approx(0.03, abs=1e-9)


# --------------------------------------------------------------------------------------
# never took off / never landed
# --------------------------------------------------------------------------------------

FLIGHT_KEYS = ("apex_m", "apex_error_m", "liftoff_velocity_mps", "flight_time_s", "touchdown_velocity_mps",
               "touchdown_sole_lag_s", "min_com_after_touchdown_m", "landing_depth_error_m", "peak_grf_bw",
               "peak_grf_filtered_bw", "model_peak_grf_bw", "reflight", "foot_lift_after_touchdown",
               "settle_time_s")


def test_never_switched_to_aerial():
    jp = Jump()
    log, _ = make(t_end=jp.T2 - 0.01)               # the log ends during the lift-off push
    m = J.jump_metrics(log, config())
    assert tuple(m) == J.JUMP_KEYS and m["took_off"] is False
    for k in FLIGHT_KEYS:
        assert m[k] is None, k
    assert m["planned_apex_m"] == pytest.approx(Z_LO + Z_H)
    assert m["liftoff_peak_grf_filtered_bw"] is not None
    assert m["zmp_margin_min_m"] == pytest.approx(0.05, abs=1e-9)
    assert m["final_com_height_m"] is not None


def test_aerial_commanded_but_feet_never_left():
    rl, _ = jump_log()
    rl["contact"][:] = True
    m = J.jump_metrics(rl.to_log(extra(), config=config()), config())
    assert m["took_off"] is False
    assert m["liftoff_velocity_mps"] is not None and m["apex_m"] is not None   # the switch happened
    for k in FLIGHT_KEYS[3:]:
        assert m[k] is None, k


def test_still_in_the_air_at_the_end():
    jp = Jump()
    log, _ = make(t_end=jp.T_apex)
    m = J.jump_metrics(log, config())
    assert m["took_off"] is True
    assert m["liftoff_velocity_mps"] is not None
    for k in FLIGHT_KEYS[3:]:
        assert m[k] is None, k


def test_missing_config_key_names_it(jump):
    log, _ = jump
    cfg = config()
    del cfg["landing_depth"]
    with pytest.raises(ValueError, match="landing_depth"):
        J.jump_metrics(log, cfg)


# --------------------------------------------------------------------------------------
# the GRF plot and its model curves
# --------------------------------------------------------------------------------------


def test_model_grf_curves(jump):
    log, jp = jump
    cur = J.model_grf_curves(log, config())
    t = log["t"]
    lo = np.flatnonzero(np.isfinite(cur["liftoff"]))
    assert t[lo[0]] == pytest.approx(jp.T1, abs=DT)
    assert cur["liftoff"][lo[0]] == pytest.approx(1 + 2 * Z_H / Z_D, abs=1e-3)   # the stoop bottom
    # the synthetic force is the model force: the curves match the logged GRF in their phases
    bw = log["grf"][:, 2] / (MASS * G)
    assert np.allclose(cur["liftoff"][lo], bw[lo], atol=1e-9)
    ld = np.flatnonzero(np.isfinite(cur["landing"]))
    assert t[ld[0]] == pytest.approx(jp.T_td, abs=DT)
    # h_td is sampled up to one tick after the touchdown instant, when the spring is already
    # compressed by up to v_td dt: the model curve is lower by up to K v_td dt / g body weights
    tol = jp.w2 ** 2 * jp.v_td * DT / G + 1e-3
    assert np.all(bw[ld] - cur["landing"][ld] >= -1e-3) and np.all(bw[ld] - cur["landing"][ld] <= tol)
    assert cur["landing"][ld[0]] == pytest.approx(1.0, abs=1e-12)             # neutral at touchdown
    peak = J.jump_metrics(log, config())["model_peak_grf_bw"]
    assert peak - tol <= np.nanmax(cur["landing"]) <= peak + 1e-3


def test_plot_jump_grf(jump, tmp_path):
    log, _ = jump
    p = JP.plot_jump_grf(log, tmp_path / "grf.png")
    assert p.is_file() and p.stat().st_size > 10_000
    # a log that never took off still plots
    jp = Jump()
    log2, _ = make(t_end=jp.T2 - 0.01)
    assert JP.plot_jump_grf(log2, tmp_path / "grf2.png").is_file()
