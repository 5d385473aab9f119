"""Before a run: can this robot do this motion within its joint, torque and speed limits?

Every check reads the limits from the robot model (``Robot.lower/upper/torque_limit/
velocity_limit``) and raises ``InfeasibleMotion`` (a ValueError) whose message names the
parameter, what it needs and the limit, e.g.
"jump height 0.12 m needs 14.2 N m at the knee l_knee; the limit is 10 N m".
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .errors import InfeasibleMotion, PostureError
from .model.posture import standing_posture
from .model.robot import SIDES, Robot
from .laws.vertical import liftoff_impedance
from .wbc.solve import damped_solve

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: fraction of a limit a plan may use (tracking lag and the PD need the rest)
TORQUE_MARGIN = 0.9
SPEED_MARGIN = 0.9


def _posture(robot, height, what, param):
    try:
        return standing_posture(robot, height)
    except PostureError:
        raise InfeasibleMotion(
            f"{what} puts the COG at {height:.3f} m above the floor, which '{robot.name}' cannot reach "
            f"within its joint limits", param) from None


def support_torques(robot: Robot, q: np.ndarray, force_bw: float) -> np.ndarray:
    """Joint torques holding configuration q statically against a vertical ground force of
    ``force_bw`` body weights whose resultant passes under the COG: each sole carries its
    share at its own centre, the shares split as the COG's projection lies between the
    soles (equal halves with the COG midway), so no sole is asked for a moment."""
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    g = pin.computeGeneralizedGravity(model, data, q)[6:]
    com = pin.centerOfMass(model, data, q)
    p = {side: data.oMf[robot.foot_frame_ids[side]].translation for side in SIDES}
    d = (p["right"] - p["left"])[:2]
    share_right = float(np.clip((com[:2] - p["left"][:2]) @ d / (d @ d), 0.0, 1.0)) if d @ d > 1e-12 else 0.5
    fz = force_bw * robot.mass * robot.gravity
    tau = g.copy()
    for side, share in (("left", 1.0 - share_right), ("right", share_right)):
        J = pin.getFrameJacobian(model, data, robot.foot_frame_ids[side], LWA)
        w = np.zeros(6)
        w[2] = share * fz  # a vertical force at the sole centre: no moment about it
        tau -= J[:, 6:].T @ w
    # the dynamic part: (force_bw - 1) m g accelerates the body; to first order the joint
    # torques scale with the ground force (the gravity torques are the 1 g case)
    return tau


def liftoff_joint_speeds(robot: Robot, q: np.ndarray, vz: float) -> np.ndarray:
    """Joint rates giving the COG a vertical speed vz with both soles planted and the base
    upright: the controller's own blocks (soles held, COG SRV, torso attitude, upper-body
    posture) with zero feedback gains, solved as each tick solves them."""
    from .interface import Measurement
    from .schemes.stand import StandScheme
    from .schemes.base import TaskGains
    from .wbc.controller import Controller

    scheme = StandScheme(height=0.2, tasks=TaskGains(k_foot=0.0, k_attitude=0.0, k_posture=0.0))
    ctrl = Controller(robot, scheme)
    m = Measurement(0.0, q[7:].copy(), np.zeros(robot.n_joints), q[:3].copy(), q[3:7].copy(),
                    np.zeros(3), np.zeros(3), np.zeros((2, 6)))
    ctrl.reset(m)
    st, plan = ctrl.state, ctrl.plan
    plan.set_support("left")
    plan.targets["cog"].velocity[:] = (0.0, 0.0, vz)
    plan.active = ("foot_rel", "cog", "attitude") + (("upper_posture",) if "upper_posture" in plan.targets else ())
    S = ctrl.stack
    S.set_active(plan.active)
    for b in ctrl.blocks:
        if b.name in plan.active:
            b.write(st, plan, S.J(b.name), S.v(b.name))
    return damped_solve(S, core=False).theta_dot.copy()


def _use(robot, demand, limit, kind):
    """(ratio, joint, demand, limit) of the joint that uses the most of its ``limit``
    (ratio = |demand| / limit; joints without a finite positive limit skipped)."""
    lim = np.asarray(limit, dtype=float)
    ok = np.isfinite(lim) & (lim > 0)
    ratio = np.where(ok, np.abs(demand) / np.where(ok, lim, 1.0), 0.0)
    k = int(np.argmax(ratio))
    return {"kind": kind, "ratio": float(ratio[k]), "joint": robot.joint_names[k], "demand": float(abs(demand[k])),
            "limit": float(lim[k])}


def jump_demands(robot: Robot, liftoff_height, stoop_depth, jump_height, landing_depth, ground_offset=0.0, g=None,
                 postures=None):
    """What a jump asks of the joints, against their limits (no margin applied): a dict of
    ``{"liftoff_torque", "liftoff_speed", "landing_torque"}``, each ``{kind, ratio, joint,
    demand, limit}`` for the joint nearest its limit, and the planned peaks
    ``liftoff_peak_force_bw``, ``liftoff_velocity_mps``, ``touchdown_velocity_mps``,
    ``landing_peak_force_bw``. ``postures``: (q_lo, q_bottom, q_td), else searched (raises
    ``InfeasibleMotion`` when one is out of reach)."""
    g = robot.gravity if g is None else g
    z_lo, z_d, z_H = liftoff_height, stoop_depth, jump_height
    if postures is None:
        q_lo = _posture(robot, z_lo, f"lift-off height {z_lo} m", "--liftoff-height")
        q_bottom = _posture(robot, z_lo - z_d, f"stoop depth {z_d} m from the lift-off height {z_lo} m",
                            "--stoop-depth")
        q_td = _posture(robot, z_lo - landing_depth,
                        f"landing depth {landing_depth} m below the touchdown height {z_lo} m", "--landing-depth")
    else:
        q_lo, q_bottom, q_td = postures
    # Eq. (11): the spring's force at the stoop bottom is m g (1 + 2 z_H / z_d)
    f_lo = 1.0 + 2.0 * z_H / z_d
    v0 = math.sqrt(2.0 * g * z_H)
    # landing: falling from the apex z_lo + z_H onto a floor offset by ground_offset (lower if < 0)
    v_td = math.sqrt(2.0 * g * max(z_H - ground_offset, 0.0))
    f_td = 1.0 + v_td * v_td / (g * landing_depth)   # Eq. (12) spring peak
    return {"liftoff_torque": _use(robot, f_lo * support_torques(robot, q_bottom, 1.0), robot.torque_limit, "N m"),
            "liftoff_speed": _use(robot, liftoff_joint_speeds(robot, q_lo, v0), robot.velocity_limit, "rad/s"),
            "landing_torque": _use(robot, f_td * support_torques(robot, q_td, 1.0), robot.torque_limit, "N m"),
            "liftoff_peak_force_bw": f_lo, "liftoff_velocity_mps": v0, "touchdown_velocity_mps": v_td,
            "landing_peak_force_bw": f_td}


#: the checks of ``check_jump``: demand key, the margin it may use, and its parameter
JUMP_CHECKS = (("liftoff_torque", TORQUE_MARGIN, "--jump-height"), ("liftoff_speed", SPEED_MARGIN, "--jump-height"),
               ("landing_torque", TORQUE_MARGIN, "--landing-depth"))


def describe_use(d: dict) -> str:
    """One demand as text: 'leg_left_4_joint 6.2 rad/s of 7 (0.88)'."""
    return f"{d['joint']} {d['demand']:.1f} {d['kind']} of {d['limit']:g} ({d['ratio']:.2f})"


def check_jump(robot: Robot, liftoff_height, stoop_depth, jump_height, landing_depth, landing_height,
               ground_offset=0.0, g=None):
    """Refuse a jump the robot's limits do not allow (before the run). Returns a dict of the
    planned peak numbers and every limit's use (``jump_demands``) for config.json."""
    g = robot.gravity if g is None else g
    z_lo, z_d, z_H = liftoff_height, stoop_depth, jump_height
    liftoff_impedance(z_lo, z_d, z_H, g)  # the design's own domain: z_d < z_lo (ParameterError)
    q_lo = _posture(robot, z_lo, f"lift-off height {z_lo} m", "--liftoff-height")
    q_bottom = _posture(robot, z_lo - z_d, f"stoop depth {z_d} m from the lift-off height {z_lo} m", "--stoop-depth")
    _posture(robot, landing_height, f"landing height {landing_height} m", "--landing-height")
    q_td = _posture(robot, z_lo - landing_depth, f"landing depth {landing_depth} m below the touchdown height {z_lo} m",
                    "--landing-depth")
    d = jump_demands(robot, z_lo, z_d, z_H, landing_depth, ground_offset, g, postures=(q_lo, q_bottom, q_td))
    what = {"liftoff_torque": f"jump height {z_H:.4g} m from a {z_d:.4g} m stoop ({d['liftoff_peak_force_bw']:.2f} "
                              "body weights at the bottom)",
            "liftoff_speed": f"jump height {z_H:.4g} m ({d['liftoff_velocity_mps']:.2f} m/s)",
            "landing_torque": f"landing at {d['touchdown_velocity_mps']:.2f} m/s with depth {landing_depth:.4g} m "
                              f"({d['landing_peak_force_bw']:.2f} body weights)"}
    over = sorted(((-round(d[key]["ratio"] / margin, 9), i, key, margin, param) for i, (key, margin, param)
                   in enumerate(JUMP_CHECKS) if d[key]["ratio"] > margin))
    if over:  # every limit exceeded, the most exceeded first (it names the parameter; ties in check order)
        parts = []
        for _, _, key, margin, _ in over:
            u = d[key]
            at = " at lift-off" if key == "liftoff_speed" else ""
            parts.append(f"{what[key]} needs {u['demand']:.1f} {u['kind']} at {u['joint']}{at}; the limit is "
                         f"{u['limit']:g} {u['kind']} (plans may use {margin:.0%} of it)")
        raise InfeasibleMotion("; and ".join(parts), over[0][4])
    return d


