"""The Ray backend: the same cells as Ray tasks, on a local Ray instance (``--ray auto``)
or on a cluster (``--ray ADDRESS``).

A task on a machine that sees the sweep folder (the sweep's own machine, or a shared file
system mounted at the same path: the marker's token tells) writes its cell in place, as a
pool worker does. Elsewhere it runs the cell in a scratch folder of its machine and returns
the row and the folder's files, which the sweep's machine writes into DIR/cells/<id>: the
machines of a cluster need share no folder, and the sweep folder holds every cell wherever
it ran. At most as many cells are handed to Ray as it has CPUs (``--workers`` caps that), so
a cell starts when it is handed over and its timeout counts from then; past it the task is
cancelled (its worker killed) and the cell is a ``failed`` row. A stop (Ctrl-C) cancels
the running tasks (they get KeyboardInterrupt: the run stops and writes its folder) and
keeps what ended as a finished run within ``STOP_GRACE`` s.
"""

from __future__ import annotations

import logging
import re
import socket
import time

from ..errors import BadInput
from .cell import WORKER_ENV, failed_row, run_cell, run_cell_elsewhere
from .folder import sees
from .pool import STOP_GRACE


def ray_task(task: dict, build_parser) -> tuple[dict, dict | None]:
    """One cell on a Ray worker (the function Ray runs): in place when this machine sees the
    sweep folder (the sweep's own machine, or a shared file system), else in a scratch folder
    whose files go back with the row."""
    if sees(task.get("sweep"), task.get("token")):
        return run_cell(task, build_parser), None
    return run_cell_elsewhere(task, build_parser)


def probe(build_parser) -> str:
    """What a Ray worker reports before the cells: it builds viip's command line (the
    function the sweep was given, unpickled there: an import of viip's command line and
    sweep modules) and says which viip it runs."""
    from .. import __version__
    build_parser()
    return __version__


def _short(exc: BaseException) -> str:
    return re.sub(r"\x1b\[[0-9;]*m", "", " ".join(str(exc).split()))[:300]


def reachable(address: str, timeout: float = 5.0) -> None:
    """A cluster address (``HOST:PORT`` or ``ray://HOST:PORT``) that answers a TCP connection
    within ``timeout`` s, or BadInput (Ray itself would retry for minutes)."""
    hostport = address.split("://", 1)[1] if "://" in address else address
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise BadInput(f"--ray: got {address!r}; must be auto, HOST:PORT (the head's GCS port, 6379 by default) "
                       "or ray://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise BadInput(f"--ray: cannot reach {hostport} ({exc.strerror or exc}); is the cluster's head running "
                       "there ('ray start --head')?") from None


class RayBackend:
    name = "ray"

    def __init__(self, address: str, workers: int | None, build_parser, cell_timeout: float | None):
        self.address = address
        self.workers = self.n_workers = workers
        self.build_parser = build_parser
        self.timeout = cell_timeout
        self.started = False
        self.cpus = None
        self.ray = None
        self.ready_at = None

    def describe(self) -> str:
        where = "a local Ray instance" if self.address == "auto" else f"the Ray cluster at {self.address}"
        return f"{where} ({self.cpus:g} CPUs)" if self.cpus else where

    def start(self) -> None:
        """Start the local instance or join the cluster (before the sweep folder exists)."""
        if self.address != "auto":
            reachable(self.address)
        try:
            import ray
        except ImportError:
            raise BadInput("--ray: needs the ray package (pip install 'viip[ray]')") from None
        env = {"env_vars": dict(WORKER_ENV)}
        kw = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR, runtime_env=env)
        try:
            if self.address == "auto":
                ray.init(address="local", num_cpus=self.workers, object_store_memory=512 * 1024 * 1024, **kw)
            else:
                ray.init(address=self.address, **kw)
        except Exception as exc:  # ConnectionError, ValueError, RuntimeError, ...
            raise BadInput(f"--ray: cannot start or reach Ray at {self.address!r} "
                           f"({type(exc).__name__}: {_short(exc)})") from None
        self.started, self.ray = True, ray
        try:  # a cluster whose machines lack viip would fail every cell: say so once, before the folder
            version = ray.get(ray.remote(num_cpus=0, max_retries=0)(probe).remote(self.build_parser), timeout=300)
        except Exception as exc:
            self.close()
            raise BadInput(f"--ray: Ray's workers cannot import viip ({type(exc).__name__}: {_short(exc)[:200]}); "
                           "install viip (pip install 'viip[ray]') on every machine of the cluster, in the Python "
                           "Ray runs") from None
        from .. import __version__
        if version != __version__:
            self.close()
            raise BadInput(f"--ray: Ray's workers run viip {version}, this machine {__version__}; install the same "
                           "viip everywhere")
        self.cpus = float(ray.cluster_resources().get("CPU", 1))
        self.ready_at = time.monotonic()

    def run(self, tasks: list, on_row) -> None:
        ray = self.ray
        remote = ray.remote(num_cpus=1, max_retries=0)(ray_task)
        cap = max(1, int(self.cpus if self.workers is None else min(self.workers, self.cpus)))
        queue, pending = list(tasks), {}
        try:
            while queue or pending:
                while queue and len(pending) < cap:
                    t = queue.pop(0)
                    pending[remote.remote(t, self.build_parser)] = (t, time.monotonic())
                done, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
                for ref in done:
                    t, _ = pending.pop(ref)
                    on_row(*self._result(ray, ref, t))
                if self.timeout:
                    now = time.monotonic()
                    for ref, (t, t0) in list(pending.items()):
                        if now - t0 > self.timeout:
                            ray.cancel(ref, force=True)
                            del pending[ref]
                            on_row(failed_row(t, f"exceeded --cell-timeout {self.timeout:g} s; cancelled"), None)
        except KeyboardInterrupt:
            self._stop(ray, pending, on_row)
            raise

    @staticmethod
    def _result(ray, ref, task):
        try:
            row, files = ray.get(ref)
        except Exception as exc:  # the worker died, the task was cancelled, ...
            return failed_row(task, f"the Ray task failed ({type(exc).__name__}: {_short(exc)})"), None
        return row, files

    def _stop(self, ray, pending, on_row) -> None:
        for ref in pending:
            ray.cancel(ref)
        end = time.monotonic() + STOP_GRACE
        while pending and time.monotonic() < end:
            done, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
            for ref in done:
                t, _ = pending.pop(ref)
                row, files = self._result(ray, ref, t)
                if row.get("status") not in ("interrupted", "failed"):
                    on_row(row, files)

    def close(self) -> None:
        if self.started:
            self.ray.shutdown()
            self.started = False

