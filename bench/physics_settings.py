"""Every motion's targets at each physics setting (docs/benchmarks.md, "Physics settings"):
the verdict and each target's value of the stand, the push, the jump, the +-20 mm unknown
floor and the step on hoap1, with the ideal estimator and with the ekf on ``--seeds`` seeds,
as a markdown table. A setting is fit to be a default only when every row passes in it.

    .venv/bin/python bench/physics_settings.py [--settings model,1ms,fast] [--seeds 3] [--jobs 2]
    .venv/bin/python bench/physics_settings.py --settings fast,fast+integrator=Euler+tolerance=1e-5

A setting is a preset of viip.sim.physics.PHYSICS or ``1ms`` (the model's at 1 ms), each
optionally with ``+FIELD=VALUE`` changes of its PhysicsSetting fields (a study).
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

CASES = {"stand": ("stand", {}), "push 0.3": ("stand", {"push": 0.3}), "jump": ("jump", {}),
         "floor+20": ("jump", {"ground_offset": 0.02}), "floor-20": ("jump", {"ground_offset": -0.02}),
         "step": ("step", {})}
#: {name: the scenarios' keywords}
SETTINGS = {"model": {}, "1ms": {"physics_dt": 0.001}, "fast": {"physics": "fast"}}


def _setting(token: str) -> dict:
    """The scenarios' keywords of a setting token (registering a changed preset as ``token``)."""
    import dataclasses

    from viip.sim import physics as P

    base, *changes = token.split("+")
    if base not in SETTINGS and base not in P.PHYSICS:
        raise SystemExit(f"--settings: got {base!r}; must be among {', '.join({**SETTINGS, **P.PHYSICS})}")
    kw = dict(SETTINGS.get(base, {"physics": base}))
    if changes:
        fields = {f.name: f.type for f in dataclasses.fields(P.PhysicsSetting)}
        upd = {}
        for c in changes:
            key, _, value = c.partition("=")
            if key not in fields:
                raise SystemExit(f"--settings: {token}: got field {key!r}; must be one of {', '.join(fields)}")
            upd[key] = float(value) if key in ("timestep", "tolerance") else value
        P.PHYSICS[token] = dataclasses.replace(P.PHYSICS[kw.get("physics", "model")], **upd)
        kw["physics"] = token
    return kw


def one(job):
    case, estimator, seed, setting = job
    from viip import load_robot
    from viip.sim import scenarios as S

    motion, kw = CASES[case]
    fn = {"stand": S.run_stand, "jump": S.run_jump, "step": S.run_step}[motion]
    r = fn(load_robot("hoap1"), None, plots=False, progress=False, estimator=estimator, seed=seed,
           **kw, **_setting(setting))
    targets = {k: (v["value"], v["ok"]) for k, v in r.metrics.get("targets", {}).items()}
    return {"case": case, "estimator": estimator, "seed": seed, "setting": setting, "status": r.status,
            "verdict": r.metrics.get("verdict"), "targets": targets, "realtime": r.metrics.get("realtime_factor")}


def _value(rows, key):
    """The target's values over the seeds (one value, or the range of them; a flag: whether
    any seed raised it; how many runs have none), bold with a cross when a seed missed it."""
    vals = [r["targets"][key] for r in rows if key in r["targets"]]
    if not vals:
        return "—"
    ok = all(o for _, o in vals)
    xs = [v for v, _ in vals if v is not None]
    if not xs:
        text = "None"
    elif all(isinstance(x, bool) for x in xs):
        text = str(any(xs))
    elif all(isinstance(x, (int, float)) for x in xs):
        lo, hi = min(xs), max(xs)
        text = f"{lo:.4g}" if lo == hi else f"{lo:.4g} … {hi:.4g}"
    else:
        text = str(xs[0])
    if len(xs) < len(vals):  # a run that never reached the quantity (a stalled swing: no settle time)
        text += f" ({len(vals) - len(xs)} none)"
    return text if ok else f"**{text} ✗**"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", default=",".join(SETTINGS))
    ap.add_argument("--seeds", type=int, default=3, help="ekf seeds per case")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    settings = a.settings.split(",")
    for s in settings:
        _setting(s)  # refused here, before any run
    runs = [(c, "ideal", 0) for c in CASES] + [(c, "ekf", k) for c in CASES for k in range(a.seeds)]
    jobs = [(*r, s) for r in runs for s in settings]
    with ProcessPoolExecutor(a.jobs) as ex:
        rows = list(ex.map(one, jobs))
    print(f"| case | estimator | target | {' | '.join(settings)} |")
    print(f"|---|---|---|{'---|' * len(settings)}")
    failed = set()
    for case in CASES:
        for est in ("ideal", "ekf"):
            by = {s: [r for r in rows if r["case"] == case and r["estimator"] == est and r["setting"] == s]
                  for s in settings}
            n = len(by[settings[0]])
            label = est if est == "ideal" else f"ekf, {n} seeds"
            verdicts = []
            for s in settings:
                passed = sum(r["verdict"] == "pass" for r in by[s])
                verdicts.append(f"{passed}/{n}" if passed == n else f"**{passed}/{n}**")
                if passed < n:
                    failed.add(s)
            print(f"| {case} | {label} | verdicts | {' | '.join(verdicts)} |")
            keys = list(dict.fromkeys(k for s in settings for r in by[s] for k in r["targets"]))
            for key in keys:
                print(f"| | | {key} | {' | '.join(_value(by[s], key) for s in settings)} |")
    rt = [f"{np.median([r['realtime'] for r in rows if r['setting'] == s and r['estimator'] == 'ideal']):.1f}x"
          for s in settings]
    print(f"| all | ideal | real time (median) | {' | '.join(rt)} |")
    for s in settings:
        print(f"{s}: {'every run passes' if s not in failed else 'a run fails'}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
