"""The commands: stand, jump and step run a motion (checks first, then the output folder,
the run and its summary); plot, metrics and bench work on a saved run or time the code."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from ..errors import BadInput
from ..folders import abandon
from ..interrupts import exit_code
from .checks import (check_out, check_pointmass_options, check_posture, check_truth_options, check_video, check_viewer,
                     default_out, make_out, open_viewer, prepare)
from .exits import EXIT_RUN_NOT_OK, one_line
from .model_error import refuse_sim_model, sim_model_option


def _git_commit():
    import subprocess
    try:
        here = Path(__file__).resolve().parent
        r = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=2)
        return r.stdout.strip() or None
    except Exception:
        return None


def extra_config(robot, command):
    from .. import __version__
    return {"viip_version": __version__, "git_commit": _git_commit(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": command,
            "feet": dict(robot.foot_frames), "sensors": dict(robot.sensor_frames)}


def sensing_options(args) -> dict:
    """--estimator, --sensor-model and --seed as run keyword arguments (the sensor model
    read and checked here, before any folder exists). Without --estimator: ekf."""
    check_truth_options(args)
    args.estimator = args.estimator or "ekf"
    if args.estimator == "ideal":
        if args.sensor_model is not None:
            raise BadInput(f"--sensor-model: got {args.sensor_model!r}; sensor models are read by the estimator "
                           "(--estimator ekf); --estimator ideal gives the controller the simulator's truth")
        return {"estimator": "ideal", "seed": args.seed}
    from ..errors import ParameterError
    from ..sim.sensors import SensorModel
    try:
        model = SensorModel.load("realistic" if args.sensor_model is None else args.sensor_model)
    except ParameterError as exc:
        raise BadInput(f"--sensor-model: {one_line(exc)}") from None
    return {"estimator": "ekf", "sensor_model": model, "seed": args.seed}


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
    print(f"{label}: {res.status} ({res.reason}); verdict {m.get('verdict', 'fail')}")
    for k in keys:
        if k in m:
            print(f"  {k} = {m[k]}")
    e = m.get("estimate")
    if e:
        rms = ", ".join(f"{k} {v * 1e3:.1f}" for k, v in e["base_vel_err_rms"].items() if v is not None)
        print(f"  estimate: base velocity error RMS (mm/s) {rms}; height drift {e['height_drift_m'] * 1e3:.2f} mm; "
              f"yaw drift {e['yaw_drift_rad'] * 1e3:.2f} mrad")
    failed = [f"{k} = {row['value']} (target {row['target']})" for k, row in m.get("targets", {}).items()
              if not row["ok"]]
    if failed:
        print(f"  missed: {'; '.join(failed)}")
    print(f"  wrote {out}/{', '.join(res.files)}")
    if res.status == "interrupted":
        return exit_code(res.signal)
    return 0 if m.get("verdict") == "pass" else EXIT_RUN_NOT_OK


def cmd_stand(args):
    sensing = sensing_options(args)
    sim_model = sim_model_option(args)
    out, robot = prepare(args, "stand")
    prof = robot.profile
    height = prof.standing_height if args.height is None else args.height
    check_posture(robot, height)
    from ..wbc.controller import Controller
    from ..schemes.stand import StandScheme
    try:
        Controller(robot, StandScheme(height=height), dt=args.dt)
    except ValueError as exc:
        raise BadInput(f"--robot: cannot control '{robot.name}' ({one_line(exc)})") from None
    from ..sim.scenarios import run_stand
    extra = extra_config(robot, "viip stand")
    return execute(args, out, "stand", ("com_height_error_final_m", "com_xy_error_final_m", "zmp_margin_min_m",
                                         "max_com_horizontal_excursion_m", "recovered_time_after_push_s",
                                         "steps_taken", "landing_error_max_m", "final_com_error_m",
                                         "capture_point_outside_max_m", "realtime_factor"),
                   lambda out: run_stand(robot, out, height=height, duration=args.duration, dt=args.dt,
                                         physics_dt=args.physics_dt, physics=args.physics, push=args.push,
                                         push_time=args.push_time, push_dir=args.push_dir,
                                         base_vel_noise=args.base_vel_noise,
                                         delay=args.delay, gains=prof.joint_gains("contact"), **sensing,
                                         tasks=prof.task_gains(), progress=False if args.quiet else None,
                                         viewer_factory=open_viewer if args.viewer else None, config_extra=extra,
                                         fault_policy=args.fault_policy, max_steps=args.max_steps,
                                         plots=not args.no_plots, sim_model=sim_model))


def _jump_design(args, robot):
    """The jump's heights: the options given, the rest from the robot's profile (the paper's
    case scaled); an unset jump height the limits refuse becomes the largest they allow --
    over the lift-off heights of ``feasibility.searched_jump_design`` when no height or depth
    is given either, else at the heights given. Returns (z_lo, z_d, z_H, landing depth,
    landing height, landing omega, note, the default design's dict when no height or depth
    was given -- the run tries it first, ``viip.sim.trials`` -- else None)."""
    J = robot.profile.jump
    z_lo = J["liftoff_height"] if args.liftoff_height is None else args.liftoff_height
    z_d = J["stoop_depth"] if args.stoop_depth is None else args.stoop_depth
    landing_h = J["landing_height"] if args.landing_height is None else args.landing_height
    from ..laws.vertical import liftoff_impedance
    try:  # the lift-off design's domain (Eq. 11): the stoop bottom above the floor
        liftoff_impedance(z_lo, z_d, 0.0 if args.jump_height is None else args.jump_height)
    except ValueError as exc:
        raise BadInput(f"--stoop-depth: got {z_d} m; {one_line(exc)}") from None
    if args.landing_depth is not None and not args.landing_depth < z_lo:  # Eq. (12)'s spring above the floor
        raise BadInput(f"--landing-depth: got {args.landing_depth:g} m; the COG would end the landing spring "
                       f"{args.landing_depth:g} m below the touchdown height {z_lo:g} m (--liftoff-height), "
                       "under the floor: must be < --liftoff-height")
    z_H, note, omega = args.jump_height, None, J["landing_omega"]
    check_posture(robot, z_lo, "--liftoff-height")
    from ..feasibility import default_jump_design, landing_depth_for, largest_jump_height
    free = all(getattr(args, k) is None for k in ("liftoff_height", "stoop_depth", "landing_height", "landing_depth"))
    landing_d, D = args.landing_depth, None
    if z_H is None and free:
        D = default_jump_design(robot, args.ground_offset)
        z_lo, z_d, z_H, landing_d, landing_h, omega = (D[k] for k in DESIGN_KEYS)
        if D["refused"] is not None:
            note = f"jump: the scaled {J['jump_height']:.3f} m is refused ({one_line(D['refused'])}); using {z_H:.3f} m, "
            if (z_lo, landing_h, omega, landing_d) != (J["liftoff_height"], J["landing_height"], J["landing_omega"],
                                                        landing_depth_for(z_d, z_H, J["jump_height"])):
                note += (f"the largest the limits allow, from a lift-off at {z_lo:.3f} m (scaled "
                         f"{J['liftoff_height']:.3f}), stoop and landing depth {z_d:.3f} m, landing height "
                         f"{landing_h:.3f} m at {omega:.1f} rad/s (docs/jump.md, 'When the limits refuse')")
            else:
                note += "the largest the limits allow"
    elif z_H is None:
        z_H, refused = largest_jump_height(robot, z_lo, z_d, J["jump_height"], args.landing_depth, landing_h,
                                           args.ground_offset)
        if refused is not None:
            note = (f"jump height: the scaled {J['jump_height']:.3f} m is refused ({one_line(refused)}); "
                    f"using {z_H:.3f} m, the largest the limits allow")
    if landing_d is None:  # Eq. (12) at the design's landing frequency (the stoop depth at the design height)
        landing_d = landing_depth_for(z_d, z_H, J["jump_height"])
    return z_lo, z_d, z_H, landing_d, landing_h, omega, note, D


#: a jump design's heights, in the order of ``_jump_design``'s first six values
DESIGN_KEYS = ("liftoff_height", "stoop_depth", "jump_height", "landing_depth", "landing_height", "landing_omega")


def _uses(robot, args, design, trial=None) -> str:
    """'; there it uses ...': every limit's use at the design (``feasibility.jump_demands``)
    and the binding one: the nearest, or ``trial`` (``viip.sim.trials.trial_limit``), the
    limit a larger jump's trial saturated."""
    from ..feasibility import describe_use, jump_demands
    z_lo, z_d, z_H, landing_d = design[:4]
    try:
        d = jump_demands(robot, z_lo, z_d, z_H, landing_d, args.ground_offset)
    except ValueError:
        return ""
    uses = sorted((d[k] for k in ("liftoff_torque", "liftoff_speed", "landing_torque")), key=lambda u: -u["ratio"])
    binding = (f"{uses[0]['joint']} {'speed' if uses[0]['kind'] == 'rad/s' else 'torque'}" if trial is None else
               f"{trial['joint']} torque, at its limit on {trial['share']:.0%} of the lift-off of the "
               f"{trial['jump_height']:.3f} m trial")
    return ("; there it uses " + ", ".join(f"{k}: {describe_use(d[k])}" for k in
                                           ("liftoff_speed", "liftoff_torque", "landing_torque"))
            + f" (binding: {binding})")


