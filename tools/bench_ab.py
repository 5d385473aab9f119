"""Interleaved A/B of `viip bench` tick rows between two source trees (e.g. an old commit's
worktree and this one): runs `viip bench --quick --json` alternately from each tree, then
prints the median over runs of each row's median and p99, and the change.

    .venv/bin/python tools/bench_ab.py OLD_SRC NEW_SRC [--runs 5] [--full]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def _rows(res: dict) -> dict:
    """{row name: (median, p99)} of the tick table of a bench JSON (old and new layouts)."""
    out = {}
    ticks = res.get("viip_tick_us") or {}
    for robot, cases in ticks.items():
        for case, st in cases.items():
            if isinstance(st, dict) and "median" in st:
                out[f"{robot} / {case}"] = (st["median"], st.get("p99", float("nan")))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--full", action="store_true")
    a = ap.parse_args(argv)
    got = {"old": [], "new": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.runs):
            for which in ("old", "new"):
                src = getattr(a, which)
                js = Path(tmp) / f"{which}-{r}.json"
                env = dict(os.environ, PYTHONPATH=src, OMP_NUM_THREADS="1")
                cmd = [sys.executable, "-m", "viip.cli", "bench", "--json", str(js)] + ([] if a.full else ["--quick"])
                subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, cwd=tmp)
                got[which].append(_rows(json.loads(js.read_text())))
                print(f"run {r + 1}/{a.runs} {which}: " + ", ".join(f"{k} {v[0]:.2f}" for k, v in got[which][-1].items()),
                      file=sys.stderr, flush=True)
    print("| row | old median / p99 (us) | new median / p99 (us) | change of the median |")
    print("|---|---|---|---|")
    for row in got["old"][0]:
        if row not in got["new"][0]:
            continue
        o = np.median([g[row] for g in got["old"]], axis=0)
        n = np.median([g[row] for g in got["new"]], axis=0)
        print(f"| {row} | {o[0]:.2f} / {o[1]:.1f} | {n[0]:.2f} / {n[1]:.1f} | {100 * (n[0] / o[0] - 1):+.1f} % |")


if __name__ == "__main__":
    main()
