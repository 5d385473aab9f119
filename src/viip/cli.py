"""The ``viip`` command line.

Every bad input ends with one line on stderr naming the parameter, the value and what is
allowed, and exit code 2 — never a traceback. A run that starts but does not end well
(fell, diverged, interrupted) still writes its log and exits with 1.

Order of work in ``viip stand``: check the options, the display (``--viewer``) and that
``--out`` can be created, load the robot, set up the simulator, solve the initial posture —
and only then create the output folder and run. Bad input therefore never leaves a
half-created run folder behind.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from pathlib import Path

EXIT_BAD_INPUT = 2
EXIT_RUN_NOT_OK = 1
EXIT_INTERRUPTED = 130

#: the run log is held in memory (~0.8 kB per control tick, copied for metrics and plots)
MAX_TICKS = 600_000


from .errors import BadInput  # noqa: E402  (a ViipError: one line, exit code 2)


def _one_line(msg) -> str:
    return " ".join(str(msg).split())


class _Parser(argparse.ArgumentParser):
    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        # "--push -1e-3", "--height -inf" are values, not options: the value is then
        # refused by its type with a message naming it (argparse only knows -1 and -.5)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def error(self, message):  # one line, exit 2 (argparse prints usage + error otherwise)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {_one_line(message)} (see '{self.prog} --help')\n")


# ---------------------------------------------------------------------------------------
# argparse value types (argparse prefixes the message with "argument --NAME: ")
# ---------------------------------------------------------------------------------------


def _finite(unit, lo=None, lo_open=False, hi=None):
    """argparse type: a finite float with optional bounds."""
    u = f" {unit}" if unit else ""

    def allowed():
        parts = []
        if lo is not None:
            parts.append(f"{'>' if lo_open else '>='} {lo:g}{u}")
        if hi is not None:
            parts.append(f"<= {hi:g}{u}")
        return "a finite number" + (" " + " and ".join(parts) if parts else "")

    def parse(text):
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"got {text!r}; must be {allowed()}") from None
        if (not math.isfinite(x) or (lo is not None and (x <= lo if lo_open else x < lo))
                or (hi is not None and x > hi)):
            raise argparse.ArgumentTypeError(f"got {text}; must be {allowed()}")
        return x
    parse.__name__ = "number"
    return parse


def _nonneg_int(text):
    try:
        x = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {text!r}; must be an integer >= 0") from None
    if x < 0:
        raise argparse.ArgumentTypeError(f"got {text}; must be an integer >= 0")
    return x


def _frame_pair(text):
    """argparse type: 'LEFT,RIGHT' -> {'left': LEFT, 'right': RIGHT}."""
    parts = [s.strip() for s in text.split(",")]
    if len(parts) != 2 or not all(parts):
        raise argparse.ArgumentTypeError(f"got {text!r}; must be two frame names LEFT,RIGHT separated by a comma")
    return {"left": parts[0], "right": parts[1]}


# ---------------------------------------------------------------------------------------
# checks
# ---------------------------------------------------------------------------------------


def _default_out(motion):
    return Path("runs") / f"{motion}-{time.strftime('%Y%m%d-%H%M%S')}"


def _check_out(out: Path) -> None:
    """Can ``out`` be created / written into? Checks only; creates nothing."""
    if str(out) in ("", "."):
        raise BadInput(f"--out: got {str(out)!r}; must be a folder path")
    try:
        _check_out_path(out)
    except OSError as exc:  # e.g. a parent that may not be searched
        raise BadInput(f"--out: cannot use '{out}' ({exc.strerror or exc}); give a writable folder") from None


def _check_out_path(out: Path) -> None:
    if out.exists():
        if not out.is_dir():
            raise BadInput(f"--out: '{out}' exists and is not a folder; give a folder path")
        if not os.access(out, os.W_OK | os.X_OK):
            raise BadInput(f"--out: folder '{out}' is not writable; give a writable folder")
        return
    a = out.absolute()
    while not a.exists() and a.parent != a:
        a = a.parent
    if not a.is_dir():
        raise BadInput(f"--out: cannot create '{out}': '{a}' is a file, not a folder; give a writable folder")
    if not os.access(a, os.W_OK | os.X_OK):
        raise BadInput(f"--out: cannot create '{out}': folder '{a}' is not writable; give a writable folder")


def _make_out(out: Path) -> list[Path]:
    """Create ``out`` (and missing parents) and probe a write; returns the folders created
    (deepest first), for ``_remove_if_empty``. Raises BadInput naming --out."""
    created = []
    p = out.absolute()
    while not p.exists() and p.parent != p:
        created.append(p)
        p = p.parent
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        _remove_if_empty(created)
        raise BadInput(f"--out: cannot write into '{out}' ({exc.strerror or exc}); give a writable folder") from None
    return created


def _remove_if_empty(created):
    for d in created:  # deepest first
        try:
            d.rmdir()
        except OSError:
            return


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _check_viewer() -> None:
    """--viewer needs a display GLFW can open. Probed here because MuJoCo's viewer ends the
    whole process (a C-level error, no exception) when GLFW does not initialize."""
    if not _has_display():
        raise BadInput("--viewer: no display here (DISPLAY and WAYLAND_DISPLAY are unset); "
                       "run without --viewer and look at the saved plots")
    where = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY")
    try:
        import glfw
    except Exception as exc:
        raise BadInput(f"--viewer: the glfw package does not load ({_one_line(exc)[:160]}); "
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


def _robot_error(exc) -> BadInput:
    """Map a RobotModelError to the option it is about."""
    msg = _one_line(exc)
    m = re.match(r"(foot|sensor)_frames\['(\w+)'\]: (.*)", msg)
    if m:
        opt = "--feet" if m.group(1) == "foot" else "--sensors"
        what = "sole" if m.group(1) == "foot" else "ankle sensor"
        return BadInput(f"{opt}: {m.group(2)} {what} {m.group(3)}")
    for prefix in ("robot model: ", "robot: "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
            break
    return BadInput(f"--robot: {msg}")


def _mjcf_sensor_sites(path: Path):
    """Parse an MJCF with MuJoCo; return {side: site name} of its ankle force sensors
    (``l_ankle_force`` / ``r_ankle_force``) where present."""
    import mujoco
    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:  # ValueError with MuJoCo's multi-line XML error
        raise BadInput(f"--robot: '{path}' does not load as an MJCF model ({_one_line(exc)[:240]})") from None
    sites = {}
    for side in ("left", "right"):
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{side[0]}_ankle_force")
        if sid >= 0 and m.sensor_objtype[sid] == mujoco.mjtObj.mjOBJ_SITE:
            sites[side] = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, m.sensor_objid[sid])
    return sites


def _load_robot(args):
    """The robot of --robot / --feet / --sensors, or BadInput naming the option."""
    from .errors import RobotModelError
    from .model.robot import BUNDLED, load_robot
    name = args.robot
    feet, sensors = args.feet, args.sensors
    if name not in BUNDLED:
        p = Path(name)
        if p.suffix.lower() not in (".xml", ".urdf"):
            raise BadInput(f"--robot: got {name!r}; must be one of {', '.join(sorted(BUNDLED))} "
                           "or a path to an .xml (MJCF) or .urdf file")
        try:
            is_file = p.is_file()
        except OSError as exc:
            raise BadInput(f"--robot: cannot read '{p}' ({exc.strerror or exc})") from None
        if not is_file:
            raise BadInput(f"--robot: file '{p}' does not exist")
        if feet is None:
            raise BadInput(f"--feet: required for a robot loaded from a file ('{p}'); "
                           "give the sole frames as --feet LEFT,RIGHT")
        if p.suffix.lower() == ".xml":
            sites = _mjcf_sensor_sites(p)
            if sensors is None and set(sites) == {"left", "right"}:
                sensors = sites  # where the simulator measures the ankle wrench
    try:
        return load_robot(name, foot_frames=feet, sensor_frames=sensors)
    except RobotModelError as exc:
        raise _robot_error(exc) from None


def _check_sim(sim, robot, args):
    """What the harness does not check itself: the feet are MJCF sites, the controller's
    ankle sensor frames are where MuJoCo's F/T sensors sit, --dt is whole physics steps."""
    import mujoco
    from .model.robot import SIDES
    m = sim.model
    for side, sid in zip(SIDES, sim.sole_site):
        if sid < 0:
            raise BadInput(f"--feet: {side} sole frame '{robot.foot_frames[side]}' is not a <site> of "
                           f"'{robot.mjcf_path}'; the simulator needs the soles as sites")
    for side in SIDES:
        fs = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{side[0]}_ankle_force")
        if m.sensor_objtype[fs] != mujoco.mjtObj.mjOBJ_SITE:
            continue
        site = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, m.sensor_objid[fs])
        if robot.sensor_frames[side] != site:
            given = ",".join(robot.sensor_frames[s] for s in SIDES)
            raise BadInput(f"--sensors: got {given}; the simulator's ankle F/T sensors of '{robot.mjcf_path}' "
                           f"sit at sites {site!r} ({side}); the controller must use the same frames "
                           "(omit --sensors to use them)")
    ts = float(m.opt.timestep)
    ratio = args.dt / ts
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        src = "--physics-dt" if args.physics_dt is not None else "the model's timestep"
        raise BadInput(f"--dt: got {args.dt:g} s; must be a whole multiple of the physics timestep "
                       f"{ts:g} s ({src})")


