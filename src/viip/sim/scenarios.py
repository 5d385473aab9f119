"""The ready-made scenarios: stand, the paper's jump (Section 4) and step (Section 5) on a
robot in MuJoCo. The command line, the benchmarks and the tests call the same functions."""

from __future__ import annotations

from pathlib import Path

from ..analysis.stand import stand_metrics
from ..errors import ParameterError
from ..model.posture import standing_posture
from ..model.robot import Robot
from ..schemes.base import TaskGains
from ..schemes.jump import JumpScheme
from ..schemes.stand import StandScheme
from ..schemes.step import StepScheme
from ..wbc.controller import Controller
from ..wbc.gains import Gains
from .harness import MujocoSim
from .physics import describe as describe_physics
from .runner import Push, RunResult, run
from .sensing import NoisyTruth

ESTIMATORS = ("ideal", "ekf")


def _sensing(robot: Robot, dt: float, estimator: str, sensor_model, seed: int, base_vel_noise=0.0, delay=0.0,
             sensor_faults=()):
    """What the controller is given: ``estimator="ideal"``, the simulator's base state (with
    the optional white velocity noise and delay of ``NoisyTruth``); ``"ekf"``, the robot's
    sensors through ``sensor_model`` (``SensorModel.load``: ideal, realistic or a TOML file)
    into the base estimator. Returns (sensing, the controller's estimator or None, config)."""
    if estimator not in ESTIMATORS:
        raise ParameterError(f"estimator: got {estimator!r}; must be one of {', '.join(ESTIMATORS)}")
    if estimator == "ideal":
        if sensor_model not in (None, "ideal"):
            raise ParameterError(f"sensor model: got {sensor_model!r} with the ideal estimator (the simulator's "
                                 "truth); sensor models need --estimator ekf")
        return NoisyTruth(dt, base_vel_noise, 0.0, delay, seed), None, {"estimator": "ideal"}
    if base_vel_noise or delay:
        raise ParameterError("base velocity noise / sensing delay: they perturb the ideal estimator's truth; "
                             "with --estimator ekf the sensor model sets the noise")
    from ..estimation.base_state import StateEstimator
    from .sensors import RobotSensors, SensorModel

    model = SensorModel.load("realistic" if sensor_model is None else sensor_model)
    est = StateEstimator(robot, sensor_model=model)
    cfg = {"estimator": "ekf", "sensor_model": model.name, "sensor_model_params": model.to_toml(),
           "estimator_compiled": type(est.filter).__name__ != "BaseEstimator"}
    return RobotSensors(model, robot, dt, seed, sensor_faults), est, cfg


def _sim(robot: Robot, physics_dt, est, sim_model, physics="model") -> MujocoSim:
    """The simulator of a run (``physics``: a preset of ``viip.sim.physics.PHYSICS``, its
    timestep overridden by ``physics_dt``); with ``sim_model``
    (``viip.model.mismatch.SimModelError``) its robot differs from the controller's (model error)."""
    sim = MujocoSim(robot, physics_dt=physics_dt, imu=est is not None, physics=physics)
    if sim_model is not None:
        sim_model.apply(sim.model, sim.data, sim.base_body)
    return sim


def _model_error(sim_model) -> dict:
    """The config entry of a model error (none without one)."""
    return {} if sim_model is None or sim_model.identity else {"sim_model": sim_model.as_dict()}


