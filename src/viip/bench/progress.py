"""The bench's progress and warning lines: on stderr (the table goes to stdout)."""

from __future__ import annotations

import sys


def progress(msg: str):
    print(f"bench: {msg}", file=sys.stderr, flush=True)