def landing_depth_for(stoop_depth: float, jump_height: float, design_height: float) -> float:
    """The touchdown spring's depth (m) for a jump of ``jump_height`` when the robot's
    design jump is ``design_height`` from a ``stoop_depth`` stoop: ``z_d sqrt(min(z_H / z_H,design, 1))``.

    Eq. (12) gives the spring's frequency ``sqrt(K_Pz) = |zdot_G-| / depth``, with
    ``|zdot_G-| = sqrt(2 g z_H)``; this depth keeps it at the design's (the paper's case
    scaled: landing depth = stoop depth), so the landing stops at the bottom with the force
    ``m g (1 + 2 sqrt(z_H z_H,design) / z_d)`` from which the standing impedance (III,
    the profile's landing frequency) rises without a jump in force. At the design height
    it is the stoop depth, and never deeper (the stoop's bottom is the posture the plan
    checks)."""
    if not (jump_height > 0 and design_height > 0):
        return float(stoop_depth)
    return float(stoop_depth * math.sqrt(min(jump_height / design_height, 1.0)))


def largest_jump_height(robot: Robot, liftoff_height, stoop_depth, upper, landing_depth=None, landing_height=None,
                        ground_offset=0.0, tol=1e-3):
    """The largest jump height in [0, upper] that ``check_jump`` allows (bisection to
    ``tol`` m), and the refusal of ``upper`` (None when upper itself is allowed).
    ``landing_depth`` None: ``landing_depth_for(stoop_depth, z_H, upper)`` at each height."""
    landing_height = liftoff_height if landing_height is None else landing_height

    def refusal(z_H):
        depth = landing_depth_for(stoop_depth, z_H, upper) if landing_depth is None else landing_depth
        try:
            check_jump(robot, liftoff_height, stoop_depth, z_H, depth, landing_height, ground_offset)
            return None
        except InfeasibleMotion as exc:
            return exc

    first = refusal(upper)
    if first is None:
        return float(upper), None
    return _largest_allowed(refusal, 0.0, float(upper), tol), first


