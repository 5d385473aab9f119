"""Writing files safely: atomically (a temporary file in the same folder, then a rename).

A file is never written through the name it ends under: a symlink there is replaced, not
followed, and a reader never sees half a file. An exception (Ctrl-C included) removes the
temporary file.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


def ensure_dir(d: Path, what: str) -> None:
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise type(e)(e.errno, f"cannot create the folder for the {what} ({e.strerror})", str(d)) from e
    if not os.access(d, os.W_OK):
        raise PermissionError(13, f"the folder for the {what} is not writable", str(d))


def _temp_next_to(path: Path) -> str:
    """A new empty file next to ``path``, created exclusively: .NAME.<random>.tmp.SUFFIX
    (hidden, unique, and of the same format by its suffix)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    except OSError as e:
        raise type(e)(e.errno, f"cannot write into the folder ({e.strerror})", str(path.parent)) from e
    os.close(fd)
    return tmp


@contextmanager
def atomic_path(path: Path):
    """A new temporary file next to ``path`` (created exclusively, empty) for a writer that
    needs a file name; renamed over ``path`` when the block ends, removed if it raises."""
    path = Path(path)
    tmp = _temp_next_to(path)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def probe_atomic(path: Path) -> None:
    """Raise the OSError that writing ``path`` atomically would meet (a name too long, a
    folder that is missing or not writable): its temp file is created and removed."""
    os.unlink(_temp_next_to(Path(path)))


def atomic_write(path: Path, write, binary: bool) -> None:
    """``write(f)`` into a temp file in the same folder, then rename it over ``path``."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())


def save_figure_atomic(fig, path: Path, dpi) -> Path:
    """A matplotlib figure written atomically, in the format of ``path``'s suffix (png)."""
    path = Path(path)
    fmt = path.suffix[1:].lower() or "png"
    atomic_write(path, lambda f: fig.savefig(f, format=fmt, dpi=dpi), binary=True)
    return path
