"""A/B of the closed loop's real-time factor between two source trees (e.g. an old commit's
worktree, its extensions built there, and this one): the default jump (hoap1, compiled
harness) in back-to-back pairs, each pair's order alternated, one process per tree and
pair (one jump to warm up, then ``--jumps`` timed); prints each tree's median and best, and
the median of the pairs' ratios, which is what to read on a machine whose speed moves.

    .venv/bin/python tools/loop_ab.py OLD_SRC NEW_SRC [--pairs 8] [--physics fast] [--estimator ekf]

``--old-reference-loop`` runs the first tree on the runner's own loop (``runner.COMPILED_LOOP``
off): ``tools/loop_ab.py src src --old-reference-loop`` measures the compiled loop.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import json, sys
from viip.bench.loop import jump_realtime
from viip.model.loading import load_robot
kw = json.loads(sys.argv[1])
if kw.pop("reference_loop", False):
    from viip.sim import runner
    runner.COMPILED_LOOP = False
robot = load_robot("hoap1")
jump_realtime(robot, True, **kw)
print(json.dumps([jump_realtime(robot, True, **kw)["realtime_factor"] for _ in range(int(sys.argv[2]))]))
"""


def _factors(src: Path, kw: dict, jumps: int) -> list[float]:
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(kw), str(jumps)], env=env, capture_output=True,
                         text=True)
    if out.returncode != 0:
        raise SystemExit(f"loop_ab: the jump failed in {src}: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="the first tree's src folder")
    ap.add_argument("new", type=Path, help="the second tree's src folder")
    ap.add_argument("--pairs", type=int, default=8)
    ap.add_argument("--jumps", type=int, default=2, help="timed jumps a process")
    ap.add_argument("--physics", default="model", help="a preset of viip.sim.physics.PHYSICS")
    ap.add_argument("--estimator", default="ideal", choices=("ideal", "ekf"))
    ap.add_argument("--old-reference-loop", action="store_true",
                    help="the first tree on the runner's own loop (runner.COMPILED_LOOP off)")
    a = ap.parse_args(argv)
    for name in ("old", "new"):
        if not (getattr(a, name) / "viip" / "__init__.py").is_file():
            ap.error(f"{name}: got {getattr(a, name)}; must be a src folder holding viip/")
    if a.pairs < 1 or a.jumps < 1:
        ap.error(f"--pairs and --jumps: got {a.pairs} and {a.jumps}; must be >= 1")
    kw = {"physics": a.physics, "estimator": a.estimator}
    got = {"old": [], "new": []}
    ratios = []
    for k in range(a.pairs):
        med = {}
        for name in (("old", "new") if k % 2 == 0 else ("new", "old")):
            f = _factors(getattr(a, name), dict(kw, reference_loop=a.old_reference_loop and name == "old"), a.jumps)
            got[name] += f
            med[name] = statistics.median(f)
        ratios.append(med["new"] / med["old"])
        print(f"pair {k + 1}: old {med['old']:.2f}x, new {med['new']:.2f}x", file=sys.stderr)
    for name, f in got.items():
        print(f"{name}: median {statistics.median(f):.2f}x, best {max(f):.2f}x ({len(f)} jumps)")
    print(f"new / old, per pair: median {statistics.median(ratios):.3f} ({', '.join(f'{r:.2f}' for r in ratios)})")


if __name__ == "__main__":
    main()
