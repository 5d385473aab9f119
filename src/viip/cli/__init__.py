"""The ``viip`` command line: ``viip stand``, ``viip jump`` and ``viip step`` run a motion and
write a run folder; ``viip plot`` and ``viip metrics`` redo the pictures and metrics.json of
a saved run; ``viip bench`` times the controller.

Every bad input ends with one line on stderr naming the parameter, the value and what is
allowed, and exit code 2 — never a traceback. A run that starts but does not end well
(fell, diverged, faulted) still writes its log and exits with 1; Ctrl-C, SIGTERM and SIGHUP
stop it with a complete run folder and exit code 128 + the signal number (130, 143, 129).

Order of work in a run (stand, jump, step): check the options, the display (``--viewer``,
``--video``) and that ``--out`` can be created, load the robot, set up the simulator (stand,
jump), solve the initial posture — and only then create the output folder and run. Bad
input therefore never leaves a half-created run folder behind.
"""

from __future__ import annotations

import os
import sys

from .. import interrupts
from ..errors import BadInput
from .exits import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_RUN_NOT_OK, one_line
from .parser import build_parser, join_push_dir

__all__ = ["main", "build_parser", "BadInput", "EXIT_BAD_INPUT", "EXIT_RUN_NOT_OK", "EXIT_INTERRUPTED"]


def main(argv=None) -> int:
    parser = build_parser()
    argv = join_push_dir(list(sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, one line already printed)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_BAD_INPUT)
    try:
        with interrupts.catching(), interrupts.raising():  # SIGTERM and SIGHUP as Ctrl-C
            return int(args.func(args) or 0)
    except BadInput as exc:
        print(f"viip {args.command}: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `viip jump | head`: the reader left; nothing more to say
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except KeyboardInterrupt as exc:  # outside a run (a run catches it itself and writes its log)
        signum = getattr(exc, "signum", None)
        print(f"viip {args.command}: interrupted ({interrupts.signal_name(signum)})", file=sys.stderr)
        return interrupts.exit_code(signum)

