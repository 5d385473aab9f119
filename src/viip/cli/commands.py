"""The commands: stand, jump and step run a motion (checks first, then the output folder,
the run and its summary); plot, metrics and bench work on a saved run or time the code."""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import BadInput
from ..folders import abandon
from ..interrupts import exit_code
from .checks import check_out, check_posture, check_video, check_viewer, default_out, make_out, open_viewer, prepare
from .exits import EXIT_RUN_NOT_OK, one_line


def _git_commit():
    import subprocess
    try:
        here = Path(__file__).resolve().parent
        r = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=2)
        return r.stdout.strip() or None
    except Exception:
        return None


def _extra_config(robot, command):
    from .. import __version__
    return {"viip_version": __version__, "git_commit": _git_commit(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": command,
            "feet": dict(robot.foot_frames), "sensors": dict(robot.sensor_frames)}


def execute(args, out, label, keys, run_fn):
    """Claim the folder last (every check passed), run ``run_fn(out)``, print the summary.
    Exit code 0 ok, 1 not ok, 128 + N stopped by signal N; with --check-only, 0 here."""
    if getattr(args, "check_only", False):
        print(f"{label}: every check passed; --check-only: nothing simulated, nothing written ({out})")
        return 0
    out, created = make_out(out, overwrite=getattr(args, "overwrite", False), unique=args.out is None)
    try:
        res = run_fn(out)
    except BaseException:
        abandon(out, created)  # only if the run wrote nothing (e.g. the viewer did not open)
        raise
    m = res.metrics
    print(f"{label}: {res.status} ({res.reason})")
    for k in keys:
        if k in m:
            print(f"  {k} = {m[k]}")
    print(f"  wrote {out}/{', '.join(res.files)}")
    if res.status == "interrupted":
        return exit_code(res.signal)
    return 0 if res.status == "ok" else EXIT_RUN_NOT_OK


def cmd_stand(args):
    out, robot = prepare(args, "stand")
    check_posture(robot, args.height)
    from ..wbc.controller import Controller
    from ..schemes.stand import StandScheme
    try:
        Controller(robot, StandScheme(height=args.height), dt=args.dt)
    except ValueError as exc:
        raise BadInput(f"--robot: cannot control '{robot.name}' ({one_line(exc)})") from None
    from ..sim.scenarios import run_stand
    extra = _extra_config(robot, "viip stand")
    return execute(args, out, "stand", ("com_height_error_final_m", "com_xy_error_final_m", "zmp_margin_min_m",
                                         "max_com_horizontal_excursion_m", "recovered_time_after_push_s",
                                         "realtime_factor"),
                   lambda out: run_stand(robot, out, height=args.height, duration=args.duration, dt=args.dt,
                                         physics_dt=args.physics_dt, push=args.push, push_time=args.push_time,
                                         push_dir=args.push_dir, base_vel_noise=args.base_vel_noise,
                                         delay=args.delay, seed=args.seed, progress=False if args.quiet else None,
                                         viewer_factory=open_viewer if args.viewer else None, config_extra=extra,
                                         fault_policy=args.fault_policy))


def cmd_jump(args):
    if not abs(args.ground_offset) <= 0.02:
        raise BadInput(f"--ground-offset: got {args.ground_offset} m; must be within -0.02 … 0.02 m")
    from ..laws.vertical import liftoff_impedance
    try:  # the lift-off design's domain (Eq. 11): the stoop bottom above the floor
        liftoff_impedance(args.liftoff_height, args.stoop_depth, args.jump_height)
    except ValueError as exc:
        raise BadInput(f"--stoop-depth: got {args.stoop_depth} m; {one_line(exc)}") from None
    landing_depth = args.stoop_depth if args.landing_depth is None else args.landing_depth
    if not landing_depth < args.liftoff_height:  # Eq. (12)'s spring must bottom out above the floor
        raise BadInput(f"--landing-depth: got {landing_depth:g} m; the COG would end the landing spring "
                       f"{landing_depth:g} m below the touchdown height {args.liftoff_height:g} m (--liftoff-height), "
                       "under the floor: must be < --liftoff-height")
    if args.video:
        check_video()
    out, robot = prepare(args, "jump")
    check_posture(robot, args.liftoff_height, "--liftoff-height")
    from ..errors import InfeasibleMotion
    from ..feasibility import check_jump
    try:
        plan = check_jump(robot, args.liftoff_height, args.stoop_depth, args.jump_height, landing_depth,
                          args.landing_height, args.ground_offset)
    except InfeasibleMotion as exc:
        raise BadInput(f"{exc.param or '--jump-height'}: {one_line(exc)}") from None
    except ValueError as exc:  # a design's own domain (a ParameterError naming the parameter)
        raise BadInput(f"jump: {one_line(exc)}") from None
    from ..sim.scenarios import run_jump
    extra = _extra_config(robot, "viip jump")
    extra["plan"] = plan

    def go(out):
        res = run_jump(robot, out, liftoff_height=args.liftoff_height, stoop_depth=args.stoop_depth,
                       jump_height=args.jump_height, landing_depth=landing_depth,
                       landing_height=args.landing_height, ground_offset=args.ground_offset,
                       duration=args.duration, dt=args.dt, physics_dt=args.physics_dt, push=args.push,
                       push_time=args.push_time, push_dir=args.push_dir, base_vel_noise=args.base_vel_noise,
                       delay=args.delay, seed=args.seed, progress=False if args.quiet else None,
                       viewer_factory=open_viewer if args.viewer else None, config_extra=extra,
                       snapshots=True, video=args.video, fault_policy=args.fault_policy)
        return res

    return execute(args, out, "jump", ("apex_error_m", "liftoff_velocity_mps", "landing_depth_error_m", "reflight",
                                        "foot_lift_after_touchdown", "settle_time_s", "peak_grf_filtered_bw",
                                        "model_peak_grf_bw", "zmp_margin_min_m", "com_horizontal_drift_m",
                                        "realtime_factor"), go)


#: default --increment per --model (m): the paper's 0.02 on the point mass; 0.012 on hoap1,
#: where 0.02 m does not lift the foot within 2 s (docs/step.md, "hoap1")
STEP_INCREMENT = {"pointmass": 0.02, "hoap1": 0.012}


def cmd_step(args):
    increment = STEP_INCREMENT[args.model] if args.increment is None else args.increment
    if args.model == "hoap1":
        return _cmd_step_hoap1(args, increment)
    if args.step_length != 0.0:
        raise BadInput(f"--step-length: got {args.step_length} m; moving the landing point forward is for "
                       "--model hoap1 only (the point-mass model is planar, in the frontal plane)")
    if args.video or args.viewer:
        raise BadInput(f"--{'video' if args.video else 'viewer'}: the point-mass model is drawn in "
                       "snapshots.png, not rendered; these options are for --model hoap1")
    if args.fault_policy != "raise":
        raise BadInput(f"--fault-policy: got {args.fault_policy}; the point-mass model has no measurements to "
                       "refuse; the option is for --model hoap1")
    out = _step_out(args, increment)
    from ..sim.pointmass import run_pointmass_step

    def go(out):
        try:
            return run_pointmass_step(out, increment=increment, increment_leg=args.increment_leg,
                                      stance=args.stance, height=args.height, duration=args.duration)
        except ValueError as exc:
            raise BadInput(one_line(exc)) from None

    return execute(args, out, "step (point mass)", STEP_SUMMARY, go)


def _step_out(args, increment):
    """The step's output folder, checked, after the MVIIP design is validated (both
    before any folder exists)."""
    out = check_out(args.out if args.out is not None else default_out("step"), args.overwrite, args.out is None)
    from ..laws.mviip.step_design import StepDesign
    try:
        StepDesign(increment=increment, increment_leg=args.increment_leg)
    except ValueError as exc:
        raise BadInput(f"--increment: {one_line(exc)}") from None
    return out


#: metrics printed after a step run (both models)
STEP_SUMMARY = ("kick_liftoff", "liftoff_time_s", "swing_clearance_m", "touchdown_time_s", "reflight",
                "support_foot_lifted", "final_com_height_m", "com_height_spread_last_0p5s_m", "settle_time_s")


def _cmd_step_hoap1(args, increment):
    """The whole-body MVIIP step of hoap1 in MuJoCo (viip.sim.scenarios.run_step)."""
    if not abs(args.step_length) <= 0.05:
        raise BadInput(f"--step-length: got {args.step_length} m; must be within -0.05 … 0.05 m")
    if args.viewer:
        check_viewer()
    if args.video:
        check_video()
    out = _step_out(args, increment)
    from ..errors import PostureError
    from ..model.posture import standing_posture
    from ..model.robot import load_robot
    robot = load_robot("hoap1")
    try:
        standing_posture(robot, args.height, stance_width=args.stance)
    except (PostureError, ValueError) as exc:
        raise BadInput(f"--height: no standing posture of hoap1 at {args.height} m with the feet "
                       f"{args.stance} m apart ({one_line(exc)}); try --height 0.20 --stance 0.10") from None
    from ..sim.scenarios import run_step
    extra = _extra_config(robot, "viip step --model hoap1")
    return execute(args, out, "step (hoap1)",
                   STEP_SUMMARY + ("zmp_margin_min_m", "com_final_offset_m", "realtime_factor"),
                   lambda out: run_step(robot, out, increment=increment, increment_leg=args.increment_leg,
                                        stance=args.stance, height=args.height, step_length=args.step_length,
                                        duration=args.duration, snapshots=True, video=args.video,
                                        viewer_factory=open_viewer if args.viewer else None, config_extra=extra,
                                        fault_policy=args.fault_policy))


def _load_run(d):
    from ..log import load_log
    try:
        exists = Path(d).exists()
    except OSError as exc:
        raise BadInput(f"run_dir: cannot read '{d}' ({exc.strerror or exc})") from None
    if not exists:
        raise BadInput(f"run_dir: got '{d}'; no such folder (give a run folder written by viip stand, jump or step)")
    try:
        return load_log(d)
    except (FileNotFoundError, ValueError, OSError) as exc:
        raise BadInput(f"run_dir: '{d}': {one_line(exc)[:400]}") from None


def cmd_plot(args):
    from ..analysis.plots import plot_loci
    log = _load_run(args.run_dir)
    d = Path(args.run_dir)
    motion = log.config.get("motion", "")
    jobs = [("loci.png", lambda p: plot_loci(log, p, title=f"viip {motion}"))]
    if motion == "jump":
        from ..analysis.jump_plots import plot_jump_grf
        from ..analysis.snapshots import render_snapshots
        jobs += [("grf.png", lambda p: plot_jump_grf(log, p)), ("snapshots.png", lambda p: render_snapshots(log, p))]
    for name, job in jobs:
        try:
            job(d / name)
        except OSError as exc:
            raise BadInput(f"run_dir: cannot write {name} into '{args.run_dir}' ({exc.strerror or exc})") from None
        except Exception as exc:  # the log passed load_log's checks: what else it breaks, said in one line
            raise BadInput(f"run_dir: '{args.run_dir}': cannot draw {name} from this log "
                           f"({type(exc).__name__}: {one_line(exc)[:300]})") from None
        print(f"wrote {d / name}")
    return 0


def cmd_metrics(args):
    import json

    from ..analysis.metrics import compute_metrics
    from ..log import to_jsonable, write_metrics
    log = _load_run(args.run_dir)
    try:
        m = compute_metrics(log, log.config)
    except Exception as exc:  # the log passed load_log's checks: what else it breaks, said in one line
        raise BadInput(f"run_dir: '{args.run_dir}': cannot compute metrics of this log "
                       f"({type(exc).__name__}: {one_line(exc)[:300]})") from None
    status = log.metrics.get("status", "ok")
    reason = log.metrics.get("reason", "")
    for k in ("wall_time_s", "realtime_factor"):
        if k in log.metrics:
            m[k] = log.metrics[k]
    stage = log.metrics.get("stage") if status == "interrupted" else None
    try:
        write_metrics(args.run_dir, m, status=status, reason=reason, stage=stage)
    except ValueError as exc:  # e.g. an unknown status in the old metrics.json
        raise BadInput(f"run_dir: '{args.run_dir}': {one_line(exc)}") from None
    except OSError as exc:
        raise BadInput(f"run_dir: cannot write metrics.json into '{args.run_dir}' ({exc.strerror or exc})") from None
    extra = {"stage": stage} if stage else {}
    print(json.dumps(to_jsonable({**m, "status": status, "reason": reason, **extra}), indent=2, sort_keys=True))
    return 0


def cmd_bench(args):
    from ..bench import main as bench_main
    return bench_main(args)