def run_stand(robot: Robot, out_dir, *, height=0.22, duration=3.0, dt=0.001, physics_dt=None, physics="model",
              push=0.0, push_time=1.0, push_dir="+y", base_vel_noise=0.0, delay=0.0, seed=0,
              tasks: TaskGains | None = None, gains: Gains | None = None, plots=True,
              progress=None, viewer_factory=None, config_extra=None, estimator="ideal", sensor_model=None,
              sensor_faults=(), fault_policy="raise", max_steps=0, stepping=None, sim_model=None) -> RunResult:
    """Stand ``robot`` at ``height`` (m above the floor) for ``duration`` s, optionally pushed
    (``push_dir``: "+x", "-x", "+y", "-y" or degrees counter-clockwise from +x); with
    ``max_steps`` > 0 it steps when the capture point leaves what standing can stop
    (``stepping``: a :class:`viip.schemes.reactive.ReactiveStepping` to use; docs/step.md).
    ``sim_model``: a :class:`viip.model.mismatch.SimModelError` for the simulated robot.

    Writes log.npz, config.json, metrics.json (and loci.png with ``plots``) into ``out_dir``.
    """
    sensing, est, est_cfg = _sensing(robot, dt, estimator, sensor_model, seed, base_vel_noise, delay, sensor_faults)
    q0 = standing_posture(robot, height)
    sim = _sim(robot, physics_dt, est, sim_model, physics)
    sim.set_state(q0)
    scheme = StandScheme(height=height, tasks=tasks, max_steps=max_steps, stepping=stepping)
    ctrl = Controller(robot, scheme, dt=dt, gains=gains, estimator=est, fault_policy=fault_policy)
    pushes = [Push(push, push_time, push_dir)] if push > 0 else []
    config = {
        "motion": "stand", "fault_policy": fault_policy, "robot": robot.name, "robot_source": robot.source,
        "height": height, "max_steps": max_steps,
        "duration": duration, "dt": dt, "physics": physics, **describe_physics(sim.model.opt), "push": push,
        "push_time": push_time, "push_dir": str(push_dir), "push_duration": pushes[0].duration if pushes else None,
        "base_vel_noise": base_vel_noise, "delay": delay, "seed": seed,
        "scheme": scheme.config(), "gains": ctrl.gains.as_dict(), **est_cfg,
        **_model_error(sim_model), **(config_extra or {}),
    }
    plots_fn = None
    if plots:
        from ..analysis.plots import plot_loci
        plots_fn = lambda log, d: plot_loci(log, Path(d) / "loci.png", title="viip stand")  # noqa: E731
    viewer = viewer_factory(sim) if viewer_factory is not None else None
    try:
        return run(ctrl, sim, duration, out_dir, config, pushes=pushes, sensing=sensing,
                   metrics_fn=stand_metrics, plots_fn=plots_fn, progress=progress, viewer=viewer)
    finally:
        if viewer is not None:
            viewer.close()


def run_walk(robot: Robot, out_dir, *, steps=10, step_length=0.03, step_width=None, turn=0.0, height=0.22,
             duration=None, dt=0.001, physics_dt=None, physics="model", push=0.0, push_time=1.0, push_dir="+y",
             base_vel_noise=0.0, delay=0.0, seed=0,
             tasks: TaskGains | None = None, gains: Gains | None = None, plots=True, snapshots=False, video=False,
             progress=None, viewer_factory=None, config_extra=None, estimator="ideal", sensor_model=None,
             sensor_faults=(), fault_policy="raise", max_steps=4, stepping=None, scheme_kwargs=None,
             sim_model=None) -> RunResult:
    """Walk ``steps`` MVIIP steps of ``step_length`` m, ``step_width`` m apart (default: as
    the robot stands), turning ``turn`` degrees over the walk, then stand with the feet side
    by side (:class:`viip.schemes.walk.WalkScheme`). Writes log.npz, config.json,
    metrics.json (:func:`viip.analysis.walk.walk_metrics`), with ``plots`` loci.png, with
    ``snapshots`` snapshots.png, with ``video`` walk.mp4. ``sim_model``: a
    :class:`viip.model.mismatch.SimModelError` for the simulated robot."""
    from ..analysis.walk import walk_metrics
    from ..schemes.walk import WalkScheme
    sensing, est, est_cfg = _sensing(robot, dt, estimator, sensor_model, seed, base_vel_noise, delay, sensor_faults)
    q0 = standing_posture(robot, height)
    sim = _sim(robot, physics_dt, est, sim_model, physics)
    sim.set_state(q0)
    scheme = WalkScheme(steps, step_length, step_width, turn, height=height, max_steps=max_steps, stepping=stepping,
                        tasks=tasks, **(scheme_kwargs or {}))
    ctrl = Controller(robot, scheme, dt=dt, gains=gains, estimator=est, fault_policy=fault_policy)
    if duration is None:  # the start, (N + 1) steps of at most 0.6 s, 2.5 s to stand
        duration = scheme.start_delay + 0.6 * (steps + 1) + 2.5
    pushes = [Push(push, push_time, push_dir)] if push > 0 else []
    config = {
        "motion": "walk", "fault_policy": fault_policy, "robot": robot.name, "robot_source": robot.source,
        "steps": steps, "step_length": step_length, "step_width": step_width, "turn": turn, "height": height,
        "max_steps": max_steps, "duration": duration, "dt": dt, "physics": physics,
        **describe_physics(sim.model.opt), "push": push,
        "push_time": push_time, "push_dir": str(push_dir), "push_duration": pushes[0].duration if pushes else None,
        "base_vel_noise": base_vel_noise, "delay": delay, "seed": seed, "scheme": scheme.config(),
        "gains": ctrl.gains.as_dict(), **est_cfg, **_model_error(sim_model),
        **(config_extra or {}),
    }
    plots_fn = _stepping_plots(robot, "walk", plots, snapshots, video)
    viewer = viewer_factory(sim) if viewer_factory is not None else None
    try:
        res = run(ctrl, sim, duration, out_dir, config, pushes=pushes, sensing=sensing, metrics_fn=walk_metrics,
                  plots_fn=plots_fn, progress=progress, viewer=viewer)
    finally:
        if viewer is not None:
            viewer.close()
    res.scheme = scheme
    return res


