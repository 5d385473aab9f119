"""The default jump and step, tried in the robot's own scene before they run (docs/jump.md,
"Trials"; docs/step.md, "Trials").

The feasibility check (``viip.feasibility``) reads the limits at the design's postures: the
lift-off's torque and speed, the landing's torque. What it does not see is the motion in
between -- e.g. G1's zero-momentum squat leans its 14.9 kg upper body 13-25 deg and its
35 N m waist pitch saturates while the lift-off straightens it (docs/robots.md). So the
default design is tried: simulated as it would run, with nothing written, and run when it
meets its verdict. When it does not, the search goes on in trials, and a design it finds
must land within the trials' margin (``TRIAL_SHARE`` of each tolerance, the ZMP
``TRIAL_ZMP_SHARE`` of the sole's half width inside): a design on the edge of a target
flips with a seed, the estimator or a millimetre.

The jump (``tried_jump_design``): the lift-off heights of ``feasibility.liftoff_designs``
(in steps of ``TRIAL_LIFTOFF_STEP``), at each a bisection of the jump height between the
best that landed and the largest the limits allow, to ``TRIAL_RESOLUTION`` of the scaled
jump height and not below ``TRIAL_FLOOR`` of it. The step (``tried_step_design``): the
profile's design with a gentler kick, a lower stance height and narrower feet, nearest
first (``STEP_INCREMENTS``, ``STEP_HEIGHTS``, ``STEP_STANCES``); the first that steps.
At most ``MAX_TRIALS`` simulations. A trial is the user's run without its disturbances:
the same control period, physics, sensors and estimator; no push, noise, delay, model
error, reactive step or floor offset (the jump's limits are checked for the floor it lands
on, the trial lands on the take-off floor: the offset is unknown to the controller).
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
#: the step's searched designs: these shares of the profile's increment, height, stance
STEP_INCREMENTS = (1.0, 0.8, 0.6, 0.4)
STEP_HEIGHTS = (1.0, 0.96, 0.92)
STEP_STANCES = (1.0, 0.8)
#: a joint "at its limit" on a tick: |tau| at least this share of its torque limit
SATURATED = 0.99
#: a searched design lands when it meets its verdict within this share of each tolerance
#: (the jump's apex, lift-off velocity and filtered peak GRF, the step's swing clearance over
#: it, the settling time; docs/log-format.md), with its ZMP ``TRIAL_ZMP_SHARE`` of the
#: sole's half width inside
TRIAL_SHARE = 0.75
TRIAL_ZMP_SHARE = 0.05


def _values(d: dict) -> str:
    return ", ".join(f"{k} {v:+.3g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else f"{k} {v}"
                     for k, v in d.items())


def _row_value(m: dict, key: str):
    return ((m.get("targets") or {}).get(key) or {}).get("value")


def margins_missed(m: dict, z_H: float, half_width: float) -> dict:
    """The jump's targets a passing run meets without the trials' margin: {name: value}."""
    from ..analysis.verdict import APEX_ERROR_FRACTION, APEX_ERROR_M, GRF_FRACTION, LIFTOFF_SPEED_FRACTION

    limits = {"apex_error_m": TRIAL_SHARE * max(APEX_ERROR_M, APEX_ERROR_FRACTION * z_H),
              "liftoff_velocity_error": TRIAL_SHARE * LIFTOFF_SPEED_FRACTION,
              "peak_grf_filtered_error": TRIAL_SHARE * GRF_FRACTION}
    out = {k: _row_value(m, k) for k, lim in limits.items()
           if _row_value(m, k) is not None and abs(_row_value(m, k)) > lim}
    return out | _settle_and_zmp_missed(m, half_width)


def step_margins_missed(m: dict, standing_height: float, half_width: float) -> dict:
    """The step's targets a passing run meets without the trials' margin: the swing
    clearance at least the verdict's over ``TRIAL_SHARE``, the settling time and the ZMP
    as the jump's."""
    from ..analysis.verdict import CLEARANCE_FRACTION

    c = _row_value(m, "swing_clearance_m")
    out = {"swing_clearance_m": c} if c is not None and c < CLEARANCE_FRACTION * standing_height / TRIAL_SHARE else {}
    return out | _settle_and_zmp_missed(m, half_width)


