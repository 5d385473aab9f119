"""A sweep's folder: claimed like a run folder, locked while a sweep works in it, and the
journal of its cells.

    DIR/.viip-sweep    the marker (viip sweep wrote this folder), locked while a sweep runs
    DIR/spec.toml      the spec, as given
    DIR/sweep.json     the cells (index, id, options) and each session that worked on them
    DIR/cells.jsonl    the journal: one row a finished cell, appended as it finishes
    DIR/cells/<id>/    each cell's run folder (viip.folders' rules)
    DIR/results.csv, summary.md, heatmap.png, success.png   the tables (viip.sweep.table)

A new sweep needs a new or empty --out (``viip.folders``' rules: never the root, the home
or the working folder); only ``--resume`` works in an earlier one, and only with the spec
it was started with. Nothing is written through a symlink: the files are written
atomically (a rename replaces a link), cells/ and a cell's folder must not be links.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
import uuid
from pathlib import Path

from ..errors import BadInput
from ..files import atomic_write
from ..folders import RUN_FILES, RUN_SUFFIXES, FolderError, check_run_folder, claim, free_name, is_protected, normalise
from ..log import to_jsonable

MARKER = ".viip-sweep"
SPEC_COPY = "spec.toml"
STATE = "sweep.json"
JOURNAL = "cells.jsonl"
CELLS = "cells"


class CellFolderError(Exception):
    """A cell's folder holds something viip may not replace (the reason says what)."""


def _lock(path: Path) -> int:
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise BadInput(f"--out: another viip sweep is working in '{path.parent}' now; wait for it or give "
                       "another folder") from None
    return fd


def _check_new(p: Path) -> None:
    if is_protected(p):
        raise BadInput(f"--out: '{p}' is the root, the home or the working folder (or above it); give a folder "
                       "of its own for the sweep")
    if p.is_dir() and any(p.iterdir()):
        names = sorted(e.name for e in p.iterdir())
        hint = (", or --resume to finish the sweep started there" if (p / MARKER).is_file()
                else "; viip never writes over an earlier run")
        raise BadInput(f"--out: folder '{p}' is not empty ({', '.join(names[:4])}{', ...' if len(names) > 4 else ''})"
                       f"; give a new or empty folder{hint}")
    try:
        check_run_folder(p, overwrite=False)
    except FolderError as exc:
        raise BadInput(f"--out: {exc}") from None


