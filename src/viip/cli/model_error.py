"""The options that make the simulated robot differ from the controller's (model error,
``viip.model.mismatch``): --sim-mass-scale, --sim-friction, --sim-com-offset."""

from __future__ import annotations

import argparse
import math

from ..errors import BadInput
from ..model.mismatch import COM_OFFSET_MAX, FRICTION_RANGE, MASS_SCALE_RANGE, SimModelError
from .exits import one_line
from .types import NUMBER, finite

OPTIONS = ("--sim-mass-scale", "--sim-friction", "--sim-com-offset")


def offset_triple(text):
    """argparse type: 'DX,DY,DZ' -> three finite numbers (m), each within +-COM_OFFSET_MAX."""
    parts = [t.strip() for t in text.split(",")]
    if len(parts) != 3 or not all(NUMBER.fullmatch(t) for t in parts):
        raise argparse.ArgumentTypeError(f"got {text!r}; must be three numbers DX,DY,DZ in m, written in ASCII digits")
    vals = tuple(float(t) for t in parts)
    if not all(math.isfinite(v) and abs(v) <= COM_OFFSET_MAX for v in vals):
        raise argparse.ArgumentTypeError(f"got {text}; each of DX,DY,DZ must be within "
                                         f"-{COM_OFFSET_MAX:g} ... {COM_OFFSET_MAX:g} m")
    return vals


def add_sim_model(p) -> None:
    """The model-error options of a run command that simulates the whole robot."""
    lo, hi = MASS_SCALE_RANGE
    p.add_argument("--sim-mass-scale", type=finite("", lo, False, hi), default=1.0, metavar="S",
                   help=f"the simulated robot's masses and inertias are S times the controller's (model error), "
                        f"{lo:g} ... {hi:g} [default: 1]")
    lo, hi = FRICTION_RANGE
    p.add_argument("--sim-friction", type=finite("", lo, False, hi), default=None, metavar="MU",
                   help=f"the floor's sliding friction coefficient in the simulation, {lo:g} ... {hi:g}; the "
                        "controller is not told [default: the scene's, 1.0 for hoap1]")
    p.add_argument("--sim-com-offset", type=offset_triple, default=(0.0, 0.0, 0.0), metavar="DX,DY,DZ",
                   help="the simulated robot's COG is displaced by DX,DY,DZ m (trunk frame) from the controller's "
                        f"(the trunk's mass centre moved), each within +-{COM_OFFSET_MAX:g} m [default: 0,0,0]")


def sim_model_option(args) -> SimModelError | None:
    """The model error the options ask for (None when they ask for none), checked."""
    try:
        err = SimModelError(args.sim_mass_scale, args.sim_friction, tuple(args.sim_com_offset))
    except ValueError as exc:
        raise BadInput(one_line(exc)) from None
    return None if err.identity else err


def refuse_sim_model(args, why: str) -> None:
    """A run that cannot take a model error: any model-error option is bad input."""
    for opt in OPTIONS:
        value = getattr(args, opt[2:].replace("-", "_"), None)
        if value not in (None, 1.0, (0.0, 0.0, 0.0)):
            raise BadInput(f"{opt}: got {value if not isinstance(value, tuple) else ','.join(map(str, value))}; {why}")
