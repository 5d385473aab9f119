"""Ctrl-C, SIGTERM and SIGHUP at each stage of a run, in a real process (os.kill): exit code
128 + the signal, a complete folder (log, config, metrics with status interrupted and the
stage), no temp file, the folder never deleted."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from viip.log import load_log

SRC = str(Path(__file__).resolve().parents[1] / "src")

#: patches run in the child before main(): each sends a real signal to the process at a stage
AT_TICK_100 = """
from viip.wbc.controller import Controller
tick, n = Controller.tick, [0]
def at_tick(self, m):  # the controller's 101st tick (either harness path, any sensing)
    n[0] += 1
    if n[0] == 101:
        os.kill(os.getpid(), SIG)
    return tick(self, m)
Controller.tick = at_tick
"""
WHILE_SAVING_TWICE = """
from viip.log import RunLog
save = RunLog.save
def twice(self, *a, **k):  # a second Ctrl-C 0.05 s after the first, both while the log is written
    os.kill(os.getpid(), SIG)
    time.sleep(0.05)
    os.kill(os.getpid(), SIG)
    time.sleep(0.05)
    return save(self, *a, **k)
RunLog.save = twice
"""
SLOW_SAVE = """
from viip.log import RunLog
save = RunLog.save
def slow(self, *a, **k):  # the save outlasts the second signal
    time.sleep(0.4)
    return save(self, *a, **k)
RunLog.save = slow
"""
INSIDE_A_PICTURE = """
from matplotlib.figure import Figure
savefig = Figure.savefig
def half(self, f, *a, **k):  # half a PNG in the temp file, then the signal
    f.write(b"\\x89PNG half")
    os.kill(os.getpid(), SIG)
    time.sleep(0.05)
    return savefig(self, f, *a, **k)
Figure.savefig = half
"""


def _child(patch: str, sig: int, argv: list) -> subprocess.CompletedProcess:
    code = f"import os, signal, sys, time\nSIG = {int(sig)}\n{textwrap.dedent(patch)}\n" \
           f"from viip.cli import main\nsys.exit(main({argv!r}))\n"
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)


def _assert_complete(out: Path, stage: str):
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if ".tmp" in n], names
    for f in ("log.npz", "config.json", "metrics.json"):
        assert f in names, names
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "interrupted" and m["stage"] == stage, m
    assert m["verdict"] == "fail", m  # bug kept as a test: a run stopped while saving said "pass"
    return load_log(out), m


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGHUP, 129)])
def test_a_signal_in_the_loop(tmp_path, sig, code):
    out = tmp_path / "r"
    r = _child(AT_TICK_100, sig, ["stand", "--duration", "2", "--quiet", "--out", str(out), "--estimator", "ideal"])
    assert r.returncode == code and "Traceback" not in r.stderr, r.stderr
    log, m = _assert_complete(out, "loop")
    assert 95 <= log.n_ticks <= 101 and signal.Signals(sig).name in m["reason"]
    assert "loci.png" not in os.listdir(out)


def test_a_signal_in_the_calibration(tmp_path):
    """On the estimator (the default) the 100th tick is in the 0.5 s calibration hold, before
    the log's t = 0: the run stops there, complete, with no tick logged and the signal named."""
    out = tmp_path / "r"
    r = _child(AT_TICK_100, signal.SIGTERM, ["stand", "--duration", "2", "--quiet", "--out", str(out)])
    assert r.returncode == 143 and "Traceback" not in r.stderr, r.stderr
    log, m = _assert_complete(out, "loop")
    assert log.n_ticks == 0 and "SIGTERM" in m["reason"] and json.loads((out / "config.json").read_text())[
        "estimator"] == "ekf"


def test_two_ctrl_c_while_saving_keep_the_folder(tmp_path):
    out = tmp_path / "r"
    r = _child(WHILE_SAVING_TWICE, signal.SIGINT, ["stand", "--duration", "0.2", "--quiet", "--out", str(out)])
    assert r.returncode == 130 and "Traceback" not in r.stderr, r.stderr
    log, m = _assert_complete(out, "save")
    assert log.n_ticks == 200 and "the run itself: ok" in m["reason"]


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGHUP, 129)])
def test_a_signal_inside_a_picture_leaves_no_temp_file(tmp_path, sig, code):
    """Ctrl-C while plotting exited 130 with metrics.json saying ok and a picture missing."""
    out = tmp_path / "r"
    r = _child(INSIDE_A_PICTURE, sig, ["stand", "--duration", "0.2", "--quiet", "--out", str(out)])
    assert r.returncode == code and "Traceback" not in r.stderr, r.stderr
    log, m = _assert_complete(out, "plots")
    assert "loci.png" not in os.listdir(out) and log.n_ticks == 200


