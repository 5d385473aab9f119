"""``viip sweep SPEC.toml``: a grid of trials of one motion (viip.sweep, docs/sweeps.md)."""

from __future__ import annotations

import argparse

from .types import INTEGER, finite

DESCRIPTION = (
    "Run every cell of a sweep spec (TOML: the motion, its fixed options, the axes; docs/sweeps.md). Each cell is "
    "'viip <motion> <options> --out DIR/cells/<index>-<hash>', checked and run as that command, in a worker "
    "process that imports viip once. DIR holds results.csv (a row a cell: options, status, verdict, metrics), "
    "summary.md, heatmap.png (two axes), success.png, cells.jsonl and the cells' folders, written as cells "
    "finish. A cell the command refuses is a 'refused' row; one that crashes or runs out of time a 'failed' "
    "row. Exit code 0: every cell finished, 1: some cell failed, 2: bad input (the spec is checked whole before "
    "any cell runs), 128+N: stopped by signal N (the finished cells and the tables are kept; --resume goes on).")


def workers_count(text):
    if not INTEGER.fullmatch(text) or len(text) > 6 or int(text) < 1:
        raise argparse.ArgumentTypeError(f"got {text!r}; must be an integer >= 1")
    return int(text)


def add_sweep(sub, build_parser) -> None:
    """The ``sweep`` subcommand; ``build_parser`` (viip's whole command line) parses its cells."""
    p = sub.add_parser("sweep", help="run a grid of trials of one motion on a local pool or on Ray",
                       description=DESCRIPTION)
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (docs/sweeps.md)")
    p.add_argument("--workers", type=workers_count, default=None, metavar="N",
                   help="worker processes (with --ray auto: the local Ray instance's CPUs; with --ray ADDRESS: "
                        "at most N cells at once) [default: the CPUs of this machine; with Ray, the cluster's]")
    p.add_argument("--ray", default=None, metavar="ADDRESS|auto",
                   help="run the cells as Ray tasks: auto starts a local Ray instance, ADDRESS joins a cluster "
                        "(host:port of its head, or ray://host:port); needs the [ray] extra [default: a local "
                        "process pool]")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="the sweep's folder, new or empty (--resume: the folder of the sweep to finish) "
                        "[default: runs/sweep-<motion>-<timestamp>[-N]/]")
    p.add_argument("--resume", action="store_true",
                   help="finish the sweep in --out: keep its finished cells, redo the unfinished and failed "
                        "ones (the same spec only) [default: off]")
    p.add_argument("--plots", action="store_true", help="each cell also draws its pictures [default: off]")
    p.add_argument("--cell-timeout", type=finite("s", 0, True), default=600.0, metavar="S",
                   help="a cell still running after S s is stopped and is a 'failed' row [default: 600]")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr [default: off]")
    p.set_defaults(func=cmd_sweep, build_parser=build_parser)


def cmd_sweep(args):
    from ..sweep.pool import WorkerStartError
    from ..sweep.runner import run_sweep
    try:
        return run_sweep(args.spec, args.build_parser, out=args.out, workers=args.workers, ray=args.ray,
                         resume=args.resume, plots=args.plots, cell_timeout=args.cell_timeout, quiet=args.quiet)
    except WorkerStartError as exc:
        import sys
        print(f"viip sweep: {exc}", file=sys.stderr)
        return 1
