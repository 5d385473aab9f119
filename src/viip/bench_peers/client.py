"""Drive a peer worker (PlaCo or TSID, each in its own venv) from viip's venv: start it with
the peer venv's Python, talk JSON lines over its stdin/stdout (protocol: worker_common.py).

Imports nothing from the peer venvs (nor pinocchio): only the standard library and numpy.

    py = find_peer_python("placo", repo_root)          # None if the venv is not built
    with PeerProcess("placo", py) as peer:
        info = peer.setup("hoap1", {"mjcf": ...}, q0, joint_names)
        ns = peer.time(300, 3000)                        # ns per step
        err = peer.converge((0.01, 0, 0), 200)           # m
"""

from __future__ import annotations

import json
import os
import select
import subprocess
import tempfile
from pathlib import Path

import numpy as np

#: peer kind -> (venv folder at the repository root, worker script beside this file)
KINDS = {"placo": (".venv-placo", "placo_worker.py"), "tsid": (".venv-tsid", "tsid_worker.py")}
HERE = Path(__file__).resolve().parent
MISSING_HINT = "run make bench-peers"


class PeerError(RuntimeError):
    """A peer worker failed: missing venv, a command it answered with ok = false, or it died."""


def default_repo_root() -> Path:
    """The repository this file sits in (src/viip/bench_peers/client.py -> ../../..)."""
    return HERE.parents[2]


def _check_kind(kind: str):
    if kind not in KINDS:
        raise ValueError(f"peer kind: got {kind!r}; one of {sorted(KINDS)}")


def find_peer_python(kind: str, repo_root=None) -> Path | None:
    """``<repo_root>/.venv-<kind>/bin/python`` if it exists, else None."""
    _check_kind(kind)
    root = Path(repo_root) if repo_root is not None else default_repo_root()
    exe = root / KINDS[kind][0] / "bin" / "python"
    return exe if exe.exists() else None


def worker_script(kind: str) -> Path:
    _check_kind(kind)
    return HERE / KINDS[kind][1]


class PeerProcess:
    """One running worker of ``kind`` ("placo" or "tsid") under ``python_exe``.

    timeout : seconds to wait for any one reply (set-up loads a model; timing 3000 TSID steps
        takes about a second)
    script : the worker script (default: the kind's worker beside this file; tests pass a fake)
    """

    def __init__(self, kind: str, python_exe, timeout: float = 600.0, script=None):
        _check_kind(kind)
        self.kind = kind
        self.timeout = float(timeout)
        venv = KINDS[kind][0]
        if python_exe is None or not Path(python_exe).exists():
            raise PeerError(f"{kind}: no Python of the {venv} venv ({python_exe or 'not found'}); {MISSING_HINT}")
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
        env["OMP_NUM_THREADS"] = "1"  # TSID uses OpenMP: one thread, as the timing wants
        env["PYTHONUNBUFFERED"] = "1"
        self._stderr = tempfile.TemporaryFile(mode="w+b")
        script = worker_script(kind) if script is None else Path(script)
        self._proc = subprocess.Popen([str(python_exe), str(script)], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=self._stderr, env=env, text=True, bufsize=1)

    # -- protocol -----------------------------------------------------------------------------
    def _stderr_tail(self) -> str:
        self._stderr.flush()
        self._stderr.seek(0)
        lines = [ln for ln in self._stderr.read().decode(errors="replace").splitlines() if ln.strip()]
        return lines[-1].strip() if lines else "no message"

    def request(self, msg: dict) -> dict:
        """Send one command; its reply (a dict with ok = true), or PeerError."""
        proc = self._proc
        if proc.poll() is not None:
            raise PeerError(f"{self.kind} worker has exited (code {proc.returncode}): {self._stderr_tail()}")
        try:
            proc.stdin.write(json.dumps(msg) + "\n")
            proc.stdin.flush()
        except (BrokenPipeError, OSError):
            proc.wait(5)
            raise PeerError(f"{self.kind} worker has exited (code {proc.returncode}): {self._stderr_tail()}") from None
        ready, _, _ = select.select([proc.stdout], [], [], self.timeout)
        if not ready:
            self.close(kill=True)
            raise PeerError(f"{self.kind} worker: no reply to '{msg.get('cmd')}' within {self.timeout:g} s")
        line = proc.stdout.readline()
        if not line:
            code = proc.wait(5)
            raise PeerError(f"{self.kind} worker died during '{msg.get('cmd')}' (code {code}): {self._stderr_tail()}")
        try:
            reply = json.loads(line)
        except json.JSONDecodeError:
            raise PeerError(f"{self.kind} worker: not a JSON reply: {line.strip()[:200]!r}") from None
        if not reply.get("ok"):
            raise PeerError(f"{self.kind} worker: '{msg.get('cmd')}' failed: {reply.get('error', 'no error given')}")
        return reply

    def setup(self, robot: str, paths: dict, q0, joint_names, dt: float = 0.001, **extra) -> dict:
        """Build the task stack of ``robot`` ("hoap1"/"talos") at viip's configuration ``q0``
        (base xyz, quaternion xyzw, joints in ``joint_names`` order); ``extra``: the optional
        fields of worker_common (feet, torso_frame, base_placement, sole_half_extents). Returns
        the worker's reply (nv, variables, equalities, inequalities, com, feet, versions, tasks)."""
        msg = {"cmd": "setup", "robot": robot, "paths": {k: str(v) for k, v in paths.items()},
               "q0": [float(x) for x in q0], "joint_names": list(joint_names), "dt": float(dt)}
        for key, value in extra.items():
            msg[key] = value.tolist() if isinstance(value, np.ndarray) else value
        return self.request(msg)

    def time(self, warmup: int = 300, n: int = 3000) -> np.ndarray:
        """ns per step for ``n`` steps after ``warmup``, each timed in the worker."""
        ns = np.asarray(self.request({"cmd": "time", "warmup": int(warmup), "n": int(n)})["ns"], dtype=float)
        if ns.shape != (int(n),):
            raise PeerError(f"{self.kind} worker: {ns.size} durations for {n} steps")
        return ns

    def converge(self, offset=(0.01, 0.0, 0.0), steps: int = 200) -> float:
        """|COM - target| [m] after ``steps`` steps toward the set-up COM + ``offset`` [m]."""
        off = [float(x) for x in offset]
        return float(self.request({"cmd": "converge", "offset": off, "steps": int(steps)})["com_error"])

    def close(self, kill: bool = False):
        """Ask the worker to quit (or kill it) and wait for it. Safe to call twice."""
        proc = self._proc
        if self._stderr.closed:
            return
        if proc.poll() is None and not kill:
            try:
                proc.stdin.write(json.dumps({"cmd": "quit"}) + "\n")
                proc.stdin.flush()
                proc.wait(10)
            except (BrokenPipeError, OSError, subprocess.TimeoutExpired):
                pass
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        for f in (proc.stdin, proc.stdout):
            try:
                f.close()
            except OSError:
                pass
        self._stderr.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
