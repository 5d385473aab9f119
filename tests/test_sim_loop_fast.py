"""The fast per-tick paths of the MuJoCo harness and the runner give the numbers of the plain
implementations they replaced.

The references below are the previous code (one ``mj_contactForce`` per contact into a
truth dict, one numpy call per Measurement field, ``StateConverter.q_mj_to_pin`` and a
field-by-field copy into the log), kept here so the comparison does not depend on git
history. They run over a closed-loop default jump: standing, stoop, flight (no contact),
landing and settling, plus states with a non-sole geom on the floor and with the floor as
the second geom of the contacts. Floats must agree to 1e-9 (today they agree bit for bit),
flags and counts exactly.
"""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from viip.bench import jump_loop
from viip.interface import Command
from viip.log import RunLog, schema_fields
from viip.model.posture import standing_posture
from viip.model.loading import load_robot
from viip.sim.harness import MujocoSim
from viip.sim.runner import run

ATOL = 1e-9
TRUTH_SHAPES = {"com": 3, "com_vel": 3, "ang_mom": 3, "grf": 3, "contact": 2, "sole_pos": (2, 3),
                "sole_yaw": 2, "torso_tilt": (), "floor_z": (), "tau": None, "tau_clipped": (), "zmp_true": 2}
DTYPES = {"contact": bool, "tau_clipped": int}
JUMP_S = 1.3  # stand, stoop, lift-off, flight and landing of the default jump


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def truth_dict(robot):
    return {k: np.zeros(robot.n_joints if s is None else s, dtype=DTYPES.get(k, float))
            for k, s in TRUTH_SHAPES.items()}


def reference_truth(sim, out):
    """The previous ``MujocoSim.truth``: the same fields, from public MuJoCo calls."""
    m, d = sim.model, sim.data
    mujoco.mj_subtreeVel(m, d)
    out["com"][:] = d.subtree_com[sim.base_body]
    out["com_vel"][:] = d.subtree_linvel[sim.base_body]
    out["ang_mom"][:] = d.subtree_angmom[sim.base_body]
    soles = {sim.sole_geom[s]: k for k, s in enumerate(("left", "right"))}
    contact = out["contact"]
    contact[:] = False
    bad = -1
    grf = np.zeros(3)
    cop, fz_sum = np.zeros(2), 0.0
    cf = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if c.geom1 in sim.floor_geoms:
            other, sign = c.geom2, 1.0
        elif c.geom2 in sim.floor_geoms:
            other, sign = c.geom1, -1.0
        else:
            continue
        mujoco.mj_contactForce(m, d, i, cf)
        r = c.frame
        f = [(r[j] * cf[0] + r[3 + j] * cf[1] + r[6 + j] * cf[2]) * sign for j in range(3)]
        grf += f
        if f[2] > 0:
            fz_sum += f[2]
            cop += [f[2] * c.pos[0], f[2] * c.pos[1]]
        if other in soles:
            contact[soles[other]] |= cf[0] > 0
        elif cf[0] > 0:
            bad = other
    out["grf"][:] = grf
    out["zmp_true"][:] = cop / fz_sum if fz_sum > 0 else math.nan
    for k, sid in enumerate(sim.sole_site):
        out["sole_pos"][k] = d.site_xpos[sid]
        R = d.site_xmat[sid]
        out["sole_yaw"][k] = math.atan2(R[3], R[0])
    out["torso_tilt"][()] = math.acos(min(max(d.xmat[sim.base_body][8], -1.0), 1.0))
    out["floor_z"][()] = d.mocap_pos[sim.floor_mocap, 2]
    out["tau"][:] = d.actuator_force[sim.act]
    out["tau_clipped"][()] = np.count_nonzero(np.abs(out["tau"]) >= sim.tau_limit - 1e-9)
    return bad


def reference_measurement(sim):
    """The previous ``MujocoSim.measure`` as a dict of arrays."""
    d, c = sim.data, sim.conv
    ft = np.concatenate([np.r_[fa:fa + 3, ta:ta + 3] for fa, ta in (sim.ft_adr[s] for s in ("left", "right"))])
    return {"q_joints": d.qpos[c.mj_q_idx], "v_joints": d.qvel[c.mj_v_idx], "base_pos": d.qpos[0:3].copy(),
            "base_quat": d.qpos[[4, 5, 6, 3]], "base_linvel": d.qvel[0:3].copy(),
            "base_angvel": d.qvel[3:6].copy(), "ankle_wrench": (d.sensordata[ft] * -1.0).reshape(2, 6)}


def as_dict(m):
    return {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}


def assert_same(new, ref, where):
    for k, r in ref.items():
        a = np.asarray(new[k])
        if a.dtype.kind in "bi":
            assert np.array_equal(a, r), (where, k, a, r)
        else:
            np.testing.assert_allclose(a, r, rtol=0, atol=ATOL, err_msg=f"{where}: {k}")


