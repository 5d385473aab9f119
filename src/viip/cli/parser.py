"""The argument parser of ``viip`` and its subcommands."""

from __future__ import annotations

from ..sim.physics import PHYSICS
from .commands import cmd_bench, cmd_jump, cmd_metrics, cmd_plot, cmd_stand, cmd_step
from .model_error import add_sim_model
from .robot import cmd_robot
from .sweep import add_sweep
from .walk import add_walk_parser
from .types import NUMBER, Parser, finite, frame_pair, nonneg_int, push_direction, size_pair


def _add_robot(p):
    p.add_argument("--robot", default="hoap1", metavar="NAME|PATH",
                   help="a bundled robot (hoap1) or a path to a biped's .urdf or .xml (MJCF) file; viip builds "
                        "the scene it simulates from it (docs/robots.md) [default: hoap1]")
    p.add_argument("--feet", type=frame_pair, default=None, metavar="LEFT,RIGHT",
                   help="the left and right sole frames (links, bodies or sites) [default: detected: one frame "
                        "per leg named like *sole*, else the lowest end of each leg; hoap1: l_sole_site,r_sole_site]")
    p.add_argument("--sole-size", type=size_pair, default=None, metavar="LENGTH,WIDTH",
                   help="the sole boxes' full length and width, m [default: fitted to the bottom of each foot's "
                        "collision geometry]")
    p.add_argument("--seed-posture", default=None, metavar="NAME",
                   help="the named posture (SRDF group state or MJCF keyframe) posture searches start from "
                        "[default: SRDF half_sitting, else an MJCF keyframe, else bent knees]")
    p.add_argument("--srdf", default=None, metavar="PATH",
                   help="an SRDF with named postures [default: one beside the URDF or in a sibling srdf/ folder]")


def _add_sensing(p):
    p.add_argument("--estimator", choices=["ekf", "ideal"], default=None,
                   help="ekf: the controller estimates its base state from the robot's sensors (trunk IMU, "
                        "encoders, ankle F/T) with the contact-aided invariant EKF of docs/estimation.md; ideal: "
                        "it is given the simulator's truth (which --base-vel-noise and --delay perturb) [default: ekf]")
    p.add_argument("--sensor-model", default=None, metavar="ideal|realistic|FILE",
                   help="the sensors the estimator reads: ideal (no error), realistic (a BMI088-class IMU, "
                        "14-bit encoders, 0.5 %% F/T; docs/estimation.md) or a sensor model TOML file "
                        "(--estimator ekf only) [default: realistic]")


def _add_physics(p):
    p.add_argument("--physics", choices=list(PHYSICS), default="model",
                   help="MuJoCo's settings: model (the scene's own: 0.5 ms, Newton, for hoap1) or fast (1 ms, "
                        "conjugate gradient, tolerance 1e-6: about 1.5x the closed loop's speed, every motion's "
                        "targets re-measured in docs/benchmarks.md) [default: model]")
    p.add_argument("--physics-dt", type=finite("s", 1e-6, False, 0.001), default=None, metavar="S",
                   help="MuJoCo timestep, s, 1e-06 ... 0.001 [default: the --physics setting's, the model's "
                        "0.0005 for hoap1]")


