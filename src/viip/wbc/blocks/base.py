"""What a constraint block is: named rows ``J θ̇ = v`` (Eq. (24)) written from the state
and the scheme's plan.

The unknowns are the joint rates θ̇ (n = nv - 6). While a support sole F is at rest the
base twist is a linear function of θ̇ (the paper's appendix, Eq. (39)-(40)), so every
block is written on joints only:

    omega_0 = -J_wF θ̇                                   (Eq. 39, world axes)
    pdot_0  = -(J_F + [(p_F - p_0) x] J_wF) θ̇           (Eq. 40, world axes)

where J_F, J_wF are the joint columns of the sole frame's world-aligned Jacobian (the
paper's R_0 0J_F and R_0 0J_wF). In the air there is no support sole and the blocks are
written relative to the base, never on the COG, which conservation of momentum makes
uncontrollable (Section 3).

A block is an object with a ``name``, its number of ``rows``, a default task ``weight``
(the diagonal of E where rows conflict), a ``target`` (preallocated buffers the scheme
fills through the plan: :meth:`Block.new_target`) and ``write(state, plan, J, v)``, the
readable Python reference that fills its rows in place. Where speed needs it the
compiled core has a twin of ``write``: ``twin`` names its writer and
:meth:`Block.twin_buffers` the buffers it reads (``viip.core``). Adding a block for a new
motion is writing one subclass.
"""

from __future__ import annotations

import numpy as np

from ...model.robot import SIDES


class Block:
    """Base class of the constraint blocks (see the module docstring).

    Subclasses set ``rows`` (or pass it), may set ``weight`` and ``twin``, and define
    :meth:`new_target`, :meth:`write` and, with a twin, :meth:`twin_buffers`."""

    #: default row weight (diagonal of E); schemes change it through the plan
    weight: float = 1.0
    #: the compiled core's writer of the same rows, or None (Python only)
    twin: str | None = None

    def __init__(self, name: str, rows: int):
        self.name = name
        self.rows = int(rows)

    def new_target(self):
        """The preallocated target the scheme fills (None: the block needs none)."""
        return None

    def init_rows(self, J: np.ndarray) -> None:
        """Write the constant part of the rows once (default: nothing is constant)."""

    def write(self, state, plan, J: np.ndarray, v: np.ndarray) -> None:  # pragma: no cover - abstract
        """Fill ``J`` (rows x n) and ``v`` (rows,) in place from the state and the plan."""
        raise NotImplementedError

    def twin_buffers(self, target, plan) -> dict:
        """The buffers the compiled twin reads (name -> numpy array)."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, rows={self.rows})"


def support_side(plan) -> str:
    """The support sole named by the plan ('left' or 'right')."""
    return SIDES[int(plan.support[0])]


def gain_buffer(k: float = 0.0) -> np.ndarray:
    """A feedback gain held in a (1,) array (so the compiled twin reads the current value)."""
    return np.array([float(k)])