def test_a_second_ctrl_c_later_changes_nothing(tmp_path):
    """The second Ctrl-C 0.2 s after the first (in the loop) came while the folder was being
    finished and left no metrics.json."""
    patch = AT_TICK_100.replace("        os.kill(os.getpid(), SIG)",
                                "        os.kill(os.getpid(), SIG)\n"
                                "        import threading; threading.Timer(0.2, os.kill, (os.getpid(), SIG)).start()")
    out = tmp_path / "r"
    r = _child(patch + SLOW_SAVE, signal.SIGINT,
               ["stand", "--duration", "2", "--quiet", "--out", str(out)])
    assert r.returncode == 130 and "Traceback" not in r.stderr, r.stderr
    _assert_complete(out, "loop")


def test_sigterm_from_outside(tmp_path):
    """`viip stand --duration 20 --out X & sleep 3; kill $!` left an empty X."""
    out = tmp_path / "r"
    env = {**os.environ, "PYTHONPATH": SRC}
    p = subprocess.Popen([sys.executable, "-m", "viip.cli", "stand", "--duration", "60", "--quiet", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    t0 = time.monotonic()
    while not (out / ".viip-run").exists() and time.monotonic() - t0 < 60:
        time.sleep(0.05)
    time.sleep(1.5)  # the set-up after claiming the folder takes ~0.1 s: now it simulates
    p.send_signal(signal.SIGTERM)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 143 and "Traceback" not in stderr, stderr
    log, m = _assert_complete(out, "loop")
    assert log.n_ticks > 100


def test_a_signal_before_the_run_leaves_no_folder(tmp_path):
    """Before the loop starts nothing is lost: the claimed, empty folder goes."""
    patch = """
import viip.model.posture
real = viip.model.posture.standing_posture
calls = [0]
def posture(*a, **k):
    calls[0] += 1
    if calls[0] == 2:  # the run's own solve, after every check and after the folder is claimed
        os.kill(os.getpid(), SIG)
        time.sleep(0.05)
    return real(*a, **k)
viip.model.posture.standing_posture = posture
import viip.sim.scenarios
viip.sim.scenarios.standing_posture = posture
"""
    out = tmp_path / "r"
    r = _child(patch, signal.SIGTERM, ["stand", "--duration", "0.2", "--quiet", "--out", str(out)])
    assert r.returncode == 143 and "Traceback" not in r.stderr, r.stderr
    assert "interrupted (SIGTERM)" in r.stderr and not out.exists()


#: a signal between taking the log's row and writing it: in the Python harness inside the
#: truth's write (after the controller's fields), in the compiled one inside the scheme's
#: fields (the estimator's run logs them), both before the row is complete
INSIDE_THE_ROW = {
    "python": """
from viip.sim import harness
harness.COMPILED = False
truth, n = harness.MujocoSim.truth, [0]
def at_row(self, B, i):
    n[0] += 1
    if n[0] == 100:
        os.kill(os.getpid(), SIG)
    return truth(self, B, i)
harness.MujocoSim.truth = at_row
""",
    "compiled": """
from viip.sim import runner
scheme_fields, n = runner._log_scheme, [0]
def at_row(*a):
    n[0] += 1
    if n[0] == 100:
        os.kill(os.getpid(), SIG)
    return scheme_fields(*a)
runner._log_scheme = at_row
"""}


@pytest.mark.parametrize("path", ["python", "compiled"])
def test_a_signal_inside_a_log_row_leaves_a_readable_log(tmp_path, path):
    """The row the signal came into, taken but not written (its t NaN), went into log.npz and
    load_log refused it (t not increasing: a rare LogFormatError of test_sigterm_from_outside).
    The loop gives that row back: the log holds the 99 complete ticks."""
    out = tmp_path / "r"
    extra = ["--estimator", "ekf" if path == "compiled" else "ideal"]
    r = _child(INSIDE_THE_ROW[path], signal.SIGTERM, ["stand", "--duration", "2", "--quiet", "--out", str(out), *extra])
    assert r.returncode == 143 and "Traceback" not in r.stderr, r.stderr
    log, m = _assert_complete(out, "loop")
    assert log.n_ticks == 99 and np.all(np.isfinite(log.t)) and np.all(np.diff(log.t) > 0)
