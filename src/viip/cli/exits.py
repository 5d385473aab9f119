"""How a command ends: its exit code, and every message on one line."""

from __future__ import annotations

EXIT_BAD_INPUT = 2
EXIT_RUN_NOT_OK = 1
EXIT_INTERRUPTED = 130  # 128 + SIGINT; SIGTERM 143, SIGHUP 129 (viip.interrupts.exit_code)


def one_line(msg) -> str:
    return " ".join(str(msg).split())

