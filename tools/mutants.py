"""The mutation check: small bugs in what matters, each of which the suite must catch.

    python tools/mutants.py [--jobs 2] [--only ID ...] [--list]

Each mutation (:data:`MUTANTS`) replaces one exact piece of source text -- an equation's
sign or factor, a frame, left and right, a phase-switch threshold, a range check, one of
the two tick paths -- in a scratch copy of ``src/`` and ``tests/`` (a mutation of the
compiled core rebuilds it there), then runs the tests that guard it (on the tick path it
names). The mutant is *killed* when those tests
fail; every mutant must be killed. A mutation whose text is not found exactly once is an
error (the list has gone stale): the check fails rather than pass vacuously.

Exit code 0 when every mutant is killed, 1 otherwise. docs/testing.md lists them.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str          # under src/viip/
    old: str           # exact text, found exactly once
    new: str
    tests: tuple       # test files (or node ids) under tests/
    what: str
    python_path: bool = False  # run the tests with VIIP_NO_CORE=1 (the mutant is in the Python path)


MUTANTS = (
    # --- MVIIP, Eq. (25)-(34)
    Mutant("centripetal-ld", "laws/mviip/law.py", "vp2 = vx * vx + vy * vy + vz * vz - ld_S * ld_S",
           "vp2 = vx * vx + vy * vy + vz * vz", ("test_mviip.py", "test_pointmass.py"),
           "centripetal force: forget to subtract l_S'^2"),
    Mutant("support-force-sign", "laws/mviip/law.py", "return m * g * d_S[-1] - f_K * dKdS - centripetal",
           "return m * g * d_S[-1] + f_K * dKdS - centripetal", ("test_mviip.py", "test_pointmass.py"),
           "Eq. (26): +f_K instead of -f_K"),
    Mutant("kick-one-sided", "laws/mviip/law.py", "    if l >= l_ref:  # Eq. (25), second case\n        return 0.0\n",
           "", ("test_mviip.py", "test_pointmass.py"), "Eq. (25): the kick spring pulls past its neutral length"),
    Mutant("eq30-factor", "laws/mviip/designs.py", "return 2.0 * m * g * h / (s * s)  # Eq. (30)",
           "return m * g * h / (s * s)  # Eq. (30)", ("test_mviip.py", "test_pointmass.py"), "Eq. (30): factor 2 lost"),
    Mutant("eq32-factor", "laws/mviip/designs.py", "return m * v_minus * v_minus / (s * s)  # Eq. (32)",
           "return 0.5 * m * v_minus * v_minus / (s * s)  # Eq. (32)", ("test_mviip.py",), "Eq. (32): halved"),
    Mutant("eq34-gravity", "laws/mviip/law.py", "    out[n - 1] -= g\n", "    out[n - 1] += g\n",
           ("test_mviip.py",), "Eq. (34): gravity with the wrong sign"),
    # --- VIIP vertical law, Eq. (8)-(15)
    Mutant("eq11-factor", "laws/vertical.py", "K_Pz = 2.0 * g * z_H / (z_d * z_d)", "K_Pz = g * z_H / (z_d * z_d)",
           ("test_pendulum.py", "test_jump.py"), "Eq. (11): K_Pz with the factor 2 lost"),
    Mutant("touchdown-spring-half", "laws/vertical.py", "return VerticalImpedance(K_Pz=r * r, K_Dz=0.0, z_ref=z_td)",
           "return VerticalImpedance(K_Pz=0.5 * r * r, K_Dz=0.0, z_ref=z_td)", ("test_jump.py",),
           "Eq. (12): touchdown spring halved (only the closed loop sees it)"),
    Mutant("eq8-damping-sign", "laws/vertical.py", "self.K_Dz * (self.zd_ref - zd)", "self.K_Dz * (zd - self.zd_ref)",
           ("test_pendulum.py", "test_stand.py"), "Eq. (8): damping with the wrong sign"),
    Mutant("eq15-floor", "laws/vertical.py", "        if r > floor:\n            floor = r\n", "",
           ("test_pendulum.py",), "Eq. (15): the contact floor in body weights ignored"),
    # --- horizontal law, Eq. (16)-(19), SRV
    Mutant("zmp-gain-k1", "laws/zmp.py", "self.k1 = 1.0 + self.q1 * self.q2", "self.k1 = 1.0 - self.q1 * self.q2",
           ("test_pendulum.py", "test_stand.py"), "ZMP manipulation: k1 = 1 - q1 q2 (unstable poles)"),
    Mutant("eq16-sign", "laws/zmp.py", "a = (w2 * (xG - zx) - ny / mh,", "a = (w2 * (zx - xG) - ny / mh,",
           ("test_pendulum.py",), "Eq. (16): x acceleration with the wrong sign"),
    Mutant("srv-blend-sign", "laws/srv.py", "v0 += a * (m0 - v0)", "v0 += a * (v0 - m0)",
           ("test_fast_paths.py", "test_stand.py"), "SRV blend pulls away from the measured velocity"),
    # --- jump phase machine: thresholds and frames
    Mutant("touchdown-frame", "schemes/jump.py",
           "self.impedance = touchdown_impedance(st.com[2], st.com_vel[2], self.landing_depth)",
           "self.impedance = touchdown_impedance(st.com[2] - st.floor_z, st.com_vel[2], self.landing_depth)",
           ("test_jump.py",), "Eq. (12): touchdown neutral height in the wrong frame (above the floor)"),
    # (the reference's transition test: on the compiled path Core.jump decides it, and the
    # Python test only follows, so the tests that hold the two equal state by state kill it)
    Mutant("landing-end", "schemes/jump.py", "if zd >= 0.0:  # the compression stopped",
           "if zd >= -0.1:  # the compression stopped", ("test_jump_twin.py",),
           "the landing spring handed over while the COG still falls at 0.1 m/s"),
    Mutant("core-landing-end", "core/contact.hpp", "return !(zd >= 0.0);  // the compression stopped",
           "return !(zd >= -0.1);  // the compression stopped", ("test_jump_twin.py",),
           "compiled jump step: the landing spring handed over while the COG still falls"),
    Mutant("stoop-end", "schemes/jump.py", "STOOP_BOTTOM_TOL, STOOP_REST_SPEED = 2e-3, 0.02",
           "STOOP_BOTTOM_TOL, STOOP_REST_SPEED = 2e-2, 0.2", ("test_jump.py",),
           "lift-off started 2 cm above the stoop bottom, still moving"),
    Mutant("detachment-height", "schemes/jump.py", "            if h >= self.z_lo:\n",
           "            if h >= self.z_lo + 0.005:\n", ("test_jump.py",), "detachment commanded 5 mm above z_lo"),
    # --- range checks
    Mutant("ground-offset-range", "cli/commands.py", "if not abs(x) <= lim:", "if False:",
           ("test_cli_motions.py",), "the --ground-offset range check removed"),
    Mutant("step-length-range", "cli/commands.py", "if not abs(args.step_length) <= 0.05:", "if False:",
           ("test_cli_motions.py",), "the --step-length range check removed"),
    # --- kinematics, frames, left/right
    Mutant("cog-lever-sign", "model/kinematics.py", "skew_diff_into(com, p_sole, C[:, 3:])",
           "skew_diff_into(p_sole, com, C[:, 3:])", ("test_blocks.py", "test_cog_jacobian.py"),
           "Eq. (42): the COG Jacobian's lever with the wrong sign"),
    Mutant("base-velocity-frame", "model/conventions.py", "v[0:3] = R.T @ qvel[0:3]  # world -> base frame",
           "v[0:3] = R @ qvel[0:3]  # world -> base frame", ("test_harness.py", "test_model_hoap1.py"),
           "MuJoCo -> pinocchio base velocity left in the world frame"),
    Mutant("ft-sides-swapped", "sim/harness.py", "for fa, ta in (self.ft_adr[s] for s in SIDES)])",
           "for fa, ta in (self.ft_adr[s] for s in SIDES[::-1])])", ("test_harness.py",),
           "the harness gives the left ankle F/T reading to the right and back"),
    Mutant("measured-zmp-sign", "state.py", "zmp[0] = (-my + zf * fx) / fz_tot", "zmp[0] = (my + zf * fx) / fz_tot",
           ("test_harness.py",), "measured ZMP x with the wrong moment sign (Python path)", python_path=True),
    # --- the Python tick path
    Mutant("damping-gain-x2", "wbc/solve.py", "lam = damping_floor * ws.inv_k * s + damping_gain * vv",
           "lam = damping_floor * ws.inv_k * s + 2.0 * damping_gain * vv", ("test_resolver.py",),
           "Python damped solve: damping gain doubled"),
    Mutant("ff-shares-swapped", "wbc/controller.py", "sl, sr = 1.0 - s, s", "sl, sr = s, 1.0 - s",
           ("test_feedforward.py", "test_stand.py"), "Python feed-forward: left/right shares swapped",
           python_path=True),
    Mutant("posture-sign", "wbc/blocks/posture.py", "np.subtract(t.nominal, self.theta_ref.take(self.joints), out=v)",
           "np.subtract(self.theta_ref.take(self.joints), t.nominal, out=v)", ("test_blocks.py",),
           "posture block drives away from the nominal posture"),
    # --- the compiled twin (rebuilt in the scratch copy: about a minute each)
    Mutant("core-ff-shares-swapped", "core/_core.cpp", "const double sl = 1.0 - s, sr = s;",
           "const double sl = s, sr = 1.0 - s;", ("test_core.py", "test_feedforward.py"),
           "compiled feed-forward: left/right shares swapped"),
    Mutant("core-eq8-damping-sign", "core/contact.hpp", "p.K_Dz * (p.zd_ref - zd)", "p.K_Dz * (zd - p.zd_ref)",
           ("test_core_contact.py",), "compiled contact tick: Eq. (8)'s damping with the wrong sign"),
    Mutant("core-cog-lever-sign", "core/_core.cpp", "J.noalias() = skew(MapVec3(com_.p) - ps) * JA(s);",
           "J.noalias() = skew(ps - MapVec3(com_.p)) * JA(s);", ("test_core.py",),
           "compiled COG block: Eq. (42)'s lever with the wrong sign"),
    Mutant("harness-floor-side", "sim/_harness.cpp", "      if (flip) {  // the floor is geom2",
           "      if (!flip) {  // the floor is geom2", ("test_harness_compiled.py",),
           "compiled harness: the floor's force on the robot with the wrong sign"),
    Mutant("one-call-gains-unchecked", "wbc/controller.py",
           "if plan.active is self._last_active and S.active_set is e and plan.gains is self._gains_applied \\",
           "if plan.active is self._last_active and S.active_set is e \\", ("test_one_call.py",),
           "the tick in one call misses gains changed between two ticks"),
    Mutant("loop-rows-unkept", "sim/_harness.cpp", "      rows_ = ++row;", "      ++row;", ("test_compiled_loop.py",),
           "the compiled loop writes its rows but the run's log does not keep them"),
    Mutant("loop-foreign-command", "sim/_harness.cpp",
           "if (cmd.ptr() != get_attr(ctrl, k_command).ptr() || row >= cap_ ||", "if (row >= cap_ ||",
           ("test_compiled_loop.py",), "the compiled loop applies the controller's command, the tick gave another"),
    Mutant("loop-scheme-fields-unwritten", "sim/_harness.cpp",
           "      for (const FieldCopy& c : copies_) std::copy(c.from, c.from + c.n, c.to);  // runner._log_scheme\n",
           "", ("test_compiled_loop.py",), "the compiled loop leaves the plan's own log values out of the log"),
    Mutant("jump-compiled-in-the-stepping-stand", "schemes/jump.py",
           "(self.stepping is None or self.phase != STAND)", "(self.stepping is None or True)",
           ("test_jump_twin.py",), "the compiled jump step runs in the stand, where the reactive steps decide"),
    Mutant("aerial-base-compensation", "wbc/blocks/aerial.py", "v[3:] = (k * ex - wx, k * ey - wy, k * ez - wz)",
           "v[3:] = (k * ex + wx, k * ey + wy, k * ez + wz)", ("test_blocks.py",),
           "aerial sole rows add the base's rotation instead of cancelling it"),
    # --- base estimation and the sensors (docs/estimation.md)
    Mutant("level-start-bias-sign", "estimation/estimator.py",
           "s.ba[:] = np.asarray(f) - self.g_norm * (R.T @ np.array([0.0, 0.0, 1.0]))",
           "s.ba[:] = np.asarray(f) + self.g_norm * (R.T @ np.array([0.0, 0.0, 1.0]))",
           ("test_estimation_compiled.py::test_realistic_sensors", "test_estimation.py"),
           "level start: the accelerometer bias with gravity added instead of removed"),
    Mutant("imu-gravity-sign", "sim/harness.py", "acc += R.T @ ((qvel[0:3] - v0) / h - g)",
           "acc += R.T @ ((qvel[0:3] - v0) / h + g)", ("test_estimation_loop.py::test_imu_of_the_harness_at_rest_and_in_free_fall",),
           "the harness's IMU: specific force with gravity added (reads 0 at rest, 2 g in free fall)"),
    Mutant("calibration-hold-weight", "wbc/controller.py",
           "self.plan.set_feedforward((0.0, 0.0, self.robot.mass * self.robot.gravity), (math.nan, math.nan),",
           "self.plan.set_feedforward((0.0, 0.0, 0.0), (math.nan, math.nan),",
           ("test_estimation_loop.py::test_calibration_hold_then_scheme",),
           "the calibration hold leaves the robot's weight to the PD (it sags and rocks)"),
    Mutant("touchdown-before-apex", "schemes/jump.py",
           "if self.airborne and self.apex_passed and self._loaded_ticks >= self.touchdown_ticks:",
           "if self.airborne and self._loaded_ticks >= self.touchdown_ticks:",
           ("test_estimation_loop.py::test_jump_absorbs_sensor_faults",),
           "an F/T spike in the rising flight is read as a touchdown"),
    Mutant("zmp-window-polygon", "analysis/series.py",
           'polygon_contact = window_contact(log) if (source == "true" and "zmp_true" in log) else contact',
           "polygon_contact = contact",
           ("test_metrics.py::test_true_zmp_margin_at_a_liftoff_keeps_the_soles_of_its_window",),
           "the averaged ZMP measured against the soles of one tick of its window"),
    # --- stepping, sweeps, robots
    Mutant("capture-point-rate", "schemes/reactive.py", "self.xi = (c[0] + v[0] / w, c[1] + v[1] / w)",
           "self.xi = (c[0] + v[0] * w, c[1] + v[1] * w)",
           ("test_stepping_hoap1.py::test_the_capture_point_is_logged_from_the_measured_state",),
           "the decision's capture point p + p' omega instead of p + p'/omega"),
    Mutant("step-confirm-ignored", "schemes/reactive.py", "if st.t - self.t_outside < self.confirm - 1e-9 or",
           "if st.t - self.t_outside < -1e-9 or",
           ("test_stepping_hoap1.py::test_velocity_noise_starts_no_step_when_the_decision_is_confirmed",),
           "a step decided on the first tick outside whatever confirm says"),
    Mutant("stance-height-tie", "model/feet.py", 'if abs(z["left"] - z["right"]) > STANCE_TIE:', "if False:",
           ("test_scene.py::test_a_y_up_model_is_refused_naming_its_feet", "test_scene.py::test_bad_input"),
           "feet at different heights (a hand taken for a foot) accepted"),
    Mutant("reachable-height", "model/profile.py", "    if ok(h):\n        return h\n    hi = h",
           "    if True:\n        return h\n    hi = h",
           ("test_profile.py::test_the_standing_height_is_one_the_robot_stands_at",),
           "the seed posture's COG height as the standing height even where no posture reaches it"),
    Mutant("landing-height-force-jump", "feasibility.py",
           "return float(min(top, bottom + touchdown_speed ** 2 / (omega * omega * depth)))",
           "return float(min(top, bottom + touchdown_speed ** 2 / (omega * depth)))",
           ("test_feasibility.py::test_the_landing_height_keeps_the_force_continuous",),
           "the searched landing's standing height with a force jump at the spring's bottom"),
    Mutant("search-keeps-the-liftoff-height", "feasibility.py",
           "LIFTOFF_SEARCH_LOW = 0.75\n",
           "LIFTOFF_SEARCH_LOW = 1.0\n",
           ("test_robots.py::test_talos_jumps_half_its_scaled_height_from_a_deeper_liftoff",),
           "the design search never moves the lift-off height (Talos back to 0.15 of its scaled jump)"),
    # --- the default jump's trials (viip.sim.trials)
    Mutant("trial-bisection-forgets-the-landing", "sim/trials.py",
           "                best, a = d, mid\n",
           "                a = mid\n",
           ("test_trials.py::test_the_search_finds_the_largest_design_that_lands",),
           "the trials' bisection narrows on a landing but keeps the lower design"),
    Mutant("trial-margin-one-sided", "sim/trials.py",
           "if _row_value(m, k) is not None and abs(_row_value(m, k)) > lim}",
           "if _row_value(m, k) is not None and _row_value(m, k) > lim}",
           ("test_trials.py::test_a_trial_lands_only_inside_its_margin",),
           "the trials' margin reads a signed error: a short lift-off or a low apex lands"),
    Mutant("physics-solver-ignored", "sim/physics.py",
           'opt.solver = getattr(mujoco.mjtSolver, f"mjSOL_{self.solver.upper()}")', "pass",
           ("test_physics.py",), "a physics preset's solver not written into MuJoCo (fast runs Newton)"),
)


def _scratch(dest: Path) -> None:
    for part in ("src", "tests", "tools"):
        shutil.copytree(ROOT / part, dest / part, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"),
                        symlinks=True)
    for name in ("pyproject.toml", "setup.py"):
        shutil.copy(ROOT / name, dest / name)


def _prebuilt(dest: Path, lib: Path) -> None:
    """The copy's built extensions (``src/viip/**/*.so``) into the build folder ``lib``, in
    their packages' places, their times kept."""
    for so in (dest / "src").rglob("*.so"):
        target = lib / so.relative_to(dest / "src")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(so, target)