def _checked_jump(args, robot, design):
    """``feasibility.check_jump`` of the design, its refusal as bad input (the plan)."""
    from ..errors import InfeasibleMotion
    from ..feasibility import check_jump
    z_lo, z_d, z_H, landing_depth, landing_height = design[:5]
    _check_ground_offset(args, robot, z_H)
    try:
        return check_jump(robot, z_lo, z_d, z_H, landing_depth, landing_height, args.ground_offset)
    except InfeasibleMotion as exc:
        raise BadInput(f"{exc.param or '--jump-height'}: {one_line(exc)}") from None
    except ValueError as exc:  # a design's own domain (a ParameterError naming the parameter)
        raise BadInput(f"jump: {one_line(exc)}") from None


#: the floor offsets hoap1's jump survives (m; docs/robustness.md), scaled with the robot's size
GROUND_OFFSET_MAX = 0.07


def _check_ground_offset(args, robot, z_H=None):
    """--ground-offset within what the robot survives; once the jump height is known, below
    the soles' clearance at the apex (about the jump height: a floor rising further would be
    moved into the soles) and not so low that the limits leave no jump at all."""
    x = args.ground_offset
    if z_H is None:
        lim = GROUND_OFFSET_MAX * robot.profile.scale
        if not abs(x) <= lim:
            raise BadInput(f"--ground-offset: got {x:g} m; must be within -{lim:.3g} … {lim:.3g} m (hoap1's jump "
                           f"survives ±{GROUND_OFFSET_MAX:g} m, scaled with the robot; docs/robustness.md)")
    elif x > 0 and not x < z_H:
        raise BadInput(f"--ground-offset: got {x:g} m; the floor would rise into the soles, which clear it by about "
                       f"the jump height {z_H:.3g} m at the apex: must be < --jump-height")
    elif x < 0 and args.jump_height is None and z_H < 1e-3:
        raise BadInput(f"--ground-offset: got {x:g} m; the robot's limits allow no jump onto a floor {-x:g} m lower "
                       "at the default landing; give a smaller drop, or --jump-height with a deeper --landing-depth")


