"""Run folders: which folders viip may write a run into, and the marker that says viip wrote one.

A run folder is new or empty when a run starts, or was written by viip and is emptied on
request (``--overwrite``): the marker file ``.viip-run``, written first, tells it apart from
any other folder, and only the files viip writes are removed from it -- a folder holding
anything else (a sub-folder, a symlink, a foreign file) is refused, as are ``/``, the home
folder and the folders above the working directory, marker or not. A folder is claimed
by creating its marker exclusively, so two runs never share one: default names take the
next free suffix (``stand-20250101-120000-2``), an explicit ``--out`` that another run
claimed first is refused before simulating.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

MARKER = ".viip-run"
#: the files a run writes (the pictures and videos by suffix)
RUN_FILES = frozenset({"log.npz", "config.json", "metrics.json", "scene.xml", "profile.toml"})
RUN_SUFFIXES = (".png", ".mp4")


class FolderError(OSError):
    """A folder viip may not use as a run folder (the message says why and what to do)."""


def normalise(out) -> Path:
    """``out`` made absolute, symlinks and ``..`` resolved (``a/x/y/../run`` is ``a/x/run``:
    no ``a/x/y`` is ever created)."""
    try:
        return Path(out).expanduser().resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise FolderError(f"cannot resolve '{out}' ({getattr(exc, 'strerror', None) or exc})") from None


def is_protected(p: Path) -> bool:
    """/, the home folder, and the working directory and its parents."""
    home = Path.home().resolve()
    cwd = Path.cwd().resolve()
    return p == Path(p.anchor) or p in (home, cwd) or p in home.parents or p in cwd.parents


def is_run_file(entry: os.DirEntry | Path) -> bool:
    """A regular file (not a symlink) that a run writes, or a temp file of its atomic writes."""
    name = entry.name
    try:
        regular = entry.is_file(follow_symlinks=False) if isinstance(entry, os.DirEntry) else \
            (entry.is_file() and not entry.is_symlink())
    except OSError:
        return False
    tmp = name.startswith(".") and ".tmp" in name  # viip.files.atomic_path: .NAME.<random>.tmp.SUFFIX
    return regular and (name in RUN_FILES or name.endswith(RUN_SUFFIXES) or name == MARKER or tmp)


def check_run_folder(out: Path, overwrite: bool) -> None:
    """May a run be written into ``out`` (absolute, normalised)? Checks only; raises FolderError."""
    if is_protected(out):
        raise FolderError(f"'{out}' is the root, the home or the working folder (or above it); "
                          "give a folder of its own for the run")
    if not out.exists():
        a = out
        while not a.exists() and a.parent != a:
            a = a.parent
        if not a.is_dir():
            raise FolderError(f"cannot create '{out}': '{a}' is a file, not a folder; give a writable folder")
        if not os.access(a, os.W_OK | os.X_OK):
            raise FolderError(f"cannot create '{out}': folder '{a}' is not writable; give a writable folder")
        return
    if not out.is_dir():
        raise FolderError(f"'{out}' exists and is not a folder; give a folder path")
    if not os.access(out, os.W_OK | os.X_OK):
        raise FolderError(f"folder '{out}' is not writable; give a writable folder")
    with os.scandir(out) as it:
        entries = list(it)
    if not entries:
        return
    names = sorted(e.name for e in entries)
    shown = ", ".join(names[:4]) + (", ..." if len(names) > 4 else "")
    if not overwrite:
        raise FolderError(f"folder '{out}' is not empty ({shown}); give a new or empty folder, or --overwrite "
                          "to replace an earlier viip run there")
    if not (out / MARKER).is_file():
        raise FolderError(f"--overwrite: folder '{out}' was not written by viip (no {MARKER} marker; it holds "
                          f"{shown}); viip only replaces its own runs")
    foreign = sorted(e.name for e in entries if not is_run_file(e))
    if foreign:
        raise FolderError(f"--overwrite: folder '{out}' holds entries viip did not write "
                          f"({', '.join(foreign[:4])}); move them away or give another folder")


def free_name(out: Path) -> Path:
    """``out``, or the first of ``out-2``, ``out-3``, ... that does not exist yet."""
    k, p = 1, out
    while p.exists() or p.is_symlink():
        k += 1
        p = out.with_name(f"{out.name}-{k}")
    return p


def claim(out: Path, overwrite: bool = False, unique: bool = False) -> tuple[Path, list[Path]]:
    """Create (or, with ``overwrite``, empty) the run folder and write its marker, exclusively.

    With ``unique`` a taken folder name gets the next free suffix ``-2``, ``-3``, ...
    Returns (the folder, the folders created, deepest first, for :func:`abandon`)."""
    base = out
    for k in range(1, 1000):  # with unique, the suffixes after free_name's (another run took it meanwhile)
        created = _missing(out)
        try:
            out.mkdir(parents=True, exist_ok=not unique)
        except FileExistsError:
            out = base.with_name(f"{base.name}-{k + 1}")
            continue
        if overwrite and (out / MARKER).exists():
            check_run_folder(out, overwrite=True)  # again, now: nothing foreign is removed
            with os.scandir(out) as it:
                for e in it:
                    if e.name != MARKER and is_run_file(e):
                        os.unlink(e.path)
            os.unlink(out / MARKER)
        try:
            fd = os.open(out / MARKER, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            if unique:
                out = base.with_name(f"{base.name}-{k + 1}")
                continue
            raise FolderError(f"another viip run started writing into '{out}' first; give another folder") from None
        except OSError:
            _remove(created)
            raise
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(json.dumps({"viip_run": 1, "pid": os.getpid(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
                    + "\n")
        return out, created
    raise FolderError(f"no free folder name like '{base}'")


def mark(out: Path) -> None:
    """Write the marker into a run folder that lacks one (a run written by the library)."""
    try:
        fd = os.open(Path(out) / MARKER, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        return
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(json.dumps({"viip_run": 1, "pid": os.getpid()}) + "\n")


def abandon(out: Path, created: list[Path]) -> None:
    """Undo :func:`claim` if nothing but the marker was written (the run never started);
    a folder with anything else in it is kept."""
    try:
        names = os.listdir(out)
    except OSError:
        return
    if names != [MARKER]:
        return
    try:
        os.unlink(out / MARKER)
    except OSError:
        return
    _remove(created)


def _remove(created: list[Path]) -> None:
    for d in created:  # deepest first
        try:
            d.rmdir()
        except OSError:
            return


def _missing(out: Path) -> list[Path]:
    created, p = [], out
    while not p.exists() and p.parent != p:
        created.append(p)
        p = p.parent
    return created
