"""A cell run where the sweep folder is not seen (a cluster's machine): in a scratch folder,
its files shipped back and written by the sweep's machine, the same as a cell written in
place; only a run's own files, by plain names, are written."""

import json

from viip.cli.parser import build_parser
from viip.sweep.cell import TIMING, run_cell, run_cell_elsewhere
from viip.sweep.folder import SweepFolder, sees
from viip.sweep.spec import load_spec


def test_a_cell_run_elsewhere_is_the_cell_run_in_place(tmp_path):
    spec_file = tmp_path / "s.toml"
    spec_file.write_text('motion = "stand"\n[options]\nduration = 0.3\nbase-vel-noise = 0.01\nestimator = "ideal"\n')
    spec = load_spec(spec_file, build_parser())
    folder = SweepFolder.open(tmp_path / "sweep", spec, resume=False)
    try:
        c = spec.cells[0]
        d = folder.cell_dir(c.id)
        task = {"index": 0, "id": c.id, "argv": c.argv("stand") + ["--quiet", f"--out={d}", "--no-plots"],
                "out": str(d)}
        assert sees(str(folder.path), folder.token) and not sees(str(folder.path), "another") \
            and not sees(str(tmp_path), folder.token)
        row, files = run_cell_elsewhere(task, build_parser)
        assert row["status"] == "ok" and row["shipped"] and not d.exists()  # nothing written here
        assert {"log.npz", "config.json", "metrics.json"} <= set(files) and ".viip-run" not in files
        folder.write_cell(c.id, dict(files, **{"../escape.json": b"{}", ".hidden": b"x", "notes.txt": b"x"}), False)
        assert sorted(p.name for p in d.iterdir()) == sorted([".viip-run", *files])  # only the run's files
        assert not (folder.path / "cells" / "escape.json").exists()
        shipped = json.loads((d / "metrics.json").read_text())
        here = tmp_path / "here"
        again = run_cell(dict(task, out=str(here), argv=task["argv"][:-2] + [f"--out={here}", "--no-plots"]),
                         build_parser)
        assert {k: v for k, v in again["metrics"].items() if k not in TIMING} == \
            {k: v for k, v in row["metrics"].items() if k not in TIMING}
        local = json.loads((here / "metrics.json").read_text())
        assert {k: v for k, v in local.items() if k not in TIMING} == {k: v for k, v in shipped.items() if k not in TIMING}
    finally:
        folder.close()
