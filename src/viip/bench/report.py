"""The bench's report: the machine it ran on (``machine_info``), the table
(``format_report``) and the check of the ``--json`` path before anything runs."""

from __future__ import annotations

import os
import platform
from pathlib import Path

import numpy as np

from ..errors import BadInput
from .loop import PERIOD_PARTS
from .peers import PEERS
from .remote import REMOTE

#: every peer of the table, in its order
ALL_PEERS = (*PEERS, *REMOTE)


def _version(dist: str) -> str | None:
    from importlib import metadata
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info(remote_versions: dict | None = None) -> dict:
    """The machine, the versions and the paths that ran; ``remote_versions``: the peer
    workers' own (``{"placo/hoap1": "placo 0.10.2, pinocchio 3.8.0", ...}``)."""
    import mujoco
    import pinocchio as pin

    from .. import __version__
    from .. import core as _core
    from ..sim.harness import compiled_status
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
            "tick_path": _core.status(), "harness_path": compiled_status()}
    for key, dist in (("pin-pink", "pin-pink"), ("mink", "mink"), ("qpsolvers", "qpsolvers"), ("daqp", "daqp"),
                      ("example-robot-data", "example-robot-data")):
        v = _version(dist)
        if v is not None:
            info[key] = v
    for kind in REMOTE:  # one robot's worker is enough: the venv is the same
        v = next((v for k, v in (remote_versions or {}).items() if k.startswith(kind + "/")), None)
        if v is not None:
            info[kind] = v
    return info


# -- table ---------------------------------------------------------------------------------------
def _row(label, s):
    return f"  {label:50s} {s['median']:9.2f} {s['p90']:9.2f} {s['p99']:9.2f}"


def _line(label, value, fmt="9.2f", extra=""):
    return f"  {label:50s} {value:{fmt}}{extra}"


def format_report(res: dict, sizes: tuple[int, int]) -> str:
    mach = res["machine"]
    warm, n = sizes
    rounds = res.get("timing_rounds", 1)
    peers = ", ".join(f"{k} {mach[k]}" for k in ("pin-pink", "mink", "qpsolvers", "daqp") if k in mach)
    load = res.get("loadavg_before", [float("nan")])[0], res.get("loadavg_after", [float("nan")])[0]
    L = [f"viip bench — {mach['cpu']}, {mach['cores']} cores; python {mach['python']}, numpy {mach['numpy']}, "
         f"pinocchio {mach['pinocchio']}, mujoco {mach['mujoco']}, viip {mach['viip']}"
         + (f"; {peers}" if peers else ""),
         *[f"  {REMOTE[k]} worker: {mach[k]} (its own venv and process)" for k in REMOTE if k in mach],
         f"  tick path: {mach.get('tick_path', 'unknown')}; harness: {mach.get('harness_path', 'unknown')}",
         f"  ({n} timed calls after {warm} warm-up calls each, the rows interleaved in {rounds} rounds; "
         f"µs per call; load average {load[0]:.2f} before, {load[1]:.2f} after)",
         "",
         f"  {'':50s} {'median':>9s} {'p90':>9s} {'p99':>9s}"]
    for robot, phases in res["viip_tick_us"].items():
        for phase, s in phases.items():
            L.append(_row(f"viip Controller.tick  {robot} / {phase}", s))
    for peer in ALL_PEERS:
        for robot, s in res.get(f"{peer}_step_us", {}).items():
            L.append(_row(f"{peer} step  {robot}", s))
    for peer, why in res.get("peers_missing", {}).items():
        L.append(f"  {peer:50s} {why}")
    for robot, why in res.get("robots_missing", {}).items():
        L.append(f"  {robot:50s} {why}")
    if "stepping_decision_us" in res:
        L.append(_line("reactive-step decision (hoap1 stand_steps - stand)",
                       res["stepping_decision_us"]))
    for peer in ALL_PEERS:
        for robot, r in res.get(f"ratio_{peer}_over_viip", {}).items():
            L.append(_line(f"{peer} step / viip tick ({robot} stand, medians)", r))
    cc = res["converge_check"]
    L += ["", f"  convergence: |COM - target| after {cc['steps']} steps toward the COM moved by "
              f"{tuple(cc['offset_m'])} m (must be <= {cc['tol_m']:g} m)"]
    for solver, by_robot in res["com_error_m"].items():
        for robot, e in by_robot.items():
            L.append(_line(f"{solver}  {robot}", e, "9.2e", "" if e <= cc["tol_m"] else "   FAILED"))
    for name, p in res.get("peer_problems", {}).items():
        L.append(f"  {name}: {p['variables']} variables, {p['equalities']} equalities, {p['inequalities']} "
                 f"inequalities; {p['tasks']}")
    L.append("")
    L.append(_row("  pinocchio calls of state.update", res["kinematics_pass_us"]))
    L.append(_row('Robot.cog_jacobian(q, "left")  (Eq. 42)', res["cog_jacobian_us"]))
    L.append(_row("plain pinocchio constrained COM Jacobian", res["pinocchio_constrained_jcom_us"]))
    L.append(_line("cog_jacobian / plain pinocchio (median)", res["cog_jacobian_ratio"],
                   extra=f"   (max |diff| {res['cog_jacobian_max_abs_diff']:.1e})"))
    est = res.get("estimator_update_us")
    if est:
        for name in ("compiled", "python"):
            if name in est:
                L.append(_row(f"base estimator update ({name})", est[name]))
        if "compiled" not in est:
            L.append(f"  {'base estimator update (compiled)':50s} {est['compiled_status']}")
    L.append("")
    L += _breakdown_lines(res)
    L.append("")
    L += _loop_lines(res)
    return "\n".join(L)


