"""Ctrl-C, SIGTERM and SIGHUP, handled alike: the first one stops the work where stopping is
safe, and the run folder is finished whatever comes next.

Inside :func:`catching` the three signals are caught (in the main thread; elsewhere the
Python defaults stay). The first one is recorded with the stage the work was in
(:func:`stage`); it raises :class:`Interrupted` (a ``KeyboardInterrupt``) only inside
:func:`raising` -- the simulation loop, the pictures, a command's checks -- and is held
everywhere else (writing log, config and metrics), where the work goes on and reads it with
:func:`received`. Later signals are ignored: the folder is being finished. The exit code of
an interrupted command is 128 + the signal number (130 SIGINT, 143 SIGTERM, 129 SIGHUP), the
convention shells and schedulers read.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class Interrupted(KeyboardInterrupt):
    """The work was stopped by a signal (``signum``)."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def exit_code(signum: int | None) -> int:
    """128 + the signal number (SIGINT when unknown)."""
    return 128 + int(signal.SIGINT if signum is None else signum)


def signal_name(signum: int | None) -> str:
    return signal.Signals(signal.SIGINT if signum is None else signum).name


class _State:
    depth = 0          # nesting of catching()
    saved: dict = {}   # the handlers catching() replaced
    raising = False    # inside raising(): the first signal raises
    stage = ""         # where the work is (recorded with the signal)
    pending = None     # (signum, stage) of the first signal, or None


def _handler(signum, frame):
    if _State.pending is not None:  # the folder is being finished: later signals wait for nothing
        return
    _State.pending = (signum, _State.stage)
    if _State.raising:
        raise Interrupted(signum)


@contextmanager
def catching():
    """Catch the signals for the enclosed work (nested: the outermost installs and restores)."""
    main = threading.current_thread() is threading.main_thread()
    if main and _State.depth == 0:
        _State.saved = {s: signal.signal(s, _handler) for s in SIGNALS}
        _State.pending = None
    _State.depth += main
    try:
        yield
    finally:
        _State.depth -= main
        if main and _State.depth == 0:
            for s, h in _State.saved.items():
                signal.signal(s, h)
            _State.saved = {}
            _State.pending = None


@contextmanager
def raising():
    """The enclosed work may be stopped: the first signal raises Interrupted (at once if one
    came before)."""
    was = _State.raising
    _State.raising = True
    try:
        if _State.pending is not None and _State.depth:
            raise Interrupted(_State.pending[0])
        yield
    finally:
        _State.raising = was


@contextmanager
def held():
    """The enclosed work is not stopped: a signal is recorded for :func:`received`."""
    was = _State.raising
    _State.raising = False
    try:
        yield
    finally:
        _State.raising = was


def stage(name: str) -> None:
    """Name the stage of the work (recorded with a signal)."""
    _State.stage = name


def received() -> tuple[int, str] | None:
    """(signum, stage) of the first signal, or None."""
    return _State.pending