def _check_times(args):
    """Options that depend on each other (not on the robot)."""
    if args.physics_dt is not None:
        ratio = args.dt / args.physics_dt
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise BadInput(f"--dt: got {args.dt:g} s; must be a whole multiple of --physics-dt {args.physics_dt:g} s")
    n_ticks = 1 if args.duration is None else round(args.duration / args.dt)
    if n_ticks < 1:
        raise BadInput(f"--duration: got {args.duration:g} s; must be at least one control period (--dt {args.dt:g} s)")
    if n_ticks > MAX_TICKS:
        raise BadInput(f"--duration: got {args.duration:g} s; at --dt {args.dt:g} s that is {n_ticks} control ticks, "
                       f"at most {MAX_TICKS} are allowed (the log is held in memory)")
    k = args.delay / args.dt
    if abs(k - round(k)) > 1e-6:
        raise BadInput(f"--delay: got {args.delay:g} s; must be a whole number of control periods (--dt {args.dt:g} s)")
    if args.push > 0 and args.duration is not None:
        from .sim.runner import Push
        pd = Push(args.push, args.push_time, args.push_dir).duration
        if args.push_time + pd > args.duration + 1e-12:
            raise BadInput(f"--push-time: got {args.push_time:g} s; the {pd * 1e3:g} ms push must end within "
                           f"--duration {args.duration:g} s, so --push-time must be <= {args.duration - pd:g} s")


