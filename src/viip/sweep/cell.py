"""One cell, in the process that runs it: the cell's command line is parsed by viip's own
parser and its command function called, exactly as ``viip <motion> <options> --out <cell
folder>`` runs -- the same checks, so the same refusals, the same run folder.

A cell ends in one row (``run_cell``): ``status`` is the run's (ok, fell, diverged,
faulted), ``refused`` (the command refused the options: bad input, exit 2), ``failed``
(it crashed, or the run folder could not be written) or ``interrupted`` (a signal stopped
it: the cell is unfinished); ``verdict`` and ``metrics`` come from its metrics.json.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import socket
import time
import traceback
from pathlib import Path

from .. import interrupts
from ..cli.exits import one_line
from ..errors import BadInput

#: run statuses of a cell that ran to its end (its row is final)
RAN = ("ok", "fell", "diverged", "faulted")
#: metrics that time the run, not the motion (left out when results are compared)
TIMING = ("wall_time_s", "realtime_factor")
#: what every worker imports once, before its first cell (the commands import these lazily)
WARM_MODULES = ("viip.sim.scenarios", "viip.analysis.metrics", "viip.feasibility", "viip.model.profile",
                "viip.analysis.plots")

#: environment of a worker process: one BLAS thread (cells run side by side, a core each)
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "VECLIB_MAXIMUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}


def warm(build_parser) -> None:
    """Import what the cells need, once per worker."""
    import importlib
    build_parser()
    for name in WARM_MODULES:
        importlib.import_module(name)


def flatten(metrics: dict) -> dict:
    """metrics.json as one level of columns: nested objects joined with '.', the verdict's
    rows as ``targets.<name>.ok`` / ``.value``; lists as JSON text."""
    out = {}

    def walk(prefix, obj):
        for k, v in obj.items():
            key = f"{prefix}{k}"
            if prefix.startswith("targets.") and k == "target":
                continue  # the threshold's text, not a measured value
            if isinstance(v, dict):
                walk(key + ".", v)
            elif isinstance(v, list):
                out[key] = json.dumps(v)
            else:
                out[key] = v

    walk("", {k: v for k, v in metrics.items() if k not in ("status", "reason", "stage", "verdict")})
    return out


def _where(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    if not tb:
        return ""
    f = tb[-1]
    return f" (at {Path(f.filename).name}:{f.lineno} in {f.name})"


def run_cell(task: dict, build_parser) -> dict:
    """Run the cell ``task`` ({index, id, argv, out}) here; return its row."""
    t0 = time.perf_counter()
    row = {"index": task["index"], "id": task["id"], "status": None, "verdict": None, "reason": "",
           "metrics": {}, "node": socket.gethostname(), "pid": os.getpid()}
    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            parser = build_parser()
            try:
                args = parser.parse_args(task["argv"])
            except SystemExit:  # the spec was checked whole: only a parser that changed since gets here
                raise BadInput(one_line(sink.getvalue()).split(": ", 1)[-1]) from None
            with interrupts.catching(), interrupts.raising():
                row["exit_code"] = int(args.func(args) or 0)
    except BadInput as exc:
        row.update(status="refused", verdict="fail", reason=one_line(exc))
    except KeyboardInterrupt as exc:
        row.update(status="interrupted", reason=interrupts.signal_name(getattr(exc, "signum", None)))
    except Exception as exc:  # a crash of this cell is its row, not the sweep's end
        row.update(status="failed", verdict="fail", reason=f"{type(exc).__name__}: {one_line(exc)[:300]}{_where(exc)}",
                   traceback="".join(traceback.format_exception(exc))[-4000:])
    else:
        _read_metrics(row, Path(task["out"]))
    row["wall_s"] = time.perf_counter() - t0
    return row


def _read_metrics(row: dict, out: Path) -> None:
    try:
        m = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        row.update(status="failed", verdict="fail", reason=f"the cell wrote no readable metrics.json ({exc})")
        return
    status = m.get("status")
    row["verdict"] = m.get("verdict", "fail")
    row["metrics"] = flatten(m)
    reason = one_line(m.get("reason", ""))
    if status in RAN:
        row.update(status=status, reason=reason)
    elif status == "interrupted":
        row.update(status="interrupted", reason=reason)
    else:
        row.update(status="failed", reason=f"run status {status}: {reason}")


def run_cell_elsewhere(task: dict, build_parser, scratch: str | None = None) -> tuple[dict, dict]:
    """Run the cell in a scratch folder of this machine and return (row, {file name: bytes})
    for the sweep's own machine to write (a worker of a cluster, which shares no folder)."""
    import tempfile
    base = tempfile.mkdtemp(prefix="viip-cell-", dir=scratch)
    try:
        out = Path(base) / task["id"]
        local = dict(task, out=str(out), argv=[a if not a.startswith("--out=") else f"--out={out}"
                                                for a in task["argv"]])
        row = run_cell(local, build_parser)
        row["shipped"] = True  # its files go back with it
        files = {}
        if out.is_dir():
            for p in sorted(out.iterdir()):
                if p.is_file() and not p.is_symlink() and not p.name.startswith("."):
                    files[p.name] = p.read_bytes()
        return row, files
    finally:
        shutil.rmtree(base, ignore_errors=True)


def failed_row(task: dict, reason: str, row: dict | None = None) -> dict:
    """The row of a cell that did not end by itself (its worker died, its time ran out);
    what its worker said, if anything, is kept beside the reason."""
    out = {"index": task["index"], "id": task["id"], "metrics": {}, "node": None, "pid": None}
    if row:
        out.update({k: row[k] for k in ("metrics", "node", "pid", "wall_s") if k in row})
    out.update(status="failed", verdict="fail", reason=reason)
    return out


def worker_env() -> dict:
    """The environment a worker starts with: this one, one BLAS thread, headless rendering."""
    env = dict(os.environ)
    env.update(WORKER_ENV)
    env.setdefault("MUJOCO_GL", "egl")
    return env
