"""The argument parser of ``viip`` and its subcommands."""

from __future__ import annotations

from .commands import cmd_bench, cmd_jump, cmd_metrics, cmd_plot, cmd_stand, cmd_step
from .types import Parser, finite, frame_pair, nonneg_int


def _add_common(p):
    p.add_argument("--robot", default="hoap1", metavar="NAME|PATH",
                   help="a bundled robot (hoap1) or a path to a biped's .xml (MJCF) or .urdf file "
                        "[default: hoap1]")
    p.add_argument("--feet", type=frame_pair, default=None, metavar="LEFT,RIGHT",
                   help="names of the left and right sole frames (MJCF sites at the sole centres); required "
                        "with a --robot path [default: the bundled robot's, hoap1: l_sole_site,r_sole_site]")
    p.add_argument("--sensors", type=frame_pair, default=None, metavar="LEFT,RIGHT",
                   help="frames of the ankle force/torque sensors [default: the bundled robot's, hoap1: "
                        "l_ankle_ft,r_ankle_ft; for a path, the sites of the MJCF's l_/r_ankle_force sensors, "
                        "else the --feet frames]")
    _add_out(p, "runs/<motion>-<timestamp>[-N]/")
    p.add_argument("--dt", type=finite("s", 0, True, 0.01), default=0.001, metavar="S",
                   help="control period, s, a whole multiple of the physics timestep, <= 0.01 [default: 0.001]")
    p.add_argument("--physics-dt", type=finite("s", 1e-6, False, 0.001), default=None, metavar="S",
                   help="MuJoCo timestep, s, 1e-06 ... 0.001 [default: the model's, 0.0005 for hoap1]")
    p.add_argument("--push", type=finite("N s", 0), default=0.0, metavar="NS",
                   help="impulse at the torso, N s; 0 = no push [default: 0]")
    p.add_argument("--push-time", type=finite("s", 0), default=1.0, metavar="S",
                   help="when the push starts, s after the start; the push lasts 10 ms [default: 1]")
    p.add_argument("--push-dir", choices=["+y", "-y", "+x", "-x"], default="+y",
                   help="push direction in the world frame, +x = forward, +y = to the robot's left [default: +y]")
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