def _largest_allowed(refusal, lo: float, hi: float, tol: float) -> float:
    """Bisection to ``tol`` for the largest height in [lo, hi) that ``refusal`` allows (None),
    ``hi`` refused; ``lo`` > 0 is known allowed, 0 is tested (0.0 when even it is refused)."""
    if lo == 0.0 and refusal(lo) is not None:
        return 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if refusal(mid) is None else (lo, mid)
    return lo


#: the lift-off heights the design search tries: from the scaled one down in steps of
#: this share of it, to at most ``LIFTOFF_SEARCH_LOW`` of it
LIFTOFF_SEARCH_STEP = 0.01
LIFTOFF_SEARCH_LOW = 0.75
#: the stoop's bottom stays this share of the standing height above the lowest COG the
#: posture search reaches (the stoop's tracking lag goes below its reference)
BOTTOM_MARGIN = 0.01


def lowest_height(robot: Robot, below: float, tol: float = 1e-3) -> float:
    """The lowest COG height (m) at which ``standing_posture`` finds the robot's posture,
    searched down from ``below`` (which must be reachable; bisection to ``tol``). The
    reachable heights form one interval here: a knee bends from straight to its limit."""
    lo, hi = 0.2 * below, below
    if _reachable(robot, lo):
        return lo
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _reachable(robot, mid) else (mid, hi)
    return hi


