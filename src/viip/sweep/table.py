"""A sweep's tables, rewritten whole (atomically) as cells finish: results.csv, one row a
finished cell (its options, status, verdict, reason, every metric), and summary.md (the
counts, the success rates per axis value and over two axes, the refusals and failures).

*Passed* is the cell's verdict ``pass`` (every target of the motion met); *survived* is
the run's status ``ok`` (it ran to its end: no fall, divergence or fault). Rates are over
the cells that ran; refused and failed cells are counted apart.
"""

from __future__ import annotations

import csv
import io
import json
import math
import statistics

from ..files import atomic_write
from .cell import RAN
from .motions import MOTIONS

FIRST = ("index", "cell")
AFTER = ("status", "verdict", "reason", "wall_s", "node")


def text(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def option_columns(spec) -> list[str]:
    cols: list[str] = []
    for c in spec.cells:
        for k in c.options:
            if k not in cols:
                cols.append(k)
    return cols


def results_csv(spec, rows: dict) -> str:
    """results.csv's text: the finished cells in index order."""
    done = [(c, rows[c.id]) for c in spec.cells if c.id in rows]
    opts = option_columns(spec)
    metrics = sorted({k for _, r in done for k in r.get("metrics", {})})
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(FIRST) + opts + list(AFTER) + metrics)
    for c, r in done:
        w.writerow([c.index, c.id] + [text(c.options.get(k)) for k in opts] + [text(r.get(k)) for k in AFTER]
                   + [text(r.get("metrics", {}).get(k)) for k in metrics])
    return buf.getvalue()


def tally(pairs) -> dict:
    """Counts of (cell, row) pairs: ran, passed, survived, refused, failed."""
    out = {"cells": 0, "ran": 0, "passed": 0, "survived": 0, "refused": 0, "failed": 0}
    for _, r in pairs:
        out["cells"] += 1
        s = r.get("status")
        if s in RAN:
            out["ran"] += 1
            out["passed"] += r.get("verdict") == "pass"
            out["survived"] += s == "ok"
        elif s == "refused":
            out["refused"] += 1
        else:
            out["failed"] += 1
    return out


def by_value(spec, rows: dict, axis: str) -> list[tuple]:
    """[(value, [(cell, row), ...])] for each value of ``axis``, finished cells only."""
    return [(v, [(c, rows[c.id]) for c in spec.cells if c.id in rows and c.options.get(axis) == v])
            for v in spec.axes[axis]]


def rate(k: int, n: int) -> str:
    return f"{100.0 * k / n:.0f} %" if n else "–"


def _median(pairs, key):
    vals = [r.get("metrics", {}).get(key) for _, r in pairs if r.get("status") in RAN]
    vals = [float(v) for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]
    return f"{statistics.median(vals):.4g}" if vals else "–"


def axis_table(spec, rows: dict, axis: str) -> list[str]:
    keys = MOTIONS[spec.motion].key_metrics
    head = f"| {axis} | ran | passed | survived | refused | failed |" + "".join(f" median {k} |" for k in keys)
    lines = [head, "|" + "---|" * (6 + len(keys))]
    for v, pairs in by_value(spec, rows, axis):
        t = tally(pairs)
        lines.append(f"| {text(v)} | {t['ran']} | {rate(t['passed'], t['ran'])} | {rate(t['survived'], t['ran'])} | "
                     f"{t['refused']} | {t['failed']} |" + "".join(f" {_median(pairs, k)} |" for k in keys))
    return lines


def grid_table(spec, rows: dict, a: str, b: str, what: str = "passed") -> list[str]:
    """Rows: values of ``a``; columns: values of ``b``; each cell 'passed/ran' (or survived)."""
    lines = [f"| {a} \\ {b} | " + " | ".join(text(v) for v in spec.axes[b]) + " |",
             "|---|" + "---|" * len(spec.axes[b])]
    for va in spec.axes[a]:
        cells = []
        for vb in spec.axes[b]:
            pairs = [(c, rows[c.id]) for c in spec.cells if c.id in rows and c.options.get(a) == va
                     and c.options.get(b) == vb]
            t = tally(pairs)
            cells.append(f"{t[what]}/{t['ran']}" if t["ran"] else ("refused" if t["refused"] else "–"))
        lines.append(f"| {text(va)} | " + " | ".join(cells) + " |")
    return lines


