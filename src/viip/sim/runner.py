"""Runs: the closed loop (controller + MuJoCo harness + log) and the one place a run
folder is written.

``run(...)`` drives a controller on the MuJoCo harness tick by tick, with fall,
divergence, fault and signal handling; ``save_run(...)`` writes ``log.npz``,
``config.json`` and ``metrics.json`` (and the pictures) into the output folder -- for every
kind of run, the point-mass model's included -- also when the run ended early, and says
why in ``metrics.json`` (status, reason; for an interrupted run the stage: loop, save,
plots). On the compiled harness a period's apply, log row, checks and physics are one call
(``Harness.period``), and the periods that need none of this module's Python (no push,
event, viewer, nor the estimator's log) run one after another inside the harness
(``Harness.periods``, the plan's own log values written there too); this module's loop
is their reference (``COMPILED_LOOP = False``), equal to the bit
(tests/test_compiled_loop.py).

Ctrl-C, SIGTERM and SIGHUP (``viip.interrupts``) stop the loop or the pictures; while log,
config and metrics are written they are held, so an interruption at any moment leaves a
consistent folder. A file that cannot be written does not lose the others: metrics.json
says which (status ``failed``).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from .. import interrupts
from ..analysis.verdict import verdict
from ..errors import MeasurementError, ParameterError, SimError
from ..files import atomic_write, ensure_dir
from ..folders import mark
from ..log import CONFIG_FILE, LOG_FILE, RunLog, schema_fields, write_json, write_metrics
from ..wbc.controller import Controller
from .harness import MujocoSim
from .sensing import NoisyTruth

PUSH_DIRECTIONS = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0)}


def push_vector(direction) -> tuple[float, float, float]:
    """The unit vector of a push direction: "+x", "-x", "+y", "-y", or an angle in degrees
    (a number or its text; world frame, counter-clockwise from +x: 90 is +y, the robot's left)."""
    if isinstance(direction, str) and direction in PUSH_DIRECTIONS:
        return PUSH_DIRECTIONS[direction]
    try:
        deg = float(direction)
    except (TypeError, ValueError):
        deg = math.nan
    if isinstance(direction, bool) or not math.isfinite(deg):
        raise ParameterError(f"push direction: got {direction!r}; must be one of {', '.join(PUSH_DIRECTIONS)} "
                             "or an angle in degrees (counter-clockwise from +x)")
    a = math.radians(deg)
    return (math.cos(a), math.sin(a), 0.0)

#: torso tilt beyond which a run counts as a fall (rad)
FALL_TILT = math.radians(45.0)

#: run the loop's periods in the compiled harness where they need no Python of the runner's
#: (Harness.periods); False: each period from this module's loop, its reference
COMPILED_LOOP = True


@dataclass
class Push:
    """An impulse (N s) at the torso: a constant force over ``duration`` starting at ``time``,
    along ``direction`` (:func:`push_vector`: "+x", "-x", "+y", "-y" or degrees)."""

    impulse: float
    time: float
    direction: str = "+y"
    duration: float = 0.01

    def __post_init__(self):
        if not (math.isfinite(self.impulse) and self.impulse >= 0):
            raise ParameterError(f"push: got {self.impulse} N s; must be finite and >= 0")
        if not (math.isfinite(self.time) and self.time >= 0):
            raise ParameterError(f"push time: got {self.time} s; must be finite and >= 0")
        self._unit = np.asarray(push_vector(self.direction))
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ParameterError(f"push duration: got {self.duration} s; must be finite and > 0")

    def force(self, t: float) -> np.ndarray:
        if self.impulse > 0 and self.time <= t < self.time + self.duration - 1e-12:
            return self._unit * (self.impulse / self.duration)
        return np.zeros(3)


@dataclass
class RunResult:
    """How a run ended: ``status`` (viip.log.STATUSES) and ``reason``; for an interrupted
    run the signal and the stage it stopped in; ``files``: what the run folder holds."""

    status: str
    reason: str
    out_dir: Path
    metrics: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    sim_time_s: float = 0.0
    signal: int | None = None
    stage: str | None = None
    files: list = field(default_factory=list)
    #: the run's ``Log`` when it ran without a folder (``out_dir=None``), else None
    log: object = None


class Progress:
    """One self-overwriting progress line on stderr (only when stderr is a terminal or forced)."""

    def __init__(self, total_s: float, label: str, enabled: bool | None = None):
        self.total = total_s
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.next_t = 0.0
        self.t0 = time.perf_counter()

    def update(self, t: float, extra: str = ""):
        if not self.enabled or t < self.next_t:
            return
        self.next_t = t + 0.25
        wall = time.perf_counter() - self.t0
        rate = t / wall if wall > 0 else 0.0
        sys.stderr.write(f"\r{self.label}: t = {t:5.2f} / {self.total:.2f} s  ({rate:4.1f}x real time) {extra}   ")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


def _all_finite(x: np.ndarray) -> bool:
    """No NaN and no inf in ``x`` (one sum; a sum of finite entries overflows only past 1e308,
    far outside any joint command or simulator state). Summed as Python floats: on these
    short vectors that is twice as fast as a numpy reduction, and it runs four times a tick."""
    return math.isfinite(sum(x.tolist()))


def _log_controller(B: dict, i: int, t: float, ctrl: Controller):
    """Write the tick's time and the controller's side of log row ``i`` (``B`` = ``RunLog.buf``;
    the simulator's truth is written by ``MujocoSim.truth``)."""
    plan = ctrl.plan
    B["t"][i] = t
    B["phase"][i] = plan.phase
    B["zmp"][i] = ctrl.state.zmp
    zmp_ref = plan.zmp_ref
    B["zmp_ref"][i] = zmp_ref if math.isfinite(zmp_ref[0]) else np.nan
    B["com_ref"][i] = plan.com_ref
    B["fz_ref"][i] = plan.fz_ref
    B["residual"][i] = ctrl.residual_array
    B["fault"][i] = ctrl.fault is not None
    _log_scheme(B, i, ctrl)


def _log_scheme(B: dict, i: int, ctrl: Controller):
    """The scheme's own per-tick values and the estimator's, into log row ``i``."""
    for name, value in ctrl.plan.log.items():
        B[name][i] = value
    if ctrl.estimator is not None:
        ctrl.estimator.log(B, i)


def _bind_twin(twin, log: RunLog, ctrl: Controller) -> int:
    """Tell the compiled harness the controller's command and log buffers and the log's
    arrays; returns the rows they hold."""
    twin.bind_command(ctrl.command)
    return twin.bind_log(log.buf, {"zmp": ctrl.state.zmp, "zmp_ref": ctrl.plan.zmp_ref,
                                   "com_ref": ctrl.plan.com_ref}, FALL_TILT)


def _compiled_stop(code: int, twin, sim: MujocoSim, B: dict, i: int, t: float) -> tuple[str, str]:
    """Why ``twin.record_step`` ended the run (its codes), as the Python loop words it."""
    if code == 1:
        return "diverged", f"non-finite simulator state at t = {t:.4f} s"
    if code == 2:
        return "fell", f"torso tilt {math.degrees(float(B['torso_tilt'][i])):.0f} deg > 45 deg at t = {t:.3f} s"
    return "fell", f"{sim.bad_contact_name(twin.bad)} touched the floor at t = {t:.3f} s"


#: the longest start-up calibration a run waits for before it fails (s)
MAX_CALIBRATION = 5.0


def _calibrate(ctrl: Controller, sim: MujocoSim, read, dt: float) -> float:
    """Tick the controller on ``read()``, holding the robot still, while its estimator
    calibrates (the ticks are not logged: the run's t = 0 is where the scheme starts).
    Returns the time it took."""
    t0 = sim.time
    while ctrl.calibrating:
        if sim.time - t0 > MAX_CALIBRATION:
            raise SimError(f"the estimator did not finish its calibration in {MAX_CALIBRATION:g} s")
        sim.apply(ctrl.tick(read()))
        sim.step(dt)
    return sim.time - t0


def _reader(sensing, sim: MujocoSim):
    """The loop's call for the controller's measurement, no argument: ``sensing.sense(sim)``
    where it has one, else ``sensing(sim.measure())``; the truth unchanged (``NoisyTruth.ideal``)
    is ``sim.measure_call()`` (the compiled harness's own, with no Python frame around it)."""
    if isinstance(sensing, NoisyTruth) and sensing.ideal:
        return sim.measure_call()
    sense = getattr(sensing, "sense", None)
    if sense is not None:
        return partial(sense, sim)
    return lambda: sensing(sim.measure())


def run(ctrl: Controller, sim: MujocoSim, duration: float, out_dir, config: dict, *,
        pushes=(), sensing: NoisyTruth | None = None, events=None, metrics_fn=None,
        progress: bool | None = None, plots_fn=None, viewer=None) -> RunResult:
    """Run ``ctrl`` on ``sim`` for ``duration`` s; log every control tick.

    ``sensing`` turns the simulator into what the controller is given: its ``sense(sim)``
    where it has one (``NoisyTruth``, ``viip.sim.sensors.RobotSensors``), else
    ``sensing(sim.measure())``; None: the truth (``NoisyTruth(dt)``).
    ``events(sim, ctrl, t)`` is called each tick before sensing (floor moves, etc.);
    ``metrics_fn(log, config) -> dict`` and ``plots_fn(log, out_dir)`` run at the end.
    ``out_dir=None``: a run that writes nothing (a design trial): the result holds the
    metrics (with ``status`` and ``reason``) and the ``Log``, no pictures.
    """
    out_dir = None if out_dir is None else Path(out_dir)
    robot = ctrl.robot
    dt = ctrl.dt
    names = ctrl.stack.block_names
    fields = schema_fields(nq=robot.nq, nu=robot.n_joints, n_residual=len(names), estimate=ctrl.estimator is not None)
    fields.update({name: (tuple(shape), np.float64) for name, shape in ctrl.scheme.log_fields.items()})
    fields["fault"] = ((), np.bool_)
    log = RunLog(fields, capacity_hint=int(round(duration / dt)) + 2)
    with interrupts.catching(), interrupts.held():  # the folder is written whatever comes
        interrupts.stage("loop")
        t_wall0 = time.perf_counter()
        # the truth's base heading and place where the estimator starts (its heading 0 and x = y = 0)
        R0 = sim.data.xmat[sim.base_body]
        start_heading = math.atan2(float(R0[3]), float(R0[0]))
        start_pos = [float(x) for x in sim.data.xpos[sim.base_body][:2]]
        status, reason, t_cal = _loop(ctrl, sim, duration, log, pushes, sensing, events, progress, viewer, config)
        interrupts.stage("save")
        wall = time.perf_counter() - t_wall0
        if ctrl.fault is not None:  # fault_policy "hold"
            held = f"the controller held its last good posture from t = {ctrl.fault_time:.3f} s: {ctrl.fault}"
            status, reason = ("faulted", held) if status == "ok" else (status, f"{reason}; {held}")
        extra = {
            "phase_names": np.array(ctrl.scheme.phase_names),
            "sole_half_extents": robot.sole_half_extents,
            "tau_limit": sim.tau_limit,
            "velocity_limit": np.asarray(robot.velocity_limit, dtype=float),
            "joint_names": np.array(robot.joint_names),
            "residual_names": np.array(names),
            "mass": robot.mass,
            "g": robot.gravity,
        }
        config = dict(config)
        config.setdefault("sim_time_s", sim.time)
        if ctrl.estimator is not None:
            config["calibration_s"] = t_cal  # held still before t = 0 while the estimator calibrated
            config["truth_start_heading"] = start_heading  # viip.analysis.estimate: truth_in_estimate_frame,
            config["truth_start_pos"] = start_pos          # controller_xy_in_truth
            metrics_fn, plots_fn = _with_estimate(metrics_fn, plots_fn)
        config.update(ctrl.scheme.results())
        if out_dir is None:
            return _unsaved(log, extra, config, status, reason, wall, dt, metrics_fn)
        files = {}
        if robot.scene is not None:  # the scene simulated, and the profile the run used
            files["scene.xml"] = robot.scene.to_xml()
        if robot.profile is not None:
            from ..model.profile import to_toml
            files["profile.toml"] = to_toml(robot.profile)
            config.setdefault("profile", robot.profile.as_dict())
        return save_run(out_dir, log, extra, config, status, reason, wall, dt, metrics_fn=metrics_fn,
                        plots_fn=plots_fn, files=files)


def _with_estimate(metrics_fn, plots_fn):
    """The motion's metrics and pictures, and the estimate's against the truth."""
    from ..analysis.estimate import estimate_metrics

    def metrics(log, config):
        out = metrics_fn(log, config) if metrics_fn is not None else {}
        out["estimate"] = estimate_metrics(log)
        return out

    def plots(log, out_dir):
        if plots_fn is not None:
            plots_fn(log, out_dir)
            from ..analysis.estimate_plots import plot_estimate_log
            plot_estimate_log(log, Path(out_dir) / "estimate.png")

    return metrics, plots


def _loop(ctrl, sim, duration, log, pushes, sensing, events, progress, viewer, config):
    """The closed loop, stoppable by a signal; returns (status, reason, the calibration's
    duration). The run's clock t is 0 where the scheme starts (after the calibration)."""
    dt = ctrl.dt
    n_ticks = int(round(duration / dt))
    status, reason = "ok", f"completed {duration:g} s"
    prog = Progress(duration, config.get("motion", "run"), progress)
    read = _reader(sensing or NoisyTruth(dt), sim)
    push_force = np.zeros(3)
    sim.push_force[:] = 0.0
    qpos, qvel = sim.data.qpos, sim.data.qvel
    t_cal = 0.0
    twin, nstep = sim.twin, sim.substeps(dt)
    clock = twin.clock if twin is not None else (lambda: sim.time)
    written = 0  # rows of the log that are complete (a signal may come between taking a row and writing it)
    try:
        with interrupts.raising():
            ctrl.reset(read())
            t_cal = _calibrate(ctrl, sim, read, dt)
            if twin is not None:
                cap = _bind_twin(twin, log, ctrl)
            # the periods that need no Python of the runner's (no push, event, viewer, nor the
            # estimator's log) run in the harness, one after another, the plan's log values too
            looped = twin is not None and COMPILED_LOOP and not pushes and events is None and viewer is None \
                and ctrl.estimator is None
            tick, report = ctrl.tick, (prog.update if prog.enabled else None)
            k = 0
            while k < n_ticks:
                if looped:
                    try:
                        code, k, t, cmd = twin.periods(k, n_ticks, len(log), t_cal, read, tick, ctrl, report, nstep)
                    finally:
                        written = twin.rows
                        log.seek(written)
                    if code == 0:
                        break
                    if code == 4:
                        status, reason = "diverged", f"non-finite joint command at t = {t:.4f} s"
                        break
                    if code != 5:
                        status, reason = _compiled_stop(code, twin, sim, log.buf, written - 1, t)
                        break
                    # code 5: tick k ran; its period goes on below
                else:
                    t = clock() - t_cal
                    if events is not None:
                        events(sim, ctrl, t)
                    cmd = ctrl.tick(read())
                k += 1
                if twin is not None and cmd is ctrl.command:  # the period below, compiled
                    if pushes:
                        push_force[:] = 0.0
                        for p in pushes:
                            push_force += p.force(t)
                        sim.push_force[:] = push_force
                    i = log.next()
                    if i >= cap:  # the log grew: its arrays are new
                        cap = _bind_twin(twin, log, ctrl)
                    plan = ctrl.plan
                    if plan.log or ctrl.estimator is not None:
                        _log_scheme(log.buf, i, ctrl)
                    # the command applied if finite, the log row, the checks, the physics: one call
                    code = twin.period(i, t, plan.phase, plan.fz_ref, ctrl.fault is not None, ctrl.residual_array,
                                       nstep)
                    if code == 4:  # not applied: the row goes back
                        log.truncate(i)
                        status, reason = "diverged", f"non-finite joint command at t = {t:.4f} s"
                        break
                    written = i + 1
                    if code:
                        status, reason = _compiled_stop(code, twin, sim, log.buf, i, t)
                        break
                    if viewer is not None:
                        viewer.sync()
                    if prog.enabled:
                        prog.update(t)
                    continue
                if not (_all_finite(cmd.theta_ref) and _all_finite(cmd.tau_ff)):
                    status, reason = "diverged", f"non-finite joint command at t = {t:.4f} s"
                    break
                sim.apply(cmd)
                if pushes:
                    push_force[:] = 0.0
                    for p in pushes:
                        push_force += p.force(t)
                    sim.push_force[:] = push_force
                i = log.next()
                B = log.buf
                _log_controller(B, i, t, ctrl)
                bad = sim.truth(B, i)  # straight into the log row: no intermediate copy
                written = i + 1
                if not (_all_finite(qpos) and _all_finite(qvel)):
                    status, reason = "diverged", f"non-finite simulator state at t = {t:.4f} s"
                    break
                tilt = B["torso_tilt"][i]
                if tilt > FALL_TILT:
                    status, reason = "fell", f"torso tilt {math.degrees(float(tilt)):.0f} deg > 45 deg at t = {t:.3f} s"
                    break
                if bad >= 0:
                    status, reason = "fell", f"{sim.bad_contact_name(bad)} touched the floor at t = {t:.3f} s"
                    break
                sim.step(dt)
                if viewer is not None:
                    viewer.sync()
                prog.update(t)
    except KeyboardInterrupt:
        log.truncate(written)  # a row the signal came into before it was written goes back
        signum = (interrupts.received() or (None,))[0]
        status, reason = "interrupted", f"{interrupts.signal_name(signum)} at t = {sim.time - t_cal:.3f} s, in the loop"
    except MeasurementError as exc:  # fault_policy "raise"
        status, reason = "faulted", f"{exc} (at t = {sim.time - t_cal:.3f} s)"
    except FloatingPointError as exc:
        status, reason = "diverged", f"{exc} at t = {sim.time - t_cal:.3f} s"
    except ParameterError as exc:  # a law left its domain (e.g. the COG down at the ZMP plane): the robot fell
        status, reason = "fell", f"the controller's law left its domain at t = {sim.time - t_cal:.3f} s ({exc})"
    finally:
        prog.close()
    return status, reason, t_cal


def _metrics(log: RunLog, run_log, config: dict, wall: float, dt: float, metrics_fn, extra=None) -> dict:
    """``metrics_fn(run_log, config)`` (``run_log`` made from ``log`` and ``extra`` when None),
    a bug in it kept as ``metrics_error`` (the run must not be lost), the wall time and the
    realtime factor: the seconds simulated in the loop -- the logged ticks and the estimator's
    calibration hold before them, whose wall time ``wall`` holds too -- per wall second."""
    metrics = {}
    if len(log) > 0 and metrics_fn is not None:
        try:
            metrics = metrics_fn(run_log if run_log is not None else log.to_log(extra=extra, config=config), config)
        except Exception as exc:
            metrics = {"metrics_error": f"{type(exc).__name__}: {exc}"}
    metrics["wall_time_s"] = wall
    metrics["realtime_factor"] = (len(log) * dt + config.get("calibration_s", 0.0)) / wall if wall > 0 else None
    return metrics


def _unsaved(log: RunLog, extra: dict, config: dict, status: str, reason: str, wall: float, dt: float,
             metrics_fn) -> RunResult:
    """What ``save_run`` computes, without a folder: the metrics (a metrics bug is kept as
    ``metrics_error``, as there), the wall time, the verdict, ``status`` and ``reason``."""
    run_log = log.to_log(extra=extra, config=config)
    metrics = _metrics(log, run_log, config, wall, dt, metrics_fn)
    metrics.update(verdict(config.get("motion"), metrics, config, status))
    metrics.update(status=status, reason=str(reason))
    sig = interrupts.received()
    return RunResult(status, reason, None, metrics, wall, len(log) * dt, signal=sig[0] if sig else None,
                     log=run_log)


def save_run(out_dir, log: RunLog, extra: dict, config: dict, status: str, reason: str, wall: float, dt: float,
             *, metrics_fn=None, plots_fn=None, files=None) -> RunResult:
    """Write a run folder: ``log.npz`` (the recorder and its static fields ``extra``),
    ``config.json``, ``metrics.json`` (``metrics_fn(log, config)``, the wall time and the
    realtime factor, the verdict, status and reason), the text ``files`` {name: text} (the
    scene, the profile) and, with ``plots_fn(log, out_dir)``, the pictures.

    Signals are held until metrics.json is written, then stop the pictures (metrics.json
    then says ``interrupted`` and the stage). A file that cannot be written is named in
    metrics.json (status ``failed``); a picture that cannot be drawn in ``pictures_error``.
    Only when metrics.json itself cannot be written does this raise (OSError)."""
    out_dir = Path(out_dir)
    with interrupts.catching(), interrupts.held():
        interrupts.stage("save")
        try:
            ensure_dir(out_dir, what="run")
            mark(out_dir)  # the folder is a viip run (--overwrite may replace it)
        except OSError:
            pass  # every file below then names the failure
        lost = []
        writers = [(LOG_FILE, lambda: log.save(out_dir, extra=extra)),
                   (CONFIG_FILE, lambda: write_json(out_dir / CONFIG_FILE, config))]
        writers += [(name, lambda name=name, text=text: atomic_write(out_dir / name, lambda f: f.write(text),
                                                                     binary=False))
                    for name, text in (files or {}).items()]
        for name, write in writers:
            try:
                write()
            except OSError as exc:
                lost.append(f"{name} ({exc.strerror or exc})")
        metrics = _metrics(log, None, config, wall, dt, metrics_fn, extra)
        if lost:
            status, reason = "failed", f"could not write {', '.join(lost)}; the run itself: {status} ({reason})"
        metrics.update(verdict(config.get("motion"), metrics, config, status))
        stage = "loop" if status == "interrupted" else None
        write_metrics(out_dir, metrics, status=status, reason=reason, stage=stage)
        sig = interrupts.received()
        if sig is not None and status != "interrupted":  # held while saving
            status, reason, stage = _interrupted(sig, "save", status, reason)
            metrics.update(verdict(config.get("motion"), metrics, config, status))  # interrupted: no pass
            write_metrics(out_dir, metrics, status=status, reason=reason, stage=stage)
        if plots_fn is not None and len(log) > 1 and status != "interrupted":
            status, reason, stage = _draw(plots_fn, log.to_log(extra=extra, config=config, metrics=metrics), out_dir,
                                          metrics, status, reason,
                                          lambda st: metrics.update(verdict(config.get("motion"), metrics, config, st)))
        sig = interrupts.received()  # read inside: the outermost catching() forgets it
    files = sorted(p.name for p in out_dir.iterdir() if p.is_file() and not p.name.startswith("."))
    return RunResult(status, reason, out_dir, metrics, wall, len(log) * dt, signal=sig[0] if sig else None,
                     stage=stage, files=files)


def _interrupted(sig, stage, status, reason):
    signum, _ = sig
    what = {"save": "while the run folder was written", "plots": "while the pictures were drawn"}[stage]
    return "interrupted", f"{interrupts.signal_name(signum)} {what}; the run itself: {status} ({reason})", stage


def _draw(plots_fn, log, out_dir, metrics, status, reason, rejudge):
    """The pictures, stoppable by a signal; metrics.json says what stopped them (and the
    verdict, through ``rejudge(status)``, that an interrupted run does not pass)."""
    interrupts.stage("plots")
    try:
        with interrupts.raising():
            plots_fn(log, out_dir)
    except KeyboardInterrupt:
        status, reason, stage = _interrupted(interrupts.received() or (2, "plots"), "plots", status, reason)
        rejudge(status)
        write_metrics(out_dir, metrics, status=status, reason=reason, stage=stage)
        return status, reason, stage
    except Exception as exc:  # a picture that cannot be drawn (no OpenGL, ...) is not a lost run
        metrics["pictures_error"] = " ".join(f"{type(exc).__name__}: {exc}".split())
        print(f"warning: pictures: {metrics['pictures_error']}", file=sys.stderr)
        write_metrics(out_dir, metrics, status=status, reason=reason)
    return status, reason, None
