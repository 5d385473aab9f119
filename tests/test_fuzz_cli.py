"""A property-based fuzz of the command line, in process: every command line of options
and values drawn from valid, edge and hostile ones goes through every check the run
commands make (parsing, robot, simulator set-up, posture, feasibility, output folder) with
``--check-only``, which simulates and writes nothing. Each ends with exit code 0 (every
check passed) or 2 and exactly one line on stderr: never a traceback, never a hang, never
a file written."""

import os
import string
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from viip.cli import main

#: cases per run of the fuzz (CI: 1200, about 25 s on 2 cores); VIIP_FUZZ_RANDOM=1 draws new
#: ones each run instead of the same derandomized sequence
CASES = int(os.environ.get("VIIP_FUZZ_CASES", "1200"))
DERANDOMIZE = os.environ.get("VIIP_FUZZ_RANDOM", "") in ("", "0")

HOSTILE = ["", " ", "nan", "-nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "0", "-0", "-1", "1_0", "٣", "１",
           "0x10", "1e", ".", "--", "-x", "+y", "abc", "a" * 300, "0.2 ", "\t1", "1,2", "None", "True"]


def numbers(lo, hi):
    """Values of a numeric option: in range (most), near the ends, and hostile text."""
    return st.one_of(
        st.floats(lo, hi, allow_nan=False).map(lambda x: f"{x:.4g}"),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.sampled_from(HOSTILE),
    )


def _opts(opt_values: dict):
    """A random subset of ``opt_values`` (option -> strategy of its text), as argv."""
    return st.lists(st.sampled_from(sorted(opt_values)), unique=True, max_size=5).flatmap(
        lambda names: st.tuples(*[opt_values[n] for n in names]).map(
            lambda vals, names=names: [x for n, v in zip(names, vals) for x in ((n,) if v is None else (n, v))]))


FLAG = st.none()
COMMON = {
    "--dt": numbers(1e-4, 0.01), "--physics-dt": numbers(1e-4, 1e-3), "--push": numbers(0, 0.5),
    "--push-time": numbers(0, 2),
    "--push-dir": st.sampled_from(["+x", "-x", "+y", "-y", "up", "", "x", "45", "-30", "360", "1e308", "nan", "90deg"]),
    "--max-steps": st.sampled_from(["0", "4", "-1", "1e3", "x", ""]),
    "--sim-mass-scale": numbers(0.5, 1.5), "--sim-friction": numbers(0.1, 1.5),
    "--sim-com-offset": st.sampled_from(["0,0,0", "0.01,0,0", "1,1,1", "nan,0,0", "0,0", "a,b,c"]),
    "--base-vel-noise": numbers(0, 0.1), "--delay": numbers(0, 0.01),
    "--seed": st.one_of(st.integers(-5, 10**30).map(str), st.sampled_from(HOSTILE)),
    "--robot": st.sampled_from(["hoap1", "hoap1", "hoap1", "nosuch", "x.xml", "x.urdf", "/", "a" * 300 + ".xml"]),
    "--feet": st.sampled_from(["l_sole_site,r_sole_site", "a,b", ",", "l_sole_site", "l_shank,r_sole_site"]),
    "--sole-size": st.sampled_from(["0.1,0.05", "0,0.05", "nan,1", "-1,2", "0.1", "a,b", "1e300,1e300"]),
    "--seed-posture": st.sampled_from(["half_sitting", "nosuch", "", "a" * 200]),
    "--srdf": st.sampled_from(["nosuch.srdf", "/", ""]),
    "--estimator": st.sampled_from(["ideal", "ekf", "kalman", ""]),
    "--sensor-model": st.sampled_from(["ideal", "realistic", "nosuch.toml", "/", "", "realistic.toml"]),
    "--fault-policy": st.sampled_from(["raise", "hold", "ignore", ""]),
    "--overwrite": FLAG, "--viewer": FLAG,
}
MOTIONS = {
    "stand": {**COMMON, "--height": numbers(0.16, 0.27), "--duration": numbers(0.01, 5)},
    "jump": {**COMMON, "--liftoff-height": numbers(0.18, 0.25), "--stoop-depth": numbers(0.01, 0.08),
             "--jump-height": numbers(0, 0.08), "--landing-depth": numbers(0.01, 0.08),
             "--landing-height": numbers(0.18, 0.25), "--ground-offset": numbers(-0.03, 0.03),
             "--duration": numbers(0.5, 5), "--video": FLAG, "--no-trials": FLAG},
    "step": {"--model": st.sampled_from(["hoap1", "pointmass", "robot"]), "--increment": numbers(0, 0.03),
             "--increment-leg": st.sampled_from(["K", "S", "k", ""]), "--stance": numbers(0.05, 0.15),
             "--height": numbers(0.16, 0.24), "--step-length": numbers(-0.06, 0.06), "--duration": numbers(0.1, 3),
             "--fault-policy": COMMON["--fault-policy"], "--overwrite": FLAG, "--viewer": FLAG, "--video": FLAG,
             "--no-trials": FLAG,
             **{k: COMMON[k] for k in ("--robot", "--feet", "--sole-size", "--estimator", "--sensor-model", "--seed")}},
}
MOTIONS["walk"] = {
    "--steps": st.sampled_from(["1", "3", "0", "101", "-2", "x", "1e9"]), "--step-length": numbers(-0.06, 0.06),
    "--step-width": numbers(0, 0.25), "--turn": numbers(-100, 100), "--height": numbers(0.16, 0.27),
    "--duration": numbers(0.1, 3),
    **{k: COMMON[k] for k in ("--dt", "--physics-dt", "--push", "--push-time", "--push-dir", "--max-steps", "--seed",
                              "--robot", "--feet", "--sole-size", "--estimator", "--sensor-model", "--fault-policy",
                              "--sim-mass-scale", "--sim-friction", "--sim-com-offset", "--overwrite", "--viewer")},
    "--video": FLAG,
}
OUT_NAMES = st.one_of(
    st.text(string.ascii_letters + string.digits + "._-", min_size=1, max_size=12),
    st.sampled_from(["run", "a/b/../c", "../up", "x/./y", "deep/" * 20 + "r", "exists_empty", "exists_full",
                     "exists_viip", "a_file", "a_file/sub", "link_out", "a" * 300]),
)