def _add_common(p):
    _add_robot(p)
    _add_sensing(p)
    _add_out(p, "runs/<motion>-<timestamp>[-N]/")
    p.add_argument("--dt", type=finite("s", 0, True, 0.01), default=0.001, metavar="S",
                   help="control period, s, a whole multiple of the physics timestep, <= 0.01 [default: 0.001]")
    _add_physics(p)
    p.add_argument("--push", type=finite("N s", 0), default=0.0, metavar="NS",
                   help="impulse at the torso, N s; 0 = no push [default: 0]")
    p.add_argument("--push-time", type=finite("s", 0), default=1.0, metavar="S",
                   help="when the push starts, s after the start; the push lasts 10 ms [default: 1]")
    p.add_argument("--push-dir", type=push_direction, default="+y", metavar="+x|-x|+y|-y|DEG",
                   help="push direction in the world frame, +x = forward, +y = to the robot's left, or an angle in "
                        "degrees counter-clockwise from +x (90 = +y) [default: +y]")
    p.add_argument("--max-steps", type=nonneg_int, default=4, metavar="N",
                   help="reactive MVIIP steps the robot may take when the capture point leaves what standing can "
                        "stop (docs/step.md); 0 = never step [default: 4]")
    p.add_argument("--base-vel-noise", type=finite("m/s", 0), default=0.0, metavar="MPS",
                   help="standard deviation of the noise on the base linear velocity estimate, m/s [default: 0]")
    p.add_argument("--delay", type=finite("s", 0, hi=0.1), default=0.0, metavar="S",
                   help="sensing delay, s, a whole number of control periods, <= 0.1 [default: 0]")
    p.add_argument("--seed", type=nonneg_int, default=0, metavar="N",
                   help="random seed of the noise, integer >= 0 [default: 0]")
    p.add_argument("--viewer", action="store_true",
                   help="open MuJoCo's passive viewer during the run (needs a display) [default: off]")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr [default: off]")
    _add_run_options(p)


def _add_out(p, default):
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder: new or empty, created if missing; a folder that holds anything is refused "
                        f"unless --overwrite [default: {default}, a free name]")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier viip run in --out (only a folder viip wrote, holding only its files) "
                        "[default: off]")


def _add_trials_option(p, doc):
    p.add_argument("--no-trials", action="store_true",
                   help="with no design option given: run the default design without trying it in simulation "
                        f"first ({doc}, 'Trials') [default: off: it is tried, and where it fails the search's "
                        "design runs]")


def _add_run_options(p):
    p.add_argument("--fault-policy", choices=["raise", "hold"], default="raise",
                   help="a measurement the controller refuses (NaN, out of range, stale): raise ends the run "
                        "(status faulted), hold keeps the last good posture to the end [default: raise]")
    p.add_argument("--no-plots", action="store_true",
                   help="write log, config and metrics but no pictures (plots, snapshots) [default: off]")
    p.add_argument("--check-only", action="store_true",
                   help="check every option (robot, posture, feasibility, output folder) and exit: nothing is "
                        "simulated or written [default: off]")


#: the exit codes, as every run command's help states them
EXITS = ("Exit code 0: ok, 1: the run fell, diverged, faulted or a file could not be written, 2: bad input, "
         "128+N: stopped by signal N (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP; the run folder is still complete).")