def _stepping_plots(robot, motion, plots, snapshots, video):
    """The pictures of a run that steps: loci.png with the footprints, snapshots.png at the
    steps' events, the video."""
    if not (plots or snapshots or video):
        return None

    def plots_fn(log, d):
        d = Path(d)
        if plots:
            from ..analysis.plots import plot_loci
            plot_loci(log, d / "loci.png", title=f"viip {motion}")
        if snapshots:
            from ..analysis.footprints import stepping_snapshot_times
            from ..analysis.snapshots import render_snapshots
            render_snapshots(log, d / "snapshots.png", robot=robot, times=stepping_snapshot_times(log),
                             title=f"viip {motion}")
        if video:
            from ..analysis.snapshots import render_video
            render_video(log, d / f"{motion}.mp4", robot=robot)

    return plots_fn


class GroundOffset:
    """Moves the floor by ``offset`` m at the apex of the flight (simulator truth: the first
    tick with no sole in contact and a falling COG). The controller is not told."""

    def __init__(self, offset: float):
        self.offset = float(offset)
        self.done = offset == 0.0
        self.time = None
        self._truth = None

    def __call__(self, sim, ctrl, t):
        if self.done:
            return
        import mujoco

        d = sim.data
        mujoco.mj_subtreeVel(sim.model, d)
        airborne = not any(sim.sole_geom[s] in (d.contact.geom1[:d.ncon].tolist() + d.contact.geom2[:d.ncon].tolist())
                           for s in sim.sole_geom)
        if airborne and d.subtree_linvel[sim.base_body, 2] <= 0.0 and d.time > 0.05:
            sim.set_floor(sim.floor_z + self.offset)
            self.done = True
            self.time = float(d.time)


class PushAtTouchdown:
    """Starts ``push`` ``delay`` s after the first touchdown that follows a flight (simulator
    truth: a sole pressed on the floor after a tick with none). The controller is not told."""

    def __init__(self, push, delay: float):
        self.push, self.delay = push, float(delay)
        self.flying = False
        self.touchdown = None

    def __call__(self, sim, ctrl, t):
        if self.touchdown is not None:
            return
        d = sim.data
        geoms = set(d.contact.geom1[:d.ncon].tolist() + d.contact.geom2[:d.ncon].tolist())
        down = any(g in geoms for g in sim.sole_geom.values())
        if not down and t > 0.05:
            self.flying = True
        elif down and self.flying:
            self.touchdown = t
            self.push.time = t + self.delay


class _Both:
    def __init__(self, *calls):
        self.calls = calls

    def __call__(self, sim, ctrl, t):
        for c in self.calls:
            c(sim, ctrl, t)


