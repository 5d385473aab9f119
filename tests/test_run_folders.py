"""Where a run is written: never outside --out, never over an earlier run unless asked,
never lost -- each repro of the probe."""

import errno
import json
import os
from pathlib import Path

import pytest

from viip.cli import main
from viip.folders import MARKER

FAST = ["--duration", "0.02", "--quiet"]


@pytest.fixture
def no_sim(monkeypatch):
    from viip.sim import harness

    def boom(*a, **k):
        raise AssertionError("the simulator was set up")
    monkeypatch.setattr(harness.MujocoSim, "step", boom)


def _bad(capsys, argv, *must):
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2 and "Traceback" not in err and len(err.splitlines()) == 1, (rc, out, err)
    for m in must:
        assert m in err, (m, err)
    return err


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_an_earlier_run_is_not_overwritten(capsys, tmp_path, no_sim):
    old = tmp_path / "old_jump"
    old.mkdir()
    for name in (MARKER, "log.npz", "config.json", "metrics.json", "grf.png", "snapshots.png"):
        (old / name).write_text("the jump")
    _bad(capsys, ["stand", *FAST, "--out", str(old)], "--out", "not empty", "--overwrite")
    assert all((old / n).read_text() == "the jump" for n in ("log.npz", "grf.png"))


def test_overwrite_replaces_an_earlier_viip_run_whole(capsys, tmp_path):
    old = tmp_path / "old_jump"
    old.mkdir()
    for name in (MARKER, "log.npz", "config.json", "metrics.json", "grf.png", "snapshots.png", ".log.npz.x.tmp.npz"):
        (old / name).write_text("the jump")
    rc, out, err = _run(capsys, ["stand", *FAST, "--out", str(old), "--overwrite"])
    assert rc == 0, err
    names = sorted(p.name for p in old.iterdir())
    assert names == sorted([MARKER, "config.json", "estimate.png", "loci.png", "log.npz", "metrics.json",
                            "profile.toml", "scene.xml"])
    wrote = out.splitlines()[-1]
    assert "grf.png" not in wrote and "snapshots.png" not in wrote and "loci.png" in wrote


@pytest.mark.parametrize("setup,must", [
    (lambda d: (d / "notes.txt").write_text("mine"), "not written by viip"),
    (lambda d: ((d / MARKER).write_text(""), (d / "notes.txt").write_text("mine")), "did not write"),
    (lambda d: ((d / MARKER).write_text(""), (d / "log.npz").mkdir()), "did not write"),
    (lambda d: ((d / MARKER).write_text(""), (d / "loci.png").symlink_to("/etc/hostname")), "did not write"),
])
def test_overwrite_only_empties_a_folder_viip_wrote(capsys, tmp_path, no_sim, setup, must):
    d = tmp_path / "d"
    d.mkdir()
    setup(d)
    before = sorted(p.name for p in d.iterdir())
    _bad(capsys, ["stand", *FAST, "--out", str(d), "--overwrite"], "--out", must)
    assert sorted(p.name for p in d.iterdir()) == before


@pytest.mark.parametrize("where", ["/", "home", "cwd", "above_cwd"])
def test_root_home_and_the_working_folder_are_never_run_folders(capsys, tmp_path, monkeypatch, no_sim, where):
    cwd = tmp_path / "work" / "here"
    cwd.mkdir(parents=True)
    monkeypatch.chdir(cwd)
    target = {"/": "/", "home": str(Path.home()), "cwd": ".", "above_cwd": ".."}[where]
    _bad(capsys, ["stand", *FAST, "--out", target, "--overwrite"], "--out")


def test_out_is_normalised_before_anything_is_created(capsys, tmp_path):
    a = tmp_path / "A"
    a.mkdir()
    rc, out, err = _run(capsys, ["stand", *FAST, "--out", str(a / "x" / "y" / ".." / "run")])
    assert rc == 0, err
    assert (a / "x" / "run" / "log.npz").is_file() and not (a / "x" / "y").exists()


def test_two_runs_in_the_same_second_get_two_folders(capsys, tmp_path, monkeypatch):
    import time
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(time, "strftime", lambda fmt, *a: "20250101-120000" if "%H" in fmt else "2025")
    for _ in range(2):
        rc, out, err = _run(capsys, ["stand", *FAST])
        assert rc == 0, err
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert runs == ["stand-20250101-120000", "stand-20250101-120000-2"]
    assert all((tmp_path / "runs" / r / "log.npz").is_file() for r in runs)


def test_an_out_that_another_run_claimed_first_is_refused(capsys, tmp_path, monkeypatch):
    """Both checked an empty folder; the second to claim it (its marker exists) stops."""
    from viip.cli import commands
    d = tmp_path / "shared"
    real = commands.make_out

    def racing(out, **kw):
        (Path(out) / MARKER).write_text("the other run")
        return real(out, **kw)
    monkeypatch.setattr(commands, "make_out", racing)
    d.mkdir()
    _bad(capsys, ["stand", *FAST, "--out", str(d)], "--out", "another viip run")
    assert (d / MARKER).read_text() == "the other run"


def test_a_log_npz_folder_is_refused_before_simulating(capsys, tmp_path, no_sim):
    (tmp_path / "X" / "log.npz").mkdir(parents=True)
    _bad(capsys, ["stand", *FAST, "--out", str(tmp_path / "X")], "--out", "not empty")


def test_a_run_that_cannot_save_its_log_still_says_why(capsys, tmp_path, monkeypatch):
    from viip.log import RunLog

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(RunLog, "save", full)
    out = tmp_path / "r"
    rc, stdout, err = _run(capsys, ["stand", *FAST, "--out", str(out)])
    assert rc == 1 and "Traceback" not in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "failed" and "log.npz" in m["reason"] and "No space left" in m["reason"]
    assert (out / "config.json").is_file() and "log.npz" not in stdout.splitlines()[-1]


def test_a_picture_that_cannot_be_drawn_does_not_lose_the_run(capsys, tmp_path, monkeypatch):
    import viip.analysis.plots as plots

    def broken(*a, **k):
        raise RuntimeError("no fonts")
    monkeypatch.setattr(plots, "plot_loci", broken)
    out = tmp_path / "r"
    rc, stdout, err = _run(capsys, ["stand", *FAST, "--out", str(out)])
    assert rc == 0 and "no fonts" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "ok" and "no fonts" in m["pictures_error"]


def test_check_only_simulates_and_writes_nothing(capsys, tmp_path, no_sim):
    rc, out, err = _run(capsys, ["jump", "--check-only", "--out", str(tmp_path / "j")])
    assert rc == 0 and "every check passed" in out, err
    assert not (tmp_path / "j").exists()


def test_bench_json_is_checked_before_timing(capsys, tmp_path, monkeypatch):
    import viip.bench

    def never(*a, **k):
        raise AssertionError("timed")
    monkeypatch.setattr(viip.bench, "run_bench", never)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for value, must in (("", "''"), (str(fifo), "not a regular file"), (str(tmp_path), "not a regular file"),
                        (str(tmp_path / ("a" * 300)), "too long"), (str(tmp_path / ("a" * 250)), "too long")):
        _bad(capsys, ["bench", "--json", value], "--json", must)
