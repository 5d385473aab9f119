"""Throughput of viip sweep: the same jump cells serially in one process, on the local pool
with 1 and 2 workers, and on a local Ray instance with 2 CPUs; the rates and whether the
metrics agree bit for bit (a study, not a test).

    .venv/bin/python bench/sweep_throughput.py [--cells 40] [--repeat 2] [--no-ray] [--out DIR]

Each line: the backend, the wall time of the whole command (imports, workers' start, tables
and pictures included), the cells per second over that, the steady rate (first cell handed
out to last row, as summary.md says it), and the load average before and after.
"""

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: a serial run of the same cells: one process, one BLAS thread, the cells one after another
SERIAL = r"""
import json, sys, time
from pathlib import Path
from viip.cli.parser import build_parser
from viip.sweep.cell import run_cell, warm
from viip.sweep.spec import load_spec
spec = load_spec(sys.argv[1], build_parser())
out = Path(sys.argv[2])
warm(build_parser)
t0 = time.perf_counter()
rows = []
for c in spec.cells:
    d = out / "cells" / c.id
    rows.append(run_cell({"index": c.index, "id": c.id, "argv": c.argv(spec.motion) + ["--quiet", f"--out={d}",
                          "--no-plots"], "out": str(d)}, build_parser))
wall = time.perf_counter() - t0
(out / "rows.json").write_text(json.dumps(rows))
print(json.dumps({"steady_s": wall}))
"""