def run_jump(robot: Robot, out_dir, *, liftoff_height=0.22, stoop_depth=0.05, jump_height=0.05,
             landing_depth=None, landing_height=0.22, ground_offset=0.0, duration=None, dt=0.001,
             physics_dt=None, physics="model", push=0.0, push_time=1.0, push_dir="+y", base_vel_noise=0.0, delay=0.0,
             seed=0,
             tasks: TaskGains | None = None, gains: Gains | None = None, aerial_gains: Gains | None = None,
             scheme_kwargs=None, plots=True, snapshots=False, video=False, progress=None, viewer_factory=None,
             config_extra=None, estimator="ideal", sensor_model=None, sensor_faults=(),
             fault_policy="raise", max_steps=0, push_after_touchdown=None, sim_model=None) -> RunResult:
    """The paper's Section 4 jump: stand at rest at z_lo, stoop, lift off, fly, land, stand.

    With ``max_steps`` > 0 the landing and the stand after it step when the capture point
    leaves what standing can stop; ``push_after_touchdown`` (s): the push comes that long
    after the touchdown (simulator truth) instead of at ``push_time``.
    Writes log.npz, config.json, metrics.json, with ``plots`` loci.png and grf.png, with
    ``snapshots`` snapshots.png (rendered headless), with ``video`` jump.mp4."""
    landing_depth = stoop_depth if landing_depth is None else landing_depth
    sensing, est, est_cfg = _sensing(robot, dt, estimator, sensor_model, seed, base_vel_noise, delay, sensor_faults)
    q0 = standing_posture(robot, liftoff_height)
    sim = _sim(robot, physics_dt, est, sim_model, physics)
    sim.set_state(q0)
    scheme = JumpScheme(liftoff_height, stoop_depth, jump_height, landing_depth, landing_height,
                        aerial_gains=aerial_gains, tasks=tasks, max_steps=max_steps, **(scheme_kwargs or {}))
    ctrl = Controller(robot, scheme, dt=dt, gains=gains, estimator=est, fault_policy=fault_policy)
    if duration is None:  # stoop + lift-off + flight + 1.5 s to settle (+ 1.5 s for a step after the landing)
        duration = scheme.stoop_time + 0.6 + 2 * (2 * jump_height / robot.gravity) ** 0.5 + 1.5
        if max_steps > 0 and push > 0:
            duration += 1.5
    pushes = [Push(push, push_time, push_dir)] if push > 0 else []
    offset = GroundOffset(ground_offset)
    events = None if offset.done else offset  # no floor move: no call a tick
    if pushes and push_after_touchdown is not None:
        pushes[0].time = float("inf")  # set at the touchdown
        events = _Both(offset, PushAtTouchdown(pushes[0], push_after_touchdown))
    config = {
        "motion": "jump", "fault_policy": fault_policy, "robot": robot.name, "robot_source": robot.source,
        "liftoff_height": liftoff_height, "stoop_depth": stoop_depth, "jump_height": jump_height,
        "landing_depth": landing_depth, "landing_height": landing_height, "ground_offset": ground_offset,
        "duration": duration, "dt": dt, "physics": physics, **describe_physics(sim.model.opt), "push": push,
        "push_time": push_time, "push_dir": str(push_dir), "push_after_touchdown": push_after_touchdown,
        "max_steps": max_steps, "base_vel_noise": base_vel_noise, "delay": delay,
        "seed": seed, "scheme": scheme.config(), "gains": ctrl.gains.as_dict(), **est_cfg, **_model_error(sim_model),
        **(config_extra or {}),
    }
    from ..analysis.metrics import compute_metrics

    def plots_fn(log, d):
        from ..analysis.plots import plot_loci
        plot_loci(log, Path(d) / "loci.png", title="viip jump")
        from ..analysis.jump_plots import plot_jump_grf
        plot_jump_grf(log, Path(d) / "grf.png")
        if snapshots:
            from ..analysis.snapshots import render_snapshots
            render_snapshots(log, Path(d) / "snapshots.png", robot=robot)
        if video:
            from ..analysis.snapshots import render_video
            render_video(log, Path(d) / "jump.mp4", robot=robot)

    viewer = viewer_factory(sim) if viewer_factory is not None else None
    try:
        res = run(ctrl, sim, duration, out_dir, config, pushes=pushes, sensing=sensing, events=events,
                  metrics_fn=compute_metrics, plots_fn=plots_fn if (plots or snapshots or video) else None,
                  progress=progress, viewer=viewer)
    finally:
        if viewer is not None:
            viewer.close()
    res.scheme = scheme
    return res


