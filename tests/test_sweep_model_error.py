"""The robustness axes a sweep runs over: the simulated robot made to differ from the
controller's (--sim-mass-scale, --sim-friction, --sim-com-offset), and the unknown floor
(--ground-offset) within what the robot survives."""

import json

import mujoco
import numpy as np
import pytest

from viip.cli import main
from viip.errors import ParameterError
from viip.log import load_log
from viip.model.loading import load_robot
from viip.model.mismatch import SimModelError
from viip.sim.harness import MujocoSim
from viip.sim.scenarios import run_stand


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.mark.parametrize("kw, needle", [
    ({"mass_scale": 0.3}, "sim mass scale: got 0.3; must be a finite number from 0.5 to 2"),
    ({"mass_scale": float("nan")}, "sim mass scale: got nan"),
    ({"friction": 0.0}, "sim friction: got 0.0; must be a finite number from 0.05 to 2"),
    ({"com_offset": (0.0, 0.1, 0.0)}, "sim COG offset: got (0.0, 0.1, 0.0)"),
    ({"com_offset": (0.0, 0.0)}, "sim COG offset"),
])
def test_a_model_error_names_the_field_it_refuses(kw, needle):
    with pytest.raises(ParameterError) as e:
        SimModelError(**kw)
    assert needle in str(e.value)


def _com(sim):
    mujoco.mj_forward(sim.model, sim.data)
    return sim.data.subtree_com[sim.base_body].copy()


def test_the_simulated_robot_differs_as_asked_and_the_controllers_not(robot):
    ref = MujocoSim(robot)
    q0 = ref.data.qpos.copy()
    sim = MujocoSim(robot)
    err = SimModelError(mass_scale=1.2, friction=0.4, com_offset=(0.01, -0.004, 0.002))
    err.apply(sim.model, sim.data, sim.base_body)
    sim.data.qpos[:] = q0
    assert np.sum(sim.model.body_mass) == pytest.approx(1.2 * robot.mass, rel=1e-12)
    assert np.allclose(sim.model.body_inertia, 1.2 * ref.model.body_inertia)
    assert np.all(sim.model.geom_friction[:, 0] == 0.4)
    assert np.allclose(_com(sim) - _com(ref), (0.01, -0.004, 0.002), atol=1e-12)  # the whole robot's COG moved
    assert np.sum(robot.scene.model.body_mass) == pytest.approx(robot.mass)  # the scene (and the controller) kept
    assert np.all(MujocoSim(robot).model.geom_friction[:, 0] == 1.0)


def test_a_heavier_simulated_robot_presses_the_floor_harder(robot, tmp_path):
    """Standing still, the floor carries the simulated robot's weight: 1.2 times the
    controller's, whose mass the log keeps."""
    res = run_stand(robot, tmp_path, duration=0.5, plots=False, progress=False, sim_model=SimModelError(1.2))
    assert res.status == "ok"
    log = load_log(tmp_path)
    fz = np.asarray(log["grf"])[-100:, 2].mean()
    assert fz / (log.mass * log.g) == pytest.approx(1.2, abs=0.01)
    assert log.mass == pytest.approx(robot.mass)
    assert json.loads((tmp_path / "config.json").read_text())["sim_model"]["mass_scale"] == 1.2
    nominal = tmp_path / "nominal"
    run_stand(robot, nominal, duration=0.5, plots=False, progress=False)
    assert "sim_model" not in json.loads((nominal / "config.json").read_text())
    assert np.asarray(load_log(nominal)["grf"])[-100:, 2].mean() / (log.mass * log.g) == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("argv, needle", [
    (["stand", "--sim-mass-scale", "3"], "--sim-mass-scale: got 3; must be a finite number >= 0.5 and <= 2"),
    (["jump", "--sim-friction", "0"], "--sim-friction: got 0; must be a finite number >= 0.05 and <= 2"),
    (["stand", "--sim-com-offset", "0.01,0"], "--sim-com-offset: got '0.01,0'; must be three numbers"),
    (["step", "--model", "pointmass", "--sim-mass-scale", "1.1"], "--sim-mass-scale: got 1.1; the point-mass"),
    (["jump", "--ground-offset", "0.08"], "--ground-offset: got 0.08 m; must be within -0.07 … 0.07 m"),
    (["jump", "--ground-offset", "0.03", "--jump-height", "0.03"], "the floor would rise into the soles"),
    (["jump", "--ground-offset", "0.06"], "--ground-offset: got 0.06 m; the floor would rise into the soles"),
])
def test_bad_model_error_and_floor_options_are_one_line(tmp_path, capsys, argv, needle):
    assert main(argv + ["--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("argv", [["--ground-offset", "0.045"], ["--ground-offset", "-0.03"],
                                  ["--ground-offset", "-0.05"],  # the design search: a 0.029 m jump lands it
                                  ["--ground-offset", "-0.05", "--jump-height", "0.02", "--landing-depth", "0.06"],
                                  ["--sim-mass-scale", "0.8", "--sim-friction", "0.4", "--sim-com-offset", "0.005,0,0"]])
def test_what_the_robot_survives_is_allowed(tmp_path, capsys, argv):
    assert main(["jump", *argv, "--check-only", "--out", str(tmp_path / "r")]) == 0
    assert "every check passed" in capsys.readouterr().out
