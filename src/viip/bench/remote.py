"""PlaCo and TSID in the bench: each in its own virtual environment and process
(``make bench-peers``; the workers and their client are viip.bench_peers), set up on a
standing case of the tick table and timed inside its worker, around its step only.

``REMOTE`` names them; :class:`RemotePeer` starts a worker on a case's robot at its first
measured configuration, checks that the worker's COM and soles are viip's (``SAME_TOL``),
and gives the timer and the convergence check the bench runs on every solver.
"""

from __future__ import annotations

import numpy as np

from ..bench_peers.client import KINDS, MISSING_HINT, PeerError, PeerProcess, find_peer_python
from .peers import base_body_frame
from .setups import q_of_measurement, talos_paths

#: peer name -> its library (the table's label)
REMOTE = {"placo": "PlaCo", "tsid": "TSID"}
#: m: the worker's COM and soles at q0 against viip's (same robot, same place)
SAME_TOL = 1e-6


def remote_available(kind: str, repo_root=None) -> str | None:
    """None if the peer's venv is built, else why not (one line)."""
    if find_peer_python(kind, repo_root) is None:
        return f"not installed ({KINDS[kind][0]} not found; {MISSING_HINT})"
    return None


def peer_problem(case) -> tuple[dict, dict]:
    """(keyword arguments of ``PeerProcess.setup``, viip's COM and sole positions) for a
    standing case of the bench: its robot at its first measured configuration."""
    import pinocchio as pin
    robot = case.robot
    model = robot.model
    q0 = q_of_measurement(robot, case.measurements[0])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    torso = base_body_frame(model)
    if robot.source.endswith(".xml"):
        paths = {"mjcf": robot.source}
    else:
        urdf, srdf = talos_paths()
        paths = {"urdf": urdf, "srdf": srdf}
    args = {"robot": robot.name, "paths": paths, "q0": q0, "dt": 0.001,
            "joint_names": [model.names[j] for j in range(2, model.njoints)],
            "feet": dict(robot.foot_frames), "torso_frame": torso,
            "base_placement": pin.SE3ToXYZQUAT(data.oMf[model.getFrameId(torso)]),
            "sole_half_extents": robot.sole_half_extents}
    expect = {"com": pin.centerOfMass(model, data, q0),
              "feet": {s: data.oMf[robot.foot_frame_ids[s]].translation.copy() for s in ("left", "right")}}
    return args, expect


def check_same_robot(kind: str, robot: str, info: dict, expect: dict, tol: float = SAME_TOL):
    """PeerError unless the worker's COM and soles at q0 are viip's (to ``tol`` m)."""
    gaps = {"com": float(np.max(np.abs(np.asarray(info["com"]) - expect["com"])))}
    for side, pos in expect["feet"].items():
        gaps[f"{side} sole"] = float(np.max(np.abs(np.asarray(info["feet"][side]) - pos)))
    worst = max(gaps, key=gaps.get)
    if not gaps[worst] <= tol:
        raise PeerError(f"{kind} on {robot}: {worst} differs from viip's by {gaps[worst]:.2e} m at q0 "
                        f"(> {tol:g}): not the same problem")


class RemotePeer:
    """One worker of ``kind`` set up on ``case`` (the problem's size and versions in
    ``info``); ``timer(warmup, n)`` gives ns per step timed in the worker."""

    def __init__(self, kind: str, case, repo_root=None, timeout: float = 600.0):
        self.kind = kind
        self.proc = PeerProcess(kind, find_peer_python(kind, repo_root), timeout=timeout)
        try:
            args, expect = peer_problem(case)
            self.info = self.proc.setup(**args)
            check_same_robot(kind, case.robot.name, self.info, expect)
        except BaseException:
            self.proc.close(kill=True)
            raise

    def timer(self, warmup: int, n: int) -> np.ndarray:
        return self.proc.time(warmup, n)

    def converge(self, offset, steps: int) -> float:
        return self.proc.converge(offset, steps)

    def close(self):
        self.proc.close()
