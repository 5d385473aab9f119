"""``viip bench``: ``run_bench(quick)`` sets up every case and peer, checks that every solver
converges, times every row and returns the numbers (with the report); ``main(args)``
prints the report and writes the JSON."""

from __future__ import annotations

import json
import os

import numpy as np

from ..bench_peers.client import PeerError
from ..errors import BadInput
from .converge import OFFSET, STEPS, TOL, viip_com_error
from .estimator import bench_estimator
from .loop import jump_realtime, period_breakdown
from .peers import PEERS, ik_problem, peer_available, talos_mujoco_model
from .progress import progress
from .remote import REMOTE, RemotePeer, remote_available
from .report import check_json_path, format_report, machine_info, physics_label
from .setups import CASES, TALOS_FEET, CaseSetup, q_of_measurement, talos_paths
from .timing import (bench_breakdown, bench_cog_jacobian, bench_core_parts, bench_kinematics_pass, check_case,
                     local_timer, stats_us, time_interleaved)

#: (warm-up calls, timed calls): full run and --quick
SIZES = {"full": (500, 5000), "quick": (100, 500)}
#: the timed calls of every row are taken in this many interleaved rounds (a VM's speed
#: drifts over seconds: interleaving keeps the rows of one run comparable)
ROUNDS = {"full": 5, "quick": 1}
#: closed-loop runs of the default jump per harness path (interleaved; the median is kept)
JUMP_RUNS = {"full": 3, "quick": 1}
#: the physics the closed loop is run at: {key: run_jump's keywords} (the model's own, 0.5 ms;
#: its 1 ms; the ``fast`` preset of viip.sim.physics), on the simulator's truth; and the
#: motion commands' default, the estimator on realistic sensors at the model's physics
PHYSICS_RUNS = {"physics_model": {}, "physics_0.001": {"physics_dt": 0.001}, "physics_fast": {"physics": "fast"},
                "physics_model_ekf": {"estimator": "ekf"}}


def _setup_cases() -> tuple[dict, dict]:
    cases: dict[tuple[str, str], CaseSetup] = {}
    missing = {}
    for (robot, phase), setup in CASES.items():
        progress(f"{robot} / {phase}: setting up")
        case = setup()
        if case is None:
            missing[robot] = "not installed (pip install example-robot-data, the [bench] extra)"
            continue
        cases[(robot, phase)] = case
    return cases, missing


def _ik_problems(standing: dict) -> dict:
    """The in-process peers' problem on every standing case (their MuJoCo models for mink)."""
    problems = {}
    for robot, case in standing.items():
        if robot == "hoap1":
            problems[robot] = ik_problem(case, case.robot.scene.model, dict(case.robot.foot_frames), "site")
        elif robot == "talos":
            problems[robot] = ik_problem(case, talos_mujoco_model(talos_paths()[0]), dict(TALOS_FEET), "body")
    return problems


def _setup_peers(standing: dict, missing: dict) -> tuple[dict, dict]:
    """The local peers (pink, mink) and the workers (PlaCo, TSID) on every standing case."""
    local, remote = {}, {}
    problems = None
    for peer, (cls, dist) in PEERS.items():
        if not peer_available(peer):
            missing[peer] = f"not installed (pip install {dist} qpsolvers daqp, the [bench] extra)"
            continue
        problems = _ik_problems(standing) if problems is None else problems
        for robot, prob in problems.items():
            progress(f"{peer} on {robot}: setting up")
            local[(peer, robot)] = cls(prob)
    for kind in REMOTE:
        why = remote_available(kind)
        if why is not None:
            missing[kind] = why
            continue
        for robot, case in standing.items():
            progress(f"{kind} on {robot}: starting its worker")
            try:
                remote[(kind, robot)] = RemotePeer(kind, case)
            except PeerError as exc:  # a broken venv or worker: the row says why, the rest runs
                missing[f"{kind} ({robot})"] = f"failed to set up: {exc}"
    return local, remote


