"""The physics presets (viip.sim.physics): what each sets in MuJoCo, that --physics-dt
overrides a preset's timestep, the refusal of an unknown name, the config a run records,
and that the ``fast`` preset still meets the paper's jump targets in the closed loop."""

import math

import mujoco
import pytest

from viip.errors import ParameterError
from viip.model.loading import load_robot
from viip.sim.harness import MujocoSim
from viip.sim.physics import PHYSICS, physics_setting


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def test_model_keeps_the_scene_and_fast_sets_its_options(robot):
    scene = robot.scene.model.opt
    model = MujocoSim(robot).model.opt
    assert (model.timestep, model.solver, model.tolerance) == (scene.timestep, scene.solver, scene.tolerance)
    fast = MujocoSim(robot, physics="fast").model.opt
    assert fast.timestep == 0.001
    assert fast.solver == mujoco.mjtSolver.mjSOL_CG
    assert fast.tolerance == 1e-6
    assert robot.scene.model.opt.solver == scene.solver  # the robot's own scene is not changed


def test_a_setting_writes_each_field_it_names_and_no_other(robot):
    from viip.sim.physics import PhysicsSetting

    opt = MujocoSim(robot).model.opt
    before = (opt.timestep, opt.solver, opt.tolerance, opt.integrator, opt.cone, opt.iterations)
    PhysicsSetting(integrator="Euler").apply(opt)
    assert opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert (opt.timestep, opt.solver, opt.tolerance, opt.cone, opt.iterations) == before[:3] + before[4:]


def test_physics_dt_overrides_the_presets_timestep(robot):
    sim = MujocoSim(robot, physics_dt=0.0005, physics="fast")
    assert sim.model.opt.timestep == 0.0005 and sim.model.opt.solver == mujoco.mjtSolver.mjSOL_CG


def test_an_unknown_preset_is_refused_by_name():
    with pytest.raises(ParameterError, match=r"physics: got 'slow'; must be one of model, fast"):
        physics_setting("slow")
    assert set(PHYSICS) == {"model", "fast"}


@pytest.mark.closed_loop
def test_the_fast_preset_meets_the_jumps_targets(robot):
    """The default jump at 1 ms / CG (docs/benchmarks.md, "Physics settings"): its verdict,
    and the apex and lift-off speed near the model physics' (the Eq. (9) lift-off speed
    sqrt(2 g z_H) within 1 %, the apex within 2 mm)."""
    from viip.sim.scenarios import run_jump

    fast = run_jump(robot, None, plots=False, progress=False, physics="fast")
    assert fast.status == "ok" and fast.metrics["verdict"] == "pass", fast.metrics.get("targets")
    cfg_keys = {"physics", "physics_dt", "physics_solver", "physics_tolerance"}
    assert fast.log.config.keys() >= cfg_keys
    assert (fast.log.config["physics"], fast.log.config["physics_solver"]) == ("fast", "CG")
    v_plan = math.sqrt(2 * robot.gravity * 0.05)
    assert abs(fast.metrics["liftoff_velocity_mps"] / v_plan - 1) < 0.01
    assert abs(fast.metrics["apex_error_m"]) < 0.002


def test_the_settings_study_reads_presets_and_their_changes():
    """bench/physics_settings.py: a token is a preset (or 1ms) with +FIELD=VALUE changes,
    registered as its own preset; an unknown preset or field is refused by name."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "bench" / "physics_settings.py"
    spec = importlib.util.spec_from_file_location("physics_settings", path)
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    assert study._setting("1ms") == {"physics_dt": 0.001}
    kw = study._setting("fast+tolerance=1e-5+integrator=Euler")
    changed = PHYSICS[kw["physics"]]
    assert (changed.timestep, changed.solver, changed.tolerance, changed.integrator) == (0.001, "CG", 1e-5, "Euler")
    del PHYSICS[kw["physics"]]
    with pytest.raises(SystemExit, match="got 'slow'"):
        study._setting("slow")
    with pytest.raises(SystemExit, match="got field 'iters'"):
        study._setting("fast+iters=3")