def cmd_jump(args):
    if not math.isfinite(args.ground_offset):
        raise BadInput(f"--ground-offset: got {args.ground_offset} m; must be a finite number")
    if args.video:
        check_video()
    sensing = sensing_options(args)
    sim_model = sim_model_option(args)
    out, robot = prepare(args, "jump")
    _check_ground_offset(args, robot)
    *design, note, default = _jump_design(args, robot)
    plan = _checked_jump(args, robot, design)
    prof = robot.profile
    timing = {k: prof.jump[k] for k in ("stoop_time", "stand_omega")}
    tried = None
    if default is not None and not (args.check_only or args.no_trials):  # tried before it runs (viip.sim.trials)
        from ..sim.trials import tried_default_jump, trials_note
        # a trial is this run without its disturbances (no push, noise, delay, model error or
        # floor offset), as long as the verdict needs, without steps: a design that must step does not land
        trial_kwargs = dict(dt=args.dt, physics_dt=args.physics_dt, physics=args.physics,
                            gains=prof.joint_gains("contact"), aerial_gains=prof.joint_gains("aerial"),
                            tasks=prof.task_gains(), scheme_kwargs=timing, fault_policy=args.fault_policy, **sensing)
        tried = tried_default_jump(robot, default, trial_kwargs,
                                   None if args.quiet else lambda line: print(line, file=sys.stderr),
                                   ground_offset=args.ground_offset)
        tried_note = trials_note(tried)
        if tried_note is not None:
            note = tried_note if note is None else f"{note}\n{tried_note}"
            design = [tried[k] for k in DESIGN_KEYS]
            plan = _checked_jump(args, robot, design)
    if note:
        from ..sim.trials import trial_limit
        print(note + _uses(robot, args, design, trial_limit(tried) if tried is not None else None))
    z_lo, z_d, z_H, landing_depth, landing_height, landing_omega = design
    from ..sim.scenarios import run_jump
    extra = extra_config(robot, "viip jump")
    extra["plan"] = plan
    timing = timing | {"landing_omega": landing_omega}
    if tried is not None:
        from ..sim.trials import trial_limit
        extra["design_trials"] = tried["trials"].summary()
        if trial_limit(tried) is not None:
            plan["trial"] = trial_limit(tried)

    def go(out):
        res = run_jump(robot, out, liftoff_height=z_lo, stoop_depth=z_d, jump_height=z_H, landing_depth=landing_depth,
                       landing_height=landing_height, ground_offset=args.ground_offset,
                       duration=args.duration, dt=args.dt, physics_dt=args.physics_dt, physics=args.physics,
                       push=args.push, push_time=args.push_time, push_dir=args.push_dir,
                       base_vel_noise=args.base_vel_noise, delay=args.delay, gains=prof.joint_gains("contact"),
                       aerial_gains=prof.joint_gains("aerial"), tasks=prof.task_gains(), scheme_kwargs=timing,
                       progress=False if args.quiet else None, **sensing,
                       viewer_factory=open_viewer if args.viewer else None, config_extra=extra,
                       plots=not args.no_plots, snapshots=not args.no_plots, video=args.video,
                       fault_policy=args.fault_policy, max_steps=args.max_steps,
                       push_after_touchdown=args.push_after_touchdown, sim_model=sim_model)
        return res

    return execute(args, out, "jump", ("apex_error_m", "liftoff_velocity_mps", "landing_depth_error_m", "reflight",
                                        "foot_lift_after_touchdown", "settle_time_s", "peak_grf_filtered_bw",
                                        "model_peak_grf_bw", "zmp_margin_min_m", "com_horizontal_drift_m",
                                        "realtime_factor"), go)


