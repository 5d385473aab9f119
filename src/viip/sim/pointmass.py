"""The paper's point-mass biped for MVIIP stepping (Sugihara & Nakamura, Section 5.2, Fig. 9-10).

A mass ``m`` concentrated at the COG on two weightless telescopic legs with point feet
(assumptions 1-4), in the frontal plane (world y-z; x = 0 throughout). Each leg pushes
along the line foot -> COG with the force :class:`viip.laws.mviip.stepper.MviipStepper` commands; a foot
on the floor cannot pull (a negative command exerts 0 and the foot counts as out of
contact); a foot in the air is placed where the stepper says (assumption 4).

Integration: classical RK4 at a fixed step (default 0.25 ms) on the COG state, the law
evaluated at every stage (the legs are ideal force sources). Two events are located by
bisection inside a step, then the step is finished with the new contact state:

* lift-off: leg K's Eq. (25) spring-damper expression reaching 0 during the kick;
* touchdown: the swing-foot target reaching the floor (z = 0) after its descent began.

The phase machine (:meth:`MviipStepper.update`) runs once per step and at each event.

Outputs (``run_pointmass_step``): ``log.npz`` in the foundation schema (docs/log-format.md)
plus ``leg_force``, ``leg_length``, ``leg_ref_length`` (N x 2, order K, S), ``config.json``,
``metrics.json`` (:func:`viip.analysis.step.step_metrics`), ``legs.png``, ``loci.png``,
``snapshots.png``. Fields without meaning for a point mass (``q``, ``tau``, ``tau_clipped``,
``sole_yaw``, ``torso_tilt``, ``ang_mom``, ``residual``) are absent; ``com_ref`` and
``zmp_ref`` are NaN (the law has no position reference); ``zmp`` and ``zmp_true`` are the
centre of pressure of the two point feet; ``sole_half_extents`` is 1 mm (point feet,
drawn as 2 mm squares so the support-region band of the loci plot exists).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..laws.checks import positive
from ..laws.constants import G
from ..laws.mviip.step_design import StepDesign
from ..laws.mviip.stepper import KICK, STEP_PHASES, SWING, MviipStepper
from ..log import RunLog, schema_fields
from ..schemes.step import StepScheme
from .runner import save_run

#: default mass (kg): HOAP-1
MASS = 6.0
#: half size of the point feet in the log (m); see the module docstring
POINT_FOOT_HALF = 1e-3
#: bisection: stop when the bracket is below this (s)
EVENT_TOL_S = 1e-9

#: extra per-tick fields of a step log: (K, S) pairs, as the whole-body step logs them
STEP_FIELDS = {name: (tuple(shape), np.float64) for name, shape in StepScheme.log_fields.items()}


@dataclass
class PointMassResult:
    """Outcome of a point-mass step run."""

    status: str  # "ok", "fell", "diverged"; of the saved run also "interrupted", "failed"
    reason: str
    metrics: dict[str, Any]
    config: dict[str, Any]
    log: Any  # viip.log.Log
    events: dict[str, float | None]
    design_values: dict[str, float | None]
    run_dir: Path | None = None
    files: list = field(default_factory=list)  # what the run folder holds
    signal: int | None = None  # the signal that interrupted the saving, if one did


@dataclass
class SimOutput:
    """Raw outcome of :func:`simulate_pointmass_step`."""

    runlog: RunLog
    extra: dict[str, Any]
    stepper: MviipStepper
    status: str
    reason: str

    def to_log(self, config: dict | None = None):
        """The run as a :class:`viip.log.Log` (validated against the schema)."""
        return self.runlog.to_log(self.extra, config=config)


def _rk4(f, t: float, s: list, h: float) -> list:
    k1 = f(t, s)
    s2 = [a + 0.5 * h * b for a, b in zip(s, k1)]
    k2 = f(t + 0.5 * h, s2)
    s3 = [a + 0.5 * h * b for a, b in zip(s, k2)]
    k3 = f(t + 0.5 * h, s3)
    s4 = [a + h * b for a, b in zip(s, k3)]
    k4 = f(t + h, s4)
    return [a + (h / 6.0) * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(s, k1, k2, k3, k4)]


def simulate_pointmass_step(
    design: StepDesign | None = None,
    *,
    stance: float = 0.10,
    height: float = 0.20,
    mass: float = MASS,
    g: float = G,
    duration: float = 2.0,
    dt: float = 2.5e-4,
    support: str = "right",
    hold: bool = False,
) -> "SimOutput":
    """Simulate the step; returns a :class:`SimOutput` (the recorder, its static fields,
    the stepper after the run, status and reason). ``stance`` is the lateral foot distance (m), ``height`` the initial COG height
    (m), centred between the feet, at rest. ``support`` names the S leg ("right": S at
    ``y = -stance/2``, K the left foot at ``+stance/2``; "left" mirrors it).

    ``hold`` (default False: the law acts continuously, evaluated at every RK4 stage,
    events bisected) runs the law as a sampled controller instead: the Eq. (34)
    acceleration of each tick ``dt`` is held over the tick (what a whole-body controller
    that integrates it into a COG velocity does), lift-off and touchdown are seen at the
    ticks. Used to measure the drift of leg S under a sampled law (docs/step.md).
    """
    zoh = bool(hold)
    design = design if design is not None else StepDesign()
    stance = positive("stance", stance, "m")
    height = positive("height", height, "m")
    mass = positive("mass", mass, "kg")
    g = positive("gravity g", g, "m/s^2")
    duration = positive("duration", duration, "s")
    dt = positive("dt", dt, "s")
    if not dt <= 1e-3:
        raise ParameterError(f"dt: got {dt!r} s; must be <= 1e-3 s (RK4 at 0.1-0.5 ms is the intended range)")
    if support not in ("right", "left"):
        raise ParameterError(f"support: got {support!r}; must be 'right' or 'left'")
    if design.increment_time >= duration:
        raise ParameterError(
            f"increment_time: got {design.increment_time!r} s; must be < duration = {duration!r} s"
        )
    sgn = -1.0 if support == "right" else 1.0  # y of the S foot is sgn * stance / 2
    iK, iS = (0, 1) if support == "right" else (1, 0)  # [left, right] index of each leg
    p_S = np.array([0.0, sgn * stance / 2.0, 0.0])
    p_K = np.array([0.0, -sgn * stance / 2.0, 0.0])
    p0 = np.array([0.0, 0.0, height])

    st = MviipStepper(design, m=mass, g=g, floor_z=0.0)
    st.reset(0.0, p0, p_K, p_S)
    contact = {"K": True, "S": True}
    pK = p_K.copy()

    def deriv(t: float, s: list) -> list:
        if st.phase == SWING:
            pos, vel = st.swing_target(t)
            kp, kv = pos, vel
        else:
            kp, kv = pK, None
        st.leg_forces(s[:3], s[3:], kp, p_S, kv, contact["K"], True)
        a = st.acc
        return [s[3], s[4], s[5], float(a[0]), float(a[1]), float(a[2])]

    n_est = int(duration / dt) + 8
    log = RunLog({**schema_fields(include=("zmp_true",)), **STEP_FIELDS}, capacity_hint=n_est)
    s = [0.0, 0.0, height, 0.0, 0.0, 0.0]
    t = 0.0
    status, reason = "ok", ""
    y_lo = min(p_S[1], p_K[1]) - stance
    y_hi = max(p_S[1], p_K[1]) + stance

    def record(t: float) -> None:
        if st.phase == SWING:
            pos, vel = st.swing_target(t)
            foot = pos.copy()
            fv = vel
        else:
            foot, fv = pK, None
        fK, fS = st.leg_forces(s[:3], s[3:], foot, p_S, fv, contact["K"], True)
        i = log.next()
        b = log.buf
        b["t"][i] = t
        b["phase"][i] = st.phase
        b["com"][i] = s[:3]
        b["com_vel"][i] = s[3:]
        dK, dS = st.d_K, st.d_S
        grf = fK * dK + fS * dS
        b["grf"][i] = grf
        b["fz_ref"][i] = grf[2]
        fzK, fzS = fK * dK[2], fS * dS[2]
        cK = contact["K"] and fK > 0.0
        cS = fS > 0.0
        b["contact"][i, iK] = cK
        b["contact"][i, iS] = cS
        fz = fzK + fzS
        if fz > 0.0:
            cop = (fzK * foot[:2] + fzS * p_S[:2]) / fz
            b["zmp"][i] = cop
            b["zmp_true"][i] = cop
        b["floor_z"][i] = 0.0
        b["sole_pos"][i, iK] = foot
        b["sole_pos"][i, iS] = p_S
        b["leg_force"][i] = (fK, fS)
        b["leg_length"][i] = (st.l_K, st.l_S)
        b["leg_ref_length"][i] = (st.l_ref_K, st.l_ref_S if st.holds_support_length else np.nan)

    while True:
        if zoh and st.phase == SWING and st.events["descent"] is not None and st.swing_height(t) <= 0.0:
            pK = st.swing_target(t)[0].copy()  # touchdown, seen at the tick
            pK[2] = 0.0
            contact["K"] = True
        # phase machine at the start of the step (K foot: its current position)
        foot = st.swing_target(t)[0] if st.phase == SWING else pK
        st.update(t, s[:3], s[3:], foot, p_S, contact["K"], True)
        if st.phase == SWING:
            contact["K"] = False
        record(t)
        if not all(math.isfinite(x) for x in s):
            status, reason = "diverged", f"non-finite COG state at t = {t:.4f} s"
            break
        if s[2] < 0.5 * height or not (y_lo < s[1] < y_hi):
            status, reason = "fell", f"COG left the stance region at t = {t:.4f} s (y = {s[1]:.4f} m, z = {s[2]:.4f} m)"
            break
        if t >= duration - 1e-12:
            break
        h_left = min(dt, duration - t)
        if zoh:  # the tick's Eq. (34) acceleration held over the tick (exact for a constant one)
            a = st.acc
            for j in range(3):
                s[j] += s[3 + j] * h_left + 0.5 * float(a[j]) * h_left * h_left
                s[3 + j] += float(a[j]) * h_left
            t += h_left
            h_left = 0.0
        while h_left > 1e-15:
            s_new = _rk4(deriv, t, s, h_left)
            tau = None
            kind = None
            if st.phase == KICK and contact["K"]:
                if st.kick_force_raw(s_new[:3], s_new[3:], pK) <= 0.0:
                    kind = "liftoff"
                    lo, hi = 0.0, h_left
                    while hi - lo > EVENT_TOL_S:
                        mid = 0.5 * (lo + hi)
                        sm = _rk4(deriv, t, s, mid)
                        if st.kick_force_raw(sm[:3], sm[3:], pK) <= 0.0:
                            hi = mid
                        else:
                            lo = mid
                    tau = hi
            elif st.phase == SWING and st.events["descent"] is not None:
                if st.swing_height(t + h_left) <= 0.0:
                    kind = "touchdown"
                    lo, hi = 0.0, h_left
                    while hi - lo > EVENT_TOL_S:
                        mid = 0.5 * (lo + hi)
                        if st.swing_height(t + mid) <= 0.0:
                            hi = mid
                        else:
                            lo = mid
                    tau = hi
            if tau is None:
                s, t, h_left = s_new, t + h_left, 0.0
                break
            s = _rk4(deriv, t, s, tau)
            t += tau
            h_left -= tau
            if kind == "liftoff":
                contact["K"] = False
                st.update(t, s[:3], s[3:], pK, p_S, False, True)
            else:
                pos = st.swing_target(t)[0]
                pK = pos.copy()
                pK[2] = 0.0
                contact["K"] = True
                st.update(t, s[:3], s[3:], pK, p_S, True, True)
        t = round(t / dt) * dt if abs(t - round(t / dt) * dt) < 1e-9 else t

    extra = {
        "phase_names": np.array(STEP_PHASES),
        "sole_half_extents": np.array([POINT_FOOT_HALF, POINT_FOOT_HALF]),
        "mass": float(mass),
        "g": float(g),
    }
    return SimOutput(runlog=log, extra=extra, stepper=st, status=status, reason=reason)


def run_pointmass_step(
    out_dir: str | os.PathLike | None = None,
    increment: float = 0.02,
    increment_leg: str = "K",
    stance: float = 0.10,
    height: float = 0.20,
    h: float | None = None,
    k: float | None = None,
    duration: float = 2.0,
    *,
    dt: float = 2.5e-4,
    mass: float = MASS,
    g: float = G,
    support: str = "right",
    hold: bool = False,
    plots: bool = True,
    **design_kw,
) -> PointMassResult:
    """Run the point-mass step (the paper's scenario by default) and write the run folder.

    ``increment`` (m) raises the neutral length of leg ``increment_leg`` ("K", default,
    or "S", the paper's literal text) at ``increment_time`` (0.1 s); ``h`` (m) is the
    design-I rise (default: the middle of :func:`viip.laws.mviip.stance.kick_rise_window`), ``k``
    (N/m) overrides Eq. (30). Other :class:`viip.laws.mviip.step_design.StepDesign` fields pass through
    ``design_kw`` (e.g. ``support_law="pid"``). With ``out_dir`` None nothing is written.
    Returns a :class:`PointMassResult` (``status`` "ok", "fell" or "diverged").
    """
    from ..analysis.step import step_metrics

    design = StepDesign(increment=increment, increment_leg=_leg_name(increment_leg), h=h, k_kick=k, **design_kw)
    t0 = time.perf_counter()
    sim = simulate_pointmass_step(
        design, stance=stance, height=height, mass=mass, g=g, duration=duration, dt=dt, support=support, hold=hold)
    wall = time.perf_counter() - t0
    st, status, reason = sim.stepper, sim.status, sim.reason
    config = {
        "motion": "step",
        "model": "pointmass",
        "robot": "pointmass",
        "support_side": support,
        "kick_side": "left" if support == "right" else "right",
        "stance": stance,
        "height": height,
        "mass": mass,
        "g": g,
        "duration": duration,
        "dt": dt,
        "hold": bool(hold),
        "increment_time": design.increment_time,
        "design": design.as_dict(),
        "design_values": dict(st.design_values),
        "events": dict(st.events),
    }
    log_c = sim.to_log(config)
    if out_dir is None:
        metrics = step_metrics(log_c, config)
        return PointMassResult(status, reason, metrics, config, log_c, dict(st.events), dict(st.design_values))

    def plots_fn(log, d):
        from ..analysis.plots import plot_loci
        from ..analysis.step_plots import plot_legs, plot_pointmass_snapshots

        plot_legs(log, Path(d) / "legs.png")
        plot_loci(log, Path(d) / "loci.png", title="MVIIP step (point mass): CoG / ZMP loci")
        plot_pointmass_snapshots(log, Path(d) / "snapshots.png")

    run = save_run(out_dir, sim.runlog, sim.extra, config, status, reason, wall, dt, metrics_fn=step_metrics,
                   plots_fn=plots_fn if plots else None)
    return PointMassResult(run.status, run.reason, run.metrics, config, log_c, dict(st.events),
                           dict(st.design_values), run_dir=Path(out_dir), files=run.files, signal=run.signal)


def _leg_name(leg: str) -> str:
    """Normalise the increment leg name ("K"/"k"/"S"/"s")."""
    if not isinstance(leg, str) or leg.upper() not in ("K", "S"):
        raise ParameterError(f"increment_leg: got {leg!r}; must be 'K' (kicking leg) or 'S' (supporting leg)")
    return leg.upper()