@st.composite
def command_lines(draw):
    cmd = draw(st.sampled_from(["stand", "stand", "jump", "jump", "step", "walk"]))
    argv = [cmd, *draw(_opts(MOTIONS[cmd]))]
    out = draw(st.one_of(st.none(), OUT_NAMES))
    return argv, out


def _arena(root: Path) -> None:
    """The folders a fuzzed --out may name: empty, full (foreign), an earlier viip run, a
    file, a symlink out of the arena."""
    (root / "exists_empty").mkdir()
    (root / "exists_full").mkdir()
    (root / "exists_full" / "notes.txt").write_text("mine")
    (root / "exists_viip").mkdir()
    for name in (".viip-run", "log.npz", "config.json", "metrics.json", "loci.png"):
        (root / "exists_viip" / name).write_text("x")
    (root / "a_file").write_text("x")
    (root / "outside").mkdir()
    (root / "link_out").symlink_to(root / "outside")


def _snapshot(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.is_dir(), p.stat().st_size if p.is_file() else 0)
            for p in sorted(root.rglob("*"))}


def test_fuzz_the_command_line(tmp_path_factory, capsys, monkeypatch):
    root = tmp_path_factory.mktemp("fuzz")
    arena = root / "arena"
    arena.mkdir()
    _arena(arena)
    monkeypatch.chdir(arena)  # relative names, the default runs/ folder: all inside the arena
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    before = _snapshot(arena)
    seen = {"cases": 0, "passed": 0, "slowest": 0.0}

    @settings(max_examples=CASES, deadline=None, database=None, derandomize=DERANDOMIZE,
              suppress_health_check=list(HealthCheck))
    @given(command_lines())
    def one(case):
        argv, out = case
        argv = [*argv, "--check-only", "--quiet"] + ([] if out is None else ["--out", out])
        t0 = time.perf_counter()
        rc = main(argv)
        dt = time.perf_counter() - t0
        got = capsys.readouterr()
        seen["cases"] += 1
        seen["slowest"] = max(seen["slowest"], dt)
        assert "Traceback" not in got.out + got.err, argv
        assert rc in (0, 2), (argv, rc, got.err)
        if rc == 2:
            lines = got.err.splitlines()
            assert len(lines) == 1 and lines[0].strip(), (argv, got.err)
        else:
            seen["passed"] += 1
            assert "--check-only" in got.out, argv
        assert dt < 10, (argv, dt)  # no hang
        assert _snapshot(arena) == before, argv  # --check-only writes nothing, anywhere

    one()
    print(f"fuzz: {seen['cases']} command lines, {seen['passed']} passed every check, "
          f"slowest {seen['slowest']:.2f} s")
    assert seen["cases"] >= min(CASES, 1000)
    assert seen["passed"] > 0.05 * seen["cases"]  # the fuzz reaches the deep checks, not only argparse


@pytest.mark.parametrize("argv", [
    ["stand", "--physics-dt", "1e-320", "--duration", "0.02"], ["stand", "--duration", "1e308"],
    ["jump", "--landing-depth", "1e6"], ["stand", "--height", "٣"], ["stand", "--height", "１"],
    ["stand", "--seed", "1_0"], ["stand", "--out", "/"], ["stand", "--out", str(Path.home())],
])
def test_the_probes_tracebacks_are_one_line(capsys, argv):
    rc = main([*argv, "--check-only"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