def landing_height_for(bottom: float, touchdown_speed: float, depth: float, omega: float, top: float) -> float:
    """The standing height after a landing whose Eq. (12) spring stops the COG ``depth``
    below the touchdown: at the bottom the spring pushes ``m g (1 + v^2 / (g d))``, and the
    standing impedance (III) of frequency ``omega`` pushes ``m (g + omega^2 (h_l - bottom))``
    with the COG at rest; equal, the force does not jump when the phase changes:
    ``h_l = bottom + v^2 / (omega^2 d)``, at most ``top`` (the touchdown height). At the
    paper's case (z_d = z_H = 0.05 m, omega = 20 rad/s) it is the touchdown height to 1 mm."""
    return float(min(top, bottom + touchdown_speed ** 2 / (omega * omega * depth)))


def settle_time(rise: float, omega: float, zeta: float, tol: float) -> float:
    """Time (s) for the over-damped standing impedance (III) to bring the COG from rest
    ``rise`` below its reference to within ``tol`` of it: the slow pole
    ``s1 = omega (zeta - sqrt(zeta^2 - 1))`` dominates, ``x(t) ~ rise (s2 / (s2 - s1)) e^(-s1 t)``."""
    r = math.sqrt(zeta * zeta - 1.0)
    s1, s2 = omega * (zeta - r), omega * (zeta + r)
    return max(0.0, math.log(max(rise * s2 / (s2 - s1) / tol, 1.0)) / s1)


def landing_omega_for(touchdown_speed: float, depth: float, omega: float, zeta: float, budget: float,
                      tol: float) -> float:
    """The standing impedance's frequency after a landing (rad/s): the profile's ``omega``,
    raised (in steps of 0.1 rad/s) until the rise from the spring's bottom to
    ``landing_height_for`` settles within ``budget`` s (``settle_time``). A stiffer III
    leaves less to rise (``v^2 / (omega^2 d)``) and rises faster: dynamic similarity
    (omega ~ 1 / sqrt(size)) would give a big robot more time than the verdict's fixed 1 s.
    No budget (``budget <= 0``: a slow spring's compression alone takes the verdict's
    time, a tiny jump onto a deep spring) keeps ``omega``: no stiffness would help."""
    w = float(omega)
    if not budget > 0.0:
        return w
    while settle_time(touchdown_speed ** 2 / (w * w * depth), w, zeta, tol) > budget and w < 10.0 * omega:
        w += 0.1
    return w


def searched_jump_design(robot: Robot, design: dict, ground_offset: float = 0.0, tol: float = 1e-3):
    """When the limits refuse a robot's scaled jump (``design``: the profile's ``[jump]``),
    the design that allows the largest jump height up to the scaled one: lift-off heights
    from the scaled one down to ``LIFTOFF_SEARCH_LOW`` of it (a more bent knee trades COG
    speed for joint speed: ``dz/dq_knee`` grows as the knee bends), each with the deepest
    stoop down to the scaled depth that keeps the bottom reachable, the landing spring as
    deep (the softest Eq. (12) landing the posture allows: the landing torque falls with the
    depth), the landing height from ``landing_height_for`` at the frequency
    ``landing_omega_for`` gives (the rise after the spring's bottom takes at most half of
    the verdict's settling time left after the spring's quarter period). Returns (design
    dict with ``liftoff_height, stoop_depth, jump_height, landing_depth, landing_height,
    landing_omega``, the refusal
    of the scaled design), or (None, None) when the scaled design is allowed, or (None,
    refusal) when no lift-off height leaves room for a stoop. The highest lift-off height
    wins ties (within ``tol``)."""
    z0, d0, H = design["liftoff_height"], design["stoop_depth"], design["jump_height"]
    omega, g = design["landing_omega"], robot.gravity
    try:  # the scaled design as it is (its landing: the stoop's depth, at the touchdown height)
        check_jump(robot, z0, d0, H, d0, design["landing_height"], ground_offset)
        return None, None
    except InfeasibleMotion as exc:
        first = exc
    best = None
    for z_lo, z_d in liftoff_designs(robot, design):
        lower = 0.0
        if best is not None:  # bisect only above the best, and only where it is beaten by tol
            lower = min(best["jump_height"] + tol, H)
            if largest_design_at(robot, z_lo, z_d, lower, omega, g, ground_offset, tol,
                                 only_top=True)["refusal"] is not None:
                continue
        cand = largest_design_at(robot, z_lo, z_d, H, omega, g, ground_offset, tol, lower=lower)
        if best is None or cand["design"]["jump_height"] > best["jump_height"] + tol:
            best = cand["design"]
        if best["jump_height"] >= H:
            break
    return best, first


