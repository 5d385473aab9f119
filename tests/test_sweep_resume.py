"""viip sweep stopped by a signal (a real process, os.kill): exit 128 + N, the finished cells
and the tables consistent (results.csv = the journal, every row's folder complete, the
summary says it stopped); --resume keeps those cells and runs the rest; an earlier sweep's
folder is never written over without --resume."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from viip.cli import main

SRC = str(Path(__file__).resolve().parents[1] / "src")
SPEC = """motion = "stand"
description = "pushed stands"
[options]
duration = 1.2
push-time = 0.2
[axes]
push = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
push-dir = ["+y", "-x"]
"""


def _journal(out: Path) -> list[dict]:
    p = out / "cells.jsonl"
    return [json.loads(x) for x in p.read_text().splitlines()] if p.exists() else []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stopped_sweep_keeps_its_finished_cells_and_resume_finishes_it(tmp_path, capsys, sig):
    spec = tmp_path / "push.toml"
    spec.write_text(SPEC)
    out = tmp_path / "sweep"
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-m", "viip.cli", "sweep", str(spec), "--out", str(out), "--workers", "2"],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 120
    while len(_journal(out)) < 2 and time.monotonic() < end and p.poll() is None:
        time.sleep(0.05)
    os.kill(p.pid, sig)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 128 + sig, stderr
    assert "Traceback" not in stderr
    assert "sweep: stopped early" in stdout and "--resume" in stdout
    rows = _journal(out)
    assert 2 <= len(rows) < 12
    table = list(csv.DictReader(open(out / "results.csv")))
    assert [r["cell"] for r in table] == sorted(r["id"] for r in rows)  # the table is the journal
    for r in rows:  # every finished cell's folder is complete
        m = json.loads((out / "cells" / r["id"] / "metrics.json").read_text())
        assert m["status"] == r["status"] == "ok"
    assert "**Stopped early**" in (out / "summary.md").read_text()
    walls = {r["id"]: json.loads((out / "cells" / r["id"] / "metrics.json").read_text())["wall_time_s"] for r in rows}

    assert main(["sweep", str(spec), "--out", str(out)]) == 2  # never over an earlier sweep
    assert "--resume to finish the sweep" in capsys.readouterr().err
    assert main(["sweep", str(spec), "--out", str(out), "--resume", "--workers", "2", "--quiet"]) == 0
    table = list(csv.DictReader(open(out / "results.csv")))
    assert len(table) == 12 and all(r["status"] == "ok" for r in table)
    for cid, wall in walls.items():  # kept, not run again
        assert json.loads((out / "cells" / cid / "metrics.json").read_text())["wall_time_s"] == wall
    ids = [r["id"] for r in _journal(out)]
    assert len(ids) == len(set(ids)) == 12  # each cell recorded once
    assert "Complete: every cell has a row (12 of 12)" in (out / "summary.md").read_text()
    assert (out / "heatmap.png").stat().st_size > 0 and (out / "success.png").stat().st_size > 0
