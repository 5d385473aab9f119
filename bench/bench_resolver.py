"""Timing of the damped solve (viip.wbc.solve.damped_solve) for humanoid-sized stacks (plain script, no pytest).

    .venv/bin/python bench/bench_resolver.py [--solves 5000]

Each case: random Jacobian contents (rewritten in place every tick, as the motion
scheme does), an unchanged active set, ``solve(out=...)``.  Prints median / p90 / p99
of one solve in µs over N solves, plus a "tick" (block writes + set_active + solve +
reading residual_array) and, for reference, Eq. (23) through np.linalg on fresh arrays.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from viip.wbc import solve as resolver  # noqa: E402
from viip.wbc.solve import damped_solve  # noqa: E402
from viip.wbc.lapack import LINEAR_SOLVER  # noqa: E402
from viip.wbc.stack import ConstraintStack  # noqa: E402

CASES = {
    # name: (n, blocks in order, active blocks)
    "n=20, 23 rows": (
        20,
        {"foot_rel": 6, "cog": 3, "attitude": 3, "ang_mom": 3, "arms": 8, "swing": 6},
        ("foot_rel", "cog", "attitude", "ang_mom", "arms"),
    ),
    "n=20, 26 rows": (
        20,
        {"foot_rel": 6, "cog": 3, "attitude": 3, "ang_mom": 3, "arms": 8, "head": 3, "swing": 6},
        ("foot_rel", "cog", "attitude", "ang_mom", "arms", "head"),
    ),
    "n=20, 29 rows": (
        20,
        {"foot_rel": 6, "cog": 3, "attitude": 3, "ang_mom": 3, "arms": 8, "head": 3,
         "waist": 3, "swing": 6},
        ("foot_rel", "cog", "attitude", "ang_mom", "arms", "head", "waist"),
    ),
    "n=20, 15 rows (m<n)": (
        20,
        {"foot_rel": 6, "cog": 3, "attitude": 3, "ang_mom": 3, "arms": 8, "swing": 6},
        ("foot_rel", "cog", "attitude", "ang_mom"),
    ),
    "n=32, 38 rows": (
        32,
        {"foot_rel": 6, "cog": 3, "attitude": 3, "ang_mom": 3, "arms": 14, "hands": 6,
         "head": 3, "swing": 6},
        ("foot_rel", "cog", "attitude", "ang_mom", "arms", "hands", "head"),
    ),
}


def _stats(ns: np.ndarray) -> str:
    us = ns / 1e3
    return (f"median {np.median(us):6.2f}  p90 {np.percentile(us, 90):6.2f}  "
            f"p99 {np.percentile(us, 99):6.2f} µs")


def bench_case(n: int, blocks: dict, active: tuple, solves: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    st = ConstraintStack(n, blocks, joint_weights=rng.uniform(0.5, 2.0, n))
    st.set_task_weight("cog", 10.0)
    # a pool of contents to rewrite each tick (precomputed: only the copies are timed)
    pool = 16
    Js = {b: rng.standard_normal((pool, r, n)) * 0.1 for b, r in blocks.items()}
    vs = {b: rng.standard_normal((pool, r)) * 0.1 for b, r in blocks.items()}
    out = np.empty(n)
    st.set_active(active)
    perf = time.perf_counter_ns

    def fill(k: int) -> None:
        for b in active:
            st.J(b)[:] = Js[b][k]
            st.v(b)[:] = vs[b][k]

    for k in range(500):  # warm-up
        fill(k % pool)
        damped_solve(st, out)

    solve_ns = np.empty(solves)
    tick_ns = np.empty(solves)
    ref_ns = np.empty(solves)
    W_inv = 1.0 / st.joint_weights
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for i in range(solves):
            fill(i % pool)
            t0 = perf()
            damped_solve(st, out)
            solve_ns[i] = perf() - t0
        for i in range(solves):
            k = i % pool
            t0 = perf()
            fill(k)
            st.set_active(active)
            damped_solve(st, out)
            st.active_set.workspace.residual_array()  # the lazily computed logging read
            tick_ns[i] = perf() - t0
        for i in range(solves):  # Eq. (23)/(normal equations) through np.linalg, fresh arrays
            k = i % pool
            t0 = perf()
            J = np.vstack([Js[b][k] for b in active])
            v = np.concatenate([vs[b][k] for b in active])
            JW = J * W_inv
            if J.shape[0] <= n:
                np.dot(JW.T, np.linalg.solve(JW @ J.T, v))
            else:
                np.linalg.solve(J.T @ J + 1e-9 * np.eye(n), J.T @ v)
            ref_ns[i] = perf() - t0
    finally:
        if gc_was:
            gc.enable()
    m = sum(blocks[b] for b in active)
    return {"m": m, "solve": solve_ns, "tick": tick_ns, "ref": ref_ns}


def bench_switch(solves: int) -> np.ndarray:
    """Cost of set_active alternating between two already-seen active sets."""
    n, blocks, active = CASES["n=20, 26 rows"]
    st = ConstraintStack(n, blocks)
    a, b = active, active[:-1] + ("swing",)
    st.set_active(a)
    st.set_active(b)
    ns = np.empty(solves)
    perf = time.perf_counter_ns
    for i in range(solves):
        t0 = perf()
        st.set_active(a if i & 1 else b)
        ns[i] = perf() - t0
    return ns


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solves", type=int, default=5000)
    ap.add_argument("--lu-too", action="store_true",
                    help="also time the numpy-LU fallback of the SPD solve")
    args = ap.parse_args()
    print(f"numpy {np.__version__}, python {sys.version.split()[0]}, {args.solves} solves each")
    backends = [LINEAR_SOLVER]
    if args.lu_too and resolver.DPOSV is not None:
        backends.append("numpy LU fallback")
    dposv = resolver.DPOSV
    for backend in backends:
        resolver.DPOSV = dposv if backend == LINEAR_SOLVER else None
        print(f"-- SPD solve: {backend}")
        for name, (n, blocks, active) in CASES.items():
            r = bench_case(n, blocks, active, args.solves)
            print(f"{name:22s} solve: {_stats(r['solve'])}")
            if backend == LINEAR_SOLVER:
                print(f"{'':22s} tick : {_stats(r['tick'])}   "
                      "(block writes + set_active + solve + residual_array)")
                print(f"{'':22s} ref  : {_stats(r['ref'])}   "
                      "(Eq. (23) via np.linalg, fresh arrays)")
    resolver.DPOSV = dposv
    print(f"{'set_active (switch)':22s}       {_stats(bench_switch(args.solves))}")


if __name__ == "__main__":
    main()
