"""What both peer workers share: the JSON-lines loop, the timing loop, the mapping of viip's
configuration onto the worker's own pinocchio model, the robots' defaults.

Runs INSIDE a peer venv (imported as a top-level module: a worker script's folder is
``sys.path[0]``); never imports viip. Needs numpy and pinocchio (any version >= 3).

Protocol: one JSON object per line on stdin, one reply per line on stdout. Every reply has
``ok``; a failed command replies ``{"ok": false, "error": "<one line>"}`` and the worker goes on.

``{"cmd": "setup", "robot": "hoap1"|"talos", "paths": {...}, "q0": [...], "joint_names": [...],
"dt": 0.001}`` — ``paths``: ``{"mjcf": ...}`` (hoap1) or ``{"urdf": ...}`` (Talos); ``q0``: viip's
pinocchio-4 configuration (base xyz [m], base quaternion xyzw, then one value per name of
``joint_names`` [rad]). Optional: ``feet`` ({"left", "right"}: sole frame names), ``torso_frame``
(the body whose orientation is held), ``base_placement`` (7 floats: world pose of ``torso_frame``
at q0 in viip's model, xyz + quaternion xyzw; the worker places its own floating base so that
this frame is there: pinocchio versions parse the free joint's placement differently),
``sole_half_extents`` ([hx, hy] m, TSID's contact rectangle). Reply: ``nv``, ``variables``,
``equalities``, ``inequalities`` (the size of the solver's problem), ``com`` and ``feet`` (world
positions at q0, for the caller to check it is the same robot in the same place), ``versions``,
``tasks`` (the set-up, one line).

``{"cmd": "time", "warmup": 300, "n": 3000}`` — ``ns``: n durations [ns] of one step each.

``{"cmd": "converge", "offset": [dx, dy, dz], "steps": 200}`` — from the set-up state, COM
target moved by ``offset`` [m]; ``com_error``: |COM - target| [m] after ``steps`` steps.

``{"cmd": "quit"}`` — reply, then exit.
"""

from __future__ import annotations

import gc
import json
import os
import sys
import time

import numpy as np

#: per robot: sole frames, the body whose orientation is held, sole rectangle half extents [m]
ROBOT_DEFAULTS = {
    "hoap1": {"feet": {"left": "l_sole_site", "right": "r_sole_site"}, "torso_frame": "waist",
              "sole_half_extents": [0.0475, 0.031]},
    "talos": {"feet": {"left": "left_sole_link", "right": "right_sole_link"}, "torso_frame": "base_link",
              "sole_half_extents": [0.1, 0.065]},
}
SIDES = ("left", "right")


def options(msg: dict) -> dict:
    """The setup message's optional fields, filled from ROBOT_DEFAULTS."""
    robot = msg.get("robot")
    if robot not in ROBOT_DEFAULTS:
        raise ValueError(f"robot: got {robot!r}; one of {sorted(ROBOT_DEFAULTS)}")
    out = dict(ROBOT_DEFAULTS[robot])
    for key in ("feet", "torso_frame", "sole_half_extents", "base_placement"):
        if msg.get(key) is not None:
            out[key] = msg[key]
    out["dt"] = float(msg.get("dt", 0.001))
    return out


def map_configuration(model, q0, joint_names, frame=None, placement=None) -> np.ndarray:
    """viip's configuration ``q0`` (base xyz, quaternion xyzw, joints in ``joint_names`` order)
    as a configuration of ``model`` (a free-flyer root, 1-dof joints, any joint order).

    With ``frame``/``placement`` (xyz + quaternion xyzw), the free flyer is set so that ``frame``
    is at ``placement`` in the world instead of copying q0's base."""
    import pinocchio as pin
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (7 + len(joint_names),):
        raise ValueError(f"q0: {q0.size} values for {len(joint_names)} joints (need 7 + one per joint)")
    q = pin.neutral(model)
    q[:7] = q0[:7]
    for name, value in zip(joint_names, q0[7:]):
        if not model.existJointName(name):
            raise ValueError(f"joint '{name}' is not in the peer's model")
        j = model.joints[model.getJointId(name)]
        if j.nq != 1:
            raise ValueError(f"joint '{name}' has nq = {j.nq} (1-dof joints only)")
        q[j.idx_q] = value
    if placement is not None:
        f = model.frames[model.getFrameId(frame)]
        if f.parentJoint != 1:
            raise ValueError(f"torso_frame '{frame}' is not on the floating base")
        target = pin.XYZQUATToSE3(np.asarray(placement, dtype=float))
        q[:7] = pin.SE3ToXYZQUAT(model.jointPlacements[1].inverse() * target * f.placement.inverse())
    return q


