"""docs/robustness.md from the sweeps in bench/robustness/ (a study, not a test).

    .venv/bin/python bench/robustness.py [--out runs/robustness] [--workers N | --ray auto] [--resume] [--only NAME]

Runs ``viip sweep`` on every spec (or finishes them with --resume), then writes
docs/robustness.md -- the success and survival grids, the largest disturbance each row
survives -- and copies each sweep's heatmap to docs/img/robustness/.
"""

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from viip.cli.parser import build_parser  # noqa: E402
from viip.sweep.cell import RAN  # noqa: E402
from viip.sweep.folder import read_rows  # noqa: E402
from viip.sweep.spec import load_spec  # noqa: E402
from viip.sweep.table import tally, text  # noqa: E402

SPECS = ROOT / "bench" / "robustness"
DOC = ROOT / "docs" / "robustness.md"
IMG = ROOT / "docs" / "img" / "robustness"
ORDER = ("jump_noise_delay", "jump_push_lateral", "jump_push_forward", "jump_floor", "jump_model", "jump_com",
         "stand_push", "stand_push_nostep")


def run_sweeps(out: Path, names, extra) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    took = {}
    for name in names:
        t0 = time.perf_counter()
        argv = [sys.executable, "-m", "viip.cli", "sweep", str(SPECS / f"{name}.toml"), "--out", str(out / name),
                *extra]
        if (out / name / ".viip-sweep").exists() and "--resume" not in extra:
            argv.append("--resume")
        r = subprocess.run(argv, env=env)
        if r.returncode not in (0, 1):
            sys.exit(f"viip sweep {name}: exit {r.returncode}")
        took[name] = time.perf_counter() - t0
    return took


def pairs(spec, rows, **fixed):
    return [(c, rows[c.id]) for c in spec.cells if c.id in rows and all(c.options.get(k) == v for k, v in fixed.items())]


def mark(t) -> str:
    if not t["cells"]:
        return "–"
    if not t["ran"]:
        return "refused" if t["refused"] else "failed"
    return f"{t['survived']}/{t['ran']} · {t['passed']}/{t['ran']}"


def grid(spec, rows, a, b) -> list[str]:
    """Rows: the values of a; columns: those of b; each 'survived/ran · passed/ran'."""
    out = [f"| {a} \\ {b} | " + " | ".join(text(v) for v in spec.axes[b]) + " |", "|---|" + "---|" * len(spec.axes[b])]
    for va in spec.axes[a]:
        out.append(f"| {text(va)} | " + " | ".join(mark(tally(pairs(spec, rows, **{a: va, b: vb})))
                                                 for vb in spec.axes[b]) + " |")
    return out


def column(spec, rows, a) -> list[str]:
    out = [f"| {a} | survived · passed | apex error (mm) | settle (s) |", "|---|---|---|---|"]
    for v in spec.axes[a]:
        ps = pairs(spec, rows, **{a: v})
        ran = [r for _, r in ps if r["status"] in RAN]
        apex = [r["metrics"].get("apex_error_m") for r in ran]
        settle = [r["metrics"].get("settle_time_s") for r in ran]
        f = lambda xs, k=1.0: ", ".join("–" if x is None else f"{x * k:.3g}" for x in xs) or "–"  # noqa: E731
        out.append(f"| {text(v)} | {mark(tally(ps))} | {f(apex, 1e3)} | {f(settle)} |")
    return out


