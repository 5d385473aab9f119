"""Smoke test of ``viip bench --quick``: it runs, checks every solver's convergence and writes
every number (no timing thresholds)."""

import importlib.util
import json
import math

import pytest

from viip.bench import TIMED_PHASES, talos_paths
from viip.bench_peers.client import find_peer_python
from viip.cli import main
from viip.core import AVAILABLE as CORE
from viip.sim.harness import COMPILED as HARNESS

TIMED = ("median", "p90", "p99")
PEERS_INSTALLED = all(importlib.util.find_spec(m) is not None for m in ("pink", "mink", "daqp", "qpsolvers"))
TALOS_INSTALLED = talos_paths() is not None
REMOTE_INSTALLED = {k: find_peer_python(k) is not None for k in ("placo", "tsid")}


def _positive_finite(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _timed(s):
    assert set(TIMED) <= set(s), s
    assert all(_positive_finite(s[k]) for k in TIMED), s
    assert s["median"] <= s["p90"] <= s["p99"], s


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "b.json"
    import contextlib
    import io
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        assert main(["bench", "--quick", "--json", str(out)]) == 0
    return json.loads(out.read_text()), text.getvalue()


def test_bench_quick_writes_every_number(quick):
    r, text = quick
    for phase in TIMED_PHASES:
        _timed(r["viip_tick_us"]["hoap1"][phase])
    # the reactive-step decision's cost a tick: the stand with steps allowed minus without
    d = r["stepping_decision_us"]
    assert d == r["viip_tick_us"]["hoap1"]["stand_steps"]["median"] - r["viip_tick_us"]["hoap1"]["stand"]["median"]
    assert "reactive-step decision (hoap1 stand_steps - stand)" in text
    for key in ("cog_jacobian_us", "pinocchio_constrained_jcom_us", "kinematics_pass_us"):
        _timed(r[key])
    bd = r["tick_breakdown_us"]
    assert set(bd) == {"state.update", "scheme.step", "core.run" if CORE else "solve", "rest"}
    assert all(_positive_finite(v) for v in bd.values()), bd
    if CORE:  # the scheme's Python and its calls into the core; the compiled pieces alone
        assert all(_positive_finite(v) for v in r["scheme_split_us"].values()) and len(r["scheme_split_us"]) == 2
        assert len(r["core_parts_us"]) == 7 and all(_positive_finite(v) for v in r["core_parts_us"].values())
    # every solver converged, viip's too
    assert r["converge_check"]["all_converged"] and r["converge_check"]["tol_m"] == 1e-4
    assert all(0 <= e <= 1e-4 for by in r["com_error_m"].values() for e in by.values()), r["com_error_m"]
    assert set(r["com_error_m"]["viip"]) == {"hoap1"} | ({"talos"} if TALOS_INSTALLED else set())
    # the closed loop on each harness path and physics timestep, and the period's parts
    loop = r["closed_loop"]
    assert {k.split("/")[0] for k in loop} == ({"compiled_harness", "python_harness"} if HARNESS
                                               else {"python_harness"})
    assert all(_positive_finite(x["realtime_factor"]) and x["status"].startswith("ok") for x in loop.values())
    from viip.bench.run import PHYSICS_RUNS
    assert {k.split("/")[1] for k in loop} == set(PHYSICS_RUNS) and "on the estimator (the CLI's default)" in text
    if HARNESS:
        for parts in r["period_breakdown_us"].values():
            assert set(parts) >= {"measure", "tick", "apply", "log row + truth + checks", "physics steps", "rest"}
            assert parts["physics steps"] > 0 and parts["tick"] > 0
    assert _positive_finite(r["cog_jacobian_ratio"])
    # the base estimator's update: the Python reference, and its compiled twin where built
    est = r["estimator_update_us"]
    _timed(est["python"])
    if "compiled" in est:
        _timed(est["compiled"])
        assert est["compiled"]["median"] < est["python"]["median"]
    assert "base estimator update" in text
    assert _positive_finite(r["realtime_factor_jump"])
    assert r["jump_status"].startswith("ok"), r["jump_status"]
    m = r["machine"]
    for k in ("cpu", "cores", "python", "numpy", "pinocchio", "mujoco", "viip"):
        assert m.get(k), k
    assert _positive_finite(m["cores"])
    # both COG Jacobians are the same matrix
    assert r["cog_jacobian_max_abs_diff"] <= 1e-8
    assert "Controller.tick" in text and "cog_jacobian" in text and "real time" in text


def test_bench_robots_and_peers(quick):
    r, text = quick
    robots = ["hoap1"] + (["talos"] if TALOS_INSTALLED else [])
    if TALOS_INSTALLED:
        _timed(r["viip_tick_us"]["talos"]["stand"])
    else:
        assert "talos" in r["robots_missing"]
    for peer in ("pink", "mink", "placo", "tsid"):
        installed = REMOTE_INSTALLED[peer] if peer in REMOTE_INSTALLED else PEERS_INSTALLED
        if not installed:
            assert peer in r["peers_missing"] and "not installed" in text
            continue
        for robot in robots:
            _timed(r[f"{peer}_step_us"][robot])
            assert r[f"ratio_{peer}_over_viip"][robot] == pytest.approx(
                r[f"{peer}_step_us"][robot]["median"] / r["viip_tick_us"][robot]["stand"]["median"])
            assert r["com_error_m"][peer][robot] <= 1e-4
        assert r["machine"].get({"pink": "pin-pink"}.get(peer, peer))
        assert f"{peer} step  hoap1" in text


def test_bench_unwritable_json_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "no-such-folder" / "b.json"
    assert main(["bench", "--quick", "--json", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--json" in err[0]
    assert main(["bench", "--quick", "--json", str(tmp_path)]) == 2  # a folder
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--json" in err[0]
    assert not bad.parent.exists()