def summary_md(spec, rows: dict, info: dict) -> str:
    """summary.md's text; ``info``: state (complete, running, stopped), reason, backend,
    out, elapsed_s, cells_run (this session)."""
    pairs = [(c, rows[c.id]) for c in spec.cells if c.id in rows]
    t = tally(pairs)
    n = len(spec.cells)
    axes = " × ".join(f"{k} ({len(v)})" for k, v in spec.axes.items() if k in spec.plot_axes) or "none"
    reps = f", {spec.seed_count} seeds each" if spec.seed_count else ""
    out = [f"# Sweep: {spec.description or spec.path.name}", "",
           f"`viip sweep {spec.path.name}`: motion `{spec.motion}`, {n} cells; axes {axes}{reps}."]
    if spec.options:
        out.append("Fixed options: " + ", ".join(f"`--{k} {text(v)}`" for k, v in spec.options.items()) + ".")
    state = info.get("state", "running")
    if state == "complete":
        out.append(f"Complete: every cell has a row ({len(pairs)} of {n}).")
    elif state == "stopped":
        out.append(f"**Stopped early** ({info.get('reason', '')}) with {len(pairs)} of {n} cells finished; "
                   f"`viip sweep {spec.path} --out {info.get('out')} --resume` finishes it.")
    else:
        out.append(f"Running: {len(pairs)} of {n} cells finished.")
    out += ["", "| cells | ran | passed | survived | refused | failed |", "|---|---|---|---|---|---|",
            f"| {n} | {t['ran']} | {t['passed']} ({rate(t['passed'], t['ran'])}) | {t['survived']} "
            f"({rate(t['survived'], t['ran'])}) | {t['refused']} | {t['failed']} |", "",
            "*passed*: verdict pass (every target met); *survived*: status ok (no fall, divergence or fault); "
            "rates over the cells that ran. *refused*: the command refused the options (as `viip "
            f"{MOTIONS[spec.motion].command}` would, exit 2); *failed*: the cell crashed or ran out of time."]
    for axis in spec.plot_axes:
        out += ["", f"## By {axis}", ""] + axis_table(spec, rows, axis)
    ax = spec.plot_axes
    if len(ax) == 2:
        out += ["", f"## {ax[0]} × {ax[1]}: passed / ran", ""] + grid_table(spec, rows, ax[0], ax[1])
        out += ["", f"## {ax[0]} × {ax[1]}: survived / ran", ""] + grid_table(spec, rows, ax[0], ax[1], "survived")
    refused: dict = {}
    for c, r in pairs:
        if r.get("status") == "refused":
            refused.setdefault(r.get("reason", ""), []).append(c.id)
    if refused:
        out += ["", "## Refused", ""]
        out += [f"- {len(ids)} cell{'s' if len(ids) > 1 else ''} (e.g. {ids[0]}): {reason}"
                for reason, ids in sorted(refused.items(), key=lambda kv: -len(kv[1]))[:20]]
    failed = [(c, r) for c, r in pairs if r.get("status") not in RAN + ("refused",)]
    if failed:
        out += ["", "## Failed", ""] + [f"- {c.id} `{json.dumps(c.options)}`: {r.get('reason', '')}"
                                        for c, r in failed[:40]]
    out += ["", "## Reproducing a cell", "",
            f"Cell `<id>` is `viip {MOTIONS[spec.motion].command} <its options> --no-plots --out DIR/cells/<id>` "
            "(results.csv lists the options; `viip plot DIR/cells/<id>` draws its pictures)."]
    if info.get("elapsed_s") and info.get("cells_run"):
        k, s = info["cells_run"], info["elapsed_s"]
        out.append(f"This session ran {k} cells in {s:.1f} s ({k / s:.2f} cells/s) on {info.get('backend', '?')}.")
    return "\n".join(out) + "\n"


def write_tables(folder, spec, info: dict) -> None:
    atomic_write(folder.path / "results.csv", lambda f: f.write(results_csv(spec, folder.rows)), binary=False)
    atomic_write(folder.path / "summary.md", lambda f: f.write(summary_md(spec, folder.rows, info)), binary=False)