def spec_text(n: int) -> str:
    """n feasible jump cells: jump heights x sensing noise (every cell runs to its end)."""
    heights = [0.03, 0.035, 0.04, 0.045, 0.05]
    k = max(1, n // len(heights))
    noise = [round(0.001 * i, 6) for i in range(k)]
    return (f'motion = "jump"\ndescription = "throughput: {len(heights) * k} jumps"\n'
            '[options]\nestimator = "ideal"\n[axes]\n'
            f"jump-height = {heights}\nbase-vel-noise = {noise}\n")


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = str(SRC) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    e.update({"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
    return e


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def cpu_busy() -> float:
    """Core-seconds this machine has been busy (/proc/stat: user, nice, system, irq, softirq;
    guest time is inside user, steal is the host's)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return (v[0] + v[1] + v[2] + v[5] + v[6]) / os.sysconf("SC_CLK_TCK")


def wait_quiet(limit: float, most: float = 600.0) -> float:
    """Wait (at most ``most`` s) until two 3 s samples in a row see less than ``limit`` cores
    busy; returns the last sample."""
    t0, calm, busy = time.monotonic(), 0, 0.0
    while time.monotonic() - t0 < most:
        b0 = cpu_busy()
        time.sleep(3.0)
        busy = (cpu_busy() - b0) / 3.0
        calm = calm + 1 if busy < limit else 0
        if calm >= 2:
            break
    return busy


def own_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def rows_of(d: Path) -> dict:
    if (d / "rows.json").exists():
        rows = json.loads((d / "rows.json").read_text())
    else:
        rows = [json.loads(x) for x in (d / "cells.jsonl").read_text().splitlines()]
    timing = ("wall_time_s", "realtime_factor")
    return {r["id"]: (r["status"], {k: v for k, v in r["metrics"].items() if k not in timing}) for r in rows}


def run(kind: str, spec: Path, out: Path) -> dict:
    before = load()
    busy0, own0 = cpu_busy(), own_cpu()
    t0 = time.perf_counter()
    if kind == "serial":
        r = subprocess.run([sys.executable, "-c", SERIAL, str(spec), str(out)], env=env(), capture_output=True,
                           text=True, check=True)
        steady = json.loads(r.stdout.strip().splitlines()[-1])["steady_s"]
    else:
        extra = {"w1": ["--workers", "1"], "w2": ["--workers", "2"], "ray2": ["--ray", "auto", "--workers", "2"]}[kind]
        subprocess.run([sys.executable, "-m", "viip.cli", "sweep", str(spec), "--out", str(out), "--quiet", *extra],
                       env=env(), capture_output=True, text=True, check=True)
        s = json.loads((out / "sweep.json").read_text())["sessions"][-1]
        steady = s["elapsed_s"] - (s["workers_ready_s"] or 0.0)  # from the workers' first cell on
    wall = time.perf_counter() - t0
    others = max(0.0, (cpu_busy() - busy0) - (own_cpu() - own0)) / wall  # cores busy with other work
    n = len(rows_of(out))
    return {"kind": kind, "cells": n, "wall_s": wall, "rate": n / wall, "steady_rate": n / steady,
            "load_before": before, "load_after": load(), "others_cores": others}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--out", default=None)
    ap.add_argument("--quiet-below", type=float, default=None,
                    help="before each run wait for a quiet machine (fewer busy cores than this) and redo a run "
                         "during which other work used more (up to 3 tries)")
    a = ap.parse_args()
    base = Path(a.out or tempfile.mkdtemp(prefix="viip-throughput-"))
    base.mkdir(parents=True, exist_ok=True)
    spec = base / "throughput.toml"
    spec.write_text(spec_text(a.cells))
    kinds = ["serial", "w1", "w2"] + ([] if a.no_ray else ["ray2"])
    results = []
    for rep in range(a.repeat):
        for kind in kinds:
            out = base / f"{kind}-{rep}"
            for attempt in range(3 if a.quiet_below else 1):
                if a.quiet_below:
                    wait_quiet(a.quiet_below)
                if out.exists():
                    shutil.rmtree(out)
                res = run(kind, spec, out)
                # Ray's own daemons and workers are not this process' children: their CPU reads as others'
                if not a.quiet_below or kind == "ray2" or res["others_cores"] < a.quiet_below:
                    break
                print(f"{kind:6s} rep {rep}: others used {res['others_cores']:.2f} cores; again", flush=True)
            results.append(res)
            print(f"{kind:6s} rep {rep}: {res['cells']} cells in {res['wall_s']:6.1f} s = {res['rate']:.3f} cells/s "
                  f"(steady {res['steady_rate']:.3f}); others used {res['others_cores']:.2f} cores; load "
                  f"{res['load_before']} -> {res['load_after']}", flush=True)
    ref = rows_of(base / "serial-0")
    for rep in range(a.repeat):
        for kind in kinds:
            same = rows_of(base / f"{kind}-{rep}") == ref
            print(f"metrics of {kind}-{rep} {'identical to' if same else 'DIFFER from'} serial-0")
    for rep in range(a.repeat):  # paired: the runs of one repetition, back to back
        r = {x["kind"]: x for x in results[rep * len(kinds):(rep + 1) * len(kinds)]}
        line = f"rep {rep}: w1/serial {r['w1']['rate'] / r['serial']['rate']:.3f} (steady " \
               f"{r['w1']['steady_rate'] / r['serial']['steady_rate']:.3f}), w2/w1 {r['w2']['rate'] / r['w1']['rate']:.2f}"
        if "ray2" in r:
            line += f", ray2/w1 {r['ray2']['rate'] / r['w1']['rate']:.2f} (steady " \
                    f"{r['ray2']['steady_rate'] / r['w1']['steady_rate']:.2f})"
        print(line + f"; others used up to {max(x['others_cores'] for x in r.values()):.2f} cores")
    best = {k: max(r["rate"] for r in results if r["kind"] == k) for k in kinds}
    steady = {k: max(r["steady_rate"] for r in results if r["kind"] == k) for k in kinds}
    print("best whole-command rates:", {k: round(v, 3) for k, v in best.items()})
    print(f"w1 / serial (steady): {steady['w1'] / steady['serial']:.3f}; w1 / serial (whole): "
          f"{best['w1'] / best['serial']:.3f}")
    print(f"w2 / w1: {best['w2'] / best['w1']:.2f}" + ("" if a.no_ray else f"; ray2 / w1: {best['ray2'] / best['w1']:.2f}"))
    (base / "throughput.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
