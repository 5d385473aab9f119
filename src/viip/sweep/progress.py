"""The sweep's progress line on stderr: a bar, the cells done / failed / refused, the rate
and the time left. On a terminal it redraws itself in place; elsewhere (a log file, CI) it
prints a line every ``LOG_EVERY`` s and at the end."""

from __future__ import annotations

import sys
import time

LOG_EVERY = 30.0
BAR = 24


def _clock(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class Progress:
    def __init__(self, total: int, already: int, enabled: bool = True, stream=None):
        self.total, self.already = total, already
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and self.stream.isatty()
        self.t0 = time.monotonic()
        self.last = 0.0
        self.counts = {"done": 0, "failed": 0, "refused": 0}

    def line(self) -> str:
        c = self.counts
        n = sum(c.values())
        finished = self.already + n
        filled = int(BAR * finished / self.total) if self.total else BAR
        wall = time.monotonic() - self.t0
        rate = n / wall if wall > 0 and n else 0.0
        left = self.total - finished
        eta = _clock(left / rate) if rate > 0 else "?"
        return (f"[{'#' * filled}{'.' * (BAR - filled)}] {finished}/{self.total}  done {c['done']}, "
                f"failed {c['failed']}, refused {c['refused']}  {rate:.2f} cells/s  ETA {eta}")

    def add(self, status: str) -> None:
        key = "refused" if status == "refused" else ("failed" if status == "failed" else "done")
        self.counts[key] += 1
        self.show()

    def show(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            self.stream.write("\r" + self.line() + "  ")
            self.stream.flush()
        elif force or now - self.last >= LOG_EVERY:
            self.last = now
            self.stream.write(self.line() + "\n")
            self.stream.flush()

    def close(self) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.line() + "\n")
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()
