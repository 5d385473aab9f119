"""viip sweep on a local Ray instance runs the same cells as the local pool, with the same
results: every metric bit-identical on one machine (the timings aside), the same logs, and
the cells' folders written on the sweep's side -- in place, or shipped back as files from a
machine that does not see the sweep folder."""

import json

import numpy as np
import pytest

from viip.cli import main
from viip.sweep.cell import TIMING

pytest.importorskip("ray", reason="the [ray] extra is not installed (pip install 'viip[ray]'; CI installs it)")

SPEC = """motion = "jump"
description = "jumps, noisy and delayed"
seed = 3
[options]
estimator = "ideal"
[axes]
jump-height = [0.03, 0.05]
base-vel-noise = [0.0, 0.01]
"""


def _rows(d):
    return {r["id"]: r for r in (json.loads(x) for x in (d / "cells.jsonl").read_text().splitlines())}


def test_ray_and_the_local_pool_give_the_same_results(tmp_path, monkeypatch):
    spec = tmp_path / "jumps.toml"
    spec.write_text(SPEC)
    pool, ray = tmp_path / "pool", tmp_path / "ray"
    assert main(["sweep", str(spec), "--out", str(pool), "--workers", "2", "--quiet"]) == 0
    assert main(["sweep", str(spec), "--out", str(ray), "--ray", "auto", "--workers", "2", "--quiet"]) == 0
    a, b = _rows(pool), _rows(ray)
    assert sorted(a) == sorted(b) and len(a) == 4
    for cid in a:
        for k in ("status", "verdict", "reason"):
            assert a[cid][k] == b[cid][k]
        ma = {k: v for k, v in a[cid]["metrics"].items() if k not in TIMING}
        mb = {k: v for k, v in b[cid]["metrics"].items() if k not in TIMING}
        assert ma == mb  # exactly: the same floats
        assert len(ma) > 40
        with np.load(pool / "cells" / cid / "log.npz") as la, np.load(ray / "cells" / cid / "log.npz") as lb:
            assert sorted(la.files) == sorted(lb.files)
            for f in la.files:
                x, y = la[f], lb[f]
                assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), f  # NaN: undefined at that tick
        names = lambda d: sorted(p.name for p in (d / "cells" / cid).iterdir())  # noqa: E731
        assert names(pool) == names(ray)
    assert {r["status"] for r in a.values()} == {"ok"}
    assert not any(r.get("shipped") for r in b.values())  # on the sweep's machine Ray's workers write in place
    noisy = [r for r in a.values() if r["metrics"]["apex_error_m"] != a[next(iter(a))]["metrics"]["apex_error_m"]]
    assert noisy  # the cells differ: the noise and the heights reached them
    # a cluster's machine that does not see the sweep folder: the cells come back as files
    from viip.sweep.folder import SweepFolder
    monkeypatch.setattr(SweepFolder, "token", property(lambda self: None))
    far = tmp_path / "far"
    assert main(["sweep", str(spec), "--out", str(far), "--ray", "auto", "--workers", "2", "--quiet"]) == 0
    c = _rows(far)
    assert all(r.get("shipped") for r in c.values())
    for cid in a:
        assert {k: v for k, v in c[cid]["metrics"].items() if k not in TIMING} == \
            {k: v for k, v in a[cid]["metrics"].items() if k not in TIMING}
        assert sorted(p.name for p in (far / "cells" / cid).iterdir()) == \
            sorted(p.name for p in (pool / "cells" / cid).iterdir())
    state = json.loads((ray / "sweep.json").read_text())
    assert state["sessions"][-1]["backend"] == "ray"
    assert (pool / "results.csv").read_text().count("\n") == (ray / "results.csv").read_text().count("\n") == 5