#: how to read a section (what the cells measure, not what they found)
NOTES = {
    "jump_noise_delay": "The noise is white, on the base velocity the controller is given (`NoisyTruth`), its "
                        "seed derived per cell from the spec's; the delay holds the whole measurement back by "
                        "whole control periods.",
    "jump_push_lateral": "Push times against the jump's phases: stoop 0-0.69 s, lift-off thrust 0.69-0.77 s, "
                         "flight 0.77-0.97 s (apex 0.87 s), landing and standing after 0.97 s.",
    "jump_floor": "The floor moves at the apex; a cell the limits refuse (the landing's knee torque onto the "
                  "lower floor) is *refused*.",
    "jump_model": "The controller keeps hoap1's nominal model; the log's `mass` is the controller's, so the "
                  "landing force is read in nominal body weights and a heavier simulated robot lands harder "
                  "than the plan (`peak_grf_filtered_error`).",
    "jump_com": "The simulated robot's COG displaced from the controller's (x forward, y left), through the "
                "trunk's mass centre.",
    "stand_push": "A 10 ms push at the torso at t = 1 s, in degrees counter-clockwise from +x (90: the robot's "
                  "left); the targets are read 2 s after it (after the last touchdown when it stepped; a stand "
                  "that stepped is judged by docs/step.md's rows: COG within 2 mm of its reference over the "
                  "final soles, no sole slipping more than 5 mm).",
    "stand_push_nostep": "The same cells as the stand with steps, with `--max-steps 0` (the stand rejects the "
                         "push by its ZMP manipulation alone).",
}
NOTES["jump_push_forward"] = NOTES["jump_push_lateral"]

#: per spec: (the axis held, the axis scanned, the undisturbed value the scan starts from)
SCAN = {"jump_noise_delay": ("delay", "base-vel-noise", 0.0), "jump_push_lateral": ("push-time", "push", 0.2),
        "jump_push_forward": ("push-time", "push", 0.2), "jump_floor": ("jump-height", "ground-offset", 0.0),
        "jump_model": ("sim-friction", "sim-mass-scale", 1.0), "stand_push": ("push-dir", "push", 0.5),
        "stand_push_nostep": ("push-dir", "push", 0.5)}


def span(spec, rows, held, scan, start, what) -> list[str]:
    """For each value of ``held``: the values of ``scan`` around ``start`` over which every cell
    (every seed) ``what`` (survived / passed), and the first on each side where one does not."""
    vals = sorted(spec.axes[scan])
    k0 = vals.index(start)
    out = []
    for h in spec.axes[held]:
        def ok(v):
            t = tally(pairs(spec, rows, **{held: h, scan: v}))
            return bool(t["ran"]) and t[what] == t["ran"]
        if not ok(start):
            out.append(f"- {held} {text(h)}: none (not even {scan} {text(start)})")
            continue
        lo = hi = k0
        while lo > 0 and ok(vals[lo - 1]):
            lo -= 1
        while hi < len(vals) - 1 and ok(vals[hi + 1]):
            hi += 1
        def edge(v):
            t = tally(pairs(spec, rows, **{held: h, scan: v}))
            return text(v) + (" refused" if t["refused"] == t["cells"] else "")
        edges = [edge(vals[k]) for k in (lo - 1, hi + 1) if 0 <= k < len(vals)]
        rng = text(vals[hi]) if lo == hi == 0 else f"{text(vals[lo])} … {text(vals[hi])}"
        out.append(f"- {held} {text(h)}: {scan} {rng}" + (f" (next: {', '.join(edges)})" if edges else " (all)"))
    return out


def section(name, spec, rows, took) -> list[str]:
    t = tally(pairs(spec, rows))
    out = ["", f"## {spec.description}", "",
           f"`bench/robustness/{name}.toml`: {len(spec.cells)} cells, {t['ran']} ran ({t['survived']} survived, "
           f"{t['passed']} passed), {t['refused']} refused, {t['failed']} failed"
           + (f"; {took[name]:.0f} s." if name in took else ".")]
    if name in NOTES:
        out.append(NOTES[name])
    missed = {}
    for _, r in pairs(spec, rows):
        if r["status"] in RAN:
            for k, v in r["metrics"].items():
                if k.startswith("targets.") and k.endswith(".ok") and v is False:
                    missed[k[8:-3]] = missed.get(k[8:-3], 0) + 1
    if missed:
        out.append("Targets missed by the cells that ran: " + ", ".join(
            f"`{k}` {n}" for k, n in sorted(missed.items(), key=lambda kv: -kv[1])) + ".")
    ax = spec.plot_axes
    if len(ax) == 2:
        a, b = ax
        out += ["", "Each cell: *survived/ran · passed/ran*.", ""] + grid(spec, rows, a, b)
        if name in SCAN:
            held, scan, start = SCAN[name]
            for what in ("survived", "passed"):
                out += ["", f"Where every cell {what}, per {held}:", ""] + span(spec, rows, held, scan, start, what)
        out += ["", f"![{name}](img/robustness/{name}.png)"]
    else:
        out += [""] + column(spec, rows, ax[0])
    return out


