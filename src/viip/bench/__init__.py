"""``viip bench``: how long one controller tick takes, beside the same task stack solved by
pink and mink; where viip's time goes; how fast the closed loop (controller + MuJoCo) runs.

What is timed, in one run on one machine (docs/benchmarks.md):

1. ``Controller.tick`` — Measurement in, Command out — per case of ``CASES`` (robot, phase):
   hoap1 standing, in the jump's lift-off and in its aerial phase (measurements recorded
   from the closed loop in MuJoCo), and Talos standing (``talos_reduced.urdf`` of the
   ``example-robot-data`` package, synthetic measurements of a standing robot);
2. one differential-IK step of pink and of mink (``PEERS``) on the same models and
   configurations with the same tasks (COM, both soles, torso orientation, posture) and
   their default QP set-up (daqp through qpsolvers): kinematics update + solve + integrate;
3. ``Robot.cog_jacobian(q, "left")`` (Eq. 42, with its own kinematics update) beside the same
   constrained COM Jacobian from plain pinocchio calls (full COM Jacobian, base eliminated
   through the support foot's 6-D constraint); both are checked to agree to 1e-8;
4. the closed-loop simulation speed of the default ``viip jump`` (``viip.sim.scenarios.run_jump``,
   logging on, no rendering): simulated seconds per wall second;
5. the primary tick split into stages: ``state.update``, ``scheme.step``, ``solve`` (the damped
   solve), rest.

Speed is measured here and never asserted anywhere. Times are per call, in µs, over many
calls after a warm-up, with the garbage collector off during the timed loops. The peers
and Talos need the ``bench`` extra (``pip install -e ".[bench]"``); without it their rows
say "not installed" and their keys are left out of the JSON.

Adding a row: register a setup function in ``CASES`` under ``(robot, phase)``; it returns a
``CaseSetup`` (a controller already in that phase and measurements recorded in it). A peer
is a class in ``PEERS`` built from an ``IkProblem`` with ``step(q)``.

The modules, one concept each:

* :mod:`.setups` -- the cases (``CASES``, ``CaseSetup``, the hoap1 and Talos set-ups);
* :mod:`.peers` -- the IK problem and the pink and mink steps (``PEERS``);
* :mod:`.timing` -- timed calls, the tick breakdown and the other timed rows;
* :mod:`.report` -- the machine, the table, the ``--json`` path check;
* :mod:`.run` -- ``run_bench(quick)`` and ``main(args)``, what ``viip bench`` calls;
* :mod:`.progress` -- the progress lines on stderr.
"""

from .peers import PEERS, IkProblem
from .run import main, run_bench
from .setups import CASES, TIMED_PHASES, CaseSetup, jump_loop, talos_paths

__all__ = ["CASES", "PEERS", "TIMED_PHASES", "CaseSetup", "IkProblem", "jump_loop", "main", "run_bench",
           "talos_paths"]
