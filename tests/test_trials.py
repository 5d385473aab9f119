"""The default jump's trials (viip.sim.trials): what a trial reads from its run, the margin
a design must land with, the search over lift-off heights and jump heights (on a stand-in
for the simulation whose landing boundary is known), and a run that writes nothing."""

import json
import math

import numpy as np
import pytest

from viip.cli import main
from viip.feasibility import default_jump_design, largest_design_at, liftoff_designs
from viip.model.profile import load_with_profile
from viip.sim import trials as T
from viip.sim.scenarios import run_stand


@pytest.fixture(scope="module")
def hoap1():
    return load_with_profile("hoap1")


def _log(phase, tau, limit):
    return {"phase_names": np.array(["stoop", "liftoff", "aerial"]), "phase": np.asarray(phase),
            "tau": np.asarray(tau, dtype=float), "tau_limit": np.asarray(limit, dtype=float),
            "joint_names": np.array(["knee", "waist", "free"])}


def test_saturation_counts_only_the_liftoff_ticks():
    """Joint 'waist' at its limit on 3 of the 4 lift-off ticks, 'knee' at 0.995 of it on 1;
    the stoop's and the flight's ticks (every joint at its limit there) do not count; a joint
    without a limit is never at it."""
    limit = [10.0, 5.0, math.inf]
    tau = [[10, 5, 1e9], [1, -5, 0], [1, 5, 0], [9.95, 1, 0], [0, -5, 0], [10, 5, 1e9]]
    s = T.saturation(_log([0, 1, 1, 1, 1, 2], tau, limit))
    assert s == {"joint": "waist", "share": 0.75, "peak": 1.0}
    assert T.saturation(_log([0, 0, 2], tau[:3], limit)) is None  # no lift-off


def _passed(apex=0.0, dv=0.0, grf=0.0, settle=0.5, zmp=0.02):
    rows = {"apex_error_m": apex, "liftoff_velocity_error": dv, "peak_grf_filtered_error": grf,
            "settle_time_s": settle, "zmp_margin_min_m": zmp, "reflight": False}
    return {"verdict": "pass", "targets": {k: {"value": v, "target": "", "ok": True} for k, v in rows.items()}}


def test_a_trial_lands_only_inside_its_margin():
    """The verdict's tolerances times TRIAL_SHARE (0.75), the ZMP 5 % of the sole's half width
    inside: a jump of 0.05 m has an apex tolerance of 2 mm, so 1.4 mm lands and 1.6 mm does not."""
    half = 0.03
    assert T.margins_missed(_passed(), 0.05, half) == {}
    assert T.margins_missed(_passed(apex=-0.0014, dv=0.007, grf=-0.11, settle=0.74, zmp=0.0016), 0.05, half) == {}
    short = T.margins_missed(_passed(apex=-0.0016, dv=-0.008, grf=0.12, settle=0.76, zmp=0.0014), 0.05, half)
    assert short == {"apex_error_m": -0.0016, "liftoff_velocity_error": -0.008, "peak_grf_filtered_error": 0.12,
                     "settle_time_s": 0.76, "zmp_margin_min_m": 0.0014}
    # a 0.2 m jump: 2 % of it (4 mm), not 2 mm
    assert T.margins_missed(_passed(apex=0.0029), 0.2, half) == {}


class Boundary(T.JumpTrials):
    """The simulation stood in for: a design lands iff its jump height is at most
    ``boundary(z_lo)``; every call is counted as a simulation."""

    def __init__(self, robot, boundary):
        super().__init__(robot, {})
        self.boundary = boundary

    def try_design(self, design, margin=True):
        key = tuple(round(float(design[k]), 9) for k in self.keys)
        if key in self._seen:
            self.last = self._seen[key]
            return self.last["ok"]
        ok = design["jump_height"] <= self.boundary(design["liftoff_height"])
        return self._keep(key, {"design": {k: float(design[k]) for k in self.keys}, "ok": ok, "status": "ok",
                                "missed": {} if ok else {"apex_error_m": 1.0}, "short": {}})


