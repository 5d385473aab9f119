"""The default jump, tried in the robot's own scene before it is run (docs/jump.md, "Trials").

The feasibility check (``viip.feasibility``) reads the limits at the design's postures: the
lift-off's torque and speed, the landing's torque. What it does not see is the motion in
between -- e.g. G1's zero-momentum squat leans its 14.9 kg upper body 13-25 deg and its
35 N m waist pitch saturates while the lift-off straightens it (docs/robots.md). So the
default design (``feasibility.default_jump_design``) is tried: simulated as it would run,
with nothing written, and kept when it meets the jump's verdict with a margin
(``TRIAL_SHARE``, ``TRIAL_ZMP_SHARE``). When it does not, the
design search goes on with trials: the lift-off heights of ``feasibility.liftoff_designs``
(in steps of ``TRIAL_LIFTOFF_STEP``), at each a bisection of the jump height between the
best that landed and the largest the limits allow, to ``TRIAL_RESOLUTION`` of the scaled
jump height and not below ``TRIAL_FLOOR`` of it, at most ``MAX_TRIALS`` simulations. A trial is the user's run without its
disturbances: the same control period, physics, sensors and estimator, and floor offset,
no push, noise, delay or model error.
"""

from __future__ import annotations

import math

import numpy as np

from .. import interrupts
from ..errors import InfeasibleMotion
from ..feasibility import check_jump, liftoff_designs, largest_design_at

#: the lift-off heights tried: steps of this share of the scaled lift-off height
TRIAL_LIFTOFF_STEP = 0.03
#: the bisection of the jump height stops at this share of the scaled jump height
TRIAL_RESOLUTION = 0.02
#: the bisection tries no jump height below this share of the scaled one
TRIAL_FLOOR = 0.25
#: at most this many simulations
MAX_TRIALS = 24
#: a joint "at its limit" on a tick: |tau| at least this share of its torque limit
SATURATED = 0.99
#: a trial lands when it meets the jump's verdict within this share of each tolerance (apex,
#: lift-off velocity, filtered peak GRF, settling time; docs/log-format.md), with its ZMP
#: ``TRIAL_ZMP_SHARE`` of the sole's half width inside: the design a trial picks must not
#: sit on the edge of a target, where a seed, the estimator or a millimetre flips it
TRIAL_SHARE = 0.75
TRIAL_ZMP_SHARE = 0.05


def margins_missed(m: dict, z_H: float, half_width: float) -> dict:
    """The jump's targets a passing run meets without the trial's margin: {name: value}."""
    from ..analysis.verdict import (APEX_ERROR_FRACTION, APEX_ERROR_M, GRF_FRACTION, LIFTOFF_SPEED_FRACTION,
                                    SETTLE_S)

    rows = m.get("targets") or {}
    limits = {"apex_error_m": TRIAL_SHARE * max(APEX_ERROR_M, APEX_ERROR_FRACTION * z_H),
              "liftoff_velocity_error": TRIAL_SHARE * LIFTOFF_SPEED_FRACTION,
              "peak_grf_filtered_error": TRIAL_SHARE * GRF_FRACTION}
    out = {k: rows[k]["value"] for k, lim in limits.items()
           if k in rows and rows[k]["value"] is not None and abs(rows[k]["value"]) > lim}
    settle = (rows.get("settle_time_s") or {}).get("value")
    if settle is not None and settle > TRIAL_SHARE * SETTLE_S:
        out["settle_time_s"] = settle
    zmp = (rows.get("zmp_margin_min_m") or {}).get("value")
    if zmp is not None and zmp < TRIAL_ZMP_SHARE * half_width:
        out["zmp_margin_min_m"] = zmp
    return out


def saturation(log) -> dict | None:
    """The joint that spent the largest share of the lift-off at its torque limit:
    ``{joint, share, peak}`` (share of the ``liftoff`` ticks with |tau| >= 0.99 of the
    limit, peak |tau| / limit over them), None without a lift-off."""
    names = [str(n) for n in log["phase_names"]]
    if "liftoff" not in names:
        return None
    ticks = np.asarray(log["phase"]) == names.index("liftoff")
    if not ticks.any():
        return None
    lim = np.asarray(log["tau_limit"], dtype=float)
    ok = np.isfinite(lim) & (lim > 0)
    ratio = np.abs(np.asarray(log["tau"])[ticks]) / np.where(ok, lim, np.inf)
    share = np.mean(ratio >= SATURATED, axis=0)
    k = int(np.argmax(share + 1e-9 * ratio.max(axis=0)))  # ties: the higher peak
    return {"joint": str(log["joint_names"][k]), "share": float(share[k]), "peak": float(ratio[:, k].max())}