def _settle_and_zmp_missed(m, half_width):
    from ..analysis.verdict import SETTLE_S

    out = {}
    settle, zmp = _row_value(m, "settle_time_s"), _row_value(m, "zmp_margin_min_m")
    if settle is not None and settle > TRIAL_SHARE * SETTLE_S:
        out["settle_time_s"] = settle
    if zmp is not None and zmp < TRIAL_ZMP_SHARE * half_width:
        out["zmp_margin_min_m"] = zmp
    return out


def saturation(log, phase: str = "liftoff") -> dict | None:
    """The joint that spent the largest share of ``phase`` at its torque limit:
    ``{joint, share, peak}`` (share of the phase's ticks with |tau| >= 0.99 of the limit,
    peak |tau| / limit over them), None when the log has no tick of that phase."""
    names = [str(n) for n in log["phase_names"]]
    if phase not in names:
        return None
    ticks = np.asarray(log["phase"]) == names.index(phase)
    if not ticks.any():
        return None
    lim = np.asarray(log["tau_limit"], dtype=float)
    ok = np.isfinite(lim) & (lim > 0)
    ratio = np.abs(np.asarray(log["tau"])[ticks]) / np.where(ok, lim, np.inf)
    share = np.mean(ratio >= SATURATED, axis=0)
    k = int(np.argmax(share + 1e-9 * ratio.max(axis=0)))  # ties: the higher peak
    return {"joint": str(log["joint_names"][k]), "share": float(share[k]), "peak": float(ratio[:, k].max())}


class Trials:
    """Runs trials of a motion's designs (``try_design``: simulated, nothing written) and
    keeps them (``trials``: each a dict of the design, ``ok``, ``status``, ``missed``
    targets, ``short`` -- met, not within the margin --, the ``saturated`` joint of
    ``phase``; or ``refused``, not simulated). A subclass gives the design's ``keys``, its
    text (``head``), its refusal before a run (``refusal``), its run (``run``) and its
    margin (``short_of``).

    ``run_kwargs``: keyword arguments of the motion's ``viip.sim.scenarios.run_*`` that
    make the trial the user's run. ``report(line)``: called with each trial's line."""

    motion = ""
    keys: tuple = ()
    phase = ""
    lands = "lands"

    def __init__(self, robot, run_kwargs: dict, report=None, max_trials: int = MAX_TRIALS):
        self.robot = robot
        self.run_kwargs = dict(run_kwargs)
        self.report = report
        self.max_trials = int(max_trials)
        self.trials: list[dict] = []
        self._seen: dict = {}
        #: the entry of the design ``try_design`` was last called with (tried now or before)
        self.last: dict | None = None
        half = robot.sole_half_extents
        self.half_width = float(np.min(half)) if half is not None else 0.0

    @property
    def simulated(self) -> int:
        return sum(1 for t in self.trials if not t.get("refused"))

    @property
    def exhausted(self) -> bool:
        return self.simulated >= self.max_trials

    def head(self, design: dict) -> str:
        raise NotImplementedError

    def refusal(self, design: dict) -> str | None:
        return None

    def run(self, design: dict):
        raise NotImplementedError

    def short_of(self, metrics: dict, design: dict) -> dict:
        raise NotImplementedError

    def try_design(self, design: dict, margin: bool = True) -> bool:
        """Whether ``design`` meets its verdict in its trial (with ``margin``: within the
        trials' margin too). A design tried before is not simulated again."""
        key = tuple(round(float(design[k]), 9) for k in self.keys)
        if key in self._seen:
            self.last = self._seen[key]
            return self.last["ok"]
        entry = {"design": {k: float(design[k]) for k in self.keys}}
        why = self.refusal(design)
        if why is not None:
            entry.update(ok=False, refused=why)
            return self._keep(key, entry)
        res = self.run(design)
        if res.status == "interrupted":
            raise interrupts.Interrupted(res.signal or interrupts.SIGNALS[0])
        m = res.metrics
        missed = {k: row["value"] for k, row in (m.get("targets") or {}).items() if not row["ok"]}
        short = self.short_of(m, design) if margin and m.get("verdict") == "pass" else {}
        sat = saturation(res.log, self.phase) if res.log is not None and len(res.log["t"]) else None
        entry.update(ok=m.get("verdict") == "pass" and not short, status=res.status, missed=missed, short=short,
                     saturated=sat)
        return self._keep(key, entry)

    def _keep(self, key, entry):
        self._seen[key] = self.last = entry
        self.trials.append(entry)
        if self.report is not None:
            self.report(f"{self.motion}: trial {len(self.trials)}: {self.describe(entry)}")
        return entry["ok"]

    def describe(self, t: dict) -> str:
        """One trial as text: '0.102 m from 0.641 m: missed liftoff_velocity_error -0.0186;
        waist_pitch_joint at its torque limit on 95% of the liftoff'."""
        head = self.head(t["design"])
        if t.get("refused"):
            return f"{head}: refused ({t['refused']})"
        if t["ok"]:
            return f"{head}: {self.lands}"
        if t["status"] != "ok":
            what = t["status"]
        elif t["missed"]:
            what = "missed " + _values(t["missed"])
        else:
            what = f"passed, not with the trials' margin ({_values(t['short'])})"
        s = t.get("saturated")
        if s and s["share"] >= 0.01:
            what += f"; {s['joint']} at its torque limit on {s['share']:.0%} of the {self.phase}"
        return f"{head}: {what}"

    def summary(self) -> list:
        """The trials for config.json (non-finite numbers as None)."""
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v
        out = []
        for t in self.trials:
            e = {"design": t["design"], "ok": t["ok"]}
            if t.get("refused"):
                e["refused"] = t["refused"]
            else:
                e.update(status=t["status"], missed={k: clean(v) for k, v in t["missed"].items()},
                         short={k: clean(v) for k, v in t["short"].items()}, saturated=t.get("saturated"))
            out.append(e)
        return out


