"""The checks of a run's options before anything is loaded, simulated or written: the
output folder, the display, the robot, the simulator, the times, the posture, the video.
Each failure is a BadInput naming the option."""

from __future__ import annotations

import math
import os
import re
import time
from pathlib import Path

from ..errors import BadInput
from ..folders import FolderError, check_run_folder, claim, free_name, normalise
from ..sim.physics import PHYSICS
from .exits import one_line


#: the run log is held in memory (~0.8 kB per control tick, copied for metrics and plots)
MAX_TICKS = 600_000


def default_out(motion):
    """runs/<motion>-<timestamp>; a taken name gets the next free suffix when it is claimed."""
    return Path("runs") / f"{motion}-{time.strftime('%Y%m%d-%H%M%S')}"


def check_out(out, overwrite: bool = False, default: bool = False) -> Path:
    """--out normalised (absolute, ``..`` and symlinks resolved) and checked: a new or empty
    folder, or with ``overwrite`` an earlier viip run (viip.folders); a ``default`` name
    takes the next free suffix. Creates nothing."""
    if str(out) in ("", "."):
        raise BadInput(f"--out: got {str(out)!r}; must be a folder path")
    try:
        p = free_name(normalise(out)) if default else normalise(out)
        check_run_folder(p, overwrite)
    except FolderError as exc:
        raise BadInput(f"--out: {exc}") from None
    except OSError as exc:  # e.g. a parent that may not be searched
        raise BadInput(f"--out: cannot use '{out}' ({exc.strerror or exc}); give a writable folder") from None
    return p


def make_out(out: Path, overwrite: bool = False, unique: bool = False) -> tuple[Path, list[Path]]:
    """Claim the run folder (create it, or empty an earlier run with ``overwrite``, and write
    its marker); returns (folder, folders created) for ``abandon``. BadInput names --out."""
    try:
        return claim(out, overwrite=overwrite, unique=unique)
    except FolderError as exc:
        raise BadInput(f"--out: {exc}") from None
    except OSError as exc:
        raise BadInput(f"--out: cannot write into '{out}' ({exc.strerror or exc}); give a writable folder") from None


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_viewer() -> None:
    """--viewer needs a display GLFW can open. Probed here because MuJoCo's viewer ends the
    whole process (a C-level error, no exception) when GLFW does not initialize."""
    if not _has_display():
        raise BadInput("--viewer: no display here (DISPLAY and WAYLAND_DISPLAY are unset); "
                       "run without --viewer and look at the saved plots")
    where = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY")
    try:
        import glfw
    except Exception as exc:
        raise BadInput(f"--viewer: the glfw package does not load ({one_line(exc)[:160]}); "
                       "run without --viewer") from None
    saved = getattr(glfw, "ERROR_REPORTING", None)
    glfw.ERROR_REPORTING = "ignore"
    try:
        ok = glfw.init()
    except Exception:
        ok = False
    finally:
        glfw.ERROR_REPORTING = saved
    if not ok:
        raise BadInput(f"--viewer: cannot open the display {where!r} (GLFW does not initialize); "
                       "run without --viewer and look at the saved plots")
    glfw.terminate()


def open_viewer(sim):
    try:
        import mujoco.viewer
        return mujoco.viewer.launch_passive(sim.model, sim.data)
    except Exception as exc:
        raise BadInput(f"--viewer: cannot open MuJoCo's viewer ({one_line(exc)[:200]}); "
                       "run without --viewer") from None


#: the parameter a robot-loading error names -> the option it came from
_ROBOT_OPTIONS = (("feet", "--feet"), ("sole_size", "--sole-size"), ("seed posture", "--seed-posture"),
                  ("srdf", "--srdf"), ("timestep", "--physics-dt"), ("path", "--robot"), ("robot", "--robot"))


