"""``viip bench``: ``run_bench(quick)`` sets up every case and peer, times every row and
returns the numbers (with the report); ``main(args)`` prints the report and writes the JSON."""

from __future__ import annotations

import json

from ..errors import BadInput
from .peers import PEERS, ik_problem, peer_available, talos_mujoco_model
from .progress import progress
from .report import check_json_path, format_report, machine_info
from .setups import CASES, TALOS_FEET, CaseSetup, talos_paths
from .timing import (bench_breakdown, bench_cog_jacobian, bench_jump_realtime, bench_kinematics_pass, check_case,
                     stats_us, time_interleaved)

#: (warm-up calls, timed calls): full run and --quick
SIZES = {"full": (500, 5000), "quick": (100, 500)}
#: the timed calls of every row are taken in this many interleaved rounds (a VM's speed
#: drifts over seconds: interleaving keeps the rows of one run comparable)
ROUNDS = {"full": 5, "quick": 1}


def run_bench(quick: bool = False) -> dict:
    size = "quick" if quick else "full"
    warm, n = SIZES[size]
    res: dict = {"viip_tick_us": {}}
    cases: dict[tuple[str, str], CaseSetup] = {}
    robots_missing: dict = {}
    for (robot, phase), setup in CASES.items():
        progress(f"{robot} / {phase}: setting up")
        case = setup()
        if case is None:
            robots_missing[robot] = "not installed (pip install example-robot-data, the [bench] extra)"
            continue
        cases[(robot, phase)] = case
    # peers, on every robot's standing case (same model, same configurations)
    problems = {}
    for (robot, phase), case in cases.items():
        if phase != "stand":
            continue
        if robot == "hoap1":
            problems[robot] = ik_problem(case, case.robot.scene.model, dict(case.robot.foot_frames), "site")
        elif robot == "talos":
            problems[robot] = ik_problem(case, talos_mujoco_model(talos_paths()[0]), dict(TALOS_FEET), "body")
    peers_missing = {}
    steps = {}
    for peer, (cls, dist) in PEERS.items():
        if not peer_available(peer):
            peers_missing[peer] = f"not installed (pip install {dist} qpsolvers daqp, the [bench] extra)"
            continue
        for robot, prob in problems.items():
            progress(f"{peer} on {robot}: setting up")
            steps[(peer, robot)] = cls(prob)
    # every row timed in the same interleaved rounds
    items = {("viip", key): (c.ctrl.tick, c.feed) for key, c in cases.items()}
    for (peer, robot), step in steps.items():
        qs = step.qs_mj if hasattr(step, "qs_mj") else problems[robot].qs
        items[(peer, robot)] = (step.step, [(q,) for q in qs])
    rounds = ROUNDS[size]
    progress(f"timing {len(items)} rows: {n} calls each after {warm} warm-up, in {rounds} interleaved rounds")
    timed = time_interleaved(items, warm, n, rounds)
    for key, case in cases.items():
        robot, phase = key
        res["viip_tick_us"].setdefault(robot, {})[phase] = stats_us(timed[("viip", key)])
        check_case(case)
    for (peer, robot) in steps:
        res.setdefault(f"{peer}_step_us", {})[robot] = stats_us(timed[(peer, robot)])
    for peer in PEERS:
        by_robot = {r: res[f"{peer}_step_us"][r]["median"] / res["viip_tick_us"][r]["stand"]["median"]
                    for r in res.get(f"{peer}_step_us", {})}
        if "hoap1" in by_robot:
            res[f"ratio_{peer}_over_viip"] = by_robot["hoap1"]
        if by_robot:
            res[f"ratio_{peer}_over_viip_by_robot"] = by_robot
    if peers_missing:
        res["peers_missing"] = peers_missing
    if robots_missing:
        res["robots_missing"] = robots_missing
    (robot, phase), case = next(iter(cases.items()))
    progress(f"{robot} / {phase}: tick breakdown over {n} ticks")
    bd, bd_total, overhead = bench_breakdown(case, warm, n)
    res["tick_breakdown_us"] = bd
    res["tick_breakdown_total_us"] = bd_total
    res["stage_timer_overhead_us"] = overhead
    res["primary_case"] = f"{robot} / {phase}"
    progress("pinocchio calls of state.update")
    res["kinematics_pass_us"] = bench_kinematics_pass(case, warm, n)
    progress(f"cog_jacobian vs plain pinocchio ({n} calls each)")
    cj = bench_cog_jacobian(case, warm, n)
    res["cog_jacobian_us"] = cj["viip"]
    res["pinocchio_constrained_jcom_us"] = cj["pinocchio"]
    res["cog_jacobian_ratio"] = cj["ratio"]
    res["cog_jacobian_max_abs_diff"] = cj["max_abs_diff"]
    progress("closed-loop default jump (no rendering)")
    jump = bench_jump_realtime(case.robot)
    if jump["status"].split()[0] != "ok":
        progress(f"WARNING: the closed-loop jump did not complete: {jump['status']}")
    res["realtime_factor_jump"] = jump["realtime_factor"]
    res["jump_status"] = jump["status"]
    res["jump_sim_time_s"] = jump["sim_time_s"]
    res["measurement_sources"] = {f"{r} / {p}": c.source for (r, p), c in cases.items()}
    res["timed_calls"] = n
    res["warmup_calls"] = warm
    res["timing_rounds"] = rounds
    res["quick"] = bool(quick)
    res["machine"] = machine_info()
    res["report"] = format_report(res, (warm, n))
    return res


def main(args) -> int:
    """``viip bench [--quick] [--json FILE]`` (args: an argparse Namespace)."""
    quick = bool(getattr(args, "quick", False))
    json_path = getattr(args, "json", None)
    jp = check_json_path(json_path) if json_path is not None else None
    res = run_bench(quick)
    print(res.pop("report"))
    if jp is not None:
        from ..files import atomic_write
        try:
            atomic_write(jp, lambda fh: fh.write(json.dumps(res, indent=2, sort_keys=True) + "\n"), binary=False)
        except OSError as exc:
            raise BadInput(f"--json: cannot write '{jp}' ({exc.strerror or exc}); give a writable file path") from None
        progress(f"wrote {jp}")
    return 0