def test_truth_measure_apply_match_the_reference_over_a_jump(robot):
    ctrl, sim = jump_loop(robot)
    new, ref = truth_dict(robot), truth_dict(robot)
    log = RunLog(schema_fields(nq=robot.nq, nu=robot.n_joints), capacity_hint=10)
    seen_ncon = []
    for k in range(int(round(JUMP_S / ctrl.dt))):
        m = sim.measure()
        assert_same(as_dict(m), reference_measurement(sim), f"measure, tick {k}")
        assert m.t == sim.time
        cmd = ctrl.tick(m)
        sim.apply(cmd)
        u = cmd.kp * cmd.theta_ref + cmd.kd * cmd.theta_dot_ref + cmd.tau_ff
        assert np.array_equal(sim.data.ctrl[sim.act], u), k
        assert np.array_equal(sim.model.actuator_biasprm[sim.act, 1:3], np.c_[-cmd.kp, -cmd.kd]), k
        bad_ref = reference_truth(sim, ref)
        assert sim.truth(new) == bad_ref
        assert_same(new, ref, f"truth, tick {k}")
        i = log.next()
        assert sim.truth(log.buf, i) == bad_ref
        assert_same({name: log.buf[name][i] for name in ref}, ref, f"truth into the log, tick {k}")
        np.testing.assert_array_equal(log.buf["q"][i], sim.conv.q_mj_to_pin(sim.data.qpos))
        seen_ncon.append(sim.data.ncon)
        sim.step(ctrl.dt)
    seen = np.array(seen_ncon)
    stand = seen[np.argmax(seen > 0):]  # the first ticks may open with the soles a hair above the floor
    flight = np.flatnonzero(stand == 0)
    landed = stand[flight[-1] + 1:] if len(flight) else stand[:0]
    assert len(flight) > 50 and flight[0] > 100 and len(landed) > 100 and (landed > 0).all(), "stand, flight, landing"


def test_measurements_own_their_arrays(robot):
    """An estimator may keep old Measurements: no array may alias MjData or a later sample."""
    ctrl, sim = jump_loop(robot)
    m1 = sim.measure()
    sim.step(0.01)
    m2 = sim.measure()
    fields = ("q_joints", "v_joints", "base_pos", "base_quat", "base_linvel", "base_angvel", "ankle_wrench")
    for f in fields:
        a = getattr(m1, f)
        for mj in (sim.data.qpos, sim.data.qvel, sim.data.sensordata):
            assert not np.shares_memory(a, mj), f
        assert not any(np.shares_memory(a, getattr(m2, g)) for g in fields), f
    assert not np.array_equal(m1.q_joints, m2.q_joints)


def test_truth_with_a_bad_contact_and_the_floor_second(robot):
    """A torso on the floor is reported (bad >= 0); a contact listing the floor as geom2 gets the
    opposite force (the order MuJoCo does not produce for hoap1, set by hand)."""
    sim = MujocoSim(robot)
    q = standing_posture(robot, 0.22)
    q[2] = 0.05
    sim.set_state(q)  # mj_forward: contacts and their forces
    new, ref = truth_dict(robot), truth_dict(robot)
    bad = reference_truth(sim, ref)
    assert bad >= 0
    assert sim.truth(new) == bad
    assert_same(new, ref, "bad contact")
    con = sim.data.contact
    g1, g2 = con.geom1.copy(), con.geom2.copy()
    con.geom1[:], con.geom2[:] = g2, g1
    bad = reference_truth(sim, ref)
    assert sim.truth(new) == bad
    assert_same(new, ref, "floor as geom2")
    assert ref["grf"][2] < 0


def test_gains_are_rewritten_only_when_they_change(robot):
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    n = robot.n_joints
    cmd = Command(np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, 30.0), np.full(n, 0.5))
    sim.apply(cmd)
    bias = sim.model.actuator_biasprm
    assert np.array_equal(bias[sim.act, 1], -cmd.kp)
    bias[sim.act, 1] = 0.0  # a stale copy would show here
    sim.apply(cmd)
    assert np.array_equal(bias[sim.act, 1], np.zeros(n)), "same gains: no rewrite"
    cmd.kp[3] = 31.0  # changed in place: still detected
    sim.apply(cmd)
    assert np.array_equal(bias[sim.act, 1], -cmd.kp)


def reference_run_log(robot, duration):
    """The previous ``run`` loop (ideal estimator, no events or pushes): truth dict, then a
    field-by-field copy into the log."""
    ctrl, sim = jump_loop(robot)
    fields = schema_fields(nq=robot.nq, nu=robot.n_joints, n_residual=len(ctrl.stack.block_names))
    fields.pop("sole_fz")  # newer than the reference loop (tests/test_harness.py checks it)
    log = RunLog(fields, capacity_hint=10)
    truth = truth_dict(robot)
    ctrl.reset(sim.measure())
    for _ in range(int(round(duration / ctrl.dt))):
        t = sim.time
        cmd = ctrl.tick(sim.measure())
        sim.apply(cmd)
        reference_truth(sim, truth)
        i = log.next()
        B = log.buf
        B["t"][i] = t
        B["phase"][i] = ctrl.plan.phase
        for name in truth:
            B[name][i] = truth[name]
        sim.conv.q_mj_to_pin(sim.data.qpos, B["q"][i])
        B["zmp"][i] = ctrl.state.zmp
        B["zmp_ref"][i] = ctrl.plan.zmp_ref if math.isfinite(ctrl.plan.zmp_ref[0]) else np.nan
        B["com_ref"][i] = ctrl.plan.com_ref
        B["fz_ref"][i] = ctrl.plan.fz_ref
        B["residual"][i] = ctrl.residual_array
        sim.step(ctrl.dt)
    return log.finish().arrays()


def test_run_logs_what_the_reference_loop_logs(robot, tmp_path):
    ctrl, sim = jump_loop(robot)
    res = run(ctrl, sim, JUMP_S, tmp_path, {"motion": "jump"}, progress=False)
    assert res.status == "ok", res.reason
    ref = reference_run_log(robot, JUMP_S)
    with np.load(tmp_path / "log.npz") as z:
        assert set(ref) <= set(z.files)
        assert_same({k: z[k] for k in ref}, ref, "run log")


def test_all_finite():
    from viip.sim.runner import _all_finite

    assert _all_finite(np.array([1.0, -2.0, 1e300])) and _all_finite(np.zeros(0))
    for bad in (np.nan, np.inf, -np.inf):
        assert not _all_finite(np.array([0.0, bad, 1.0]))
    assert not _all_finite(np.array([np.inf, -np.inf]))