def _breakdown_lines(res: dict) -> list:
    bd = res["tick_breakdown_us"]
    tot = sum(bd.values())
    L = [f"  tick breakdown ({res['primary_case']}; medians; sum {tot:.1f} µs, "
         f"whole tick with stage timers {res['tick_breakdown_total_us']:.1f} µs)"]
    for s, v in bd.items():
        L.append(f"    {s:48s} {v:9.2f}   {100 * v / tot:5.1f} %")
        if s == "scheme.step":
            for label, x in res.get("scheme_split_us", {}).items():
                L.append(f"      {label[len('scheme: '):]:46s} {x:9.2f}")
    parts = res.get("core_parts_us", {})
    if parts:
        L.append("  the compiled pieces, each called alone (medians, each with its own crossing)")
        for label, x in parts.items():
            L.append(f"    {label:48s} {x:9.2f}")
    return L


def physics_label(key: str) -> str:
    """The words for a closed-loop run's physics key (bench.run.PHYSICS_RUNS)."""
    if key == "physics_model":
        return "physics 0.5 ms (the model's)"
    if key == "physics_model_ekf":
        return "physics 0.5 ms, on the estimator (the CLI's default)"
    if key == "physics_fast":
        return "physics fast (1 ms, CG)"
    return f"physics {float(key[8:]) * 1e3:g} ms"


def _loop_lines(res: dict) -> list:
    L = [f"  closed-loop default jump ({res['jump_sim_time_s']:.2f} s simulated, controller + MuJoCo + the full "
         "log, no rendering; medians of the runs)"]
    for key, r in res.get("closed_loop", {}).items():
        harness, physics = key.split("/")
        label = f"{harness.replace('_', ' ')}, {physics_label(physics)}"
        L.append(f"    {label:72s} {r['realtime_factor']:6.1f}x real time"
                 f"  [{r['status']}]")
    for key, parts in res.get("period_breakdown_us", {}).items():
        L.append(f"  one control period, compiled harness, {physics_label(key)} (µs, medians over "
                 f"{parts['periods']} periods; the instrumented run {parts['realtime_factor_instrumented']:.1f}x "
                 "real time)")
        for part in PERIOD_PARTS:
            L.append(f"    {part:48s} {parts[part]:9.1f}   {100 * parts[part] / parts['period']:5.1f} %")
        L.append(f"    {'the period (median)':48s} {parts['period']:9.1f}   = {1e3 / parts['period']:.1f}x real time")
    return L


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