def _height_error(robot, height, exc) -> BadInput:
    """--height unreachable: say which heights the posture solver does reach (bisection,
    a few dozen solves, only on this error path)."""
    import numpy as np

    from .errors import PostureError
    from .model.posture import standing_posture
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
        return BadInput(f"{base} ({_one_line(exc)})")

    def edge(reach, miss, tol=1e-3):  # reach is reachable, miss is not
        while abs(miss - reach) > tol:
            mid = 0.5 * (reach + miss)
            if ok(mid):
                reach = mid
            else:
                miss = mid
        return reach

    hi_miss = min(height, 2.0 * good) if height > good else 2.0 * good  # bounded bisection
    hi = edge(good, hi_miss) if not ok(hi_miss) else None
    lo = edge(good, height if height < good else 0.0)
    lo_s = f"{math.ceil(lo * 1e3) / 1e3:.3f}"
    if hi is None:
        return BadInput(f"{base}; reachable: from about {lo_s} m to at least {hi_miss:.3f} m")
    hi_s = f"{math.floor(hi * 1e3) / 1e3:.3f}"
    if lo <= height <= hi:
        return BadInput(f"--height: got {height:g} m; the posture solver found no standing posture there "
                        f"(it does from about {lo_s} to {hi_s} m)")
    return BadInput(f"{base}; reachable: about {lo_s} to {hi_s} m")