def check_frames(model, names):
    for n in names:
        if not model.existFrame(n):
            raise ValueError(f"frame '{n}' is not in the peer's model")


def time_steps(peer, warmup: int, n: int) -> list[int]:
    """ns per ``peer.step()`` for ``n`` calls after ``warmup``; each call starts from the set-up
    state (``peer.reset()``, not timed); the garbage collector is off while timing."""
    perf = time.perf_counter_ns
    for _ in range(int(warmup)):
        peer.reset()
        peer.step()
    out = [0] * int(n)
    gc.collect()
    was = gc.isenabled()
    gc.disable()
    try:
        for i in range(int(n)):
            peer.reset()
            t0 = perf()
            peer.step()
            out[i] = perf() - t0
    finally:
        if was:
            gc.enable()
    peer.reset()
    return out


def dist_version(name: str) -> str:
    """The installed version of the distribution ``name`` (a peer without ``__version__``)."""
    from importlib import metadata
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "unknown"


def _one_line(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".replace("\n", " ").strip()
    return text[:500]


def _protocol_stream():
    """The real stdout for replies; fd 1 then points at stderr, so whatever the libraries print
    (PlaCo's C++ code writes to stdout) cannot corrupt the protocol."""
    sys.stdout.flush()
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    return proto


def serve(make_peer, stdin=None):
    """Answer commands from stdin until ``quit`` or end of input. ``make_peer(msg)`` builds the
    peer (``setup() -> dict``, ``step()``, ``reset()``, ``converge(offset, steps) -> float``)."""
    proto = _protocol_stream()
    stdin = stdin or sys.stdin
    peer = None

    def reply(obj):
        proto.write(json.dumps(obj) + "\n")
        proto.flush()

    for line in stdin:
        if not line.strip():
            continue
        try:
            msg = json.loads(line)
            cmd = msg.get("cmd")
            if cmd == "quit":
                reply({"ok": True})
                return
            if cmd == "setup":
                peer = None
                peer = make_peer(msg)
                reply({"ok": True, **peer.setup()})
            elif cmd in ("time", "converge"):
                if peer is None:
                    raise RuntimeError(f"'{cmd}' before a successful 'setup'")
                if cmd == "time":
                    reply({"ok": True, "ns": time_steps(peer, msg.get("warmup", 300), msg.get("n", 3000))})
                else:
                    err = peer.converge(np.asarray(msg.get("offset", [0.01, 0, 0]), dtype=float),
                                        int(msg.get("steps", 200)))
                    reply({"ok": True, "com_error": float(err)})
            else:
                raise ValueError(f"unknown cmd {cmd!r} (setup, time, converge, quit)")
        except Exception as exc:  # one bad command must not end the worker
            reply({"ok": False, "error": _one_line(exc)})


def smoke(make_peer, mjcf: str, tol: float = 1e-4) -> int:
    """``--smoke MJCF``: set up hoap1 at its MJCF's neutral posture (knees straight, base at the
    origin), time 20 steps, move the COM target 5 mm forward; print one line on stdout (what the
    libraries print goes to stderr), 0 if all went."""
    import pinocchio as pin
    out = _protocol_stream()
    model = pin.buildModelFromMJCF(mjcf)
    names = [model.names[j] for j in range(2, model.njoints)]
    q0 = pin.neutral(model)
    msg = {"cmd": "setup", "robot": "hoap1", "paths": {"mjcf": mjcf}, "q0": q0.tolist(), "joint_names": names}
    peer = make_peer(msg)
    info = peer.setup()
    ns = time_steps(peer, 10, 20)
    err = peer.converge(np.array([0.005, 0.0, 0.0]), 200)
    ok = bool(err <= tol and all(t > 0 for t in ns))
    print(f"smoke {'ok' if ok else 'FAILED'}: {info['versions']}; hoap1 nv={info['nv']}, {info['variables']} "
          f"variables, {info['equalities']} equalities, {info['inequalities']} inequalities; step "
          f"{np.median(ns) / 1e3:.1f} us (median of 20); COM error after 200 steps toward +5 mm: {err:.2e} m "
          f"(tolerance {tol:g})", file=out, flush=True)
    return 0 if ok else 1


def main(make_peer, argv=None) -> int:
    """Entry point of a worker script: ``serve`` (default) or ``--smoke MJCF``."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--smoke"]:
        if len(argv) != 2:
            print("usage: WORKER --smoke HOAP1_MJCF", file=sys.stderr)
            return 2
        return smoke(make_peer, argv[1])
    if argv:
        print("usage: WORKER [--smoke HOAP1_MJCF]   (no argument: JSON lines on stdin/stdout)", file=sys.stderr)
        return 2
    serve(make_peer)
    return 0