class JumpTrials(Trials):
    """Trials of jump designs (``feasibility``'s design dicts). ``run_kwargs``: of
    ``run_jump`` (dt, physics_dt, gains, tasks, estimator, sensor_model, seed, ...);
    ``scheme_kwargs`` without ``landing_omega``, which each design sets. ``ground_offset``:
    the floor the run lands on, which the limits are checked for (``check_jump``); the
    trial itself lands on the take-off floor: the offset is unknown to the controller, a
    disturbance like a push."""

    motion, phase = "jump", "liftoff"
    keys = ("liftoff_height", "stoop_depth", "jump_height", "landing_depth", "landing_height", "landing_omega")

    def __init__(self, robot, run_kwargs: dict, report=None, max_trials: int = MAX_TRIALS, ground_offset=0.0):
        super().__init__(robot, run_kwargs, report, max_trials)
        self.ground_offset = float(ground_offset)

    def head(self, d):
        return f"{d['jump_height']:.3f} m from {d['liftoff_height']:.3f} m"

    def refusal(self, design):
        offset = self.ground_offset
        if offset > 0 and not offset < design["jump_height"]:
            return f"the floor {offset:g} m up would rise into the soles"
        try:
            check_jump(self.robot, design["liftoff_height"], design["stoop_depth"], design["jump_height"],
                       design["landing_depth"], design["landing_height"], offset)
        except InfeasibleMotion as exc:
            return str(exc)
        return None

    def run(self, design):
        from .scenarios import run_jump

        kw = dict(self.run_kwargs)
        kw["scheme_kwargs"] = dict(kw.get("scheme_kwargs") or {}, landing_omega=design["landing_omega"])
        return run_jump(self.robot, None, liftoff_height=design["liftoff_height"], stoop_depth=design["stoop_depth"],
                        jump_height=design["jump_height"], landing_depth=design["landing_depth"],
                        landing_height=design["landing_height"], plots=False, progress=False, **kw)

    def short_of(self, metrics, design):
        return margins_missed(metrics, float(design["jump_height"]), self.half_width)


class StepTrials(Trials):
    """Trials of step designs ``{increment, stance, height}``. ``run_kwargs``: of
    ``run_step`` (srv_tau, dt, physics_dt, gains, tasks, design_kwargs, estimator, ...)."""

    motion, phase, lands = "step", "kick", "steps"
    keys = ("increment", "stance", "height")

    def head(self, d):
        return f"increment {d['increment'] * 1e3:.1f} mm, stance {d['stance']:.3f} m, height {d['height']:.3f} m"

    def refusal(self, design):
        from ..errors import PostureError
        from ..model.posture import standing_posture
        try:
            standing_posture(self.robot, design["height"], stance_width=design["stance"])
        except (PostureError, ValueError) as exc:
            return str(exc)
        return None

    def run(self, design):
        from .scenarios import run_step

        return run_step(self.robot, None, increment=design["increment"], stance=design["stance"],
                        height=design["height"], plots=False, progress=False, **self.run_kwargs)

    def short_of(self, metrics, design):
        return step_margins_missed(metrics, float(self.robot.profile.standing_height), self.half_width)