# ---------------------------------------------------------------------------------------
# commands
# ---------------------------------------------------------------------------------------


def _open_viewer(sim):
    try:
        import mujoco.viewer
        return mujoco.viewer.launch_passive(sim.model, sim.data)
    except Exception as exc:
        raise BadInput(f"--viewer: cannot open MuJoCo's viewer ({_one_line(exc)[:200]}); "
                       "run without --viewer") from None


def _git_commit():
    import subprocess
    try:
        here = Path(__file__).resolve().parent
        r = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=2)
        return r.stdout.strip() or None
    except Exception:
        return None


def _prepare(args, motion):
    """Checks shared by every motion: nothing is loaded, simulated or written before they pass.
    Returns (out folder, robot)."""
    if args.viewer:
        _check_viewer()
    out = Path(args.out) if args.out is not None else _default_out(motion)
    _check_out(out)
    _check_times(args)
    from .errors import SimError
    from .sim.harness import MujocoSim
    robot = _load_robot(args)
    try:
        sim = MujocoSim(robot, physics_dt=args.physics_dt)  # physics_dt is checked by argparse
    except (SimError, ValueError) as exc:
        raise BadInput(f"--robot: {_one_line(exc)}") from None
    _check_sim(sim, robot, args)
    return out, robot


def _check_posture(robot, height, option="--height"):
    import numpy as np

    from .errors import PostureError
    from .model.posture import standing_posture
    try:
        with np.errstate(all="ignore"):  # an absurd height overflows inside the solver
            standing_posture(robot, height)
    except PostureError as exc:
        with np.errstate(all="ignore"):
            err = _height_error(robot, height, exc)
        raise BadInput(str(err).replace("--height", option, 1)) from None
    except ValueError as exc:  # the model lacks what the posture solver needs (legs, ...)
        raise BadInput(f"--robot: no standing posture for '{robot.name}' ({_one_line(exc)})") from None


