"""Jump sweeps behind docs/jump.md (a study, not a test).

    .venv/bin/python bench/sweep_jump.py grid     # z_H 0.02-0.08 m x z_d 0.03-0.07 m
    .venv/bin/python bench/sweep_jump.py offset   # unknown floor -0.02 ... +0.02 m
    .venv/bin/python bench/sweep_jump.py noise    # base-velocity noise x sensing delay

One line per case: the parameters, the status and the main metrics, or the refusal message.
"""

import itertools
import json
import sys
import tempfile

from viip.sim.scenarios import run_jump
from viip.feasibility import InfeasibleMotion, check_jump
from viip.model.loading import load_robot

KEYS = ("apex_error_m", "liftoff_velocity_mps", "planned_liftoff_velocity_mps", "landing_depth_error_m",
        "settle_time_s", "zmp_margin_min_m", "com_horizontal_drift_m", "tau_clip_ticks", "peak_grf_filtered_bw",
        "model_peak_grf_bw", "peak_grf_bw", "reflight", "foot_lift_after_touchdown")


def cases(mode):
    if mode == "grid":
        return [dict(jump_height=h, stoop_depth=d)
                for h, d in itertools.product([0.02, 0.035, 0.05, 0.065, 0.08], [0.03, 0.04, 0.05, 0.06, 0.07])]
    if mode == "offset":
        return [dict(ground_offset=o) for o in (-0.02, -0.01, 0.01, 0.02)]
    if mode == "noise":
        return [dict(base_vel_noise=n, delay=d) for n, d in
                [(0.01, 0.002), (0.03, 0.002), (0.1, 0.002), (0.01, 0.005), (0.01, 0.01), (0.01, 0.02),
                 (0.03, 0.005), (0.05, 0.01)]]
    raise SystemExit(f"mode: got {mode!r}; must be grid, offset or noise")


def main(mode):
    robot = load_robot("hoap1")
    for c in cases(mode):
        z_d = c.get("stoop_depth", 0.05)
        try:
            check_jump(robot, 0.22, z_d, c.get("jump_height", 0.05), z_d, 0.22, c.get("ground_offset", 0.0))
        except InfeasibleMotion as exc:
            print(json.dumps(c), "REFUSED:", exc, flush=True)
            continue
        with tempfile.TemporaryDirectory() as td:
            res = run_jump(robot, td, plots=False, progress=False, **c)
        m = res.metrics
        print(json.dumps(c), res.status,
              {k: round(m[k], 4) if isinstance(m.get(k), float) else m.get(k) for k in KEYS}, flush=True)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "grid")