def build_parser():
    p = Parser(prog="viip", description="VIIP / MVIIP model control of humanoid robots (Sugihara & Nakamura).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser, metavar="COMMAND")
    s = sub.add_parser("stand", help="stand at a COG height with the standing impedance; optional push",
                       description="Stand at a COG height with the standing impedance, optionally pushed. "
                                   "Writes log.npz, config.json, metrics.json, loci.png (and estimate.png on "
                                   "the estimator) into --out. " + EXITS)
    _add_common(s)
    add_sim_model(s)
    s.add_argument("--height", type=finite("m", 0, True), default=None, metavar="M",
                   help="COG height above the floor, m; an unreachable one is refused with the reachable "
                        "range [default: the robot's standing COG height, 0.22 for hoap1]")
    s.add_argument("--duration", type=finite("s", 0, True), default=3.0, metavar="S",
                   help="simulated time, s [default: 3]")
    s.set_defaults(func=cmd_stand)
    j = sub.add_parser("jump", help="the paper's Section 4 jump: stoop, lift off, fly, land, stand",
                       description="The paper's Section 4 jump under VIIP model control: stand at rest at the "
                                   "lift-off height, stoop, lift off (Eq. 10-11), fly, land (Eq. 12), stand (III). "
                                   "All heights are of the COG above the floor. Writes log.npz, config.json, "
                                   "metrics.json, loci.png, grf.png, snapshots.png (estimate.png on the "
                                   "estimator, jump.mp4 with --video) into --out. A jump the robot's limits "
                                   "do not allow is bad input. With no height or depth given, the default "
                                   "design is first tried in simulation "
                                   "(nothing written) and, where it does not land, the largest design that does "
                                   "is searched and run (docs/jump.md, 'Trials'; not with --check-only). " + EXITS)
    _add_common(j)
    add_sim_model(j)
    _add_trials_option(j, "docs/jump.md")
    j.add_argument("--liftoff-height", type=finite("m", 0, True), default=None, metavar="M",
                   help="z_lo: detachment height, the robot starts at rest there, m [default: the paper's 0.22 "
                        "scaled by the robot's standing COG height over hoap1's]")
    j.add_argument("--stoop-depth", type=finite("m", 0, True), default=None, metavar="M",
                   help="z_d: stoop below z_lo, m [default: the paper's 0.05, scaled]")
    j.add_argument("--jump-height", type=finite("m", 0), default=None, metavar="M",
                   help="z_H: planned apex above z_lo, m [default: the paper's 0.05, scaled; if the robot's limits "
                        "refuse it, the largest they allow; if that does not land in its trial, the largest that "
                        "does]")
    j.add_argument("--landing-depth", type=finite("m", 0, True), default=None, metavar="M",
                   help="depth of the touchdown spring (Eq. 12) below the touchdown height, m [default: z_d]")
    j.add_argument("--landing-height", type=finite("m", 0, True), default=None, metavar="M",
                   help="standing height after landing, m [default: the paper's 0.22, scaled]")
    j.add_argument("--ground-offset", type=finite("m"), default=0.0, metavar="M",
                   help="the floor moves by M at the apex, unknown to the controller; |M| <= 0.07 m scaled with the "
                        "robot (what hoap1 survives), and M < the jump height [default: 0]")
    j.add_argument("--duration", type=finite("s", 0, True), default=None, metavar="S",
                   help="simulated time, s [default: stoop + flight + 1.5 s to settle]")
    j.add_argument("--video", action="store_true", help="also write jump.mp4 (headless rendering) [default: off]")
    j.add_argument("--push-after-touchdown", type=finite("s", 0), default=None, metavar="S",
                   help="the push (--push) comes S s after the touchdown instead of at --push-time [default: off]")
    j.set_defaults(func=cmd_jump, push_time=1.5)
    st = sub.add_parser("step", help="MVIIP stepping (Section 5): a kick emerges from the leg impedance",
                        description="MVIIP stepping, the paper's Section 5: each leg applies a telescopic "
                                    "force (Eq. 25-29); raising the kicking leg's neutral length makes it push "
                                    "the COG toward the supporting leg until its force reaches zero and its "
                                    "foot lifts off; the foot is carried to its landing point and lands "
                                    "(Eq. 32), then stands (Eq. 33). Writes log.npz, config.json, metrics.json, "
                                    "legs.png, loci.png, snapshots.png (estimate.png on the estimator, "
                                    "step.mp4 with --video) into --out. " + EXITS)
    _add_robot(st)
    st.add_argument("--model", choices=["robot", "pointmass"], default="robot",
                    help="robot: the whole robot of --robot in MuJoCo; pointmass: the paper's concentrated mass "
                         "on two weightless telescopic legs [default: robot]")
    st.add_argument("--dt", type=finite("s", 0, True, 0.01), default=0.001, metavar="S",
                    help="control period, s, a whole multiple of the physics timestep, <= 0.01 [default: 0.001]")
    _add_physics(st)
    st.add_argument("--quiet", action="store_true", help="no progress line on stderr [default: off]")
    _add_sensing(st)
    st.add_argument("--seed", type=nonneg_int, default=0, metavar="N",
                    help="random seed of the sensor noise, integer >= 0 [default: 0]")
    st.add_argument("--increment", type=finite("m", 0, True), default=None, metavar="M",
                    help="increment of the virtual neutral length, m [default: the paper's 0.02; for another robot "
                         "than hoap1 the share of its longest kick hoap1's 0.012 m had (docs/robots.md)]")
    st.add_argument("--increment-leg", choices=["K", "S"], default="K",
                    help="K: the kicking leg's neutral length (Eq. 25); S: the paper's literal text, the "
                         "supporting leg's (docs/step.md) [default: K]")
    st.add_argument("--stance", type=finite("m", 0, True), default=None, metavar="M",
                    help="lateral distance between the feet, m [default: 0.10; for the robot hoap1's 0.10 scaled by "
                         "how far apart its feet stand]")
    st.add_argument("--height", type=finite("m", 0, True), default=None, metavar="M",
                    help="initial COG height, m [default: 0.20; for the robot hoap1's 0.20, scaled]")
    st.add_argument("--step-length", type=finite("m"), default=0.0, metavar="M",
                    help="move the landing point forward by M, m (--model robot only) [default: 0]")
    st.add_argument("--duration", type=finite("s", 0, True), default=2.0, metavar="S",
                    help="simulated time, s [default: 2]")
    _add_out(st, "runs/step-<timestamp>[-N]/")
    _add_run_options(st)
    add_sim_model(st)
    _add_trials_option(st, "docs/step.md")
    st.add_argument("--video", action="store_true", help="write step.mp4 (--model robot only) [default: off]")
    st.add_argument("--viewer", action="store_true",
                    help="MuJoCo's passive viewer (--model robot only) [default: off]")
    st.set_defaults(func=cmd_step)
    add_walk_parser(sub, _add_common, EXITS)
    r = sub.add_parser("robot", help="what viip sees of a robot; 'viip robot init FILE' writes its profile",
                       description="viip robot FILE: print what viip sees of a robot model (mass, joints, legs, feet, "
                                   "sole boxes, seed posture, standing COG height, limits, the scaled paper cases). "
                                   "viip robot init FILE: also write the robot's profile (TOML: feet, sole boxes, seed, "
                                   "gains, the scaled cases, limits) to edit and pass back as --robot PROFILE.toml.")
    r.add_argument("words", nargs="+", metavar="[init] FILE", help="a bundled name, .urdf, .xml or profile .toml")
    r.add_argument("--feet", type=frame_pair, default=None, metavar="LEFT,RIGHT",
                   help="the sole frames [default: detected]")
    r.add_argument("--sole-size", type=size_pair, default=None, metavar="LENGTH,WIDTH",
                   help="the sole boxes' full length and width, m [default: fitted]")
    r.add_argument("--seed-posture", default=None, metavar="NAME", help="the seed posture's name [default: as loaded]")
    r.add_argument("--srdf", default=None, metavar="PATH", help="an SRDF with named postures [default: found]")
    r.add_argument("--out", default=None, metavar="FILE",
                   help="with init: the profile to write, a new file [default: <model>.viip.toml]")
    r.set_defaults(func=cmd_robot)
    for name, fn, hlp in (("plot", cmd_plot, "redo the pictures of a saved run"),
                          ("metrics", cmd_metrics, "recompute metrics.json of a saved run")):
        q = sub.add_parser(name, help=hlp, description=hlp[0].upper() + hlp[1:] + ".")
        q.add_argument("run_dir", metavar="RUN_DIR",
                       help="a run folder written by a viip run (stand, jump, step); it holds log.npz")
        q.set_defaults(func=fn)
    b = sub.add_parser("bench", help="time the controller tick (stand, lift-off, aerial; hoap1, Talos) beside "
                                       "pink, mink, PlaCo and TSID, the COG Jacobian, and the closed-loop jump",
                       description="Time one Controller.tick in the standing scheme and the jump's lift-off and "
                                   "aerial phases (hoap1, and Talos when example-robot-data is installed), the "
                                   "same task stack solved by pink and mink (the [bench] extra) and by PlaCo and "
                                   "TSID (their venvs: make bench-peers), check that every solver converges "
                                   "(exit 1 if one does not), cog_jacobian (Eq. 42) beside the pinocchio-call "
                                   "version, and the default jump's simulated seconds per wall second and its "
                                   "control period in parts.")
    b.add_argument("--quick", action="store_true", help="a short run [default: off]")
    b.add_argument("--json", default=None, metavar="FILE",
                   help="also write the numbers to this JSON file [default: none]")
    b.set_defaults(func=cmd_bench)
    add_sweep(sub, build_parser)
    return p


def join_push_dir(argv):
    """`--push-dir -x` (or `-45`) would read -x as an option: join it to `--push-dir=-x`."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a == "--push-dir" and i + 1 < len(argv) and (argv[i + 1] in ("-x", "-y", "+x", "+y")
                                                         or NUMBER.fullmatch(argv[i + 1])):
            out.append(f"--push-dir={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out

