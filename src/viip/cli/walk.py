"""``viip walk``: the parser entry and the command (a walk of MVIIP steps, docs/step.md)."""

from __future__ import annotations

from .model_error import add_sim_model, sim_model_option
from .types import finite, nonneg_int


def add_walk_parser(sub, add_common, exits):
    w = sub.add_parser("walk", help="walk N MVIIP steps of length L, turning, then stand with the feet side by side",
                       description="A walk of alternating MVIIP steps (Section 5): each step's kick emerges from the "
                                   "kicking leg's impedance (Eq. 25, 30), started on the touchdown of the previous "
                                   "step; the foot lands on its footprint (N steps of --step-length along a path "
                                   "that turns by --turn), moved with the capture point when a push asks for it; "
                                   "the walk ends with a closing step and stands. Writes log.npz, config.json, "
                                   "metrics.json, loci.png (with the footprints), snapshots.png (estimate.png on the "
                                   "estimator, walk.mp4 with --video) into --out. " + exits)
    add_common(w)  # robot, sensing, --out, --dt, --physics-dt, the push, --max-steps, noise, --seed, run options
    w.add_argument("--steps", type=_steps, default=10, metavar="N",
                   help="steps, an integer 1 ... 100 (then a closing step brings the feet side by side) [default: 10]")
    w.add_argument("--step-length", type=finite("m"), default=None, metavar="M",
                   help=f"how far each step moves the robot along its path, m, within +-{LENGTH_MAX:g} x the robot's "
                        f"scale (hoap1: 1) [default: {LENGTH:g}]")
    w.add_argument("--step-width", type=finite("m", 0, True), default=None, metavar="M",
                   help=f"distance of the soles across the path, m, > 0 and <= {WIDTH_MAX:g} x the robot's scale "
                        "[default: 1.4 x how far apart the robot's feet stand, 0.11 for hoap1]")
    w.add_argument("--turn", type=finite("deg", -90, False, 90), default=0.0, metavar="DEG",
                   help="heading change over the walk, degrees, counter-clockwise positive, -90 ... 90 [default: 0]")
    w.add_argument("--height", type=finite("m", 0, True), default=None, metavar="M",
                   help="COG height above the floor, m [default: the robot's standing COG height, 0.22 for hoap1]")
    w.add_argument("--duration", type=finite("s", 0, True), default=None, metavar="S",
                   help="simulated time, s [default: 0.2 + 0.6 (N + 1) + 2.5]")
    w.add_argument("--video", action="store_true", help="also write walk.mp4 (headless rendering) [default: off]")
    add_sim_model(w)
    w.set_defaults(func=cmd_walk)
    return w


#: the default step length (hoap1's, for every robot: Talos walks 4 steps of 0.03 m, and
#: falls with the same step scaled, 0.11 m) and the largest step length and width, m, which
#: scale with the robot's size (``Profile.scale``: the standing COG height over hoap1's)
LENGTH, LENGTH_MAX, WIDTH_MAX = 0.03, 0.05, 0.2


def _scaled_range(args, scale: float) -> float:
    """--step-length (default ``LENGTH``) and --step-width within the ranges scaled with
    the robot; returns the step length."""
    from ..errors import BadInput
    length = LENGTH if args.step_length is None else args.step_length
    if not abs(length) <= LENGTH_MAX * scale:
        raise BadInput(f"--step-length: got {length:g} m; must be within -{LENGTH_MAX * scale:.3g} ... "
                       f"{LENGTH_MAX * scale:.3g} m ({LENGTH_MAX:g} m scaled with the robot, scale {scale:.3g})")
    if args.step_width is not None and not args.step_width <= WIDTH_MAX * scale:
        raise BadInput(f"--step-width: got {args.step_width:g} m; must be > 0 and <= {WIDTH_MAX * scale:.3g} m "
                       f"({WIDTH_MAX:g} m scaled with the robot, scale {scale:.3g})")
    return length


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
    step_length = _scaled_range(args, prof.scale)
    height = prof.standing_height if args.height is None else args.height
    check_posture(robot, height)
    from ..sim.scenarios import run_walk
    extra = extra_config(robot, "viip walk")
    return execute(args, out, f"walk ({robot.name})", WALK_SUMMARY,
                   lambda out: run_walk(robot, out, steps=args.steps, step_length=step_length,
                                        step_width=args.step_width, turn=args.turn, height=height,
                                        duration=args.duration, dt=args.dt, physics_dt=args.physics_dt,
                                        physics=args.physics,
                                        push=args.push, push_time=args.push_time, push_dir=args.push_dir,
                                        base_vel_noise=args.base_vel_noise, delay=args.delay,
                                        max_steps=args.max_steps, gains=prof.joint_gains("contact"),
                                        tasks=prof.task_gains(), plots=not args.no_plots,
                                        snapshots=not args.no_plots, video=args.video, sim_model=sim_model, **sensing,
                                        progress=False if args.quiet else None,
                                        viewer_factory=open_viewer if args.viewer else None, config_extra=extra,
                                        fault_policy=args.fault_policy))