def liftoff_designs(robot: Robot, design: dict, step: float = LIFTOFF_SEARCH_STEP) -> list:
    """The (lift-off height, stoop depth) pairs the design search tries, highest first: the
    scaled lift-off height ``design["liftoff_height"]`` and below it in steps of ``step`` of
    it, down to ``LIFTOFF_SEARCH_LOW`` of it; each with the scaled stoop depth, or less where
    its bottom would come within ``BOTTOM_MARGIN`` of the standing height of the lowest COG
    the posture search reaches (the list ends where no stoop is left)."""
    z0, d0 = design["liftoff_height"], design["stoop_depth"]
    z_min = lowest_height(robot, z0 - d0 if _reachable(robot, z0 - d0) else z0)
    out = []
    for k in range(int(math.floor((1.0 - LIFTOFF_SEARCH_LOW) / step + 1e-9)) + 1):
        z_lo = z0 * (1.0 - step * k)
        z_d = min(d0, z_lo - z_min - BOTTOM_MARGIN * z0)
        if z_d <= 0.0:
            break
        out.append((z_lo, z_d))
    return out


def _reachable(robot, h):
    try:
        standing_posture(robot, h)
        return True
    except PostureError:
        return False


def largest_design_at(robot, z_lo, z_d, upper, omega, g, ground_offset, tol, only_top=False, lower=0.0):
    """The largest allowed jump height of one lift-off height and stoop (bisection from
    ``lower``, which the caller knows allowed when > 0), as ``{"design", "refusal"}`` (the
    refusal of ``upper``, None when it is allowed); with ``only_top`` just whether
    ``upper`` is allowed."""
    from .analysis.jump import SETTLE_TOL_M
    from .analysis.verdict import SETTLE_S
    from .schemes.jump import LANDING_ZETA

    def design(z_H):
        v_td = math.sqrt(2.0 * g * max(z_H - ground_offset, 0.0))
        w = omega
        if v_td > 0.0:  # the Eq. (12) spring's quarter period: sqrt(K_Pz) = v / d
            w = landing_omega_for(v_td, z_d, omega, LANDING_ZETA, 0.5 * (SETTLE_S - 0.5 * math.pi * z_d / v_td),
                                  SETTLE_TOL_M)
        return {"liftoff_height": z_lo, "stoop_depth": z_d, "jump_height": z_H, "landing_depth": z_d,
                "landing_height": landing_height_for(z_lo - z_d, v_td, z_d, w, z_lo), "landing_omega": w}

    def refusal(z_H):
        d = design(z_H)
        try:
            check_jump(robot, z_lo, z_d, z_H, d["landing_depth"], d["landing_height"], ground_offset)
            return None
        except InfeasibleMotion as exc:
            return exc

    top = refusal(upper)
    if top is None or only_top:
        return {"design": design(upper), "refusal": top}
    return {"design": design(_largest_allowed(refusal, float(lower), float(upper), tol)), "refusal": top}


def default_jump_design(robot: Robot, ground_offset: float = 0.0) -> dict:
    """The jump ``viip jump --robot FILE`` runs when no height or depth is given: the
    profile's scaled design (``robot.profile.jump``) when the limits allow it, else the
    design of ``searched_jump_design``, else (no lift-off height leaves room for a stoop)
    the largest jump height at the scaled heights. The dict of ``searched_jump_design``
    plus ``refused``: the refusal of the scaled design (None when it runs as scaled)."""
    J = robot.profile.jump
    D, refused = searched_jump_design(robot, J, ground_offset)
    if D is None:
        z_lo, z_d = J["liftoff_height"], J["stoop_depth"]
        z_H = J["jump_height"]
        if refused is not None:
            z_H, _ = largest_jump_height(robot, z_lo, z_d, J["jump_height"], None, J["landing_height"], ground_offset)
        D = {"liftoff_height": z_lo, "stoop_depth": z_d, "jump_height": z_H,
             "landing_depth": landing_depth_for(z_d, z_H, J["jump_height"]), "landing_height": J["landing_height"],
             "landing_omega": J["landing_omega"]}
    return D | {"refused": refused}
