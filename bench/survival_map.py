"""Survival maps of `viip stand` (hoap1) over push directions and impulses, with reactive
steps and without (a study, not a test).

    PYTHONPATH=src .venv/bin/python bench/survival_map.py [--impulses 1 1.5 2 2.5 3 3.5 4]
        [--every 30] [--jobs 2] [--json docs/img/survival.json] [--png docs/img/survival.png]

For each direction (degrees, world frame, counter-clockwise from +x, every ``--every``) and
impulse (N s, at the torso, 1 s into a 3.5 s stand) it runs the stand twice, with
``max_steps`` 4 and 0, and records whether it survived (status ok) and how many steps it
took. A push survives with steps when it ends standing (status ok); the map of the same
build without steps is drawn beside it, and the script says whether the stepping map
contains the other (every push survived without steps also survived with them).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src"))


def trial(args):
    direction, impulse, max_steps = args
    from viip.model.loading import load_robot
    from viip.sim.scenarios import run_stand
    robot = load_robot("hoap1")
    with tempfile.TemporaryDirectory() as td:
        res = run_stand(robot, td, duration=3.5, push=impulse, push_time=1.0, push_dir=str(direction),
                        max_steps=max_steps, plots=False, progress=False)
    m = res.metrics
    return {"direction": direction, "impulse": impulse, "max_steps": max_steps, "ok": res.status == "ok",
            "status": res.status, "steps": m.get("steps_taken") or 0, "verdict": m.get("verdict"),
            "final_com_error_m": m.get("final_com_error_m"), "sole_slip_max_m": m.get("sole_slip_max_m")}


def draw(results, directions, impulses, path):
    import numpy as np
    from matplotlib.figure import Figure
    fig = Figure(figsize=(11, 5.2), layout="constrained")
    for k, (ms, title) in enumerate(((0, "without steps (--max-steps 0)"), (4, "with reactive steps (--max-steps 4)"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="polar")
        for r in results:
            if r["max_steps"] != ms:
                continue
            th = np.radians(r["direction"])
            colour = "C2" if r["ok"] else "C3"
            marker = "o" if r["steps"] == 0 else "s"
            ax.plot([th], [r["impulse"]], marker, color=colour, ms=7, alpha=0.9)
            if r["ok"] and r["steps"]:
                ax.annotate(str(r["steps"]), (th, r["impulse"]), fontsize=6, ha="center", va="center", color="w")
        ax.set_rlim(0, max(impulses) + 0.3)
        ax.set_title(title, fontsize=10)
        ax.set_thetagrids(list(range(0, 360, 30)))
    fig.suptitle("hoap1 stand, a 10 ms push at the torso 1 s in. Green survived, red fell; squares stepped (the\n"
                 "number of steps). Radius: impulse (N s); angle: push direction (90 = +y, the robot's left)", fontsize=9)
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--impulses", type=float, nargs="+", default=[1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0])
    ap.add_argument("--every", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", default=None)
    ap.add_argument("--png", default=None)
    args = ap.parse_args(argv)
    directions = [round(d, 6) for d in [k * args.every for k in range(int(round(360 / args.every)))]]
    cases = [(d, j, ms) for d in directions for j in args.impulses for ms in (4, 0)]
    with ProcessPoolExecutor(args.jobs) as ex:
        results = list(ex.map(trial, cases))
    ok = {(r["direction"], r["impulse"], r["max_steps"]): r["ok"] for r in results}
    missing = [(d, j) for d in directions for j in args.impulses if ok[d, j, 0] and not ok[d, j, 4]]
    for d in directions:
        row = " ".join(f"{j:g}:{'S' if ok[d, j, 4] else '-'}{'s' if ok[d, j, 0] else '-'}" for j in args.impulses)
        best = max([j for j in args.impulses if ok[d, j, 4]], default=0.0)
        best0 = max([j for j in args.impulses if ok[d, j, 0]], default=0.0)
        print(f"{d:5.0f} deg: {row}   largest survived: {best:g} N s with steps, {best0:g} without", flush=True)
    print("the stepping map contains the no-step map" if not missing else f"NOT contained: {missing}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"directions": directions, "impulses": args.impulses, "results": results,
                       "contains": not missing, "not_contained": missing}, f, indent=1)
    if args.png:
        draw(results, directions, args.impulses, args.png)


if __name__ == "__main__":
    main()