def _robot_error(exc) -> BadInput:
    """Map a RobotModelError (or SceneError) to the option it is about."""
    msg = one_line(exc)
    for prefix, opt in _ROBOT_OPTIONS:
        if msg.startswith(prefix):
            rest = msg[len(prefix):]
            m = re.match(r"\['(\w+)'\]:\s*(.*)", rest)
            if m:
                return BadInput(f"{opt}: {m.group(1)}: {m.group(2)}")
            return BadInput(f"{opt}: {rest.lstrip(':').strip()}")
    return BadInput(f"--robot: {msg}")


def load_robot_option(args):
    """The robot of --robot / --feet / --sole-size / --seed-posture / --srdf, with its profile
    (``robot.profile``), or BadInput naming the option."""
    from ..errors import RobotModelError
    from ..model.profile import load_with_profile
    from ..model.robot import BUNDLED
    name = args.robot
    if name not in BUNDLED:
        p = Path(name)
        if p.suffix.lower() not in (".xml", ".urdf", ".toml"):
            raise BadInput(f"--robot: got {name!r}; must be one of {', '.join(sorted(BUNDLED))}, a path to an .xml "
                           "(MJCF) or .urdf file, or a robot profile .toml (viip robot init)")
        try:
            is_file = p.is_file()
        except OSError as exc:
            raise BadInput(f"--robot: cannot read '{p}' ({exc.strerror or exc})") from None
        if not is_file:
            raise BadInput(f"--robot: file '{p}' does not exist")
    timestep = 0.0005 if args.physics_dt is None else args.physics_dt
    try:
        return load_with_profile(name, feet=args.feet, sole_size=args.sole_size, seed=args.seed_posture,
                                 srdf=args.srdf, timestep=timestep)
    except RobotModelError as exc:
        raise _robot_error(exc) from None


def check_sim(sim, robot, args):
    """--dt must be whole physics steps of the simulated scene."""
    ts = float(sim.model.opt.timestep)
    ratio = args.dt / ts
    if not _whole(ratio):
        src = ("--physics-dt" if args.physics_dt is not None else f"--physics {args.physics}"
               if PHYSICS[args.physics].timestep is not None else "the scene's timestep")
        raise BadInput(f"--dt: got {args.dt:g} s; must be a whole multiple of the physics timestep "
                       f"{ts:g} s ({src})")


def check_times(args):
    """Options that depend on each other (not on the robot)."""
    ts, src = ((args.physics_dt, "--physics-dt") if args.physics_dt is not None else
               (PHYSICS[args.physics].timestep, f"the timestep of --physics {args.physics}"))
    if ts is not None and not _whole(args.dt / ts):
        raise BadInput(f"--dt: got {args.dt:g} s; must be a whole multiple of {src} {ts:g} s")
    ticks = 1.0 if args.duration is None else args.duration / args.dt  # float: 1e308 / 1e-3 is inf
    if not ticks >= 0.5:
        raise BadInput(f"--duration: got {args.duration:g} s; must be at least one control period (--dt {args.dt:g} s)")
    if not ticks <= MAX_TICKS + 0.5:
        raise BadInput(f"--duration: got {args.duration:g} s; at --dt {args.dt:g} s that is {ticks:.3g} control ticks, "
                       f"at most {MAX_TICKS} are allowed (the log is held in memory)")
    k = args.delay / args.dt
    if abs(k - round(k)) > 1e-6:
        raise BadInput(f"--delay: got {args.delay:g} s; must be a whole number of control periods (--dt {args.dt:g} s)")
    if args.push > 0 and args.duration is not None:
        from ..sim.runner import Push
        pd = Push(args.push, args.push_time, args.push_dir).duration
        if args.push_time + pd > args.duration + 1e-12:
            raise BadInput(f"--push-time: got {args.push_time:g} s; the {pd * 1e3:g} ms push must end within "
                           f"--duration {args.duration:g} s, so --push-time must be <= {args.duration - pd:g} s")


def _whole(ratio: float) -> bool:
    """A ratio of periods that is a whole number >= 1 (False for inf: a timestep of 1e-320 s)."""
    return math.isfinite(ratio) and ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) <= 1e-6


