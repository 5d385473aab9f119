"""Every hoap1 motion's verdict at a physics setting (a study, not a test): the default
stand, the stand pushed 0.3 N s, the default jump, the jump onto floors moved +20 and
-20 mm, the default step; each with its targets (metrics.json) and its real-time factor.

    .venv/bin/python bench/physics_settings.py                        # the model's (0.5 ms)
    .venv/bin/python bench/physics_settings.py --dt 0.001             # 1 ms
    .venv/bin/python bench/physics_settings.py --dt 0.001 --solver cg --tolerance 1e-6 --cone elliptic
    .venv/bin/python bench/physics_settings.py --only jump step --json out.json

Prints one line per run (verdict, real-time factor, every target's value, the failed ones).
docs/benchmarks.md, "Physics settings", has the results.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from unittest import mock

import mujoco

from viip.model.loading import load_robot
from viip.sim import scenarios
from viip.sim.harness import MujocoSim

RUNS = {
    "stand": lambda robot, d, dt: scenarios.run_stand(robot, d, plots=False, progress=False, physics_dt=dt),
    "stand_push": lambda robot, d, dt: scenarios.run_stand(robot, d, push=0.3, plots=False, progress=False,
                                                           physics_dt=dt),
    "jump": lambda robot, d, dt: scenarios.run_jump(robot, d, plots=False, progress=False, physics_dt=dt),
    "jump_floor_up": lambda robot, d, dt: scenarios.run_jump(robot, d, ground_offset=0.02, plots=False,
                                                             progress=False, physics_dt=dt),
    "jump_floor_down": lambda robot, d, dt: scenarios.run_jump(robot, d, ground_offset=-0.02, plots=False,
                                                               progress=False, physics_dt=dt),
    "step": lambda robot, d, dt: scenarios.run_step(robot, d, plots=False, progress=False, physics_dt=dt),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, default=None, help="physics timestep, s [default: the model's]")
    ap.add_argument("--solver", choices=("newton", "cg", "pgs"), help="MuJoCo's constraint solver")
    ap.add_argument("--iterations", type=int, help="the solver's iterations")
    ap.add_argument("--tolerance", type=float, help="the solver's tolerance")
    ap.add_argument("--cone", choices=("pyramidal", "elliptic"), help="the friction cone")
    ap.add_argument("--only", nargs="*", choices=tuple(RUNS), help="these runs only")
    ap.add_argument("--json", help="also write the verdicts to this file")
    a = ap.parse_args(argv)

    def sim_with_options(*args, **kw):
        sim = MujocoSim(*args, **kw)
        opt = sim.model.opt
        if a.solver:
            opt.solver = getattr(mujoco.mjtSolver, "mjSOL_" + a.solver.upper())
        if a.iterations:
            opt.iterations = a.iterations
        if a.tolerance is not None:
            opt.tolerance = a.tolerance
        if a.cone:
            opt.cone = getattr(mujoco.mjtCone, "mjCONE_" + a.cone.upper())
        return sim

    robot = load_robot("hoap1")
    out, failed = {}, []
    with mock.patch.object(scenarios, "MujocoSim", sim_with_options), tempfile.TemporaryDirectory() as tmp:
        for name, run in RUNS.items():
            if a.only and name not in a.only:
                continue
            res = run(robot, Path(tmp) / name, a.dt)
            m = res.metrics
            targets = {k: v["value"] for k, v in m.get("targets", {}).items()}
            bad = [k for k, v in m.get("targets", {}).items() if not v["ok"]]
            out[name] = {"verdict": m.get("verdict"), "status": res.status, "realtime_factor": m.get("realtime_factor"),
                         "targets": targets, "failed": bad}
            vals = ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in targets.items())
            print(f"{name:16s} {m.get('verdict', '?'):4s} {m.get('realtime_factor') or 0:5.1f}x  {vals}"
                  + (f"   FAILED: {', '.join(bad)}" if bad else ""), flush=True)
            if m.get("verdict") != "pass":
                failed.append(name)
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2) + "\n")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
