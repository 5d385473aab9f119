"""The motions a sweep can run: one registry entry each.

A sweep's cell is the command line ``viip <command> <options>``: the motion's options are
the options of its subcommand, read from the command line's own parser, so an entry only
names the subcommand and the metrics its summary shows beside the success rates. A motion
another module adds becomes sweepable with one line here.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Motion:
    """A sweepable motion: ``command`` is its subcommand of ``viip``; ``key_metrics`` the
    metrics.json keys summary.md gives per axis value (their median over the cells that ran)."""

    command: str
    key_metrics: tuple[str, ...] = ()


#: motion name -> its entry
MOTIONS = {
    "stand": Motion("stand", ("max_com_horizontal_excursion_m", "recovered_time_after_push_s", "zmp_margin_min_m")),
    "jump": Motion("jump", ("apex_error_m", "settle_time_s", "peak_grf_filtered_bw", "zmp_margin_min_m")),
    "step": Motion("step", ("swing_clearance_m", "settle_time_s", "zmp_margin_min_m")),
    "walk": Motion("walk", ("end_error_m", "max_step_time_s", "landing_error_max_m")),
}

#: options a sweep sets itself on every cell (never in a spec): the cell's folder, no
#: progress line, the pictures by --plots; and what needs a person at the machine
MANAGED = {"out": "viip sweep gives each cell its folder DIR/cells/<index>-<hash>",
           "overwrite": "viip sweep decides (only --resume redoes a cell's folder)",
           "quiet": "cells never print a progress line",
           "no-plots": "pictures are drawn with viip sweep --plots",
           "check-only": "a cell runs; viip sweep checks the whole spec before any cell",
           "viewer": "a sweep's cells run headless",
           "video": "a sweep writes no videos",
           "help": "not a run option"}
