"""A sweep's spec (TOML): the motion, its fixed options, the axes; checked whole and
expanded into cells before any cell runs.

    motion = "jump"              # a viip.sweep.motions entry
    description = "..."          # optional, shown in summary.md
    seed = 7                     # optional (default 0): the per-cell seeds derive from it
    [options]                    # fixed options of every cell, named as on the command line
    duration = 3.0
    [axes]                       # one value list per option; the cells are their product
    jump-height = [0.03, 0.05]
    delay = { start = 0, stop = 0.01, step = 0.005 }   # a range, both ends included
    stoop-depth = { start = 0.03, stop = 0.07, num = 5 } # evenly spaced values
    seed = { count = 3 }         # replicates: three seeds derived from the spec's seed

Every value is checked by the command line's own parser action of that option (its type
and choices), so a spec is refused for exactly what ``viip <motion>`` refuses at parsing;
what the command refuses later (the robot's limits, the feasibility check) makes a cell
``refused``, not the spec. A spec error is a ``BadInput`` naming the file and the key.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..cli.checks import check_truth_options
from ..cli.exits import one_line
from ..errors import BadInput
from .motions import MANAGED, MOTIONS

MAX_SPEC_BYTES = 1 << 20
MAX_CELLS = 100_000
MAX_AXIS = 10_000
TOP_KEYS = ("motion", "description", "seed", "options", "axes")


@dataclass(frozen=True)
class Cell:
    """One trial: ``options`` {option: value} (the spec's values, the derived seed included);
    ``id`` ``<index>-<hash of the options>`` names its folder DIR/cells/<id>."""

    index: int
    id: str
    options: dict

    def argv(self, motion: str) -> list[str]:
        """The cell's command line after ``viip``, without the options the sweep manages."""
        out = [MOTIONS[motion].command]
        for k, v in self.options.items():
            if isinstance(v, bool):
                if v:
                    out.append(f"--{k}")
            else:
                out.append(f"--{k}={as_text(v)}")
        return out


@dataclass
class Spec:
    path: Path
    motion: str
    description: str
    seed: int
    options: dict
    axes: dict                    # option -> list of values (a seed count: the replicate numbers)
    cells: list = field(default_factory=list)
    text: str = ""
    seed_count: int = 0           # seed = {count = N}: N replicates per combination

    @property
    def plot_axes(self) -> list[str]:
        """The axes results are tabulated over (replicate seeds are pooled, not an axis)."""
        return [k for k in self.axes if not (k == "seed" and self.seed_count)]

    def as_dict(self) -> dict:
        return {"motion": self.motion, "description": self.description, "seed": self.seed, "options": self.options,
                "axes": self.axes, "seed_count": self.seed_count, "cells": len(self.cells)}


def as_text(v) -> str:
    """A spec value as the command line writes it (floats in their shortest exact form)."""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def subcommand(parser: argparse.ArgumentParser, command: str):
    """The subparser of ``command``, or None."""
    for act in parser._actions:
        if isinstance(act, argparse._SubParsersAction):
            return act.choices.get(command)
    return None


def option_actions(sub) -> dict:
    """option name (without --) -> its argparse action."""
    return {s[2:]: act for act in sub._actions for s in act.option_strings if s.startswith("--")}


def check_value(label: str, name: str, act, v) -> None:
    """``v`` as the parser takes ``--name``, or BadInput naming ``label``."""
    if act.nargs == 0:  # a switch
        if not isinstance(v, bool):
            raise BadInput(f"{label}: got {v!r}; --{name} is a switch: true or false")
        return
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise BadInput(f"{label}: got {v!r}; must be a number or a string (the value of --{name})")
    text = as_text(v)
    value = text
    if act.type is not None:
        try:
            value = act.type(text)
        except (argparse.ArgumentTypeError, ValueError, TypeError) as exc:
            raise BadInput(f"{label}: {one_line(exc)}") from None
    if act.choices is not None and value not in act.choices:
        raise BadInput(f"{label}: got {text!r}; must be one of {', '.join(map(str, act.choices))}")


def _number(label, raw, key):
    x = raw.get(key)
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise BadInput(f"{label}.{key}: got {x!r}; must be a finite number")
    return x


def _clean(x: float) -> float:
    x = round(float(x), 12)
    return 0.0 if x == 0 else x


def expand_axis(label: str, name: str, raw) -> list | int:
    """An axis' values; for ``seed = {count = N}`` the count N."""
    if isinstance(raw, list):
        if not raw:
            raise BadInput(f"{label}: empty; give at least one value")
        seen = set()
        for i, v in enumerate(raw):
            key = json.dumps(v, sort_keys=True, default=str)
            if key in seen:
                raise BadInput(f"{label}[{i}]: got {v!r} a second time; each value once")
            seen.add(key)
        return list(raw)
    if not isinstance(raw, dict):
        raise BadInput(f"{label}: got {raw!r}; an axis is a list of values, {{start, stop, step}}, "
                       "{start, stop, num}" + (" or {count}" if name == "seed" else "") + " (use [options] for one value)")
    keys = set(raw)
    if name == "seed" and keys == {"count"}:
        n = raw["count"]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_AXIS:
            raise BadInput(f"{label}.count: got {n!r}; must be an integer from 1 to {MAX_AXIS}")
        return n
    if keys == {"start", "stop", "step"}:
        a, b, h = (_number(label, raw, k) for k in ("start", "stop", "step"))
        if not h > 0 or b < a:
            raise BadInput(f"{label}: got start {a}, stop {b}, step {h}; needs step > 0 and stop >= start")
        n = int(math.floor((b - a) / h + 1e-9)) + 1
        if n > MAX_AXIS:
            raise BadInput(f"{label}: {n} values; at most {MAX_AXIS}")
        if all(isinstance(x, int) for x in (a, b, h)):
            return [a + i * h for i in range(n)]
        return [_clean(a + i * h) for i in range(n)]
    if keys == {"start", "stop", "num"}:
        a, b = _number(label, raw, "start"), _number(label, raw, "stop")
        n = raw["num"]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_AXIS:
            raise BadInput(f"{label}.num: got {n!r}; must be an integer from 1 to {MAX_AXIS}")
        if n == 1:
            return [_clean(a)]
        vals = [_clean(a + (b - a) * i / (n - 1)) for i in range(n)]
        if len(set(vals)) < n:
            raise BadInput(f"{label}: start {a} and stop {b} give repeated values with num {n}")
        return vals
    raise BadInput(f"{label}: got the keys {', '.join(sorted(keys))}; a range is {{start, stop, step}} or "
                   "{start, stop, num}" + (" (or {count} for seeds)" if name == "seed" else ""))


def derived_seed(spec_seed: int, options: dict, replicate: int) -> int:
    """A cell's seed: from the spec's seed, the cell's other options and its replicate number."""
    key = json.dumps({"seed": spec_seed, "options": options, "replicate": replicate}, sort_keys=True)
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:4], "big") % (2 ** 31)