class SweepFolder:
    """The folder of one sweep (see the module docstring); ``rows`` {cell id: its row}."""

    def __init__(self, path: Path, lock_fd: int, state: dict, rows: dict):
        self.path = path
        self.lock_fd = lock_fd
        self.state = state
        self.rows = rows
        self.journal_fd = None

    @classmethod
    def open(cls, out, spec, resume: bool, default: bool = False) -> "SweepFolder":
        try:
            p = normalise(out)
        except FolderError as exc:
            raise BadInput(f"--out: {exc}") from None
        ids = [c.id for c in spec.cells]
        if resume:
            if not (p / MARKER).is_file() or (p / MARKER).is_symlink():
                raise BadInput(f"--resume: '{p}' is not a folder viip sweep wrote (no {MARKER}); give the --out of "
                               "the sweep to finish")
            fd = _lock(p / MARKER)
            state = cls._read_state(p)
            old = [c["id"] for c in state.get("cells", [])]
            if old != ids:
                os.close(fd)
                first = next((f"cell {i}: {a} there, {b} here" for i, (a, b) in enumerate(zip(old, ids)) if a != b),
                             f"{len(old)} cells there, {len(ids)} here")
                raise BadInput(f"--resume: {spec.path.name} gives other cells than the sweep in '{p}' ({first}); "
                               "give the spec the sweep was started with, or a new --out")
            rows = cls._read_journal(p, set(ids))
        else:
            if default:
                p = free_name(p)
            _check_new(p)
            p.mkdir(parents=True, exist_ok=True)
            try:
                mfd = os.open(p / MARKER, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
            except FileExistsError:
                raise BadInput(f"--out: another viip sweep started in '{p}' first; give another folder") from None
            with os.fdopen(mfd, "w", encoding="utf-8") as f:  # the token tells a worker it sees this folder
                f.write(json.dumps({"viip_sweep": 1, "pid": os.getpid(), "token": uuid.uuid4().hex}) + "\n")
            fd = _lock(p / MARKER)
            state = {"viip_sweep": 1, "spec_file": str(spec.path), "spec": spec.as_dict(),
                     "cells": [{"index": c.index, "id": c.id, "options": c.options} for c in spec.cells],
                     "sessions": []}
            atomic_write(p / SPEC_COPY, lambda f: f.write(spec.text), binary=False)
            rows = {}
        cells = p / CELLS
        if cells.is_symlink() or (cells.exists() and not cells.is_dir()):
            raise BadInput(f"--out: '{cells}' is not a folder (a symlink or a file); viip writes cells only into "
                           "its own folder")
        cells.mkdir(exist_ok=True)
        folder = cls(p, fd, state, rows)
        return folder

    @staticmethod
    def _read_state(p: Path) -> dict:
        try:
            state = json.loads((p / STATE).read_text(encoding="utf-8"))
            if not isinstance(state, dict) or not isinstance(state.get("cells"), list):
                raise ValueError("no cell list")
            return state
        except (OSError, ValueError) as exc:
            raise BadInput(f"--resume: cannot read {STATE} of '{p}' ({exc}); the folder is not a complete sweep") \
                from None

    @staticmethod
    def _read_journal(p: Path, ids: set) -> dict:
        rows = {}
        try:
            text = (p / JOURNAL).read_text(encoding="utf-8")
        except FileNotFoundError:
            return rows
        except OSError as exc:
            raise BadInput(f"--resume: cannot read {JOURNAL} of '{p}' ({exc.strerror or exc})") from None
        for line in text.splitlines():
            try:
                row = json.loads(line)
            except ValueError:  # a line cut short by a crash of the sweep itself
                continue
            if isinstance(row, dict) and row.get("id") in ids:
                rows[row["id"]] = row
        return rows

    @property
    def token(self) -> str | None:
        """The marker's token: a worker that reads the same one sees this very folder."""
        try:
            return json.loads((self.path / MARKER).read_text(encoding="utf-8")).get("token")
        except (OSError, ValueError, AttributeError):
            return None

    def begin(self, session: dict) -> None:
        self.state["sessions"].append(session)
        self.write_state()

    def write_state(self) -> None:
        atomic_write(self.path / STATE, lambda f: f.write(json.dumps(to_jsonable(self.state), indent=1) + "\n"),
                     binary=False)

    def record(self, row: dict) -> None:
        """Append a finished cell's row to the journal (one line, synced)."""
        if self.journal_fd is None:
            self.journal_fd = os.open(self.path / JOURNAL, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW,
                                      0o644)
        os.write(self.journal_fd, (json.dumps(to_jsonable(row)) + "\n").encode())
        os.fsync(self.journal_fd)
        self.rows[row["id"]] = row

    def cell_dir(self, cell_id: str) -> Path:
        return self.path / CELLS / cell_id

    def prepare_cell(self, cell_id: str) -> bool:
        """May the cell run into its folder? Returns whether an earlier, unfinished run of it
        there is to be replaced (--overwrite); CellFolderError when it may not."""
        d = self.cell_dir(cell_id)
        if d.is_symlink():
            raise CellFolderError(f"its folder '{d}' is a symlink; viip writes cells only into its own folder")
        if not d.exists():
            return False
        if not d.is_dir():
            raise CellFolderError(f"'{d}' is not a folder")
        if not any(d.iterdir()):
            return False
        try:
            check_run_folder(d, overwrite=True)
        except FolderError as exc:
            raise CellFolderError(str(exc)) from None
        return True

    def write_cell(self, cell_id: str, files: dict, overwrite: bool) -> None:
        """Write a cell's files that ran elsewhere (a Ray worker) into its folder."""
        d, _ = claim(self.cell_dir(cell_id), overwrite=overwrite)
        for name, data in files.items():
            if Path(name).name != name or name.startswith(".") or not (name in RUN_FILES or
                                                                       name.endswith(RUN_SUFFIXES)):
                continue  # only the files a run writes, by their plain names
            atomic_write(d / name, lambda f, data=data: f.write(data), binary=True)

    def close(self) -> None:
        for fd in (self.journal_fd, self.lock_fd):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.journal_fd = self.lock_fd = None


def session(backend: str, workers, plots: bool, cell_timeout) -> dict:
    from .. import __version__
    return {"started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "backend": backend, "workers": workers,
            "plots": plots, "cell_timeout_s": cell_timeout, "viip_version": __version__, "pid": os.getpid()}


def sees(folder: str, token: str | None) -> bool:
    """Does this machine see the sweep folder ``folder`` (the same marker token)? A worker
    that does writes its cell in place; one that does not ships the files back."""
    if not token:
        return False
    try:
        return json.loads((Path(folder) / MARKER).read_text(encoding="utf-8")).get("token") == token
    except (OSError, ValueError, AttributeError):
        return False


def read_rows(out, spec) -> dict:
    """The rows of a sweep folder's journal {cell id: row} (the latest per cell), for reading
    a finished sweep's results."""
    return SweepFolder._read_journal(normalise(out), {c.id for c in spec.cells})
