"""``python -m viip.bench_peers.measure``: PlaCo's and TSID's step (each in its own venv, run
as a worker process) beside viip's ``Controller.tick``, on the standing cases of viip.bench
(hoap1 in MuJoCo's closed loop, Talos on synthetic measurements).

For every peer and robot: the worker is set up at the case's first measured configuration
(same model files, same sole frames, same floating-base body pose; the worker's COM and sole
positions are checked against viip's to ``SAME_TOL``), the COM-convergence check is run (target
moved by ``OFFSET`` for ``STEPS`` steps), then every row is timed in ``rounds`` interleaved rounds
of ``n`` calls after ``warmup`` calls each (viip's tick through ``viip.timing.time_calls``, the
peers' steps inside their workers). Times are µs per call. Runs in viip's venv.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from ..bench import peers as bench_peers_mod
from ..bench import setups, timing
from .client import KINDS, PeerError, PeerProcess, find_peer_python

#: robot -> viip.bench setup function of its standing case
ROBOTS = {"hoap1": setups.setup_hoap1_stand, "talos": setups.setup_talos_stand}
OFFSET = (0.01, 0.0, 0.0)
STEPS = 200
CONVERGE_TOL = 1e-4
#: m: the worker's COM and soles at q0 against viip's (same robot, same place)
SAME_TOL = 1e-6


def _say(msg: str):
    print(f"bench-peers: {msg}", file=sys.stderr, flush=True)


def peer_problem(case) -> tuple[dict, dict]:
    """(keyword arguments of ``PeerProcess.setup``, viip's COM and sole positions) for a
    standing case of viip.bench: its robot at its first measured configuration."""
    import pinocchio as pin
    robot = case.robot
    model = robot.model
    q0 = setups.q_of_measurement(robot, case.measurements[0])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    torso = bench_peers_mod.base_body_frame(model)
    if robot.source.endswith(".xml"):
        paths = {"mjcf": robot.source}
    else:
        urdf, srdf = setups.talos_paths()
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


def run(kinds=tuple(KINDS), robots=tuple(ROBOTS), warmup: int = 300, n: int = 3000, rounds: int = 3,
        repo_root=None) -> dict:
    """Set up, check and time every row; the results as a dict (see ``format_report``)."""
    res = {"warmup": warmup, "n": n, "rounds": rounds, "loadavg_before": list(os.getloadavg()),
           "tick_us": {}, "step_us": {}, "round_medians_us": {}, "problems": {}, "com_error": {}, "missing": {}}
    cases, peers = {}, {}
    try:
        for robot in robots:
            _say(f"{robot}: setting up viip's standing case")
            case = ROBOTS[robot]()
            if case is None:
                res["missing"][robot] = "not installed (example-robot-data)"
                continue
            cases[robot] = case
        for kind in kinds:
            py = find_peer_python(kind, repo_root)
            if py is None:
                res["missing"][kind] = f"{KINDS[kind][0]} not found; run make bench-peers"
                continue
            for robot, case in cases.items():
                _say(f"{kind} on {robot}: setting up")
                args, expect = peer_problem(case)
                peer = PeerProcess(kind, py)
                peers[(kind, robot)] = peer
                info = peer.setup(**args)
                check_same_robot(kind, robot, info, expect)
                keep = ("nv", "variables", "equalities", "inequalities", "versions", "tasks")
                res["problems"][f"{kind}/{robot}"] = {k: info[k] for k in keep}
                err = peer.converge(OFFSET, STEPS)
                res["com_error"][f"{kind}/{robot}"] = err
                if not err <= CONVERGE_TOL:
                    _say(f"WARNING: {kind} on {robot}: COM error {err:.2e} m after {STEPS} steps (> {CONVERGE_TOL:g})")
        rows = {("viip", r): None for r in cases} | {key: None for key in peers}
        timed = {key: [] for key in rows}
        for k in range(rounds):
            _say(f"round {k + 1}/{rounds}: {len(rows)} rows, {n} calls each after {warmup} warm-up")
            for key in rows:
                who, robot = key
                if who == "viip":
                    case = cases[robot]
                    ns = timing.time_calls(case.ctrl.tick, [(m,) for m in case.measurements], warmup, n)
                else:
                    ns = peers[key].time(warmup, n)
                timed[key].append(ns)
        for robot, case in cases.items():
            timing.check_case(case)
        for (who, robot), parts in timed.items():
            name = f"{who}/{robot}"
            res["step_us" if who != "viip" else "tick_us"][name] = timing.stats_us(np.concatenate(parts))
            res["round_medians_us"][name] = [float(np.median(p)) / 1e3 for p in parts]
    finally:
        for peer in peers.values():
            peer.close()
    res["loadavg_after"] = list(os.getloadavg())
    return res


def format_report(res: dict) -> str:
    L = [f"peers beside viip — {res['rounds']} interleaved rounds of {res['n']} calls after {res['warmup']} "
         f"warm-up each; µs per call; load average before {res['loadavg_before'][0]:.2f}, "
         f"after {res['loadavg_after'][0]:.2f}",
         f"  {'':34s} {'median':>8s} {'p90':>8s} {'p99':>8s}   round medians"]
    for table, label in (("tick_us", "viip Controller.tick"), ("step_us", "step")):
        for name, s in res[table].items():
            who, robot = name.split("/")
            what = f"{label} {robot}" if who == "viip" else f"{who} {label} {robot}"
            rm = " ".join(f"{x:.1f}" for x in res["round_medians_us"][name])
            L.append(f"  {what:34s} {s['median']:8.1f} {s['p90']:8.1f} {s['p99']:8.1f}   {rm}")
    for name, p in res["problems"].items():
        L.append(f"  {name:14s} {p['versions']}; nv {p['nv']}: {p['variables']} variables, {p['equalities']} "
                 f"equalities, {p['inequalities']} inequalities; COM error after {STEPS} steps toward "
                 f"+{OFFSET}: {res['com_error'][name]:.2e} m")
        L.append(f"  {'':14s} {p['tasks']}")
    for what, why in res["missing"].items():
        L.append(f"  {what}: {why}")
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m viip.bench_peers.measure", description=__doc__.split("\n\n")[0])
    ap.add_argument("--peers", default=",".join(KINDS), help="comma-separated: placo,tsid")
    ap.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated: hoap1,talos")
    ap.add_argument("--warmup", type=int, default=300)
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", help="also write the numbers to this file")
    a = ap.parse_args(argv)
    kinds = [k for k in a.peers.split(",") if k]
    robots = [r for r in a.robots.split(",") if r]
    for k in kinds:
        if k not in KINDS:
            ap.error(f"--peers: unknown peer '{k}' ({', '.join(KINDS)})")
    for r in robots:
        if r not in ROBOTS:
            ap.error(f"--robots: unknown robot '{r}' ({', '.join(ROBOTS)})")
    try:
        res = run(kinds, robots, a.warmup, a.n, a.rounds)
    except PeerError as exc:
        print(f"bench-peers: {exc}", file=sys.stderr)
        return 1
    print(format_report(res))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=2, sort_keys=True)
            fh.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
