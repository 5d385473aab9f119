"""The local backend: a pool of worker processes on this machine, one cell at a time each.

Each worker is a fresh Python (``spawn``) with one BLAS thread; it imports viip once and
then runs cell after cell (``viip.sweep.cell.run_cell``), writing each cell's folder
itself. The pool gives out the cells in order and enforces the per-cell timeout: past it
the worker gets SIGTERM (the run stops and still writes its folder), and SIGKILL
``KILL_GRACE`` s later; a worker that dies (a crash in C, a kill) is replaced and its cell
is a ``failed`` row naming how it died.

On a stop (Ctrl-C, SIGTERM, SIGHUP in the sweep) no cell is given out any more, the
running ones get SIGINT and ``STOP_GRACE`` s to end; what ends in that time as a finished
run is kept, the rest are unfinished (no row): ``--resume`` redoes them.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from multiprocessing.connection import wait

from .cell import failed_row, run_cell, warm, worker_env

KILL_GRACE = 10.0
STOP_GRACE = 10.0
START_TIMEOUT = 120.0


class WorkerStartError(RuntimeError):
    """A worker could not import viip or build the command line."""


def worker_main(conn, build_parser) -> None:
    """A worker's life: warm up, then run the cells the pool sends until it sends None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C at the terminal: the pool decides
    try:
        warm(build_parser)
    except BaseException as exc:  # reported, then this worker ends
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", os.getpid()))
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(("row", run_cell(task, build_parser)))


def _death(code) -> str:
    if code is None:
        return "the worker process ended"
    if code < 0:
        try:
            return f"the worker process was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"the worker process was killed by signal {-code}"
    return f"the worker process exited with code {code}"


class _Worker:
    def __init__(self, ctx, build_parser):
        self.conn, child = ctx.Pipe()
        env = worker_env()
        saved = {k: os.environ.get(k) for k in env}
        os.environ.update(env)  # a spawned child starts with this environment
        try:
            self.proc = ctx.Process(target=worker_main, args=(child, build_parser), daemon=True)
            self.proc.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        child.close()
        self.task = None
        self.deadline = None
        self.termed = None     # when SIGTERM was sent for the timeout
        self.ready = False

    def send(self, task, timeout):
        self.task = task
        self.deadline = time.monotonic() + timeout if timeout else None
        self.termed = None
        try:
            self.conn.send(task)
        except OSError:  # it died idle: the pool sees its sentinel and gives the cell a row
            pass

    def kill(self):
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(5)
        self.conn.close()


class LocalPool:
    """``workers`` processes; ``build_parser`` is viip's command line (picklable by name)."""

    name = "local"

    def __init__(self, workers: int, build_parser, cell_timeout: float | None):
        self.n = self.n_workers = int(workers)
        self.build_parser = build_parser
        self.timeout = cell_timeout
        self.ctx = mp.get_context("spawn")
        self.procs: list[_Worker] = []
        self.ready_at = None   # when the workers had imported viip (time.monotonic)

    def describe(self) -> str:
        return f"local pool of {self.n} worker process{'es' if self.n != 1 else ''}"

    def start(self) -> None:
        """Nothing to do before the cells are known: the workers start with ``run``."""

    def _spawn(self) -> _Worker:
        w = _Worker(self.ctx, self.build_parser)
        self.procs.append(w)
        return w

    def _await_ready(self, w: _Worker) -> None:
        if not w.conn.poll(START_TIMEOUT):
            raise WorkerStartError(f"a worker did not start in {START_TIMEOUT:g} s")
        try:
            kind, what = w.conn.recv()
        except (EOFError, OSError):
            raise WorkerStartError(f"a worker died while importing viip ({_death(w.proc.exitcode)})") from None
        if kind != "ready":
            raise WorkerStartError(f"a worker cannot import viip: {what}")
        w.ready = True

    def run(self, tasks: list, on_row) -> None:
        """Run every task, calling ``on_row(row, None)`` as each ends (the files are in
        place). A KeyboardInterrupt stops the pool (see the module docstring) and is raised on."""
        queue = list(tasks)
        try:
            for _ in range(min(self.n, len(queue))):
                self._spawn()
            for w in self.procs:
                self._await_ready(w)
            self.ready_at = time.monotonic()
            self._loop(queue, on_row)
        except KeyboardInterrupt:
            self._stop(on_row)
            raise
        finally:
            self.close()

    def _give(self, w: _Worker, queue: list) -> None:
        if queue:
            w.send(queue.pop(0), self.timeout)

    def _loop(self, queue, on_row) -> None:
        for w in self.procs:
            self._give(w, queue)
        while any(w.task is not None for w in self.procs):
            busy = [w for w in self.procs if w.task is not None]
            now = time.monotonic()
            waits = [(w.termed + KILL_GRACE if w.termed else w.deadline) - now for w in busy if w.deadline]
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy],
                         timeout=max(0.0, min(waits + [0.5])))
            for w in busy:
                if w.conn in ready or w.proc.sentinel in ready:
                    self._collect(w, on_row, queue)
                elif w.deadline and time.monotonic() >= w.deadline:
                    self._overtime(w, on_row, queue)

    def _collect(self, w: _Worker, on_row, queue) -> None:
        task = w.task
        try:
            kind, row = w.conn.recv()
        except (EOFError, OSError):
            w.proc.join(2)
            why = _death(w.proc.exitcode)
            if w.termed:
                why = f"exceeded --cell-timeout {self.timeout:g} s ({why})"
            self._replace(w, queue)
            on_row(failed_row(task, why), None)
            return
        w.task = None
        if w.termed:  # it ended after the SIGTERM of its timeout
            row = failed_row(task, f"exceeded --cell-timeout {self.timeout:g} s (stopped: {row.get('reason', '')})",
                             row)
        if w.proc.is_alive():
            self._give(w, queue)  # the next cell first: a worker never waits for the tables
        else:
            self._replace(w, queue)
        on_row(row, None)

    def _overtime(self, w: _Worker, on_row, queue) -> None:
        if w.termed is None:
            w.termed = time.monotonic()
            os.kill(w.proc.pid, signal.SIGTERM)
            return
        if time.monotonic() - w.termed >= KILL_GRACE:
            task = w.task
            self._replace(w, queue)
            on_row(failed_row(task, f"exceeded --cell-timeout {self.timeout:g} s; killed"), None)

    def _replace(self, w: _Worker, queue) -> None:
        w.kill()
        self.procs.remove(w)
        if queue:
            n = self._spawn()
            self._await_ready(n)
            self._give(n, queue)

    def _stop(self, on_row) -> None:
        """Ctrl-C: no new cell; the running ones get SIGINT and STOP_GRACE s."""
        busy = [w for w in self.procs if w.task is not None and w.proc.is_alive()]
        for w in busy:
            try:
                os.kill(w.proc.pid, signal.SIGINT)
            except OSError:
                pass
        end = time.monotonic() + STOP_GRACE
        while busy and time.monotonic() < end:
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=0.2)
            for w in list(busy):
                if w.conn in ready or w.proc.sentinel in ready:
                    busy.remove(w)
                    try:
                        _, row = w.conn.recv()
                    except (EOFError, OSError):
                        continue
                    if row.get("status") != "interrupted":
                        on_row(row, None)
                    w.task = None

    def close(self) -> None:
        for w in self.procs:
            try:
                if w.task is None and w.proc.is_alive():
                    w.conn.send(None)
            except OSError:
                pass
        for w in self.procs:
            w.proc.join(1)
            w.kill()
        self.procs = []