def _converge(standing: dict, local: dict, remote: dict) -> dict:
    """|COM - target| (m) of every solver on every robot after the convergence check."""
    err = {}
    for robot, case in standing.items():
        progress(f"viip on {robot}: convergence check")
        err.setdefault("viip", {})[robot] = viip_com_error(case.robot, q_of_measurement(case.robot,
                                                                                        case.measurements[0]))
    for (peer, robot), step in {**local, **remote}.items():
        progress(f"{peer} on {robot}: convergence check")
        err.setdefault(peer, {})[robot] = float(step.converge(OFFSET, STEPS))
    return err


def run_bench(quick: bool = False) -> dict:
    size = "quick" if quick else "full"
    warm, n = SIZES[size]
    rounds = ROUNDS[size]
    res: dict = {"viip_tick_us": {}, "loadavg_before": list(os.getloadavg())}
    cases, robots_missing = _setup_cases()
    standing = {robot: c for (robot, phase), c in cases.items() if phase == "stand"}
    peers_missing: dict = {}
    local, remote = _setup_peers(standing, peers_missing)
    try:
        res["com_error_m"] = _converge(standing, local, remote)
        timers = {("viip", key): local_timer(c.ctrl.tick, c.feed) for key, c in cases.items()}
        for (peer, robot), step in local.items():
            timers[(peer, robot)] = local_timer(step.step, [(q,) for q in step.qs])
        for key, rp in remote.items():
            timers[key] = rp.timer
        progress(f"timing {len(timers)} rows: {n} calls each after {warm} warm-up, in {rounds} interleaved rounds")
        timed = time_interleaved(timers, warm, n, rounds)
        res["peer_problems"] = {f"{k}/{r}": {f: rp.info[f] for f in ("variables", "equalities", "inequalities",
                                                                      "versions", "tasks")}
                                for (k, r), rp in remote.items()}
    finally:
        for rp in remote.values():
            rp.close()
    for key, case in cases.items():
        robot, phase = key
        res["viip_tick_us"].setdefault(robot, {})[phase] = stats_us(timed[("viip", key)])
        check_case(case)
    h = res["viip_tick_us"].get("hoap1", {})
    if "stand" in h and "stand_steps" in h:  # the decision's cost a tick (docs/step.md: <= 5 us)
        res["stepping_decision_us"] = h["stand_steps"]["median"] - h["stand"]["median"]
    peers = (*PEERS, *REMOTE)
    for peer, robot in (*local, *remote):
        res.setdefault(f"{peer}_step_us", {})[robot] = stats_us(timed[(peer, robot)])
    for peer in peers:
        ratios = {r: res[f"{peer}_step_us"][r]["median"] / res["viip_tick_us"][r]["stand"]["median"]
                  for r in res.get(f"{peer}_step_us", {})}
        if ratios:
            res[f"ratio_{peer}_over_viip"] = ratios
    res["converge_check"] = {"offset_m": list(OFFSET), "steps": STEPS, "tol_m": TOL,
                             "all_converged": all(e <= TOL for by in res["com_error_m"].values() for e in by.values())}
    if peers_missing:
        res["peers_missing"] = peers_missing
    if robots_missing:
        res["robots_missing"] = robots_missing
    _tick_parts(res, cases, warm, n)
    progress("the base estimator's update: Python and compiled")
    res["estimator_update_us"] = bench_estimator(next(iter(cases.values())).robot, 1 if quick else 3)
    _closed_loop(res, next(iter(cases.values())).robot, size)
    res["measurement_sources"] = {f"{r} / {p}": c.source for (r, p), c in cases.items()}
    res.update(timed_calls=n, warmup_calls=warm, timing_rounds=rounds, quick=bool(quick))
    res["loadavg_after"] = list(os.getloadavg())
    res["machine"] = machine_info({f"{k}/{r}": rp.info["versions"] for (k, r), rp in remote.items()})
    res["report"] = format_report(res, (warm, n))
    return res