def tried_jump_design(robot, design: dict, trials: JumpTrials, tol: float = 1e-3) -> tuple[dict | None, dict | None]:
    """The default jump design (``feasibility.default_jump_design``'s dict) if it lands in
    its trial, else the design with the largest jump height that landed among the searched
    ones (module docstring), else None. Returns (that design or None, what refuses a larger
    jump: the failed trial of the smallest jump height above the chosen one at its lift-off
    height, None when the limits refuse it first or nothing was tried there)."""
    if trials.try_design(design, margin=False):  # the default runs when it meets its verdict
        return design, None
    J = robot.profile.jump
    H, omega, g = J["jump_height"], J["landing_omega"], robot.gravity
    offset = trials.ground_offset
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
            d = at(lo + res)
            if not trials.try_design(d):
                continue
            best, lo = d, lo + res
            if hi - lo < res:
                continue
        d = at(hi)
        if trials.try_design(d):
            best = d
            continue
        a, b = lo, hi  # a landed (or is 0), b did not
        while b - a > res and 0.5 * (a + b) >= TRIAL_FLOOR * H and not trials.exhausted:
            mid = 0.5 * (a + b)
            d = at(mid)
            if trials.try_design(d):
                best, a = d, mid
            else:
                b = mid
    if best is None:
        return None, None
    above = [t for t in trials.trials if not t["ok"] and not t.get("refused")
             and abs(t["design"]["liftoff_height"] - best["liftoff_height"]) < 1e-9
             and t["design"]["jump_height"] > best["jump_height"]]
    return best, min(above, key=lambda t: t["design"]["jump_height"]) if above else None


def tried_default_jump(robot, D: dict, run_kwargs: dict, report=None, ground_offset: float = 0.0) -> dict:
    """``D`` (``feasibility.default_jump_design``'s dict: the design, ``refused``: the
    limits' refusal of the scaled design), tried (:func:`tried_jump_design`): that dict for
    the design that landed -- ``D`` itself when it did -- plus ``trials`` (the
    :class:`JumpTrials`), ``trial_refusal`` (the failed trial just above the chosen design,
    or None) and ``landed`` (False: no trial landed; the design is then ``D``'s)."""
    T = JumpTrials(robot, run_kwargs, report, ground_offset=ground_offset)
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
                f"the first: {T.describe(first)}); running the default design")
    s = (f"jump: the default design does not land in its trial ({T.describe(first)}); of {T.simulated} trials "
         f"(docs/jump.md, 'Trials') the largest that lands is {D['jump_height']:.3f} m from a lift-off at "
         f"{D['liftoff_height']:.3f} m, stoop and landing depth {D['stoop_depth']:.3f} m, landing height "
         f"{D['landing_height']:.3f} m at {D['landing_omega']:.1f} rad/s")
    if D["trial_refusal"] is not None:
        s += f"; above it {T.describe(D['trial_refusal'])}"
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


def tried_step_design(design: dict, trials: StepTrials) -> dict | None:
    """The step ``design`` ({increment, stance, height}) if it meets its verdict in its
    trial, else the first of the searched designs that steps within the trials' margin:
    the heights of ``STEP_HEIGHTS`` (outermost), stances of ``STEP_STANCES``, increments of
    ``STEP_INCREMENTS`` (innermost), each a share of the design's; else None."""
    if trials.try_design(design, margin=False):
        return design
    for h in STEP_HEIGHTS:
        for w in STEP_STANCES:
            for k in STEP_INCREMENTS:
                if trials.exhausted:
                    return None
                cand = {"increment": k * design["increment"], "stance": w * design["stance"],
                        "height": h * design["height"]}
                if trials.try_design(cand):
                    return cand
                if trials.last.get("refused"):  # no posture at this height and stance: no kick helps
                    break
    return None


def steps_note(design: dict, chosen: dict | None, trials: StepTrials) -> str | None:
    """One line on what the step's trials changed (None when the design stepped as it was)."""
    first = trials.trials[0]
    if first["ok"]:
        return None
    if chosen is None:
        return (f"step: no design the trials tried steps ({trials.simulated} simulations, docs/step.md, 'Trials'; "
                f"the profile's: {trials.describe(first)}); running the profile's")
    return (f"step: the profile's design does not step in its trial ({trials.describe(first)}); of "
            f"{trials.simulated} trials (docs/step.md, 'Trials') the first that steps: {trials.head(chosen)}")
