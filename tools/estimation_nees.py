"""Where a run's NEES leaves its bounds: per case and phase, the share of ticks below and above
the 95 % chi-square interval of the 6-dof NEES (rotation, velocity: ``viip.analysis.estimate``)
and each error component over its sigma (mean, RMS; a consistent filter: 0 and 1).

Reads the run folders ``tools/estimation_runs.py --out DIR`` wrote (``DIR/<case>-<seed>/log.npz``):

    .venv/bin/python tools/estimation_nees.py runs/estimation [--cases stand,jump,step] [--seeds 10]

The stand and the push have one phase: they are cut at 0.5 s and 1.5 s after the calibration
(the start, the push, the rest).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from viip.analysis.estimate import CHI2_6_95, invariant_errors, quat_xyzw_to_matrices

COMPONENTS = ("roll", "pitch", "yaw", "vx", "vy", "vz")


def run_errors(log) -> tuple[np.ndarray, np.ndarray]:
    """(N,) NEES and (N, 6) error over sigma of one run's log (the IMU at the base origin)."""
    q = np.asarray(log["q"], float)
    R_true = quat_xyzw_to_matrices(q[:, 3:7])
    R_est = quat_xyzw_to_matrices(np.asarray(log["base_quat_est"], float))
    xi = invariant_errors(R_est, np.asarray(log["base_vel_est"], float), R_true, np.asarray(log["base_vel"], float))
    P = np.asarray(log["est_cov_rv"], float)
    nees = np.einsum("ni,ni->n", xi, np.linalg.solve(P, xi[:, :, None])[:, :, 0])
    return nees, xi / np.sqrt(np.einsum("nii->ni", P))


def labels(log, case: str) -> list:
    """Each tick's phase name (the stand and push: by time)."""
    t = np.asarray(log["t"], float)
    if case in ("stand", "push"):
        return ["t<0.5" if x < 0.5 else ("t<1.5" if x < 1.5 else "t>=1.5") for x in t]
    names = [str(n) for n in np.atleast_1d(log["phase_names"])]
    return [names[i] if 0 <= i < len(names) else str(i) for i in np.asarray(log["phase"], int)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("--cases", default="stand,push,jump,floor+20,floor-20,step")
    ap.add_argument("--seeds", type=int, default=10)
    a = ap.parse_args(argv)
    lo, hi = CHI2_6_95
    print("| case | phase | ticks | below | above | NEES mean | error / sigma mean (" + ", ".join(COMPONENTS)
          + ") | RMS |")
    print("|---|---|---|---|---|---|---|---|")
    for case in a.cases.split(","):
        acc: dict = {}
        for seed in range(a.seeds):
            path = a.runs / f"{case}-{seed}" / "log.npz"
            if not path.exists():
                continue
            log = dict(np.load(path))
            nees, z = run_errors(log)
            for name, n, zi in zip(labels(log, case), nees, z):
                s = acc.setdefault(name, [0, 0, 0, 0.0, np.zeros(6), np.zeros(6)])
                s[0] += 1
                s[1] += n < lo
                s[2] += n > hi
                s[3] += n
                s[4] += zi
                s[5] += zi * zi
        for name, (n, below, above, total, zs, z2) in acc.items():
            print(f"| {case} | {name} | {n} | {below / n:.3f} | {above / n:.3f} | {total / n:.2f} | "
                  + " ".join(f"{x:+.2f}" for x in zs / n) + " | " + " ".join(f"{x:.2f}" for x in np.sqrt(z2 / n)) + " |")


if __name__ == "__main__":
    main()
