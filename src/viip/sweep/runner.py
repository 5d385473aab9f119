"""``run_sweep``: check the spec, claim (or, with --resume, reopen) the sweep folder, hand
the unfinished cells to a backend and record each row as it comes.

Rows are written as cells finish: the journal line (synced) at once, results.csv and
summary.md at most every ``TABLE_EVERY`` s, the pictures every ``PLOT_EVERY`` s, and all of
them at the end. A signal (Ctrl-C, SIGTERM,
SIGHUP) stops the backend (``viip.sweep.pool``); the rows already recorded stay, the
tables are written once more and say the sweep stopped early, and the exit code is 128 + N.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from .. import interrupts
from ..errors import BadInput
from .cell import failed_row
from .folder import CellFolderError, SweepFolder, session
from .motions import MOTIONS
from .progress import Progress
from .spec import load_spec
from .table import tally, write_tables

PLOT_EVERY = 60.0
#: results.csv and summary.md are rewritten whole: at most this often (s), and at the end
TABLE_EVERY = 2.0
DEFAULT_CELL_TIMEOUT = 600.0


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def make_backend(build_parser, workers, ray, cell_timeout):
    if ray is None:
        from .pool import LocalPool
        return LocalPool(workers or default_workers(), build_parser, cell_timeout)
    from .ray_backend import RayBackend
    return RayBackend(ray, workers, build_parser, cell_timeout)


class Session:
    """One ``viip sweep`` working on a folder: the cells still to run, and their rows."""

    def __init__(self, spec, folder: SweepFolder, backend, plots: bool, quiet: bool):
        self.spec, self.folder, self.backend = spec, folder, backend
        self.plots, self.quiet = plots, quiet
        self.overwrite: dict = {}
        self.stopping = False
        self.ran = 0
        self.t0 = time.monotonic()
        self.last_plot = time.monotonic()
        self.last_table = 0.0

    def tasks(self) -> list[dict]:
        out, token = [], self.folder.token
        for c in self.spec.cells:
            row = self.folder.rows.get(c.id)
            if row is not None and row.get("status") != "failed":
                continue  # finished: kept
            try:
                overwrite = self.folder.prepare_cell(c.id)
            except CellFolderError as exc:
                self.folder.record(failed_row({"index": c.index, "id": c.id}, f"cell folder: {exc}"))
                continue
            d = self.folder.cell_dir(c.id)
            self.overwrite[c.id] = overwrite
            argv = c.argv(self.spec.motion) + ["--quiet", f"--out={d}"] + ([] if self.plots else ["--no-plots"])
            out.append({"index": c.index, "id": c.id, "argv": argv + (["--overwrite"] if overwrite else []),
                        "out": str(d), "sweep": str(self.folder.path), "token": token})
        return out

    def info(self, state: str, reason: str = "") -> dict:
        return {"state": state, "reason": reason, "out": self.folder.path, "backend": self.backend.describe(),
                "elapsed_s": time.monotonic() - self.t0, "cells_run": self.ran}

    def on_row(self, row: dict, files) -> None:
        with interrupts.held():
            if row.get("status") != "interrupted":  # an interrupted cell is unfinished: no row
                if files is not None:
                    try:
                        self.folder.write_cell(row["id"], files, self.overwrite.get(row["id"], False))
                    except OSError as exc:
                        row = failed_row(row, f"cannot write the cell's folder ({exc.strerror or exc})", row)
                self.folder.record(row)
                self.ran += 1
                self.progress.add(row["status"])
                now = time.monotonic()
                if now - self.last_table >= TABLE_EVERY:  # the journal has every row at once
                    write_tables(self.folder, self.spec, self.info("running"))
                    self.last_table = time.monotonic()
                if now - self.last_plot >= PLOT_EVERY:
                    self.draw()
        sig = interrupts.received()
        if sig is not None and not self.stopping:
            self.stopping = True
            raise interrupts.Interrupted(sig[0])

    def draw(self) -> list[str]:
        self.last_plot = time.monotonic()
        from .plots import draw
        try:
            return draw(self.folder, self.spec)
        except Exception as exc:  # a picture is not worth the sweep
            print(f"warning: sweep pictures: {type(exc).__name__}: {exc}", file=sys.stderr)
            return []

    def go(self) -> int:
        todo = self.tasks()
        n = len(self.spec.cells)
        self.folder.begin(session(self.backend.name, self.backend.n_workers, self.plots, self.backend.timeout))
        self.progress = Progress(n, n - len(todo), enabled=not self.quiet)
        write_tables(self.folder, self.spec, self.info("running"))
        stopped = None
        try:
            with interrupts.raising():
                if todo:
                    self.backend.run(todo, self.on_row)
        except KeyboardInterrupt as exc:
            self.stopping = True
            stopped = getattr(exc, "signum", None)
        except OSError as exc:  # the sweep folder cannot be written (disk full, permissions)
            self.progress.close()
            print(f"viip sweep: cannot write into '{self.folder.path}' ({exc.strerror or exc}); the cells "
                  "recorded so far are in cells.jsonl", file=sys.stderr)
            return 1
        with interrupts.held():
            self.progress.close()
            return self.finish(stopped)

    def finish(self, stopped) -> int:
        spec, folder = self.spec, self.folder
        if stopped is not None:
            state, reason = "stopped", f"{interrupts.signal_name(stopped)}"
        else:
            state, reason = "complete", ""
        write_tables(folder, spec, self.info(state, reason))
        pictures = self.draw()
        ready = getattr(self.backend, "ready_at", None)
        folder.state["sessions"][-1].update(ended=time.strftime("%Y-%m-%dT%H:%M:%S%z"), state=state,
                                            cells_run=self.ran, elapsed_s=time.monotonic() - self.t0,
                                            workers_ready_s=None if ready is None else max(0.0, ready - self.t0))
        folder.write_state()
        pairs = [(c, folder.rows[c.id]) for c in spec.cells if c.id in folder.rows]
        t = tally(pairs)
        head = "sweep: stopped early" if stopped is not None else "sweep: complete"
        print(f"{head}, {len(pairs)} of {len(spec.cells)} cells: {t['ran']} ran ({t['passed']} passed, "
              f"{t['survived']} survived), {t['refused']} refused, {t['failed']} failed"
              + (f"; {self.ran} cells in {self.info(state)['elapsed_s']:.1f} s on {self.backend.describe()}"
                 if self.ran else ""))
        print(f"  wrote {folder.path}/{', '.join(['results.csv', 'summary.md'] + pictures)}")
        if stopped is not None:
            print(f"  finish it with: viip sweep {spec.path} --out {folder.path} --resume")
            return interrupts.exit_code(stopped)
        return 1 if t["failed"] else 0


def run_sweep(spec_path, build_parser, *, out=None, workers=None, ray=None, resume=False, plots=False,
              cell_timeout=DEFAULT_CELL_TIMEOUT, quiet=False) -> int:
    """Run the sweep of ``spec_path`` (see docs/sweeps.md); ``build_parser`` is viip's command
    line (``viip.cli.parser.build_parser``), which every cell is parsed and run by. Returns the
    exit code: 0 every cell finished, 1 some cell failed, 128 + N stopped by signal N."""
    parser = build_parser()
    spec = load_spec(spec_path, parser)
    default = out is None
    if out is None:
        if resume:
            raise BadInput("--resume: give the --out of the sweep to finish")
        out = Path("runs") / f"sweep-{MOTIONS[spec.motion].command}-{time.strftime('%Y%m%d-%H%M%S')}"
    backend = make_backend(build_parser, workers, ray, cell_timeout)
    backend.start()  # Ray: the instance or the cluster, before any folder exists
    try:
        with interrupts.catching():
            folder = SweepFolder.open(out, spec, resume, default)
            try:
                return Session(spec, folder, backend, plots, quiet).go()
            finally:
                folder.close()
    finally:
        backend.close()
