"""TSID as a benchmark peer: a worker run with ``.venv-tsid/bin/python`` (TSID 1.10.0 on pin
4.0.0; run it with OMP_NUM_THREADS=1), driven over JSON lines (protocol: worker_common.py).
Never imports viip.

The problem (TSID's ``InverseDynamicsFormulationAccForce``, set up as TSID's biped exercise
``TsidBiped`` does): one QP per step over the accelerations dv (nv) and the contact forces
(3 per sole corner, 4 corners per sole: 24), solved by ``SolverHQuadProgFast``:

- hard (priority 0): the 6 floating-base rows of the dynamics, both soles' 6-D rigid contacts
  (``Contact6d``, feet accelerations = PD toward their set-up poses), and the contact forces'
  linearised friction cones (mu = 0.3, 4 faces per corner) and normal-force bounds
  (5 N <= total normal force <= 1000 N) as inequalities;
- soft (priority 1, weighted): COM (``TaskComEquality``), torso orientation (``TaskSE3Equality``
  on the floating-base body, orientation rows only), posture toward q0 (``TaskJointPosture``),
  contact-force regularisation (TSID's w_forceRef).

Gains: PD tasks, kd = 2 sqrt(kp). TSID's example uses kp_com = 10 (a COM time constant of 0.3 s);
the convergence check asks for 1e-4 m of 1 cm within 200 steps of 1 ms, so the COM, torso and
contact gains are raised (KP_COM, KP_TORSO, KP_CONTACT below) and the posture weight lowered.

One step = ``formulation.computeProblemData(t, q, v)`` (kinematics and dynamics update) +
``solver.solve``; the converge command integrates dv as TSID's example does (v += dt dv,
q = integrate(q, dt (v + dt dv / 2))).

``python tsid_worker.py --smoke HOAP1_MJCF`` checks the install (setup.sh runs it).
"""

from __future__ import annotations

import sys

import numpy as np

import worker_common as wc

#: contact (TSID's talos_conf values): friction coefficient, normal force bounds [N]
MU, F_MIN, F_MAX = 0.3, 5.0, 1000.0
#: PD gains [1/s^2] and task weights
KP_CONTACT = 100.0
KP_COM = 2000.0
KP_TORSO = 2000.0
KP_POSTURE = 10.0
W_COM = 1.0
W_TORSO = 1.0
W_POSTURE = 1e-4
W_FORCE_REF = 1e-5


def build_model(robot: str, paths: dict):
    """pinocchio model: hoap1 from viip's MJCF (its free joint), Talos from its URDF + free flyer."""
    import pinocchio as pin
    if robot == "hoap1":
        return pin.buildModelFromMJCF(str(paths["mjcf"]))
    return pin.buildModelFromUrdf(str(paths["urdf"]), pin.JointModelFreeFlyer())


def _pd(task, kp: float, n: int):
    task.setKp(kp * np.ones(n))
    task.setKd(2.0 * np.sqrt(kp) * np.ones(n))


