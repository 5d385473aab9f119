"""``viip walk``: the parser entry and the command (a walk of MVIIP steps, docs/step.md)."""

from __future__ import annotations

from .model_error import add_sim_model, sim_model_option
from .types import finite, nonneg_int


def add_walk_parser(sub, add_robot, add_sensing, add_out, add_run_options, exits):
    w = sub.add_parser("walk", help="walk N MVIIP steps of length L, turning, then stand with the feet side by side",
                       description="A walk of alternating MVIIP steps (Section 5): each step's kick emerges from the "
                                   "kicking leg's impedance (Eq. 25, 30), started on the touchdown of the previous "
                                   "step; the foot lands on its footprint (N steps of --step-length along a path "
                                   "that turns by --turn), moved with the capture point when a push asks for it; "
                                   "the walk ends with a closing step and stands. Writes log.npz, config.json, "
                                   "metrics.json, loci.png (with the footprints), snapshots.png (and walk.mp4 with "
                                   "--video) into --out. " + exits)
    add_robot(w)
    add_sensing(w)
    add_out(w, "runs/walk-<timestamp>[-N]/")
    w.add_argument("--steps", type=_steps, default=10, metavar="N",
                   help="steps, an integer 1 ... 100 (then a closing step brings the feet side by side) [default: 10]")
    w.add_argument("--step-length", type=finite("m", -0.05, False, 0.05), default=0.03, metavar="M",
                   help="how far each step moves the robot along its path, m, -0.05 ... 0.05 [default: 0.03]")
    w.add_argument("--step-width", type=finite("m", 0, True, 0.2), default=None, metavar="M",
                   help="distance of the soles across the path, m, > 0 and <= 0.2 [default: 1.4 x how far apart the "
                        "robot's feet stand, 0.11 for hoap1]")
    w.add_argument("--turn", type=finite("deg", -90, False, 90), default=0.0, metavar="DEG",
                   help="heading change over the walk, degrees, counter-clockwise positive, -90 ... 90 [default: 0]")
    w.add_argument("--height", type=finite("m", 0, True), default=None, metavar="M",
                   help="COG height above the floor, m [default: the robot's standing COG height, 0.22 for hoap1]")
    w.add_argument("--duration", type=finite("s", 0, True), default=None, metavar="S",
                   help="simulated time, s [default: 0.2 + 0.6 (N + 1) + 2.5]")
    w.add_argument("--dt", type=finite("s", 0, True, 0.01), default=0.001, metavar="S",
                   help="control period, s, a whole multiple of the physics timestep, <= 0.01 [default: 0.001]")
    w.add_argument("--physics-dt", type=finite("s", 1e-6, False, 0.001), default=None, metavar="S",
                   help="MuJoCo timestep, s, 1e-06 ... 0.001 [default: the model's, 0.0005 for hoap1]")
    from .types import push_direction
    w.add_argument("--push", type=finite("N s", 0), default=0.0, metavar="NS",
                   help="impulse at the torso, N s; 0 = no push [default: 0]")
    w.add_argument("--push-time", type=finite("s", 0), default=1.0, metavar="S",
                   help="when the push starts, s after the start; it lasts 10 ms [default: 1]")
    w.add_argument("--push-dir", type=push_direction, default="+y", metavar="+x|-x|+y|-y|DEG",
                   help="push direction, world frame, or degrees counter-clockwise from +x [default: +y]")
    w.add_argument("--max-steps", type=nonneg_int, default=4, metavar="N",
                   help="reactive steps the stand after the walk may take [default: 4]")
    w.add_argument("--seed", type=nonneg_int, default=0, metavar="N", help="random seed of the sensor noise [default: 0]")
    w.add_argument("--video", action="store_true", help="also write walk.mp4 (headless rendering) [default: off]")
    w.add_argument("--viewer", action="store_true", help="MuJoCo's passive viewer (needs a display) [default: off]")
    w.add_argument("--quiet", action="store_true", help="no progress line on stderr [default: off]")
    add_run_options(w)
    add_sim_model(w)
    w.set_defaults(func=cmd_walk, base_vel_noise=0.0, delay=0.0)
    return w


def _steps(text):
    import argparse
    n = nonneg_int(text)
    if not 1 <= n <= 100:
        raise argparse.ArgumentTypeError(f"got {text}; must be an integer 1 ... 100")
    return n


#: metrics printed after a walk
WALK_SUMMARY = ("steps_taken", "max_step_time_s", "relift_or_scuff", "landing_error_max_m", "end_error_m",
                "sole_slip_max_m", "realtime_factor")


def cmd_walk(args):
    from .checks import check_posture, check_video, open_viewer, prepare
    from .commands import execute, extra_config, sensing_options
    if args.video:
        check_video()
    sensing = sensing_options(args)
    sim_model = sim_model_option(args)
    out, robot = prepare(args, "walk")
    prof = robot.profile
    height = prof.standing_height if args.height is None else args.height
    check_posture(robot, height)
    from ..sim.scenarios import run_walk
    extra = extra_config(robot, "viip walk")
    return execute(args, out, f"walk ({robot.name})", WALK_SUMMARY,
                   lambda out: run_walk(robot, out, steps=args.steps, step_length=args.step_length,
                                        step_width=args.step_width, turn=args.turn, height=height,
                                        duration=args.duration, dt=args.dt, physics_dt=args.physics_dt,
                                        push=args.push, push_time=args.push_time, push_dir=args.push_dir,
                                        max_steps=args.max_steps, gains=prof.joint_gains("contact"),
                                        tasks=prof.task_gains(), plots=not args.no_plots,
                                        snapshots=not args.no_plots, video=args.video, sim_model=sim_model, **sensing,
                                        progress=False if args.quiet else None,
                                        viewer_factory=open_viewer if args.viewer else None, config_extra=extra,
                                        fault_policy=args.fault_policy))
