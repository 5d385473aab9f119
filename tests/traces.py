"""Reference traces: every scenario's closed loop, decimated, on each tick path.

A trace is every 10th control tick of the simulated configuration ``q`` and the COG
(simulator truth) and of the controller's command (theta_ref, theta_dot_ref, tau_ff, kp,
kd); for the point-mass step, every 10th sample of the COG and the leg forces and
lengths. The traces in ``tests/data/traces/`` were recorded before a change meant to
keep behaviour; ``tests/test_traces.py`` holds every path to its own trace to 1e-9.

A change that alters behaviour on purpose records them again in its own commit::

    .venv/bin/python tests/traces.py record            # every scenario, both paths
    .venv/bin/python tests/traces.py record jump       # one scenario

Floating-point results depend on the CPU's instruction set (the compiled core is built
with -march=native; numpy's OpenBLAS picks kernels per CPU), so each file records the
CPU it was made on; on another CPU the comparison is skipped, not loosened.
"""

from __future__ import annotations

import contextlib
import hashlib
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TRACE_DIR = HERE / "data" / "traces"
DECIMATE = 10
TOLERANCE = 1e-9

#: scenario -> the tick paths it runs on ("pointmass" has no controller tick)
PATHS = {"stand": ("core", "python"), "stand_push": ("core", "python"), "jump": ("core", "python"),
         "jump_floor_up": ("core", "python"), "jump_floor_down": ("core", "python"),
         "step_hoap1": ("core", "python"), "step_pointmass": ("model",)}


def cpu_signature() -> str:
    """The CPU model and flags (what decides the float kernels), hashed."""
    text = ""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
        text = "\n".join(sorted({ln for ln in lines if ln.startswith(("model name", "flags"))}))
    except OSError:
        import platform
        text = platform.processor() + platform.machine()
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@contextlib.contextmanager
def tick_path(path: str):
    """Run the enclosed closed loops on the compiled core ("core") or the Python path."""
    from viip import core as core_mod
    saved = core_mod.AVAILABLE
    if path == "core" and not saved:
        raise RuntimeError(f"the compiled core is not available ({core_mod.status()})")
    core_mod.AVAILABLE = path == "core"
    try:
        yield
    finally:
        core_mod.AVAILABLE = saved


@contextlib.contextmanager
def command_spy(rows: list):
    """Record every DECIMATE-th Command the controller returns (copies)."""
    from viip.wbc.controller import Controller
    original = Controller.tick
    count = [0]

    def tick(self, m):
        cmd = original(self, m)
        if count[0] % DECIMATE == 0:
            rows.append(np.concatenate([cmd.theta_ref, cmd.theta_dot_ref, cmd.tau_ff, cmd.kp, cmd.kd]))
        count[0] += 1
        return cmd

    Controller.tick = tick
    try:
        yield
    finally:
        Controller.tick = original


def _hoap1_run(run):
    from viip.log import load_log
    rows: list = []
    with tempfile.TemporaryDirectory() as tmp, command_spy(rows):
        res = run(Path(tmp) / "run")
        log = load_log(res.out_dir)
        q = np.array(log["q"][::DECIMATE])
        com = np.array(log["com"][::DECIMATE])
    cmd = np.array(rows)
    n = min(len(q), len(cmd))  # the last tick may be logged without a further command
    return {"q": q[:n], "com": com[:n], "command": cmd[:n], "status": np.array(res.status)}


def run_scenario(name: str, path: str) -> dict:
    """The decimated trace of scenario ``name`` on tick path ``path``."""
    from viip.sim.scenarios import run_jump, run_stand, run_step
    from viip.model.loading import load_robot
    if name == "step_pointmass":
        from viip.sim.pointmass import run_pointmass_step
        res = run_pointmass_step(None, plots=False)
        log = res.log
        return {"com": np.array(log["com"][::DECIMATE]), "leg_force": np.array(log["leg_force"][::DECIMATE]),
                "leg_length": np.array(log["leg_length"][::DECIMATE]), "status": np.array(res.status)}
    with tick_path(path):
        robot = load_robot("hoap1")
        runs = {
            "stand": lambda d: run_stand(robot, d, duration=2.0, plots=False, progress=False),
            "stand_push": lambda d: run_stand(robot, d, duration=2.0, push=0.3, push_time=1.0, push_dir="+y",
                                              plots=False, progress=False),
            "jump": lambda d: run_jump(robot, d, plots=False, progress=False),
            "jump_floor_up": lambda d: run_jump(robot, d, ground_offset=0.02, plots=False, progress=False),
            "jump_floor_down": lambda d: run_jump(robot, d, ground_offset=-0.02, plots=False, progress=False),
            "step_hoap1": lambda d: run_step(robot, d, plots=False, progress=False),
        }
        return _hoap1_run(runs[name])


def trace_file(name: str, path: str) -> Path:
    return TRACE_DIR / f"{name}-{path}.npz"


def record(names=None) -> None:
    TRACE_DIR.mkdir(parents=True, exist_ok=True)
    for name in names or PATHS:
        for path in PATHS[name]:
            tr = run_scenario(name, path)
            np.savez_compressed(trace_file(name, path), cpu=np.array(cpu_signature()), **tr)
            print(f"recorded {trace_file(name, path).name}: status {tr['status']}, "
                  f"{len(next(iter(v for k, v in tr.items() if k != 'status')))} rows")


def compare(name: str, path: str) -> tuple[str, float]:
    """Largest absolute difference from the stored trace, per field: (field, value)."""
    with np.load(trace_file(name, path)) as z:
        ref = {k: z[k] for k in z.files}
    got = run_scenario(name, path)
    assert str(got["status"]) == str(ref["status"]), f"status {got['status']} != recorded {ref['status']}"
    worst = ("", 0.0)
    for k, v in ref.items():
        if k in ("cpu", "status"):
            continue
        g = got[k]
        assert g.shape == v.shape, f"{k}: shape {g.shape} != recorded {v.shape}"
        d = float(np.max(np.abs(g - v))) if v.size else 0.0
        if d > worst[1] or not worst[0]:
            worst = (k, d)
    return worst


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "record":
        record(sys.argv[2:] or None)
    else:
        sys.exit("usage: traces.py record [SCENARIO ...]")