class TsidPeer:
    """One robot's task stack in TSID (see the module docstring)."""

    def __init__(self, msg: dict):
        import pinocchio as pin
        import tsid
        self.pin, self.tsid = pin, tsid
        opt = wc.options(msg)
        self.dt = opt["dt"]
        model = build_model(msg["robot"], msg.get("paths", {}))
        self.feet = [opt["feet"][s] for s in wc.SIDES]
        wc.check_frames(model, self.feet + [opt["torso_frame"]])
        self.q0 = wc.map_configuration(model, msg["q0"], msg["joint_names"], opt["torso_frame"],
                                       opt.get("base_placement"))
        self.v0 = np.zeros(model.nv)
        self.robot = robot = tsid.RobotWrapper(model, False)
        self.model = robot.model()
        form = tsid.InverseDynamicsFormulationAccForce("tsid", robot, False)
        form.computeProblemData(0.0, self.q0, self.v0)
        data = form.data()

        hx, hy = opt["sole_half_extents"]
        corners = np.zeros((3, 4))  # sole frame at the sole surface
        corners[0, :] = [-hx, -hx, hx, hx]
        corners[1, :] = [-hy, hy, -hy, hy]
        self.contacts = []
        for side, frame in zip(wc.SIDES, self.feet):
            c = tsid.Contact6d(f"contact_{side}", robot, frame, corners, np.array([0.0, 0.0, 1.0]), MU, F_MIN, F_MAX)
            _pd(c, KP_CONTACT, 6)
            c.setReference(robot.framePosition(data, self.model.getFrameId(frame)))
            form.addRigidContact(c, W_FORCE_REF)  # no motion weight: a hard constraint
            self.contacts.append(c)

        self.com_task = tsid.TaskComEquality("task-com", robot)
        _pd(self.com_task, KP_COM, 3)
        form.addMotionTask(self.com_task, W_COM, 1, 0.0)
        self.com0 = np.array(robot.com(data))
        self.com_traj = tsid.TrajectoryEuclidianConstant("traj-com", self.com0)
        self.com_task.setReference(self.com_traj.computeNext())

        torso = tsid.TaskSE3Equality("task-torso", robot, opt["torso_frame"])
        _pd(torso, KP_TORSO, 6)
        torso.setMask(np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0]))  # orientation only
        form.addMotionTask(torso, W_TORSO, 1, 0.0)
        torso_traj = tsid.TrajectorySE3Constant("traj-torso",
                                                robot.framePosition(data, self.model.getFrameId(opt["torso_frame"])))
        torso.setReference(torso_traj.computeNext())

        posture = tsid.TaskJointPosture("task-posture", robot)
        _pd(posture, KP_POSTURE, robot.na)
        form.addMotionTask(posture, W_POSTURE, 1, 0.0)
        posture.setReference(tsid.TrajectoryEuclidianConstant("traj-posture", self.q0[7:].copy()).computeNext())
        # the tasks hold references to these: keep them alive
        self._keep = (torso, torso_traj, posture)

        self.form = form
        self.solver = tsid.SolverHQuadProgFast("qp solver")
        self.solver.resize(form.nVar, form.nEq, form.nIn)
        self.q, self.v, self.t = self.q0.copy(), self.v0.copy(), 0.0
        self.sol = None

    def setup(self) -> dict:
        import tsid
        self.step()
        if self.sol.status != 0:
            raise RuntimeError(f"TSID's QP failed at the set-up posture (status {self.sol.status})")
        data = self.form.data()
        feet = {s: self.robot.framePosition(data, self.model.getFrameId(f)).translation.tolist()
                for s, f in zip(wc.SIDES, self.feet)}
        version = getattr(tsid, "__version__", None) or wc.dist_version("tsid")
        return {"nv": int(self.model.nv), "variables": int(self.form.nVar), "equalities": int(self.form.nEq),
                "inequalities": int(self.form.nIn), "com": self.com0.tolist(), "feet": feet,
                "versions": f"tsid {version}, pinocchio {self.pin.__version__}",
                "tasks": (f"QP over dv + 24 contact forces; hard: dynamics, 2 rigid 6-D contacts (kp {KP_CONTACT:g}), "
                          f"friction cones mu {MU:g}; weighted: COM {W_COM:g} (kp {KP_COM:g}), torso orientation "
                          f"{W_TORSO:g} (kp {KP_TORSO:g}), posture {W_POSTURE:g} (kp {KP_POSTURE:g}), "
                          f"forces {W_FORCE_REF:g}; kd = 2 sqrt(kp)")}

    def reset(self):
        """Back to the set-up state: q0, zero velocity, t = 0 (not timed)."""
        self.q[:] = self.q0
        self.v[:] = self.v0
        self.t = 0.0

    def step(self):
        hqp = self.form.computeProblemData(self.t, self.q, self.v)
        self.sol = self.solver.solve(hqp)

    def converge(self, offset, steps: int) -> float:
        pin = self.pin
        self.reset()
        target = self.com0 + offset
        sample = self.tsid.TrajectoryEuclidianConstant("traj-com-target", target).computeNext()
        self.com_task.setReference(sample)
        try:
            for k in range(steps):
                self.step()
                if self.sol.status != 0:
                    raise RuntimeError(f"TSID's QP failed at step {k} (status {self.sol.status})")
                dv = self.form.getAccelerations(self.sol)
                v_mean = self.v + 0.5 * self.dt * dv
                self.v = self.v + self.dt * dv
                self.q = pin.integrate(self.model, self.q, self.dt * v_mean)
                self.t += self.dt
            com = pin.centerOfMass(self.model, self.model.createData(), self.q)
            return float(np.linalg.norm(com - target))
        finally:
            self.com_task.setReference(self.com_traj.computeNext())
            self.reset()


if __name__ == "__main__":
    sys.exit(wc.main(TsidPeer))