def test_the_search_finds_the_largest_design_that_lands(hoap1):
    """hoap1's profile, a landing boundary that peaks at the second lift-off height tried
    (0.0286 m there, lower above and below): the search returns a design at that height
    within TRIAL_RESOLUTION of the boundary, below it, and the failed trial just above it."""
    J = hoap1.profile.jump
    cands = liftoff_designs(hoap1, J, T.TRIAL_LIFTOFF_STEP)
    assert len(cands) >= 4 and cands[0][0] == pytest.approx(J["liftoff_height"])
    peak = cands[1][0]

    def boundary(z_lo):
        return 0.0286 - 2.0 * abs(z_lo - peak)

    first = default_jump_design(hoap1) | {"jump_height": J["jump_height"]}
    trials = Boundary(hoap1, boundary)
    best, above = T.tried_jump_design(hoap1, first, trials)
    res = T.TRIAL_RESOLUTION * J["jump_height"]
    assert best["liftoff_height"] == pytest.approx(peak)
    assert boundary(peak) - res <= best["jump_height"] <= boundary(peak)
    # the rest of the design is the limits' one at that height (landing from feasibility)
    ref = largest_design_at(hoap1, peak, cands[1][1], best["jump_height"], J["landing_omega"], hoap1.gravity, 0.0,
                            1e-3, only_top=True)["design"]
    assert best == ref
    assert above is not None and not above["ok"] and above["design"]["liftoff_height"] == pytest.approx(peak)
    assert best["jump_height"] < above["design"]["jump_height"] <= best["jump_height"] + res + 1e-12
    assert trials.simulated <= T.MAX_TRIALS
    # no design was simulated twice
    keys = [tuple(t["design"][k] for k in trials.keys) for t in trials.trials]
    assert len(keys) == len(set(keys))


def test_a_design_that_lands_is_kept_with_one_trial(hoap1):
    D = default_jump_design(hoap1)
    trials = Boundary(hoap1, lambda z_lo: 1.0)
    assert T.tried_jump_design(hoap1, D, trials) == (D, None)
    assert trials.simulated == 1


def test_no_design_lands_then_none(hoap1):
    """Nothing lands: None. The bisection stops at TRIAL_FLOOR of the scaled height: below
    it only a lift-off height's largest allowed jump is tried."""
    J = hoap1.profile.jump
    trials = Boundary(hoap1, lambda z_lo: -1.0)
    assert T.tried_jump_design(hoap1, default_jump_design(hoap1), trials) == (None, None)
    largest = {round(z_lo, 9): largest_design_at(hoap1, z_lo, z_d, J["jump_height"], J["landing_omega"],
                                                 hoap1.gravity, 0.0, 1e-3)["design"]["jump_height"]
               for z_lo, z_d in liftoff_designs(hoap1, J, T.TRIAL_LIFTOFF_STEP)}
    low = [t["design"] for t in trials.trials[1:] if t["design"]["jump_height"] < T.TRIAL_FLOOR * J["jump_height"]]
    assert all(d["jump_height"] == largest[round(d["liftoff_height"], 9)] for d in low)
    assert len(trials.trials) > 1 and trials.simulated <= T.MAX_TRIALS


def test_a_run_without_a_folder_writes_nothing_and_judges_the_same(hoap1, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    kw = dict(height=hoap1.profile.standing_height, duration=0.4, plots=False, progress=False)
    mem = run_stand(hoap1, None, **kw)
    saved = run_stand(hoap1, tmp_path / "r", **kw)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]
    assert mem.out_dir is None and mem.files == [] and mem.log is not None and saved.log is None
    on_disk = json.loads((tmp_path / "r" / "metrics.json").read_text())
    for k in ("verdict", "status", "targets", "com_height_error_final_m"):
        assert mem.metrics[k] == on_disk[k], k
    np.testing.assert_array_equal(np.asarray(mem.log["com"]), np.load(tmp_path / "r" / "log.npz")["com"])