def run_step(robot: Robot, out_dir, *, increment=0.02, increment_leg="K", stance=0.10, height=0.20, srv_tau=0.05,
             step_length=0.0, duration=2.0, dt=0.001, physics_dt=None, physics="model", tasks: TaskGains | None = None,
             gains: Gains | None = None, design_kwargs=None, scheme_kwargs=None, plots=True, snapshots=False,
             video=False, progress=None, viewer_factory=None, config_extra=None, estimator="ideal",
             sensor_model=None, sensor_faults=(), seed=0, fault_policy="raise", sim_model=None) -> RunResult:
    """The paper's Section 5 step on the whole robot: right leg S, left leg K (docs/step.md).

    Stands at rest with the COG ``height`` m above the floor, centred between the feet
    ``stance`` m apart; at ``increment_time`` the kick spring's neutral length is raised by
    ``increment`` m (default the paper's 0.02 m), the COG SRV blended towards the measured
    velocity with ``srv_tau`` (default 50 ms, not the other motions' 20 ms: the kick keeps
    its energy, docs/step.md, "hoap1").
    ``design_kwargs`` pass through to :class:`viip.laws.mviip.step_design.StepDesign` (default support law
    ``centripetal+pid``), ``scheme_kwargs`` to :class:`viip.schemes.step.StepScheme`;
    ``gains`` default to kp_leg 60, kd_leg 2.0 (the other motions' kd_leg is 1.0).

    Writes log.npz (with ``leg_force``, ``leg_length``, ``leg_ref_length``, N x 2 in the
    order K, S: the stepper's commanded forces and lengths, logged every tick),
    config.json (with the stepper's ``events`` and ``design_values``), metrics.json
    (:func:`viip.analysis.step.step_metrics`), with ``plots`` legs.png and loci.png, with
    ``snapshots`` snapshots.png (headless), with ``video`` step.mp4.
    """
    import numpy as np

    from ..analysis.step import step_metrics
    from ..laws.mviip.step_design import StepDesign

    sensing, est, est_cfg = _sensing(robot, dt, estimator, sensor_model, seed, sensor_faults=sensor_faults)
    q0 = standing_posture(robot, height, stance_width=stance)
    sim = _sim(robot, physics_dt, est, sim_model, physics)
    sim.set_state(q0)
    dkw = {"support_law": "centripetal+pid", **(design_kwargs or {})}
    design = StepDesign(increment=increment, increment_leg=increment_leg, **dkw)
    scheme = StepScheme(design, support="right", step_length=step_length, tasks=tasks,
                        **{"srv_tau": srv_tau, **(scheme_kwargs or {})})
    if gains is None:  # joint damping 2 (not 1): docs/step.md, "hoap1" (swing-foot overshoot)
        gains = Gains(kp_leg=60.0, kd_leg=2.0)
    ctrl = Controller(robot, scheme, dt=dt, gains=gains, estimator=est, fault_policy=fault_policy)
    config = {
        "motion": "step", "model": "robot", "fault_policy": fault_policy, "robot": robot.name,
        "robot_source": robot.source,
        "support_side": scheme.support, "kick_side": scheme.kick,
        "increment": increment, "increment_leg": increment_leg, "stance": stance, "height": height,
        "step_length": step_length, "duration": duration, "dt": dt, "physics": physics,
        **describe_physics(sim.model.opt),
        "increment_time": design.increment_time, "scheme": scheme.config(), "gains": ctrl.gains.as_dict(),
        "seed": seed, **est_cfg, **_model_error(sim_model), **(config_extra or {}),
    }

    def plots_fn(log, out):
        out = Path(out)
        if plots:
            from ..analysis.plots import plot_loci
            from ..analysis.step_plots import plot_legs
            plot_legs(log, out / "legs.png", title="viip step (hoap1): MVIIP leg forces and lengths")
            plot_loci(log, out / "loci.png", title="viip step (hoap1)")
        if snapshots:  # the step's events (Fig. 10), seen from the front (the step is lateral)
            from ..analysis.snapshots import render_snapshots
            from ..analysis.step import step_snapshot_ticks
            t = np.asarray(log["t"], dtype=float)
            render_snapshots(log, out / "snapshots.png", camera="front", robot=robot,
                             times=[float(t[i]) for i in step_snapshot_ticks(log, log.config)],
                             title="viip step (hoap1), MVIIP: right leg S, left leg K")
        if video:
            from ..analysis.snapshots import render_video
            render_video(log, out / "step.mp4", camera="front", robot=robot)

    viewer = viewer_factory(sim) if viewer_factory is not None else None
    try:
        res = run(ctrl, sim, duration, out_dir, config, sensing=sensing, metrics_fn=step_metrics,
                  plots_fn=plots_fn if (plots or snapshots or video) else None, progress=progress, viewer=viewer)
    finally:
        if viewer is not None:
            viewer.close()
    res.scheme = scheme
    return res
