"""Sweeps: grids of trials of one motion, run on a local process pool or on Ray.

A spec (TOML, docs/sweeps.md) names the motion, its fixed options and the axes; every
cell is the command line ``viip <motion> <options> --out DIR/cells/<id>``, run by viip's
own parser and command function in a worker that imports viip once. ``run_sweep`` is
``viip sweep``; ``load_spec`` checks and expands a spec; ``MOTIONS`` is the registry of
sweepable motions.
"""

from .motions import MOTIONS, Motion
from .runner import run_sweep
from .spec import load_spec

__all__ = ["MOTIONS", "Motion", "run_sweep", "load_spec"]
