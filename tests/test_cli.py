"""The ``viip`` command line: bad input is one line on stderr naming the option and the
value, exit code 2, no traceback, nothing half-written; a run that ends early still
writes its log (exit code 1)."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import viip.cli as cli
from viip.cli import main
from viip.model.robot import ROBOTS_DIR

HOAP1_XML = ROBOTS_DIR / "hoap1" / "hoap1.xml"
FAST = ["--duration", "0.2", "--quiet"]


def call(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def assert_bad(capsys, argv, *must):
    """Exit 2, exactly one non-empty stderr line containing every string in ``must``."""
    rc, out, err = call(capsys, argv)
    assert "Traceback" not in out + err
    assert rc == 2, (rc, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].strip(), err
    for m in must:
        assert m in lines[0], (m, lines[0])
    return lines[0]


@pytest.fixture
def no_sim(monkeypatch):
    """Fail the test if a simulation would be set up."""
    from viip.sim import harness as mujoco_sim

    def boom(*a, **k):
        raise AssertionError("the simulator was set up")
    monkeypatch.setattr(mujoco_sim.MujocoSim, "__init__", boom)


# -- help ------------------------------------------------------------------------------------


def test_help(capsys):
    rc, out, _ = call(capsys, ["--help"])
    assert rc == 0 and "stand" in out
    rc, out, _ = call(capsys, ["stand", "--help"])
    assert rc == 0 and "--height" in out and "--feet" in out


UNITS = {"--dt": ", s", "--physics-dt": ", s", "--push": "N s", "--push-time": ", s", "--delay": ", s",
         "--base-vel-noise": "m/s", "--height": ", m", "--duration": ", s"}


def test_every_option_says_its_default_and_unit():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        for a in p._actions:
            if a.dest == "help":
                continue
            if a.option_strings:
                assert "[default:" in (a.help or ""), (name, a.option_strings)
            opt = a.option_strings[-1] if a.option_strings else a.dest
            if opt in UNITS:
                assert UNITS[opt] in a.help, (name, opt, a.help)


# -- robot -----------------------------------------------------------------------------------


def test_unknown_robot(capsys, tmp_path, no_sim):
    line = assert_bad(capsys, ["stand", "--robot", "nosuch", "--out", str(tmp_path / "r")], "--robot", "nosuch")
    assert "hoap1" in line and ".xml" in line and ".urdf" in line
    assert not (tmp_path / "r").exists()


def test_missing_model_file(capsys, tmp_path, no_sim):
    assert_bad(capsys, ["stand", "--robot", str(tmp_path / "none.xml"), "--feet", "a,b"],
               "--robot", str(tmp_path / "none.xml"))


@pytest.mark.parametrize("feet", [[], ["--feet", "a,b"]])
def test_model_that_does_not_parse(capsys, tmp_path, no_sim, feet):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='x'>< garbage")
    assert_bad(capsys, ["stand", "--robot", str(bad), *feet, "--out", str(tmp_path / "r")], str(bad))
    assert not (tmp_path / "r").exists()


@pytest.fixture
def hoap1_copy(tmp_path):
    p = tmp_path / "copy.xml"
    shutil.copy(HOAP1_XML, p)
    return p


def test_missing_foot_frames(capsys, hoap1_copy, tmp_path, no_sim):
    assert_bad(capsys, ["stand", "--robot", str(hoap1_copy), "--feet", "nope_l,nope_r",
                        "--out", str(tmp_path / "r")], "--feet", "nope_l")
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("value", ["l_sole_site", "l_sole_site,", ",r", "a,b,c"])
def test_feet_must_be_a_pair(capsys, value):
    assert_bad(capsys, ["stand", "--feet", value], "--feet", value)


def test_feet_on_one_leg(capsys, tmp_path, no_sim):
    # two frames of the same leg: the builder cannot put a sole under each
    assert_bad(capsys, ["stand", "--feet", "l_shank,l_sole_site", "--out", str(tmp_path / "r")], "--feet", "l_shank")
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("value", ["0,0.1", "-0.1,0.05", "nan,0.1", "0.1", "a,b"])
def test_sole_size_must_be_two_positive_numbers(capsys, tmp_path, value):
    assert_bad(capsys, ["stand", "--sole-size", value, "--out", str(tmp_path / "r")], "--sole-size", value)


def test_unknown_seed_posture(capsys, tmp_path, no_sim):
    line = assert_bad(capsys, ["stand", "--seed-posture", "nope", "--out", str(tmp_path / "r")],
                      "--seed-posture", "nope")
    assert "half_sitting" in line  # the postures there are


def test_model_without_viip_conventions_is_built(capsys, tmp_path):
    """An MJCF whose soles are not named as viip names them: the scene builder makes them."""
    p = tmp_path / "nosole.xml"
    p.write_text(HOAP1_XML.read_text().replace('name="l_sole"', 'name="l_foot_box"'))
    rc, stdout, err = call(capsys, ["stand", "--robot", str(p), *FAST, "--out", str(tmp_path / "r")])
    assert rc == 0, (stdout, err)


def test_robot_from_a_file_runs(capsys, hoap1_copy, tmp_path):
    out = tmp_path / "r"
    rc, stdout, err = call(capsys, ["stand", "--robot", str(hoap1_copy), *FAST, "--out", str(out)])
    assert rc == 0, (stdout, err)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["robot_source"] == str(hoap1_copy)
    assert cfg["feet"] == {"left": "l_sole_site", "right": "r_sole_site"}  # detected: *sole* frames
    assert cfg["sensors"] == {"left": "l_ankle_ft", "right": "r_ankle_ft"}  # the scene's F/T sites


# -- numbers ---------------------------------------------------------------------------------


@pytest.mark.parametrize("opt,value", [
    ("--height", "0"), ("--height", "-1"), ("--height", "nan"), ("--height", "inf"), ("--height", "abc"),
    ("--duration", "0"), ("--duration", "-2"), ("--duration", "inf"), ("--duration", "nan"),
    ("--dt", "0"), ("--dt", "-0.001"), ("--dt", "nan"), ("--dt", "0.5"),
    ("--physics-dt", "0.002"), ("--physics-dt", "0"), ("--physics-dt", "-inf"),
    ("--push", "-1"), ("--push", "-1e-3"), ("--push", "nan"), ("--push", "inf"),
    ("--push-time", "-1"), ("--push-time", "nan"),
    ("--base-vel-noise", "-0.1"), ("--base-vel-noise", "nan"),
    ("--delay", "-0.001"), ("--delay", "1"), ("--delay", "inf"),
    ("--seed", "-1"), ("--seed", "1.5"),
])
def test_bad_numbers(capsys, tmp_path, no_sim, opt, value):
    assert_bad(capsys, ["stand", opt, value, "--out", str(tmp_path / "r")], opt, value)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("argv,opt,value", [
    (["--dt", "0.0007"], "--dt", "0.0007"),                         # not whole physics steps (0.5 ms)
    (["--physics-dt", "0.0003"], "--dt", "0.0003"),
    (["--physics", "fast", "--dt", "0.0005"], "--dt", "0.0005"),   # not whole steps of the preset's 1 ms
    (["--delay", "0.0004"], "--delay", "0.0004"),                   # not whole control periods
    (["--duration", "0.0001"], "--duration", "0.0001"),             # less than one tick
    (["--duration", "1e9"], "--duration", "1e+09"),                 # the log would not fit in memory
    (["--push", "0.3", "--push-time", "5"], "--push-time", "5"),    # the push would never happen
])
def test_inconsistent_numbers(capsys, tmp_path, argv, opt, value):
    assert_bad(capsys, ["stand", *argv, "--out", str(tmp_path / "r")], opt, value)
    assert not (tmp_path / "r").exists()


def test_unreachable_height(capsys, tmp_path):
    from viip.errors import PostureError
    from viip.model.posture import standing_posture
    from viip.model.loading import load_robot
    lines = [assert_bad(capsys, ["stand", "--height", h, "--out", str(tmp_path / "r")], "--height", h)
             for h in ("0.5", "0.05")]
    assert not (tmp_path / "r").exists()
    assert lines[0].split("m;", 1)[1] == lines[1].split("m;", 1)[1]
    lo, hi = map(float, re.search(r"reachable: about ([\d.]+) to ([\d.]+) m", lines[0]).groups())
    assert 0.05 < lo < hi < 0.5
    robot = load_robot("hoap1")
    standing_posture(robot, lo)        # the range said is reachable ...
    standing_posture(robot, hi)
    for h in (lo - 0.005, hi + 0.005):  # ... and (nearly) all of it
        with pytest.raises(PostureError):
            standing_posture(robot, h)


def test_absurd_height_is_one_line(capsys):
    assert_bad(capsys, ["stand", "--height", "1e300"], "--height", "1e+300")  # no numpy overflow warnings


# -- output folder ---------------------------------------------------------------------------


def test_out_under_a_file(capsys, tmp_path, no_sim):
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "afile" / "sub"
    assert_bad(capsys, ["stand", "--out", str(out)], "--out", str(out))


def test_out_is_a_file(capsys, tmp_path, no_sim):
    (tmp_path / "afile").write_text("x")
    assert_bad(capsys, ["stand", "--out", str(tmp_path / "afile")], "--out", str(tmp_path / "afile"))


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs /proc")
def test_out_in_proc(capsys):
    assert_bad(capsys, ["stand", *FAST, "--out", "/proc/nope/run"], "--out", "/proc/nope/run")
    assert not Path("/proc/nope").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_out_in_read_only_folder(capsys, tmp_path, no_sim):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert_bad(capsys, ["stand", "--out", str(ro / "run")], "--out", str(ro / "run"))
    finally:
        ro.chmod(0o700)


# -- viewer, argparse ------------------------------------------------------------------------


def test_viewer_without_display(capsys, tmp_path, monkeypatch, no_sim):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "r"
    line = assert_bad(capsys, ["stand", "--viewer", "--out", str(out)], "--viewer")
    assert "display" in line
    assert not out.exists()


def test_viewer_with_a_display_that_does_not_open(capsys, tmp_path, monkeypatch, no_sim):
    # MuJoCo's viewer would end the process from C; the CLI probes GLFW first
    monkeypatch.setenv("DISPLAY", ":4242")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "r"
    assert_bad(capsys, ["stand", "--viewer", "--out", str(out)], "--viewer", ":4242")
    assert not out.exists()


@pytest.mark.parametrize("argv,must", [
    (["stand", "--push-dir", "up"], ["--push-dir", "up"]),
    (["stand", "--bogus"], ["--bogus"]),
    (["nosuch"], ["nosuch"]),
    ([], ["COMMAND"]),
    (["plot"], ["RUN_DIR"]),
])
def test_argparse_errors(capsys, argv, must):
    assert_bad(capsys, argv, *must)


# -- plot / metrics of a saved run -------------------------------------------------------------


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "r"
    assert main(["stand", *FAST, "--out", str(out)]) == 0
    return out


def test_stand_plot_metrics(capsys, good_run):
    for f in ("log.npz", "config.json", "metrics.json", "loci.png"):
        assert (good_run / f).is_file()
    (good_run / "loci.png").unlink()
    rc, out, err = call(capsys, ["plot", str(good_run)])
    assert rc == 0 and (good_run / "loci.png").is_file(), err
    rc, out, err = call(capsys, ["metrics", str(good_run)])
    assert rc == 0, err
    assert json.loads(out)["status"] == "ok"


@pytest.mark.parametrize("command", ["plot", "metrics"])
@pytest.mark.parametrize("case", ["missing", "no_log", "corrupt_log", "corrupt_config", "a_file"])
def test_bad_run_folder(capsys, tmp_path, good_run, command, case):
    d = tmp_path / "run"
    if case != "missing":
        d.mkdir()
    if case == "corrupt_log":
        (d / "log.npz").write_bytes(b"PK\x03\x04 not really a zip")
    elif case == "corrupt_config":
        shutil.copy(good_run / "log.npz", d / "log.npz")
        (d / "config.json").write_text("{not json")
    elif case == "a_file":
        d.rmdir()
        d.write_text("x")
    assert_bad(capsys, [command, str(d)], "run_dir", str(d))


# -- runs that end early -----------------------------------------------------------------------


def test_interrupted_run_writes_its_log(capsys, tmp_path, monkeypatch):
    from viip.sim import harness as mujoco_sim
    measure = mujoco_sim.MujocoSim.measure
    calls = {"n": 0}

    def measure_then_interrupt(self):  # every tick measures (either harness path), the reset first
        calls["n"] += 1
        if calls["n"] > 102:
            raise KeyboardInterrupt
        return measure(self)
    monkeypatch.setattr(mujoco_sim.MujocoSim, "measure", measure_then_interrupt)
    out = tmp_path / "r"
    rc, stdout, err = call(capsys, ["stand", "--duration", "0.5", "--quiet", "--out", str(out), "--estimator", "ideal"])
    assert rc == 130, (stdout, err)  # 128 + SIGINT
    assert "Traceback" not in stdout + err
    assert stdout.splitlines()[0].startswith("stand: interrupted (")
    for f in ("log.npz", "config.json", "metrics.json"):
        assert (out / f).is_file()
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "interrupted" and m["stage"] == "loop"
    from viip.log import load_log
    assert load_log(out).n_ticks == 101


def test_interrupt_before_the_run(capsys, tmp_path, monkeypatch):
    import viip.model.posture

    def interrupt(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(viip.model.posture, "standing_posture", interrupt)
    out = tmp_path / "r"
    rc, stdout, err = call(capsys, ["stand", *FAST, "--out", str(out)])
    assert rc == 130 and err.strip() == "viip stand: interrupted (SIGINT)"
    assert not out.exists()


# -- the console path ------------------------------------------------------------------------


def _console(*args):
    exe = Path(sys.executable).parent / "viip"
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "viip.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=60)


def test_console_bad_input(tmp_path):
    for args, must in ((["stand", "--robot", "nosuch"], "nosuch"), (["stand", "--height", "nan"], "nan")):
        r = _console(*args, "--out", str(tmp_path / "r"))
        assert r.returncode == 2, r
        assert "Traceback" not in r.stderr
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and must in lines[0] and r.stdout == ""
    assert not (tmp_path / "r").exists()


def test_module_path_help():
    r = subprocess.run([sys.executable, "-m", "viip.cli", "stand", "--help"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "--duration" in r.stdout


def test_push_dir_accepts_a_negative_axis(tmp_path, capsys):
    rc = main(["stand", "--duration", "0.3", "--push", "0.05", "--push-time", "0.1", "--push-dir", "-x",
               "--out", str(tmp_path / "r"), "--quiet"])
    import json
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    # the run ran; its verdict fails: it ends before the 2 s after the push the stand is judged at
    assert metrics["status"] == "ok" and metrics["verdict"] == "fail" and rc == 1
    assert metrics["targets"]["com_height_error_2s_after_push_m"]["value"] is None
    cfg = json.loads((tmp_path / "r" / "config.json").read_text())
    assert cfg["push_dir"] == "-x"


def test_step_pointmass_runs_and_writes_its_folder(tmp_path, capsys):
    rc = main(["step", "--model", "pointmass", "--out", str(tmp_path / "s")])
    assert rc == 0, capsys.readouterr().err
    for f in ("log.npz", "config.json", "metrics.json", "legs.png", "loci.png", "snapshots.png"):
        assert (tmp_path / "s" / f).is_file(), f


@pytest.mark.parametrize("argv, word", [
    (["step", "--model", "pointmass", "--step-length", "0.03"], "--step-length"),
    (["step", "--increment", "-0.01"], "--increment"),
    (["step", "--increment", "nan"], "--increment"),
])
def test_step_bad_input(tmp_path, capsys, argv, word):
    rc = main(argv + ["--out", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and word in err[0]
    assert not (tmp_path / "s").exists()