def _add_run_options(p):
    p.add_argument("--fault-policy", choices=["raise", "hold"], default="raise",
                   help="a measurement the controller refuses (NaN, out of range, stale): raise ends the run "
                        "(status faulted), hold keeps the last good posture to the end [default: raise]")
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
                                   "Writes log.npz, config.json, metrics.json and loci.png into --out. " + EXITS)
    _add_common(s)
    s.add_argument("--height", type=finite("m", 0, True), default=0.22, metavar="M",
                   help="COG height above the floor, m; an unreachable one is refused with the reachable "
                        "range [default: 0.22]")
    s.add_argument("--duration", type=finite("s", 0, True), default=3.0, metavar="S",
                   help="simulated time, s [default: 3]")
    s.set_defaults(func=cmd_stand)
    j = sub.add_parser("jump", help="the paper's Section 4 jump: stoop, lift off, fly, land, stand",
                       description="The paper's Section 4 jump under VIIP model control: stand at rest at the "
                                   "lift-off height, stoop, lift off (Eq. 10-11), fly, land (Eq. 12), stand (III). "
                                   "All heights are of the COG above the floor. Writes log.npz, config.json, "
                                   "metrics.json, loci.png, grf.png, snapshots.png (and jump.mp4 with --video) "
                                   "into --out. A jump the robot's limits do not allow is bad input. " + EXITS)
    _add_common(j)
    j.add_argument("--liftoff-height", type=finite("m", 0, True), default=0.22, metavar="M",
                   help="z_lo: detachment height, the robot starts at rest there, m [default: 0.22]")
    j.add_argument("--stoop-depth", type=finite("m", 0, True), default=0.05, metavar="M",
                   help="z_d: stoop below z_lo, m [default: 0.05]")
    j.add_argument("--jump-height", type=finite("m", 0), default=0.05, metavar="M",
                   help="z_H: planned apex above z_lo, m [default: 0.05]")
    j.add_argument("--landing-depth", type=finite("m", 0, True), default=None, metavar="M",
                   help="depth of the touchdown spring (Eq. 12) below the touchdown height, m [default: z_d]")
    j.add_argument("--landing-height", type=finite("m", 0, True), default=0.22, metavar="M",
                   help="standing height after landing, m [default: 0.22]")
    j.add_argument("--ground-offset", type=finite("m"), default=0.0, metavar="M",
                   help="the floor moves by M at the apex, unknown to the controller, |M| <= 0.02 m [default: 0]")
    j.add_argument("--duration", type=finite("s", 0, True), default=None, metavar="S",
                   help="simulated time, s [default: stoop + flight + 1.5 s to settle]")
    j.add_argument("--video", action="store_true", help="also write jump.mp4 (headless rendering) [default: off]")
    j.set_defaults(func=cmd_jump, push_time=1.5)
    st = sub.add_parser("step", help="MVIIP stepping (Section 5): a kick emerges from the leg impedance",
                        description="MVIIP stepping, the paper's Section 5: each leg applies a telescopic "
                                    "force (Eq. 25-29); raising the kicking leg's neutral length makes it push "
                                    "the COG toward the supporting leg until its force reaches zero and its "
                                    "foot lifts off; the foot is carried to its landing point and lands "
                                    "(Eq. 32), then stands (Eq. 33). Writes log.npz, config.json, metrics.json, "
                                    "legs.png, loci.png, snapshots.png (and step.mp4 with --video, hoap1) into "
                                    "--out. " + EXITS)
    st.add_argument("--model", choices=["pointmass", "hoap1"], default="hoap1",
                    help="pointmass: the paper's concentrated mass on two weightless telescopic legs; hoap1: the "
                         "whole robot in MuJoCo [default: hoap1]")
    st.add_argument("--increment", type=finite("m", 0, True), default=None, metavar="M",
                    help="increment of the virtual neutral length, m [default: 0.02 for pointmass, 0.012 for "
                         "hoap1 (docs/step.md)]")
    st.add_argument("--increment-leg", choices=["K", "S"], default="K",
                    help="K: the kicking leg's neutral length (Eq. 25); S: the paper's literal text, the "
                         "supporting leg's (docs/step.md) [default: K]")
    st.add_argument("--stance", type=finite("m", 0, True), default=0.10, metavar="M",
                    help="lateral distance between the feet, m [default: 0.10]")
    st.add_argument("--height", type=finite("m", 0, True), default=0.20, metavar="M",
                    help="initial COG height, m [default: 0.20]")
    st.add_argument("--step-length", type=finite("m"), default=0.0, metavar="M",
                    help="move the landing point forward by M, m (hoap1 only) [default: 0]")
    st.add_argument("--duration", type=finite("s", 0, True), default=2.0, metavar="S",
                    help="simulated time, s [default: 2]")
    _add_out(st, "runs/step-<timestamp>[-N]/")
    _add_run_options(st)
    st.add_argument("--video", action="store_true", help="write step.mp4 (hoap1 only) [default: off]")
    st.add_argument("--viewer", action="store_true", help="MuJoCo's passive viewer (hoap1 only) [default: off]")
    st.set_defaults(func=cmd_step)
    for name, fn, hlp in (("plot", cmd_plot, "redo the pictures of a saved run"),
                          ("metrics", cmd_metrics, "recompute metrics.json of a saved run")):
        q = sub.add_parser(name, help=hlp, description=hlp[0].upper() + hlp[1:] + ".")
        q.add_argument("run_dir", metavar="RUN_DIR",
                       help="a run folder written by a viip run (stand, jump, step); it holds log.npz")
        q.set_defaults(func=fn)
    b = sub.add_parser("bench", help="time the controller tick (stand, lift-off, aerial; hoap1, Talos) beside "
                                       "pink and mink, the COG Jacobian, and the closed-loop jump",
                       description="Time one Controller.tick in the standing scheme and the jump's lift-off and "
                                   "aerial phases (hoap1, and Talos when example-robot-data is installed), the "
                                   "same task stack solved by pink and mink (the [bench] extra), cog_jacobian "
                                   "(Eq. 42) beside the pinocchio-call version, and the default jump's "
                                   "simulated seconds per wall second.")
    b.add_argument("--quick", action="store_true", help="a short run [default: off]")
    b.add_argument("--json", default=None, metavar="FILE",
                   help="also write the numbers to this JSON file [default: none]")
    b.set_defaults(func=cmd_bench)
    return p


def join_push_dir(argv):
    """`--push-dir -x` would read -x as an option: join it to `--push-dir=-x`."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a == "--push-dir" and i + 1 < len(argv) and argv[i + 1] in ("-x", "-y", "+x", "+y"):
            out.append(f"--push-dir={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out