def _no_posture_at_all(robot, seed) -> str:
    """Why no height at all is reachable, where the model says it: a leg with fewer than
    the 6 joints that hold a sole flat under an upright pelvis, or a seed posture outside
    the joint limits (e.g. an SRDF whose half_sitting the URDF's limits do not allow)."""
    legs = {s: [robot.joint_names[j] for j in robot.leg_joints[s]] for s in ("left", "right")}
    short = [f"the {s} leg has {len(j)} joints ({', '.join(j)})" for s, j in legs.items() if len(j) < 6]
    if short:
        return "; ".join(short) + "; a sole kept flat under an upright pelvis needs 6 (viip's feet are flat soles)"
    v, lo, hi = seed[7:], robot.lower, robot.upper
    out = [f"{robot.joint_names[k]} {v[k]:.3f} rad outside [{lo[k]:.3f}, {hi[k]:.3f}]" for k in range(len(v))
           if v[k] < lo[k] - 1e-6 or v[k] > hi[k] + 1e-6]
    if out:
        return (f"its seed posture {robot.seed_name!r} is outside the joint limits: {', '.join(out[:4])}"
                + (f" and {len(out) - 4} more" if len(out) > 4 else "") + "; give --seed-posture or fix the limits")
    return ""


def _height_error(robot, height, exc) -> BadInput:
    """--height unreachable: say which heights the posture solver does reach (bisection,
    a few dozen solves, only on this error path)."""
    import numpy as np

    from ..errors import PostureError
    from ..model.posture import standing_posture
    seed = robot.default_seed()

    def ok(h):
        try:
            standing_posture(robot, h, seed=seed)
            return True
        except PostureError:
            return False

    # a reachable height: fractions of the seed posture's COG height above its soles
    soles = np.mean([robot.foot_pose(seed, s).translation[2] for s in ("left", "right")])
    h0 = float(robot.com(seed)[2] - soles)
    good = None
    if h0 > 0:
        for f in (0.95, 0.9, 0.8, 0.7, 0.6, 0.5, 1.0):
            if ok(f * h0):
                good = f * h0
                break
    base = f"--height: got {height:g} m; {robot.name!r} cannot stand with its COG there within the joint limits"
    if good is None:
        why = _no_posture_at_all(robot, seed)
        return BadInput(f"{base} ({one_line(exc)})" + (f"; {why}" if why else ""))

    def edge(reach, miss, tol=1e-3):  # reach is reachable, miss is not
        while abs(miss - reach) > tol:
            mid = 0.5 * (reach + miss)
            if ok(mid):
                reach = mid
            else:
                miss = mid
        return reach

    hi_miss = 2.0 * good  # the same brackets whatever height was asked: the same range is said
    hi = edge(good, hi_miss) if not ok(hi_miss) else None
    lo = edge(good, 0.0)
    lo_s = f"{math.ceil(lo * 1e3) / 1e3:.3f}"
    if hi is None:
        return BadInput(f"{base}; reachable: from about {lo_s} m to at least {hi_miss:.3f} m")
    hi_s = f"{math.floor(hi * 1e3) / 1e3:.3f}"
    if lo <= height <= hi:
        return BadInput(f"--height: got {height:g} m; the posture solver found no standing posture there "
                        f"(it does from about {lo_s} to {hi_s} m)")
    return BadInput(f"{base}; reachable: about {lo_s} to {hi_s} m")


def check_posture(robot, height, option="--height"):
    import numpy as np

    from ..errors import PostureError
    from ..model.posture import standing_posture
    try:
        with np.errstate(all="ignore"):  # an absurd height overflows inside the solver
            standing_posture(robot, height)
    except PostureError as exc:
        with np.errstate(all="ignore"):
            err = _height_error(robot, height, exc)
        raise BadInput(str(err).replace("--height", option, 1)) from None
    except ValueError as exc:  # the model lacks what the posture solver needs (legs, ...)
        raise BadInput(f"--robot: no standing posture for '{robot.name}' ({one_line(exc)})") from None