def contains(out: Path, stepping: str, standing: str) -> list[str]:
    """Whether every push the stand survives without steps it also survives with them (the
    two specs hold the same cells but for --max-steps): the cells where it does not."""
    maps = {}
    for name in (stepping, standing):
        spec = load_spec(SPECS / f"{name}.toml", build_parser())
        rows = read_rows(out / name, spec)
        maps[name] = {(c.options["push-dir"], c.options["push"]): rows[c.id]["status"] == "ok"
                      for c in spec.cells if c.id in rows and rows[c.id]["status"] in RAN}
    both = sorted(set(maps[stepping]) & set(maps[standing]))
    lost = [k for k in both if maps[standing][k] and not maps[stepping][k]]
    gained = [k for k in both if maps[stepping][k] and not maps[standing][k]]
    head = (f"**The map with steps contains the map without** ({len(both)} cells in both; steps save "
            f"{len(gained)} pushes the stand alone does not survive)." if not lost else
            f"**The map with steps does not contain the map without**: {len(lost)} of {len(both)} pushes survived "
            "without steps fall with them: " + ", ".join(f"{text(d)} deg {text(p)} N s" for d, p in lost) + ".")
    return ["", head]


def write_doc(out: Path, names, took) -> None:
    IMG.mkdir(parents=True, exist_ok=True)
    from viip import __version__
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    lines = ["# Robustness of hoap1's jump and stand", "",
             f"Generated by `bench/robustness.py` from the sweep specs in `bench/robustness/` (`viip sweep`, "
             f"docs/sweeps.md), viip {__version__} at {commit or '?'}, on {time.strftime('%Y-%m-%d')}"
             + (f", {sum(took.values()) / 60:.1f} min on 2 cores" if took else "") + ". Every cell is a "
             "`viip jump` or `viip stand` with the defaults (hoap1) on the ideal estimator (the simulator's "
             "truth: `estimator = \"ideal\"` in every spec) but for the options its sweep varies. "
             "Regenerate with `python bench/robustness.py`.", "",
             "*survived*: the run's status is ok (no fall, divergence or refused measurement, to the end of the "
             "run); *passed*: its verdict is pass (every target of docs/log-format.md's table met: apex, lift-off "
             "speed, no re-flight or foot lift, settled within 1 s, landing force within 15 % of Eq. 12, ZMP "
             "inside the soles; the stand's COG back within 1 mm 2 s after the push and no foot lifted). "
             "*refused*: the command refused the cell before running it (the robot's limits), as `viip` would."]
    for name in names:
        spec = load_spec(SPECS / f"{name}.toml", build_parser())
        rows = read_rows(out / name, spec)
        lines += section(name, spec, rows, took)
        if name == "stand_push_nostep" and "stand_push" in names:
            lines += contains(out, "stand_push", "stand_push_nostep")
        src = out / name / "heatmap.png"
        if src.exists():
            shutil.copyfile(src, IMG / f"{name}.png")
    DOC.write_text("\n".join(lines) + "\n")
    print(f"wrote {DOC}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "runs" / "robustness"))
    ap.add_argument("--workers", default=None)
    ap.add_argument("--ray", default=None)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--only", action="append", default=None)
    ap.add_argument("--doc-only", action="store_true", help="write the doc from the sweeps already in --out")
    a = ap.parse_args()
    names = a.only or list(ORDER)
    extra = ["--quiet"] + (["--workers", a.workers] if a.workers else []) + (["--ray", a.ray] if a.ray else []) \
        + (["--resume"] if a.resume else [])
    out = Path(a.out)
    import json
    saved = out / "took.json"
    took = json.loads(saved.read_text()) if saved.exists() else {}
    if not a.doc_only:
        took.update(run_sweeps(out, names, extra))
        saved.write_text(json.dumps(took))
    write_doc(out, list(ORDER) if a.doc_only or not a.only else names, took)


if __name__ == "__main__":
    main()