def apply(mutant: Mutant, dest: Path) -> None:
    path = dest / "src" / "viip" / mutant.file
    text = path.read_text()
    n = text.count(mutant.old)
    if n != 1:
        raise SystemExit(f"mutants: {mutant.id}: the text to replace is found {n} times in {mutant.file} "
                         "(must be exactly once); update tools/mutants.py")
    path.write_text(text.replace(mutant.old, mutant.new))


def run(mutant: Mutant) -> tuple[Mutant, bool, float, str]:
    """(mutant, killed, seconds, the failing test's line)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"viip-mutant-{mutant.id}-") as tmp:
        dest = Path(tmp)
        _scratch(dest)
        apply(mutant, dest)
        env = dict(os.environ, PYTHONPATH=str(dest / "src"), PYTHONDONTWRITEBYTECODE="1")
        if mutant.file.endswith((".cpp", ".hpp")):
            # rebuild the extensions built from the mutated source, only those: build_ext compares
            # its build folder's extensions with their sources, and the one given here holds the
            # tree's own, built after their sources (their times kept): only the mutated file is
            # newer than its extension
            _prebuilt(dest, dest / "prebuilt")
            b = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace", "-b", "prebuilt"], cwd=dest,
                               env=env, capture_output=True, text=True)
            if b.returncode != 0:
                return mutant, False, time.perf_counter() - t0, "the mutated core does not build: " + b.stderr[-200:]
        env["VIIP_NO_CORE"] = "1" if mutant.python_path else env.get("VIIP_NO_CORE", "")
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header",
               *[f"tests/{t}" for t in mutant.tests]]
        r = subprocess.run(cmd, cwd=dest, env=env, capture_output=True, text=True)
    failed = [ln for ln in r.stdout.splitlines() if ln.startswith(("FAILED", "ERROR"))]
    return mutant, r.returncode != 0, time.perf_counter() - t0, (failed[0] if failed else r.stdout[-200:])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2, help="mutants run at once [default: 2]")
    p.add_argument("--only", nargs="*", default=None, metavar="ID", help="run these mutants only")
    p.add_argument("--list", action="store_true", help="list the mutants and exit")
    a = p.parse_args(argv)
    mutants = [m for m in MUTANTS if a.only is None or m.id in a.only]
    if a.list:
        for m in mutants:
            print(f"{m.id:26s} {m.file:24s} {m.what}")
        return 0
    if a.only and len(mutants) != len(a.only):
        known = {m.id for m in MUTANTS}
        print(f"mutants: --only: unknown {sorted(set(a.only) - known)}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    survived = []
    with ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        for m, killed, secs, line in pool.map(run, mutants):
            verdict = "killed" if killed else "SURVIVED"
            print(f"{verdict:8s} {m.id:26s} {secs:5.1f} s  {line.strip()[:110]}", flush=True)
            if not killed:
                survived.append(m.id)
    print(f"{len(mutants) - len(survived)} of {len(mutants)} mutants killed in {time.perf_counter() - t0:.0f} s"
          + (f"; survived: {', '.join(survived)}" if survived else ""))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