def _extra_config(robot, command):
    from . import __version__
    return {"viip_version": __version__, "git_commit": _git_commit(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "command": command,
            "feet": dict(robot.foot_frames), "sensors": dict(robot.sensor_frames)}


def _execute(out, label, keys, run_fn):
    """Create the folder last, run, print the summary; exit code 0 ok / 1 not ok."""
    created = _make_out(out)
    try:
        res = run_fn()
    except BaseException:
        _remove_if_empty(created)  # e.g. the viewer did not open: leave no empty folder behind
        raise
    m = res.metrics
    print(f"{label}: {res.status} ({res.reason})")
    for k in keys:
        if k in m:
            print(f"  {k} = {m[k]}")
    files = ["log.npz", "config.json", "metrics.json"] + sorted(p.name for p in out.glob("*.png")) + \
        sorted(p.name for p in out.glob("*.mp4"))
    print(f"  wrote {out}/{', '.join(files)}")
    return 0 if res.status == "ok" else EXIT_RUN_NOT_OK


def cmd_stand(args):
    out, robot = _prepare(args, "stand")
    _check_posture(robot, args.height)
    from .wbc.controller import Controller
    from .schemes.stand import StandScheme
    try:
        Controller(robot, StandScheme(height=args.height), dt=args.dt)
    except ValueError as exc:
        raise BadInput(f"--robot: cannot control '{robot.name}' ({_one_line(exc)})") from None
    from .sim.scenarios import run_stand
    extra = _extra_config(robot, "viip stand")
    return _execute(out, "stand", ("com_height_error_final_m", "com_xy_error_final_m", "zmp_margin_min_m",
                                   "max_com_horizontal_excursion_m", "recovered_time_after_push_s",
                                   "realtime_factor"),
                    lambda: run_stand(robot, out, height=args.height, duration=args.duration, dt=args.dt,
                                      physics_dt=args.physics_dt, push=args.push, push_time=args.push_time,
                                      push_dir=args.push_dir, base_vel_noise=args.base_vel_noise,
                                      delay=args.delay, seed=args.seed, progress=False if args.quiet else None,
                                      viewer_factory=_open_viewer if args.viewer else None, config_extra=extra))


def _check_video() -> None:
    """--video needs a headless OpenGL backend and imageio-ffmpeg (checked before any run)."""
    from .render import RenderError, ensure_backend
    try:
        ensure_backend()
    except RenderError as exc:
        raise BadInput(f"--video: {_one_line(exc)}") from None
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise BadInput("--video: needs the package imageio-ffmpeg (pip install imageio-ffmpeg)") from None


def cmd_jump(args):
    if not abs(args.ground_offset) <= 0.02:
        raise BadInput(f"--ground-offset: got {args.ground_offset} m; must be within -0.02 … 0.02 m")
    if args.stoop_depth >= args.liftoff_height:
        raise BadInput(f"--stoop-depth: got {args.stoop_depth} m; must be smaller than --liftoff-height "
                       f"({args.liftoff_height} m)")
    landing_depth = args.stoop_depth if args.landing_depth is None else args.landing_depth
    if args.video:
        _check_video()
    out, robot = _prepare(args, "jump")
    _check_posture(robot, args.liftoff_height, "--liftoff-height")
    from .errors import InfeasibleMotion
    from .feasibility import check_jump
    try:
        plan = check_jump(robot, args.liftoff_height, args.stoop_depth, args.jump_height, landing_depth,
                          args.landing_height, args.ground_offset)
    except InfeasibleMotion as exc:
        raise BadInput(f"{exc.param or '--jump-height'}: {_one_line(exc)}") from None
    from .sim.scenarios import run_jump
    extra = _extra_config(robot, "viip jump")
    extra["plan"] = plan

    def go():
        res = run_jump(robot, out, liftoff_height=args.liftoff_height, stoop_depth=args.stoop_depth,
                       jump_height=args.jump_height, landing_depth=landing_depth,
                       landing_height=args.landing_height, ground_offset=args.ground_offset,
                       duration=args.duration, dt=args.dt, physics_dt=args.physics_dt, push=args.push,
                       push_time=args.push_time, push_dir=args.push_dir, base_vel_noise=args.base_vel_noise,
                       delay=args.delay, seed=args.seed, progress=False if args.quiet else None,
                       viewer_factory=_open_viewer if args.viewer else None, config_extra=extra,
                       snapshots=True, video=args.video)
        return res

    return _execute(out, "jump", ("apex_error_m", "liftoff_velocity_mps", "landing_depth_error_m", "reflight",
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
    out = _step_out(args, increment)
    from .sim.pointmass import run_pointmass_step

    def go():
        try:
            return run_pointmass_step(out, increment=increment, increment_leg=args.increment_leg,
                                      stance=args.stance, height=args.height, duration=args.duration)
        except ValueError as exc:
            raise BadInput(_one_line(exc)) from None

    return _execute(out, "step (point mass)", STEP_SUMMARY, go)


def _step_out(args, increment):
    """The step's output folder, checked, after the MVIIP design is validated (both
    before any folder exists)."""
    out = Path(args.out) if args.out is not None else _default_out("step")
    _check_out(out)
    from .laws.mviip.step_design import StepDesign
    try:
        StepDesign(increment=increment, increment_leg=args.increment_leg)
    except ValueError as exc:
        raise BadInput(f"--increment: {_one_line(exc)}") from None
    return out


#: metrics printed after a step run (both models)
STEP_SUMMARY = ("kick_liftoff", "liftoff_time_s", "swing_clearance_m", "touchdown_time_s", "reflight",
                "support_foot_lifted", "final_com_height_m", "com_height_spread_last_0p5s_m", "settle_time_s")


def _cmd_step_hoap1(args, increment):
    """The whole-body MVIIP step of hoap1 in MuJoCo (viip.sim.scenarios.run_step)."""
    if not abs(args.step_length) <= 0.05:
        raise BadInput(f"--step-length: got {args.step_length} m; must be within -0.05 … 0.05 m")
    if args.viewer:
        _check_viewer()
    if args.video:
        _check_video()
    out = _step_out(args, increment)
    from .errors import PostureError
    from .model.posture import standing_posture
    from .model.robot import load_robot
    robot = load_robot("hoap1")
    try:
        standing_posture(robot, args.height, stance_width=args.stance)
    except (PostureError, ValueError) as exc:
        raise BadInput(f"--height: no standing posture of hoap1 at {args.height} m with the feet "
                       f"{args.stance} m apart ({_one_line(exc)}); try --height 0.20 --stance 0.10") from None
    from .sim.scenarios import run_step
    extra = _extra_config(robot, "viip step --model hoap1")
    return _execute(out, "step (hoap1)", STEP_SUMMARY + ("zmp_margin_min_m", "com_final_offset_m", "realtime_factor"),
                    lambda: run_step(robot, out, increment=increment, increment_leg=args.increment_leg,
                                     stance=args.stance, height=args.height, step_length=args.step_length,
                                     duration=args.duration, snapshots=True, video=args.video,
                                     viewer_factory=_open_viewer if args.viewer else None, config_extra=extra))


def _load_run(d):
    from .log import load_log
    try:
        exists = Path(d).exists()
    except OSError as exc:
        raise BadInput(f"run_dir: cannot read '{d}' ({exc.strerror or exc})") from None
    if not exists:
        raise BadInput(f"run_dir: got '{d}'; no such folder (give a folder written by 'viip stand')")
    try:
        return load_log(d)
    except (FileNotFoundError, ValueError, OSError) as exc:
        raise BadInput(f"run_dir: '{d}': {_one_line(exc)}") from None


def cmd_plot(args):
    from .analysis.plots import plot_loci
    log = _load_run(args.run_dir)
    d = Path(args.run_dir)
    motion = log.config.get("motion", "")
    jobs = [("loci.png", lambda p: plot_loci(log, p, title=f"viip {motion}"))]
    if motion == "jump":
        from .analysis.jump_plots import plot_jump_grf
        from .analysis.snapshots import render_snapshots
        jobs += [("grf.png", lambda p: plot_jump_grf(log, p)), ("snapshots.png", lambda p: render_snapshots(log, p))]
    for name, job in jobs:
        try:
            job(d / name)
        except (ValueError, KeyError) as exc:
            raise BadInput(f"run_dir: '{args.run_dir}': cannot draw {name} from this log ({_one_line(exc)})") from None
        except OSError as exc:
            raise BadInput(f"run_dir: cannot write {name} into '{args.run_dir}' ({exc.strerror or exc})") from None
        print(f"wrote {d / name}")
    return 0


def cmd_metrics(args):
    import json

    from .analysis.metrics import compute_metrics
    from .log import to_jsonable, write_metrics
    log = _load_run(args.run_dir)
    try:
        m = compute_metrics(log, log.config)
    except (ValueError, KeyError) as exc:
        raise BadInput(f"run_dir: '{args.run_dir}': cannot compute metrics of this log ({_one_line(exc)})") from None
    status = log.metrics.get("status", "ok")
    reason = log.metrics.get("reason", "")
    for k in ("wall_time_s", "realtime_factor"):
        if k in log.metrics:
            m[k] = log.metrics[k]
    try:
        write_metrics(args.run_dir, m, status=status, reason=reason)
    except ValueError as exc:  # e.g. an unknown status in the old metrics.json
        raise BadInput(f"run_dir: '{args.run_dir}': {_one_line(exc)}") from None
    except OSError as exc:
        raise BadInput(f"run_dir: cannot write metrics.json into '{args.run_dir}' ({exc.strerror or exc})") from None
    print(json.dumps(to_jsonable({**m, "status": status, "reason": reason}), indent=2, sort_keys=True))
    return 0


def cmd_bench(args):
    from .bench import main as bench_main
    return bench_main(args)


# ---------------------------------------------------------------------------------------
# parser
# ---------------------------------------------------------------------------------------


def _add_common(p):
    p.add_argument("--robot", default="hoap1", metavar="NAME|PATH",
                   help="a bundled robot (hoap1) or a path to a biped's .xml (MJCF) or .urdf file "
                        "[default: hoap1]")
    p.add_argument("--feet", type=_frame_pair, default=None, metavar="LEFT,RIGHT",
                   help="names of the left and right sole frames (MJCF sites at the sole centres); required "
                        "with a --robot path [default: the bundled robot's, hoap1: l_sole_site,r_sole_site]")
    p.add_argument("--sensors", type=_frame_pair, default=None, metavar="LEFT,RIGHT",
                   help="frames of the ankle force/torque sensors [default: the bundled robot's, hoap1: "
                        "l_ankle_ft,r_ankle_ft; for a path, the sites of the MJCF's l_/r_ankle_force sensors, "
                        "else the --feet frames]")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder, created if missing [default: runs/<motion>-<timestamp>/]")
    p.add_argument("--dt", type=_finite("s", 0, True, 0.01), default=0.001, metavar="S",
                   help="control period, s, a whole multiple of the physics timestep, <= 0.01 [default: 0.001]")
    p.add_argument("--physics-dt", type=_finite("s", 0, True, 0.001), default=None, metavar="S",
                   help="MuJoCo timestep, s, <= 0.001 [default: the model's, 0.0005 for hoap1]")
    p.add_argument("--push", type=_finite("N s", 0), default=0.0, metavar="NS",
                   help="impulse at the torso, N s; 0 = no push [default: 0]")
    p.add_argument("--push-time", type=_finite("s", 0), default=1.0, metavar="S",
                   help="when the push starts, s after the start; the push lasts 10 ms [default: 1]")
    p.add_argument("--push-dir", choices=["+y", "-y", "+x", "-x"], default="+y",
                   help="push direction in the world frame, +x = forward, +y = to the robot's left [default: +y]")
    p.add_argument("--base-vel-noise", type=_finite("m/s", 0), default=0.0, metavar="MPS",
                   help="standard deviation of the noise on the base linear velocity estimate, m/s [default: 0]")
    p.add_argument("--delay", type=_finite("s", 0, hi=0.1), default=0.0, metavar="S",
                   help="sensing delay, s, a whole number of control periods, <= 0.1 [default: 0]")
    p.add_argument("--seed", type=_nonneg_int, default=0, metavar="N",
                   help="random seed of the noise, integer >= 0 [default: 0]")
    p.add_argument("--viewer", action="store_true",
                   help="open MuJoCo's passive viewer during the run (needs a display) [default: off]")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr [default: off]")


def build_parser():
    p = _Parser(prog="viip", description="VIIP / MVIIP model control of humanoid robots (Sugihara & Nakamura).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    s = sub.add_parser("stand", help="stand at a COG height with the standing impedance; optional push",
                       description="Stand at a COG height with the standing impedance, optionally pushed. "
                                   "Writes log.npz, config.json, metrics.json and loci.png into --out. "
                                   "Exit code 0: ok, 1: the run fell, diverged or was interrupted, 2: bad input.")
    _add_common(s)
    s.add_argument("--height", type=_finite("m", 0, True), default=0.22, metavar="M",
                   help="COG height above the floor, m; an unreachable one is refused with the reachable "
                        "range [default: 0.22]")
    s.add_argument("--duration", type=_finite("s", 0, True), default=3.0, metavar="S",
                   help="simulated time, s [default: 3]")
    s.set_defaults(func=cmd_stand)
    j = sub.add_parser("jump", help="the paper's Section 4 jump: stoop, lift off, fly, land, stand",
                       description="The paper's Section 4 jump under VIIP model control: stand at rest at the "
                                   "lift-off height, stoop, lift off (Eq. 10-11), fly, land (Eq. 12), stand (III). "
                                   "All heights are of the COG above the floor. Writes log.npz, config.json, "
                                   "metrics.json, loci.png, grf.png, snapshots.png (and jump.mp4 with --video) "
                                   "into --out. Exit code 0: ok, 1: the run fell, diverged or was interrupted, "
                                   "2: bad input or a jump the robot's limits do not allow.")
    _add_common(j)
    j.add_argument("--liftoff-height", type=_finite("m", 0, True), default=0.22, metavar="M",
                   help="z_lo: detachment height, the robot starts at rest there, m [default: 0.22]")
    j.add_argument("--stoop-depth", type=_finite("m", 0, True), default=0.05, metavar="M",
                   help="z_d: stoop below z_lo, m [default: 0.05]")
    j.add_argument("--jump-height", type=_finite("m", 0), default=0.05, metavar="M",
                   help="z_H: planned apex above z_lo, m [default: 0.05]")
    j.add_argument("--landing-depth", type=_finite("m", 0, True), default=None, metavar="M",
                   help="depth of the touchdown spring (Eq. 12) below the touchdown height, m [default: z_d]")
    j.add_argument("--landing-height", type=_finite("m", 0, True), default=0.22, metavar="M",
                   help="standing height after landing, m [default: 0.22]")
    j.add_argument("--ground-offset", type=_finite("m"), default=0.0, metavar="M",
                   help="the floor moves by M at the apex, unknown to the controller, |M| <= 0.02 m [default: 0]")
    j.add_argument("--duration", type=_finite("s", 0, True), default=None, metavar="S",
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
                                    "--out. Exit code 0: ok, 1: the run fell or diverged, 2: bad input.")
    st.add_argument("--model", choices=["pointmass", "hoap1"], default="hoap1",
                    help="pointmass: the paper's concentrated mass on two weightless telescopic legs; hoap1: the "
                         "whole robot in MuJoCo [default: hoap1]")
    st.add_argument("--increment", type=_finite("m", 0, True), default=None, metavar="M",
                    help="increment of the virtual neutral length, m [default: 0.02 for pointmass, 0.012 for "
                         "hoap1 (docs/step.md)]")
    st.add_argument("--increment-leg", choices=["K", "S"], default="K",
                    help="K: the kicking leg's neutral length (Eq. 25); S: the paper's literal text, the "
                         "supporting leg's (docs/step.md) [default: K]")
    st.add_argument("--stance", type=_finite("m", 0, True), default=0.10, metavar="M",
                    help="lateral distance between the feet, m [default: 0.10]")
    st.add_argument("--height", type=_finite("m", 0, True), default=0.20, metavar="M",
                    help="initial COG height, m [default: 0.20]")
    st.add_argument("--step-length", type=_finite("m"), default=0.0, metavar="M",
                    help="move the landing point forward by M, m (hoap1 only) [default: 0]")
    st.add_argument("--duration", type=_finite("s", 0, True), default=2.0, metavar="S",
                    help="simulated time, s [default: 2]")
    st.add_argument("--out", default=None, metavar="DIR",
                    help="output folder, created if missing [default: runs/step-<timestamp>/]")
    st.add_argument("--video", action="store_true", help="write step.mp4 (hoap1 only) [default: off]")
    st.add_argument("--viewer", action="store_true", help="MuJoCo's passive viewer (hoap1 only) [default: off]")
    st.set_defaults(func=cmd_step)
    for name, fn, hlp in (("plot", cmd_plot, "redo the pictures of a saved run"),
                          ("metrics", cmd_metrics, "recompute metrics.json of a saved run")):
        q = sub.add_parser(name, help=hlp, description=hlp[0].upper() + hlp[1:] + ".")
        q.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by 'viip stand' (holds log.npz)")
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


def _join_push_dir(argv):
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


def main(argv=None) -> int:
    parser = build_parser()
    argv = _join_push_dir(list(sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, one line already printed)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_BAD_INPUT)
    try:
        return int(args.func(args) or 0)
    except BadInput as exc:
        print(f"viip {args.command}: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `viip jump | head`: the reader left; nothing more to say
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except KeyboardInterrupt:  # outside a run (a run catches it itself and writes its log)
        print(f"viip {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
