"""The closed loop on the base estimator, seeds 0-9 of each case (docs/estimation.md,
"Closed loop"): verdicts and the estimate's errors as a markdown table.

    .venv/bin/python tools/estimation_runs.py [--out runs/estimation] [--seeds 10] [--jobs 2]
        [--cases stand,push,jump,floor+20,floor-20,step] [--sensor-model realistic]
        [--param foothold_cop=false ...]

``--param KEY=VALUE`` overrides a field of the estimator's ``EstimatorParams`` (the runs build
it from the sensor model: ``EstimatorParams.from_sensor_model(model, KEY=VALUE)``).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

CASES = {"stand": ("stand", {}), "push": ("stand", {"push": 0.3}), "jump": ("jump", {}),
         "floor+20": ("jump", {"ground_offset": 0.02}), "floor-20": ("jump", {"ground_offset": -0.02}),
         "step": ("step", {})}


_OVERRIDDEN: list = []


def _override_params(overrides: dict) -> None:
    """Every EstimatorParams the runs build from a sensor model gets ``overrides`` (once per
    worker process)."""
    if not overrides or _OVERRIDDEN:
        return
    _OVERRIDDEN.append(overrides)
    from viip.estimation.params import EstimatorParams

    base = EstimatorParams.from_sensor_model.__func__

    def from_sensor_model(cls, model, **kw):
        return base(cls, model, **{**overrides, **kw})

    EstimatorParams.from_sensor_model = classmethod(from_sensor_model)


def _parse_params(items) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--param: got {item!r}; must be KEY=VALUE")
        out[key] = json.loads(value)
    return out


def one(job):
    case, seed, out, sensor_model, overrides = job
    from viip import load_robot
    from viip.sim import scenarios as S

    _override_params(overrides)

    motion, kw = CASES[case]
    fn = {"stand": S.run_stand, "jump": S.run_jump, "step": S.run_step}[motion]
    r = fn(load_robot("hoap1"), Path(out) / f"{case}-{seed}", estimator="ekf", sensor_model=sensor_model, seed=seed,
           plots=False, progress=False, **kw)
    e = r.metrics.get("estimate", {})
    return {"case": case, "seed": seed, "status": r.status, "verdict": r.metrics.get("verdict"),
            "missed": [k for k, v in r.metrics.get("targets", {}).items() if not v["ok"]],
            "vel_contact": e["base_vel_err_rms"]["contact"], "vel_landing": e["base_vel_err_rms"]["landing"],
            "vel_flight": e["base_vel_err_rms"]["flight"], "com_vel": e["com_vel_err_rms_contact"],
            "height_drift": e["height_drift_m"], "yaw_drift": e["yaw_drift_rad"], "tilt": e["tilt_err_rms_rad"],
            "nees_inside": e.get("nees_inside_95"), "nees_mean": e.get("nees_mean"),
            "realtime": r.metrics.get("realtime_factor")}


def _fmt(xs, scale, digits=1, worst=None):
    """mean / worst of the seeds: the largest magnitude, or ``worst`` (min, max) of them."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return "—"
    a = np.asarray(xs) * scale
    w = worst(a) if worst is not None else a[np.argmax(np.abs(a))]
    return f"{a.mean():.{digits}f} / {w:.{digits}f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/estimation")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--sensor-model", default="realistic")
    ap.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                    help="an EstimatorParams field for every run (repeatable), e.g. foothold_creep=0")
    a = ap.parse_args(argv)
    cases = a.cases.split(",")
    overrides = _parse_params(a.param)
    jobs = [(c, s, a.out, a.sensor_model, overrides) for c in cases for s in range(a.seeds)]
    rows = []
    with ProcessPoolExecutor(a.jobs) as ex:
        for row in ex.map(one, jobs):
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    print("| case | verdicts | base vel. RMS contact (mm/s) | 50 ms after touchdown | flight | COG vel. contact "
          "| height drift (mm) | yaw drift (mrad) | tilt RMS (mrad) | NEES inside 95 % | real time |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for c in cases:
        R = [r for r in rows if r["case"] == c]
        passed = sum(r["verdict"] == "pass" for r in R)
        missed = sorted({m for r in R for m in r["missed"]})
        print(f"| {c} | {passed}/{len(R)}{' (' + ', '.join(missed) + ')' if missed else ''} "
              f"| {_fmt([r['vel_contact'] for r in R], 1e3)} | {_fmt([r['vel_landing'] for r in R], 1e3)} "
              f"| {_fmt([r['vel_flight'] for r in R], 1e3)} | {_fmt([r['com_vel'] for r in R], 1e3)} "
              f"| {_fmt([r['height_drift'] for r in R], 1e3, 2)} | {_fmt([r['yaw_drift'] for r in R], 1e3, 2)} "
              f"| {_fmt([r['tilt'] for r in R], 1e3, 2)} | {_fmt([r['nees_inside'] for r in R], 100, 0, min)} % "
              f"| {_fmt([r['realtime'] for r in R], 1, 1, min)} |")
    print("\n(mean / worst of the seeds)")


if __name__ == "__main__":
    main()