def cell_hash(motion: str, options: dict) -> str:
    key = json.dumps({"motion": motion, "options": options}, sort_keys=True)
    return hashlib.sha256(key.encode()).hexdigest()[:10]


def read_spec(path) -> tuple[Path, str, dict]:
    p = Path(path)
    try:
        if not p.is_file():
            raise BadInput(f"SPEC: '{p}' is not a file; give a sweep spec (.toml, docs/sweeps.md)")
        if p.stat().st_size > MAX_SPEC_BYTES:
            raise BadInput(f"SPEC: '{p}' is larger than {MAX_SPEC_BYTES} bytes")
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise BadInput(f"SPEC: cannot read '{p}' ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise BadInput(f"SPEC: '{p}' is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise BadInput(f"{p.name}: not valid TOML ({one_line(exc)})") from None
    return p, text, data


def _name(label: str, key: str, actions: dict, command: str, where: dict) -> str:
    name = key.replace("_", "-")
    if name in MANAGED:
        raise BadInput(f"{label}: --{name} cannot be in a spec ({MANAGED[name]})")
    if name not in actions:
        known = ", ".join(sorted(k for k in actions if k not in MANAGED))
        raise BadInput(f"{label}: not an option of viip {command} (its options: {known})")
    if name in where:
        raise BadInput(f"{label}: --{name} is given twice (as {where[name]} and as {label})")
    return name


def load_spec(path, parser: argparse.ArgumentParser) -> Spec:
    """Read, check and expand a spec against the command line ``parser`` (``viip``'s)."""
    p, text, data = read_spec(path)
    f = p.name
    for k in data:
        if k not in TOP_KEYS:
            raise BadInput(f"{f}: {k}: not a spec key (the keys: {', '.join(TOP_KEYS)})")
    motion = data.get("motion")
    if motion not in MOTIONS:
        raise BadInput(f"{f}: motion: got {motion!r}; must be one of {', '.join(MOTIONS)}")
    command = MOTIONS[motion].command
    sub = subcommand(parser, command)
    if sub is None:
        raise BadInput(f"{f}: motion: '{motion}' has no command 'viip {command}' in this viip")
    actions = option_actions(sub)
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise BadInput(f"{f}: description: got {desc!r}; must be a string")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
        raise BadInput(f"{f}: seed: got {seed!r}; must be an integer >= 0")
    where: dict = {}
    fixed, axes = {}, {}
    for table in ("options", "axes"):
        raw = data.get(table, {})
        if not isinstance(raw, dict):
            raise BadInput(f"{f}: {table}: got {raw!r}; must be a table ([{table}])")
        for key, v in raw.items():
            label = f"{f}: {table}.{key}"
            name = _name(label, key, actions, command, where)
            where[name] = f"{table}.{key}"
            if table == "options":
                check_value(label, name, actions[name], v)
                fixed[name] = v
            else:
                vals = expand_axis(label, name, v)
                if not isinstance(vals, int):
                    for i, x in enumerate(vals):
                        check_value(f"{label}[{i}]", name, actions[name], x)
                axes[name] = vals
    spec = Spec(p, motion, desc, seed, fixed, {}, text=text)
    spec.seed_count = axes["seed"] if isinstance(axes.get("seed"), int) else 0
    spec.axes = {k: (list(range(v)) if isinstance(v, int) else v) for k, v in axes.items()}
    spec.cells = expand(spec, seeded="seed" in actions)
    check_cells(spec, parser)
    return spec


def expand(spec: Spec, seeded: bool) -> list[Cell]:
    names = list(spec.axes)
    n = math.prod(len(v) for v in spec.axes.values()) if names else 1
    if n > MAX_CELLS:
        raise BadInput(f"{spec.path.name}: axes: {n} cells; at most {MAX_CELLS}")
    width = max(4, len(str(n - 1)))
    cells = []
    for i, combo in enumerate(itertools.product(*spec.axes.values())):
        opts = dict(spec.options)
        replicate = 0
        for k, v in zip(names, combo):
            if k == "seed" and spec.seed_count:
                replicate = v
            else:
                opts[k] = v
        if seeded and "seed" not in opts:
            opts["seed"] = derived_seed(spec.seed, opts, replicate)
        cells.append(Cell(i, f"{i:0{width}d}-{cell_hash(spec.motion, opts)}", opts))
    return cells


def check_cells(spec: Spec, parser) -> None:
    """Every cell's command line parses (the parser's own last word on the options), and its
    --base-vel-noise or --delay comes with the ideal estimator (``check_truth_options``)."""
    def where(cell):  # named in a refusal only (a spec may hold 100 000 cells)
        return f"{spec.path.name}: cell {cell.index} ({json.dumps(cell.options)})"

    for cell in spec.cells:
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err):
                args = parser.parse_args(cell.argv(spec.motion) + ["--out=cell"])
        except SystemExit:
            msg = one_line(err.getvalue()).split(": ", 1)[-1]
            raise BadInput(f"{where(cell)}: {msg}") from None
        try:
            check_truth_options(args)
        except BadInput as exc:
            raise BadInput(f"{where(cell)}: {exc} (a spec: estimator = \"ideal\" in [options])") from None
