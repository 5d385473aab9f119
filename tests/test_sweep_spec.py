"""viip sweep's spec: checked whole before any cell runs (one line naming the key, exit 2,
no folder), expanded into cells whose command lines the CLI's own parser takes."""

import json

import pytest

from viip.cli import main
from viip.cli.parser import build_parser
from viip.sweep import MOTIONS, load_spec
from viip.sweep.spec import derived_seed


def _spec(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BAD = [
    ('motion = "stand"\n[axes]\npushh = [1.0]\n', "axes.pushh: not an option of viip stand"),
    ('motion = "stand"\n[axes]\npush = []\n', "axes.push: empty"),
    ('motion = "stand"\n[axes]\npush = [0.5, -1.0]\n', "axes.push[1]: got -1.0; must be a finite number >= 0"),
    ('motion = "jump"\n[options]\nground-offset = "low"\n', "options.ground-offset: got 'low'"),
    ('motion = "stand"\n[axes]\npush-dir = ["+y", "+z"]\n', "axes.push-dir[1]: got '+z'; must be one of"),
    ('motion = "stand"\n[options]\nout = "elsewhere"\n', "options.out: --out cannot be in a spec"),
    ('motion = "jump"\n[options]\nvideo = true\n', "options.video: --video cannot be in a spec"),
    ('motion = "dance"\n', "motion: got 'dance'; must be one of stand, jump, step, walk"),
    ('motion = "stand"\ncells = 3\n', "cells: not a spec key"),
    ('motion = "stand"\n[axes]\ndelay = { start = 0.0, stop = 0.01, step = 0 }\n', "axes.delay: got start 0.0"),
    ('motion = "stand"\n[axes]\nheight = { count = 3 }\n', "axes.height: got the keys count"),
    ('motion = "stand"\n[axes]\npush = 1.0\n', "axes.push: got 1.0; an axis is a list"),
    ('motion = "stand"\n[options]\npush = 1.0\n[axes]\npush = [1.0, 2.0]\n', "--push is given twice"),
    ('motion = "stand"\n[options]\nduration = true\n', "options.duration: got True; must be a number"),
    ('motion = "stand"\n[axes]\npush = [0.5, 0.5]\n', "axes.push[1]: got 0.5 a second time"),
    ('motion = "stand\n', "s.toml: not valid TOML"),
    ('motion = "step"\n[axes]\nmodel = ["robot", "legs"]\n', "axes.model[1]: got 'legs'"),
    ('motion = "walk"\n[axes]\nsteps = [2, 0]\n', "axes.steps[1]: got 0; must be an integer 1 ... 100"),
    ('motion = "walk"\n[axes]\nturn = [30, 120]\n', "axes.turn[1]: got 120"),
    ('motion = "stand"\n[axes]\npush-dir = [0, "up"]\n', "axes.push-dir[1]: got 'up'"),
    ('motion = "jump"\n[axes]\nbase-vel-noise = [0.0, 0.01]\n',  # the default estimator is ekf
     'cell 1 ({"base-vel-noise": 0.01, "seed": '),
    ('motion = "jump"\n[options]\nestimator = "ekf"\n[axes]\ndelay = [0.002]\n', "--delay: got 0.002"),
]


@pytest.mark.parametrize("text,needle", BAD)
def test_a_malformed_spec_is_one_line_naming_the_key_and_nothing_runs(tmp_path, capsys, text, needle):
    out = tmp_path / "sweep"
    assert main(["sweep", str(_spec(tmp_path, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("viip sweep: s.toml: ") and needle in err, err
    assert "Traceback" not in err
    assert not out.exists()  # checked before the folder, before any cell


def test_a_missing_spec_and_a_bad_option_of_the_command(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "none.toml")]) == 2
    assert "is not a file" in capsys.readouterr().err
    p = _spec(tmp_path, 'motion = "stand"\n')
    for argv, needle in ((["--workers", "0"], "--workers: got '0'"), (["--cell-timeout", "-1"], "--cell-timeout"),
                         (["--resume"], "--resume: give the --out")):
        assert main(["sweep", str(p)] + argv) == 2
        assert needle in capsys.readouterr().err


def test_ranges_seeds_and_ids(tmp_path):
    p = _spec(tmp_path, """
motion = "jump"
seed = 5
[options]
duration = 2.5
estimator = "ideal"
[axes]
jump-height = { start = 0.02, stop = 0.05, step = 0.01 }
delay = { start = 0.0, stop = 0.004, num = 3 }
seed = { count = 2 }
""")
    spec = load_spec(p, build_parser())
    assert spec.axes["jump-height"] == [0.02, 0.03, 0.04, 0.05]  # both ends, no 0.030000000000000002
    assert spec.axes["delay"] == [0.0, 0.002, 0.004]
    assert len(spec.cells) == 4 * 3 * 2 and spec.plot_axes == ["jump-height", "delay"]
    seeds = [c.options["seed"] for c in spec.cells]
    assert len(set(seeds)) == len(seeds)  # every cell its own seed
    again = load_spec(p, build_parser())
    assert [c.id for c in again.cells] == [c.id for c in spec.cells]  # ids are stable
    assert len({c.id for c in spec.cells}) == len(spec.cells)
    c = spec.cells[7]
    assert c.options["seed"] == derived_seed(5, {k: v for k, v in c.options.items() if k != "seed"}, 1)
    args = build_parser().parse_args(c.argv("jump") + ["--out=x"])
    assert (args.jump_height, args.delay, args.duration, args.seed) == (0.03, 0.0, 2.5, c.options["seed"])
    other = _spec(tmp_path, p.read_text().replace("seed = 5", "seed = 6"), "t.toml")
    assert [c.options["seed"] for c in load_spec(other, build_parser()).cells] != seeds


def test_flags_strings_and_negative_values_reach_the_command_as_written(tmp_path):
    p = _spec(tmp_path, """
motion = "stand"
[options]
sim-com-offset = "0.01,-0.005,0"
estimator = "ideal"
[axes]
push-dir = ["-x", "+y"]
base-vel-noise = [0.0, 1e-05]
""")
    spec = load_spec(p, build_parser())
    a = build_parser().parse_args(spec.cells[1].argv("stand") + ["--out=x"])
    assert a.push_dir == "-x" and a.base_vel_noise == 1e-05 and a.sim_com_offset == (0.01, -0.005, 0.0)
    assert "seed" in spec.cells[0].options  # no seed given: derived from the spec


def test_every_motion_of_the_registry_is_a_command():
    p = build_parser()
    from viip.sweep.spec import subcommand
    for name, m in MOTIONS.items():
        assert subcommand(p, m.command) is not None, name


def test_the_cells_of_a_spec_are_listed_in_the_folder(tmp_path):
    """sweep.json keeps the cells (index, id, options) --resume compares against."""
    from viip.sweep.folder import SweepFolder
    spec = load_spec(_spec(tmp_path, 'motion = "stand"\n[axes]\npush = [0.0, 0.5]\n'), build_parser())
    f = SweepFolder.open(tmp_path / "sw", spec, resume=False)
    f.begin({"backend": "none"})
    f.close()
    state = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert [c["id"] for c in state["cells"]] == [c.id for c in spec.cells]
    assert (tmp_path / "sw" / "spec.toml").read_text() == spec.text
