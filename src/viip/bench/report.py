"""The bench's report: the machine it ran on (``machine_info``), the table
(``format_report``) and the check of the ``--json`` path before anything runs."""

from __future__ import annotations

import os
import platform
from pathlib import Path

import numpy as np

from ..errors import BadInput
from .peers import PEERS
from .timing import STAGES


def _version(dist: str) -> str | None:
    from importlib import metadata
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info() -> dict:
    import mujoco
    import pinocchio as pin

    from .. import __version__
    from .. import core as _core
    cpu = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cpu = cpu or platform.processor() or platform.machine() or "unknown"
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count() or 1
    info = {"cpu": cpu, "cores": int(usable), "python": platform.python_version(), "numpy": np.__version__,
            "pinocchio": pin.__version__, "mujoco": mujoco.__version__, "viip": __version__,
            "tick_path": _core.status()}
    for key, dist in (("pin-pink", "pin-pink"), ("mink", "mink"), ("qpsolvers", "qpsolvers"), ("daqp", "daqp"),
                      ("example-robot-data", "example-robot-data")):
        v = _version(dist)
        if v is not None:
            info[key] = v
    return info


# -- table ---------------------------------------------------------------------------------------
def _row(label, s):
    return f"  {label:46s} {s['median']:9.2f} {s['p90']:9.2f} {s['p99']:9.2f}"


def format_report(res: dict, sizes: tuple[int, int]) -> str:
    mach = res["machine"]
    warm, n = sizes
    rounds = res.get("timing_rounds", 1)
    peers = ", ".join(f"{k} {mach[k]}" for k in ("pin-pink", "mink", "qpsolvers", "daqp") if k in mach)
    L = [f"viip bench — {mach['cpu']}, {mach['cores']} cores; python {mach['python']}, numpy {mach['numpy']}, "
         f"pinocchio {mach['pinocchio']}, mujoco {mach['mujoco']}, viip {mach['viip']}"
         + (f"; {peers}" if peers else ""),
         f"  tick path: {mach.get('tick_path', 'unknown')}",
         f"  ({n} timed calls after {warm} warm-up calls each, the rows interleaved in {rounds} rounds; "
         "µs per call)",
         "",
         f"  {'':46s} {'median':>9s} {'p90':>9s} {'p99':>9s}"]
    for robot, phases in res["viip_tick_us"].items():
        for phase, s in phases.items():
            L.append(_row(f"viip Controller.tick  {robot} / {phase}", s))
    for peer in PEERS:
        for robot, s in res.get(f"{peer}_step_us", {}).items():
            L.append(_row(f"{peer} IK step (update+solve+integrate)  {robot}", s))
    for peer, why in res.get("peers_missing", {}).items():
        L.append(f"  {peer:46s} {why}")
    for robot, why in res.get("robots_missing", {}).items():
        L.append(f"  {robot:46s} {why}")
    for peer in PEERS:
        r = res.get(f"ratio_{peer}_over_viip")
        if r is not None:
            L.append(f"  {peer + ' step / viip tick (hoap1 stand, medians)':46s} {r:9.2f}")
        for robot, r in res.get(f"ratio_{peer}_over_viip_by_robot", {}).items():
            if robot != "hoap1":
                L.append(f"  {peer + f' step / viip tick ({robot} stand, medians)':46s} {r:9.2f}")
    L.append("")
    L.append(_row("  pinocchio calls of state.update", res["kinematics_pass_us"]))
    L.append(_row('Robot.cog_jacobian(q, "left")  (Eq. 42)', res["cog_jacobian_us"]))
    L.append(_row("plain pinocchio constrained COM Jacobian", res["pinocchio_constrained_jcom_us"]))
    L.append(f"  {'cog_jacobian / plain pinocchio (median)':46s} {res['cog_jacobian_ratio']:9.2f}"
             f"   (max |diff| {res['cog_jacobian_max_abs_diff']:.1e})")
    L.append("")
    bd = res["tick_breakdown_us"]
    tot = sum(bd.values())
    L.append(f"  tick breakdown ({res['primary_case']}; medians; sum {tot:.1f} µs, "
             f"whole tick with stage timers {res['tick_breakdown_total_us']:.1f} µs)")
    for s in STAGES:
        L.append(f"    {s:44s} {bd[s]:9.2f}   {100 * bd[s] / tot:5.1f} %")
    L.append("")
    L.append(f"  closed-loop default jump ({res['jump_sim_time_s']:.2f} s simulated, controller + MuJoCo + log, "
             f"no rendering): {res['realtime_factor_jump']:.1f}x real time  [{res['jump_status']}]")
    return "\n".join(L)


def check_json_path(path: str) -> Path:
    """``--json FILE``: a regular file or a new one (never a folder, a FIFO, a device), which
    can be written atomically (checked by creating and removing its temp file), or BadInput
    naming --json."""
    import stat

    from ..files import probe_atomic
    if not path:
        raise BadInput("--json: got ''; give a file path to write the numbers to")
    p = Path(path)
    try:
        st = p.stat() if p.exists() else None
        if st is not None and not stat.S_ISREG(st.st_mode):
            raise BadInput(f"--json: '{p}' is not a regular file (a folder, a FIFO, a device); give a file path")
        probe_atomic(p)
    except OSError as exc:
        raise BadInput(f"--json: cannot write '{p}' ({exc.strerror or exc}); give a writable file path") from None
    return p