#: default --increment per --model (m): the paper's 0.02 on the point mass; the robot's
#: from its profile (the paper's 0.02 on hoap1, docs/step.md, "hoap1")
STEP_INCREMENT = {"pointmass": 0.02}


def cmd_step(args):
    if args.model == "robot":
        return _cmd_step_robot(args)
    increment = STEP_INCREMENT[args.model] if args.increment is None else args.increment
    if args.height is None:
        args.height = 0.20
    if args.stance is None:
        args.stance = 0.10
    check_pointmass_options(args)
    refuse_sim_model(args, "the point-mass model has no robot to make differ; the option is for --model robot")
    out = _step_out(args, increment)
    from ..sim.pointmass import run_pointmass_step

    def go(out):
        try:
            return run_pointmass_step(out, increment=increment, increment_leg=args.increment_leg,
                                      stance=args.stance, height=args.height, duration=args.duration,
                                      plots=not args.no_plots)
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


def _cmd_step_robot(args):
    """The whole-body MVIIP step of the robot in MuJoCo (viip.sim.scenarios.run_step), its
    height, stance and increment by default from the robot's profile (the paper's scaled)."""
    if not abs(args.step_length) <= 0.05:
        raise BadInput(f"--step-length: got {args.step_length} m; must be within -0.05 … 0.05 m")
    if args.viewer:
        check_viewer()
    if args.video:
        check_video()
    sensing = sensing_options(args)
    sim_model = sim_model_option(args)
    from .checks import load_robot_option
    if args.increment is not None:  # a bad design is refused before the robot is loaded
        _step_out(args, args.increment)
    robot = load_robot_option(args)
    P = robot.profile.step
    increment = P["increment"] if args.increment is None else args.increment
    height = P["height"] if args.height is None else args.height
    stance = P["stance"] if args.stance is None else args.stance
    out = _step_out(args, increment)
    from ..errors import PostureError
    from ..model.posture import standing_posture
    try:
        standing_posture(robot, height, stance_width=stance)
    except (PostureError, ValueError) as exc:
        raise BadInput(f"--height: no standing posture of {robot.name} at {height:g} m with the feet "
                       f"{stance:g} m apart ({one_line(exc)})") from None
    from ..sim.scenarios import run_step
    extra = extra_config(robot, "viip step")
    common = dict(srv_tau=P.get("srv_tau", 0.02), increment_leg=args.increment_leg, dt=args.dt,
                  physics_dt=args.physics_dt, physics=args.physics, gains=robot.profile.joint_gains("step"),
                  tasks=robot.profile.task_gains(), design_kwargs=robot.profile.step_design)
    default = all(getattr(args, k) is None for k in ("increment", "height", "stance")) and args.step_length == 0.0
    if default and not (args.check_only or args.no_trials):  # the profile's: tried before it runs (viip.sim.trials)
        from ..sim.trials import StepTrials, steps_note, tried_step_design
        trials = StepTrials(robot, common | {"fault_policy": args.fault_policy, **sensing},
                            None if args.quiet else lambda line: print(line, file=sys.stderr))
        design = {"increment": increment, "stance": stance, "height": height}
        chosen = tried_step_design(design, trials)
        note = steps_note(design, chosen, trials)
        if note is not None:
            print(note)
        if chosen is not None:
            increment, stance, height = chosen["increment"], chosen["stance"], chosen["height"]
        extra["design_trials"] = trials.summary()
    return execute(args, out, f"step ({robot.name})",
                   STEP_SUMMARY + ("zmp_margin_min_m", "com_final_offset_m", "realtime_factor"),
                   lambda out: run_step(robot, out, increment=increment, stance=stance, height=height,
                                        step_length=args.step_length, duration=args.duration, **common,
                                        plots=not args.no_plots,
                                        snapshots=not args.no_plots, video=args.video, sim_model=sim_model,
                                        **sensing, progress=False if args.quiet else None,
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
    if motion == "step" and "leg_force" in log:
        from ..analysis.step_plots import plot_legs
        jobs.append(("legs.png", lambda p: plot_legs(log, p, title=f"viip step ({log.config.get('robot', '')})")))
    if "base_vel_est" in log:  # a run on the estimator
        from ..analysis.estimate_plots import plot_estimate_log
        jobs.append(("estimate.png", lambda p: plot_estimate_log(log, p)))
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
    from ..analysis.verdict import verdict
    if status in ("ok", "fell", "diverged", "interrupted", "faulted", "failed"):
        m.update(verdict(log.config.get("motion"), m, log.config, status))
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