def test_the_cli_tries_the_default_and_records_it(tmp_path, capsys):
    """hoap1's default (the paper's case, allowed) lands in its one trial: the run is that
    design, config.json lists the trial; --check-only simulates nothing."""
    assert main(["jump", "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    captured = capsys.readouterr()
    assert "jump: trial 1: 0.050 m from 0.220 m: lands" in captured.err
    cfg = json.loads((tmp_path / "r" / "config.json").read_text())
    assert [t["ok"] for t in cfg["design_trials"]] == [True]
    assert cfg["jump_height"] == cfg["design_trials"][0]["design"]["jump_height"] == pytest.approx(0.05)
    assert main(["jump", "--check-only", "--out", str(tmp_path / "c")]) == 0
    assert "trial" not in capsys.readouterr().err


def test_a_step_trial_steps_only_inside_its_margin():
    """The swing clearance at least the verdict's 2.5 % of the standing height over 0.75,
    the settling time within 0.75 s, the ZMP 5 % of the half width inside."""
    h_s, half = 0.48, 0.025
    rows = {"swing_clearance_m": 0.0161, "settle_time_s": 0.74, "zmp_margin_min_m": 0.0013, "kick_liftoff": True}
    m = {"targets": {k: {"value": v, "target": "", "ok": True} for k, v in rows.items()}}
    assert T.step_margins_missed(m, h_s, half) == {}
    m["targets"]["swing_clearance_m"]["value"] = 0.0159
    m["targets"]["settle_time_s"]["value"] = 0.76
    m["targets"]["zmp_margin_min_m"]["value"] = 0.0012
    assert T.step_margins_missed(m, h_s, half) == {"swing_clearance_m": 0.0159, "settle_time_s": 0.76,
                                                   "zmp_margin_min_m": 0.0012}


class StepRule(T.StepTrials):
    """A step lands iff ``rule(increment, stance, height)``; a height above ``top`` has no
    posture (refused, not simulated)."""

    def __init__(self, robot, rule, top=1.0):
        super().__init__(robot, {})
        self.rule, self.top = rule, top

    def refusal(self, d):
        return "no posture" if d["height"] > self.top else None

    def try_design(self, design, margin=True):
        key = tuple(round(float(design[k]), 9) for k in self.keys)
        if key in self._seen:
            self.last = self._seen[key]
            return self.last["ok"]
        entry = {"design": {k: float(design[k]) for k in self.keys}}
        if self.refusal(design):
            return self._keep(key, entry | {"ok": False, "refused": "no posture"})
        ok = self.rule(design["increment"], design["stance"], design["height"])
        return self._keep(key, entry | {"ok": ok, "status": "ok", "missed": {}, "short": {}})


def test_the_step_search_takes_the_nearest_design_that_steps(hoap1):
    """Heights outermost, then stances, then increments, each from the profile's down; a
    height and stance with no posture is not tried with the other increments."""
    D = {"increment": 0.02, "stance": 0.1, "height": 0.2}
    # lands with a kick of at most 60 % at the lower stance height
    trials = StepRule(hoap1, lambda k, w, h: k <= 0.0121 and h < 0.199)
    got = T.tried_step_design(D, trials)
    assert got == pytest.approx({"increment": 0.6 * 0.02, "stance": 0.1, "height": 0.96 * 0.2})
    assert trials.simulated == 1 + 3 + 4 + 3  # the profile's (also the first candidate), the other kicks, both stances, then three
    assert T.tried_step_design(D, StepRule(hoap1, lambda k, w, h: True)) == D
    # no posture at the profile's height nor at 96 % of it, at either stance: one refusal
    # each (the profile's design is the first), then every kick at both stances at 92 %
    trials = StepRule(hoap1, lambda k, w, h: False, top=0.19)
    assert T.tried_step_design(D, trials) is None
    assert sum(1 for t in trials.trials if t.get("refused")) == 1 + 1 + 2 and trials.simulated == 4 * 2


def test_no_trials_runs_the_default_untried(tmp_path, capsys):
    """--no-trials: the default design runs as it is, nothing tried, nothing recorded; the
    point-mass step has no trials and refuses the option in one line."""
    assert main(["jump", "--no-trials", "--out", str(tmp_path / "r"), "--no-plots"]) == 0
    assert "trial" not in capsys.readouterr().err
    assert "design_trials" not in json.loads((tmp_path / "r" / "config.json").read_text())
    assert main(["step", "--model", "pointmass", "--no-trials", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("viip step: --no-trials:")