def check_video() -> None:
    """--video needs a headless OpenGL backend and imageio-ffmpeg (checked before any run)."""
    from ..render import RenderError, ensure_backend
    try:
        ensure_backend()
    except RenderError as exc:
        raise BadInput(f"--video: {one_line(exc)}") from None
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise BadInput("--video: needs the package imageio-ffmpeg (pip install imageio-ffmpeg)") from None


def prepare(args, motion):
    """Checks shared by every motion: nothing is loaded, simulated or written before they pass.
    Returns (out folder, robot)."""
    if args.viewer:
        check_viewer()
    out = check_out(args.out if args.out is not None else default_out(motion), args.overwrite, args.out is None)
    check_times(args)
    from ..errors import SimError
    from ..sim.harness import MujocoSim
    robot = load_robot_option(args)
    try:
        sim = MujocoSim(robot, physics_dt=args.physics_dt, physics=args.physics)  # both checked by argparse
    except (SimError, ValueError) as exc:
        raise BadInput(f"--robot: {one_line(exc)}") from None
    check_sim(sim, robot, args)
    return out, robot



def check_out_file(path: Path, option: str) -> None:
    """A new file may be written at ``path``: its folder exists and is writable, the file
    does not exist yet (nothing is overwritten) and is not reached through a symlink."""
    if path.is_symlink() or path.exists():
        raise BadInput(f"{option}: '{path}' exists; give a new file name (viip never overwrites a file)")
    folder = path.absolute().parent
    if not folder.is_dir():
        raise BadInput(f"{option}: the folder of '{path}' does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BadInput(f"{option}: the folder of '{path}' is not writable")


def check_truth_options(args) -> None:
    """--base-vel-noise and --delay perturb the simulator's truth: given with --estimator ideal
    only (``args.estimator`` None is the default, ekf)."""
    estimator = getattr(args, "estimator", None)
    if estimator == "ideal":
        return
    for opt, key in (("--base-vel-noise", "base_vel_noise"), ("--delay", "delay")):
        val = getattr(args, key, 0.0)
        if val:
            raise BadInput(f"{opt}: got {val:g}; it perturbs the simulator's truth, which --estimator ideal gives; "
                           f"with --estimator ekf{' (the default)' if estimator is None else ''} the sensor model "
                           "sets the errors")


def check_pointmass_options(args):
    """The options of ``viip step --model pointmass`` that only the whole robot has: refused,
    each in one line naming it (the point-mass model is the paper's design, planar, with no
    sensors and no MuJoCo)."""
    if args.no_trials:
        raise BadInput("--no-trials: the point-mass model's step is the paper's design, run as given; trials are "
                       "for --model robot")
    if args.step_length != 0.0:
        raise BadInput(f"--step-length: got {args.step_length} m; moving the landing point forward is for "
                       "--model robot only (the point-mass model is planar, in the frontal plane)")
    if args.video or args.viewer:
        raise BadInput(f"--{'video' if args.video else 'viewer'}: the point-mass model is drawn in "
                       "snapshots.png, not rendered; these options are for --model robot")
    if args.estimator not in (None, "ideal") or args.sensor_model is not None:
        raise BadInput(f"--estimator: got {args.estimator!r}; the point-mass model has no sensors to estimate "
                       "from (--model robot)")
    if args.fault_policy != "raise":
        raise BadInput(f"--fault-policy: got {args.fault_policy}; the point-mass model has no measurements to "
                       "refuse; the option is for --model robot")
    if args.physics != "model" or args.physics_dt is not None:
        opt, got = ("--physics-dt", f"{args.physics_dt:g} s") if args.physics_dt is not None else \
            ("--physics", args.physics)
        raise BadInput(f"{opt}: got {got}; the point-mass model is integrated on its own, not in MuJoCo; the option "
                       "is for --model robot")
