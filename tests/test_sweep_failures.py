"""viip sweep when cells go wrong: a cell the command refuses is a 'refused' row with the
command's own message; a cell that raises, whose worker dies, or that outlives
--cell-timeout is a 'failed' row naming why, and the sweep goes on; --resume then keeps
the finished cells and redoes the failed ones.

The faults come from a command line whose ``stand`` breaks at chosen heights
(``faulty_parser``: the workers import it by name, as they import viip's own)."""

import csv
import json
import os
import time

from viip.cli import main
from viip.cli.parser import build_parser
from viip.sweep import run_sweep
from viip.sweep import pool as pool_module
from viip.sweep.spec import subcommand

RAISES, DIES, HANGS, STUCK = 0.201, 0.202, 0.203, 0.204


def faulty_parser():
    p = build_parser()
    stand = subcommand(p, "stand")
    real = stand.get_default("func")

    def func(args):
        if args.height == RAISES:
            raise RuntimeError("a bug in this cell")
        if args.height == DIES:
            os._exit(3)
        if args.height == HANGS:
            args.duration = 60.0  # far beyond the timeout: SIGTERM stops the run, which writes its folder
        if args.height == STUCK:
            import signal
            signal.signal(signal.SIGTERM, signal.SIG_IGN)  # like a call stuck in C: only SIGKILL ends it
            time.sleep(60)
        return real(args)

    stand.set_defaults(func=func)
    return p


SPEC = """motion = "stand"
[options]
duration = 0.3
[axes]
height = [0.22, {raises}, {dies}, 0.6, {hangs}, {stuck}, 0.21]
""".format(raises=RAISES, dies=DIES, hangs=HANGS, stuck=STUCK)


def _rows(d):
    return {r["height"]: r for r in csv.DictReader(open(d / "results.csv"))}


def test_refused_crashed_and_timed_out_cells_are_rows_and_the_sweep_goes_on(tmp_path, monkeypatch, capsys):
    # the SIGTERMed run saves its folder within the grace: at 3 s the 60 s stand has logged
    # about 20 s (the faster the loop, the more), whose log.npz alone takes 2.3 s to write
    # on an idle machine; 5 s was too short under CI's load (its metrics.json lost)
    monkeypatch.setattr(pool_module, "KILL_GRACE", 10.0)
    spec = tmp_path / "faults.toml"
    spec.write_text(SPEC)
    out = tmp_path / "sweep"
    t0 = time.monotonic()
    code = run_sweep(spec, faulty_parser, out=out, workers=2, cell_timeout=3.0, quiet=True)
    assert time.monotonic() - t0 < 60
    assert code == 1  # some cell failed
    rows = _rows(out)
    assert len(rows) == 7
    assert rows["0.22"]["status"] == "ok" and rows["0.21"]["status"] == "ok"  # the cells after the faults ran
    assert rows["0.6"]["status"] == "refused"
    assert rows["0.6"]["reason"].startswith("--height: got 0.6 m;")  # the command's own words
    assert rows[str(RAISES)]["status"] == "failed"
    assert rows[str(RAISES)]["reason"].startswith("RuntimeError: a bug in this cell (at test_sweep_failures.py:")
    assert rows[str(DIES)]["status"] == "failed" and "exited with code 3" in rows[str(DIES)]["reason"]
    assert rows[str(HANGS)]["status"] == "failed" and "exceeded --cell-timeout 3 s" in rows[str(HANGS)]["reason"]
    assert rows[str(STUCK)]["status"] == "failed" and "killed" in rows[str(STUCK)]["reason"]
    # the stopped cell still wrote its folder (the run caught SIGTERM): its log up to the stop
    hung = json.loads((out / "cells" / rows[str(HANGS)]["cell"] / "metrics.json").read_text())
    assert hung["status"] == "interrupted" and hung["reason"].startswith("SIGTERM at t = ")
    ok = out / "cells" / rows["0.22"]["cell"]
    assert {"log.npz", "config.json", "metrics.json"} <= {p.name for p in ok.iterdir()}
    assert not any(p.suffix == ".png" for p in ok.iterdir())  # no pictures without --plots
    summary = (out / "summary.md").read_text()
    assert "Complete: every cell has a row (7 of 7)" in summary and "## Failed" in summary
    assert "## Refused" in summary and "--height: got 0.6 m" in summary

    # --resume with the real command line: the failed cells run again, the others are kept
    kept = {h: json.loads((out / "cells" / r["cell"] / "metrics.json").read_text())["wall_time_s"]
            for h, r in rows.items() if r["status"] == "ok"}
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(out), "--resume", "--workers", "2", "--quiet"]) == 0
    again = _rows(out)
    assert [again[h]["status"] for h in ("0.22", str(RAISES), str(DIES), str(HANGS), str(STUCK), "0.21")] == ["ok"] * 6
    assert again["0.6"]["status"] == "refused"
    for h, wall in kept.items():  # not run again
        assert json.loads((out / "cells" / again[h]["cell"] / "metrics.json").read_text())["wall_time_s"] == wall
    assert len((out / "cells.jsonl").read_text().splitlines()) == 7 + 4  # the redone cells appended once each