def describe_trial(t: dict) -> str:
    """One trial as text: '0.101 m from 0.641 m: missed liftoff_velocity_error -0.016 (...);
    waist_pitch_joint at its torque limit on 96 % of the lift-off'."""
    d = t["design"]
    head = f"{d['jump_height']:.3f} m from {d['liftoff_height']:.3f} m"
    if t.get("refused"):
        return f"{head}: refused ({t['refused']})"
    if t["ok"]:
        return f"{head}: lands"

    def values(d):
        return ", ".join(f"{k} {v:+.3g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else f"{k} {v}"
                         for k, v in d.items())
    if t["status"] != "ok":
        what = t["status"]
    elif t["missed"]:
        what = "missed " + values(t["missed"])
    else:
        what = f"passed, not with the trials' margin ({values(t['short'])})"
    s = t.get("saturated")
    if s and s["share"] > 0:
        what += f"; {s['joint']} at its torque limit on {s['share']:.0%} of the lift-off"
    return f"{head}: {what}"


class JumpTrials:
    """Runs trials of jump designs (``try_design``) and keeps them (``trials``, a list of
    dicts: design, ok, status, missed targets, the saturated joint; or the refusal of the
    feasibility check, not simulated).

    ``run_kwargs``: the keyword arguments of ``viip.sim.scenarios.run_jump`` that make the
    trial the user's run (dt, physics_dt, gains, tasks, estimator, sensor_model, seed,
    ground_offset, ...); ``scheme_kwargs`` without ``landing_omega``, which each design
    sets. ``report(line)``: called with each trial's line (progress)."""

    def __init__(self, robot, run_kwargs: dict, report=None, max_trials: int = MAX_TRIALS):
        self.robot = robot
        self.run_kwargs = dict(run_kwargs)
        self.report = report
        self.max_trials = int(max_trials)
        self.trials: list[dict] = []
        self._seen: dict = {}

    @property
    def simulated(self) -> int:
        return sum(1 for t in self.trials if not t.get("refused"))

    def try_design(self, design: dict) -> bool:
        from .scenarios import run_jump

        key = (round(float(design["liftoff_height"]), 9), round(float(design["jump_height"]), 9))
        if key in self._seen:  # tried already (the default design is one of the searched ones)
            return self._seen[key]
        kw = dict(self.run_kwargs)
        offset = float(kw.get("ground_offset", 0.0))
        entry = {"design": {k: float(design[k]) for k in ("liftoff_height", "stoop_depth", "jump_height",
                                                           "landing_depth", "landing_height", "landing_omega")}}
        if offset > 0 and not offset < design["jump_height"]:  # the floor would rise into the soles
            entry.update(ok=False, refused=f"the floor {offset:g} m up would rise into the soles")
            return self._keep(entry)
        try:
            check_jump(self.robot, design["liftoff_height"], design["stoop_depth"], design["jump_height"],
                       design["landing_depth"], design["landing_height"], offset)
        except InfeasibleMotion as exc:
            entry.update(ok=False, refused=str(exc))
            return self._keep(entry)
        kw["scheme_kwargs"] = dict(kw.get("scheme_kwargs") or {}, landing_omega=design["landing_omega"])
        res = run_jump(self.robot, None, liftoff_height=design["liftoff_height"], stoop_depth=design["stoop_depth"],
                       jump_height=design["jump_height"], landing_depth=design["landing_depth"],
                       landing_height=design["landing_height"], plots=False, progress=False, **kw)
        if res.status == "interrupted":
            raise interrupts.Interrupted(res.signal or interrupts.SIGNALS[0])
        m = res.metrics
        missed = {k: row["value"] for k, row in (m.get("targets") or {}).items() if not row["ok"]}
        short = {}
        if m.get("verdict") == "pass":  # passed: with the trial's margins?
            half = self.robot.sole_half_extents
            short = margins_missed(m, float(design["jump_height"]), float(np.min(half)) if half is not None else 0.0)
        entry.update(ok=m.get("verdict") == "pass" and not short, status=res.status, missed=missed, short=short,
                     saturated=saturation(res.log) if res.log is not None and len(res.log["t"]) else None)
        return self._keep(entry)

    def _keep(self, entry):
        d = entry["design"]
        self._seen[(round(d["liftoff_height"], 9), round(d["jump_height"], 9))] = entry["ok"]
        self.trials.append(entry)
        if self.report is not None:
            self.report(f"jump: trial {len(self.trials)}: {describe_trial(entry)}")
        return entry["ok"]

    @property
    def exhausted(self) -> bool:
        return self.simulated >= self.max_trials