def _tick_parts(res: dict, cases: dict, warm: int, n: int):
    """The primary case's tick in stages, its compiled pieces alone, the COG Jacobian rows."""
    (robot, phase), case = next(iter(cases.items()))
    progress(f"{robot} / {phase}: tick breakdown over {n} ticks")
    bd, bd_total, overhead, split = bench_breakdown(case, warm, n)
    res.update(tick_breakdown_us=bd, tick_breakdown_total_us=bd_total, stage_timer_overhead_us=overhead,
               scheme_split_us=split, primary_case=f"{robot} / {phase}")
    res["core_parts_us"] = bench_core_parts(case, warm, n)
    progress("pinocchio calls of state.update")
    res["kinematics_pass_us"] = bench_kinematics_pass(case, warm, n)
    progress(f"cog_jacobian vs plain pinocchio ({n} calls each)")
    cj = bench_cog_jacobian(case, warm, n)
    res.update(cog_jacobian_us=cj["viip"], pinocchio_constrained_jcom_us=cj["pinocchio"],
               cog_jacobian_ratio=cj["ratio"], cog_jacobian_max_abs_diff=cj["max_abs_diff"])


def _closed_loop(res: dict, robot, size: str):
    """The default jump's real-time factor on both harness paths and at each physics of
    PHYSICS_RUNS (runs interleaved, medians), and the compiled period's parts."""
    from ..sim.harness import COMPILED
    paths = (True, False) if COMPILED else (False,)
    runs = {(c, p): [] for c in paths for p in PHYSICS_RUNS}
    for k in range(JUMP_RUNS[size]):
        for (compiled, p), out in runs.items():
            progress(f"closed-loop default jump, {'compiled' if compiled else 'Python'} harness, "
                     f"{physics_label(p)} (run {k + 1})")
            out.append(jump_realtime(robot, compiled, **PHYSICS_RUNS[p]))
    loop = {}
    for (compiled, p), out in runs.items():
        key = f"{'compiled' if compiled else 'python'}_harness/{p}"
        bad = [r["status"] for r in out if not r["status"].startswith("ok")]
        if bad:
            progress(f"WARNING: the closed-loop jump did not complete ({key}): {bad[0]}")
        loop[key] = {"realtime_factor": float(np.median([r["realtime_factor"] for r in out])),
                     "status": out[-1]["status"], "sim_time_s": out[-1]["sim_time_s"]}
    res["closed_loop"] = loop
    first = loop[next(iter(loop))]
    res.update(realtime_factor_jump=first["realtime_factor"], jump_status=first["status"],
               jump_sim_time_s=first["sim_time_s"])
    progress("closed-loop default jump: the period's parts")
    res["period_breakdown_us"] = {p: period_breakdown(robot, **kw) for p, kw in PHYSICS_RUNS.items()} \
        if COMPILED else {}


def main(args) -> int:
    """``viip bench [--quick] [--json FILE]`` (args: an argparse Namespace). Exit 1 if a
    solver failed its convergence check (the numbers are written all the same)."""
    quick = bool(getattr(args, "quick", False))
    json_path = getattr(args, "json", None)
    jp = check_json_path(json_path) if json_path is not None else None
    try:
        res = run_bench(quick)
    except PeerError as exc:  # a worker died or refused a command after its set-up
        progress(f"FAILED: {exc}")
        return 1
    print(res.pop("report"))
    if jp is not None:
        from ..files import atomic_write
        try:
            atomic_write(jp, lambda fh: fh.write(json.dumps(res, indent=2, sort_keys=True) + "\n"), binary=False)
        except OSError as exc:
            raise BadInput(f"--json: cannot write '{jp}' ({exc.strerror or exc}); give a writable file path") from None
        progress(f"wrote {jp}")
    if not res["converge_check"]["all_converged"]:
        progress(f"FAILED: a solver's COM is more than {TOL:g} m from its target after {STEPS} steps "
                 "(the table's convergence rows)")
        return 1
    return 0
