"""``viip bench``: how long one controller tick takes, beside the same task stack solved by
pink, mink, PlaCo and TSID; that every one of them converges; where viip's time goes; how
fast the closed loop (controller + MuJoCo) runs and where its period's time goes.

What is timed, in one run on one machine (docs/benchmarks.md):

1. ``Controller.tick`` — Measurement in, Command out — per case of ``CASES`` (robot, phase):
   hoap1 standing, in the jump's lift-off and in its aerial phase (measurements recorded
   from the closed loop in MuJoCo), and Talos standing (``talos_reduced.urdf`` of the
   ``example-robot-data`` package, synthetic measurements of a standing robot);
2. one step of each peer on the same models and configurations with the same tasks (COM,
   both soles, torso orientation, posture): pink and mink (``PEERS``, in this process,
   daqp through qpsolvers), PlaCo and TSID (``REMOTE``: other pinocchio versions, each in
   its own venv and worker process, ``make bench-peers``, timed inside the worker around
   its step only); the rows of every solver interleaved in the same rounds;
3. the convergence check of every solver, viip's included (:mod:`.converge`): the COM
   within 1e-4 m of a target moved by 1 cm after 200 steps;
4. ``Robot.cog_jacobian(q, "left")`` (Eq. 42, with its own kinematics update) beside the same
   constrained COM Jacobian from plain pinocchio calls; both are checked to agree to 1e-8;
5. the primary tick split into stages (``state.update``, ``scheme.step`` -- its Python and
   its calls into the core --, the compiled rest of the tick, the glue) and the compiled
   pieces called alone;
6. the closed-loop default ``viip jump`` (logging on, no rendering) on the compiled and the
   Python harness, at the model's physics timestep and at 1 ms: simulated seconds per wall
   second, and one control period in parts (:mod:`.loop`).

Speed is measured here and never asserted anywhere. Times are per call, in µs, over many
calls after a warm-up, with the garbage collector off during the timed loops. pink, mink
and Talos need the ``bench`` extra (``pip install -e ".[bench]"``), PlaCo and TSID their
venvs; without them their rows say "not installed" and their keys are left out of the
JSON.

Adding a row: register a setup function in ``CASES`` under ``(robot, phase)``; it returns a
``CaseSetup`` (a controller already in that phase and measurements recorded in it). A peer
is a class in ``PEERS`` built from an ``IkProblem`` with ``step(q)`` and
``converge(offset, steps)``.

The modules, one concept each:

* :mod:`.setups` -- the cases (``CASES``, ``CaseSetup``, the hoap1 and Talos set-ups);
* :mod:`.peers` -- the IK problem and the pink and mink steps (``PEERS``);
* :mod:`.remote` -- PlaCo and TSID through their workers (``REMOTE``, ``RemotePeer``);
* :mod:`.converge` -- the convergence check, viip's kinematic loop;
* :mod:`.timing` -- timed calls, interleaved rounds, the tick breakdown, the other rows;
* :mod:`.loop` -- the closed loop's speed and its period's parts;
* :mod:`.report` -- the machine, the table, the ``--json`` path check;
* :mod:`.run` -- ``run_bench(quick)`` and ``main(args)``, what ``viip bench`` calls;
* :mod:`.progress` -- the progress lines on stderr.
"""

from .peers import PEERS, IkProblem
from .remote import REMOTE
from .run import main, run_bench
from .setups import CASES, TIMED_PHASES, CaseSetup, jump_loop, talos_paths

__all__ = ["CASES", "PEERS", "REMOTE", "TIMED_PHASES", "CaseSetup", "IkProblem", "jump_loop", "main", "run_bench",
           "talos_paths"]