def tried_jump_design(robot, design: dict, trials: JumpTrials, tol: float = 1e-3) -> tuple[dict | None, dict | None]:
    """The default jump design (``feasibility.default_jump_design``'s dict) if it lands in
    its trial, else the design with the largest jump height that landed among the searched
    ones (module docstring), else None. Returns (that design or None, what refuses a larger
    jump: the failed trial of the smallest jump height above the chosen one at its lift-off
    height, None when the limits refuse it first or nothing was tried there)."""
    if trials.try_design(design):
        return design, None
    J = robot.profile.jump
    H, omega, g = J["jump_height"], J["landing_omega"], robot.gravity
    offset = float(trials.run_kwargs.get("ground_offset", 0.0))
    res = TRIAL_RESOLUTION * H
    best = None
    for z_lo, z_d in liftoff_designs(robot, J, TRIAL_LIFTOFF_STEP):
        if trials.exhausted:
            break
        hi = largest_design_at(robot, z_lo, z_d, H, omega, g, offset, tol)["design"]["jump_height"]
        lo = 0.0 if best is None else best["jump_height"]
        if hi < lo + res:  # the limits leave no room to beat the best
            continue

        def at(z_H, z_lo=z_lo, z_d=z_d):
            return largest_design_at(robot, z_lo, z_d, z_H, omega, g, offset, tol, only_top=True)["design"]

        if best is not None:  # does this lift-off height beat the best at all?
            if not trials.try_design(at(lo + res)):
                continue
            best, lo = at(lo + res), lo + res
            if hi - lo < res:
                continue
        if trials.try_design(at(hi)):
            best = at(hi)
            continue
        a, b = lo, hi  # a landed (or is 0), b did not
        while b - a > res and 0.5 * (a + b) >= TRIAL_FLOOR * H and not trials.exhausted:
            mid = 0.5 * (a + b)
            if trials.try_design(at(mid)):
                best, a = at(mid), mid
            else:
                b = mid
    if best is None:
        return None, None
    above = [t for t in trials.trials if not t["ok"] and not t.get("refused")
             and abs(t["design"]["liftoff_height"] - best["liftoff_height"]) < 1e-9
             and t["design"]["jump_height"] > best["jump_height"]]
    return best, min(above, key=lambda t: t["design"]["jump_height"]) if above else None


def trial_summary(trials: JumpTrials) -> list:
    """The trials for config.json: each one's design, ok, status, missed targets (finite
    numbers or None) and saturated joint."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v
    out = []
    for t in trials.trials:
        e = {"design": t["design"], "ok": t["ok"]}
        if t.get("refused"):
            e["refused"] = t["refused"]
        else:
            e.update(status=t["status"], missed={k: clean(v) for k, v in t["missed"].items()},
                     short={k: clean(v) for k, v in t["short"].items()}, saturated=t.get("saturated"))
        out.append(e)
    return out


def tried_default_jump(robot, D: dict, run_kwargs: dict, report=None) -> dict:
    """``D`` (``feasibility.default_jump_design``'s dict: the design, ``refused``: the
    limits' refusal of the scaled design), tried (:func:`tried_jump_design`): that dict for
    the design that landed -- ``D`` itself when it did -- plus ``trials`` (the
    :class:`JumpTrials`), ``trial_refusal`` (the failed trial just above the chosen design,
    or None) and ``landed`` (False: no trial landed; the design is then ``D``'s)."""
    T = JumpTrials(robot, run_kwargs, report)
    best, above = tried_jump_design(robot, D, T)
    out = (D if best is None else dict(best)) | {"refused": D["refused"]}
    return out | {"trials": T, "trial_refusal": above, "landed": best is not None}


def trials_note(D: dict) -> str | None:
    """One line on what the trials changed (None when the default landed as it was)."""
    T = D["trials"]
    first = T.trials[0]
    if first["ok"]:
        return None
    if not D["landed"]:
        return (f"jump: no design the trials tried lands ({T.simulated} simulations, docs/jump.md, 'Trials'; "
                f"the first: {describe_trial(first)}); running the limits' largest")
    s = (f"jump: the limits' largest does not land in its trial ({describe_trial(first)}); of {T.simulated} trials "
         f"(docs/jump.md, 'Trials') the largest that lands is {D['jump_height']:.3f} m from a lift-off at "
         f"{D['liftoff_height']:.3f} m, stoop and landing depth {D['stoop_depth']:.3f} m, landing height "
         f"{D['landing_height']:.3f} m at {D['landing_omega']:.1f} rad/s")
    if D["trial_refusal"] is not None:
        s += f"; above it {describe_trial(D['trial_refusal'])}"
    return s


def trial_limit(D: dict) -> dict | None:
    """The limit that refused a larger jump in its trial, for the run's plan (config.json
    ``plan.trial``; ``limits_used.trial`` in metrics.json holds the run's peak on it):
    ``{kind, joint, ratio (the trial's peak |tau| / limit), share, jump_height}``."""
    ref = D.get("trial_refusal")
    s = ref.get("saturated") if ref else None
    if not s or s["share"] <= 0:
        return None
    return {"kind": "N m", "joint": s["joint"], "ratio": s["peak"], "share": s["share"],
            "jump_height": ref["design"]["jump_height"]}
