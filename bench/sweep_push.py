"""Largest torso push `viip stand` survives, per direction (bisection; a study, not a test).

    .venv/bin/python bench/sweep_push.py +y -y +x -x

For each direction prints the largest impulse (N s) with status "ok" and the largest with
no foot lifting, each bracketed by the first failing value.
"""

import sys
import tempfile

from viip.sim.scenarios import run_stand
from viip.model.loading import load_robot


def trial(robot, impulse, direction):
    with tempfile.TemporaryDirectory() as td:
        res = run_stand(robot, td, duration=3.5, push=impulse, push_dir=direction, plots=False, progress=False)
        return res.status == "ok", bool(res.metrics.get("foot_lifted"))


def main(directions):
    robot = load_robot("hoap1")
    for d in directions:
        for crit in ("survive", "nolift"):
            lo, hi = 0.0, 4.0
            for _ in range(7):
                mid = 0.5 * (lo + hi)
                ok, lifted = trial(robot, mid, d)
                good = ok if crit == "survive" else (ok and not lifted)
                lo, hi = (mid, hi) if good else (lo, mid)
            print(f"{d} {crit}: largest {lo:.3f} N s (first failing {hi:.3f})", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or ["+y", "-y", "+x", "-x"])
