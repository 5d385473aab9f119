r"""The constraint stack: named blocks of rows J_i θ̇ = v_i, their weights, the active set.

Every motion command and every physical constraint of the VIIP controller is a partial
constraint on the joint rates, Eq. (24) of Sugihara & Nakamura:

    J_i θ̇ = v_i            (J_i: r_i × n,  v_i: r_i)

The motion scheme switches them on and off with the contact phase ("the phase is the
active set"); the active blocks, stacked in block order, form Eq. (21), ``J θ̇ = v``.
This module only stores them: the rows of all blocks live in one (R × (n+1)) array
``[J | v]`` (:attr:`ConstraintStack.rows_array`); :meth:`~ConstraintStack.J` and
:meth:`~ConstraintStack.v` return cached writable views into it (row stride n+1, not
C-contiguous). The weights are the diagonal of W (joints) of Eq. (22) and E (task rows,
where rows conflict). The damped solve of Eq. (22)-(23) is :func:`viip.wbc.solve.damped_solve`.

Real-time use: all storage is allocated in the constructor or the first time an active
set is seen (:class:`ActiveSet`: its row indices and the scaling ``[E^½ W^-½ | E^½]``,
rebuilt only after a weight changed).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from ..errors import ParameterError

_isfinite = math.isfinite


class ActiveSet:
    """The rows of one active set (built once, reused): block ids in block order, their
    row indices into the stack, and the scaling ``[E^½ J W^-½ | E^½ v]`` of the solve.

    ``workspace`` is the solve's own preallocated state for this set (filled in by
    :func:`viip.wbc.solve.damped_solve` the first time the set is solved)."""

    __slots__ = ("names", "block_ids", "rows", "m", "weights_version", "scale", "inv_sqrt_e", "unit_scale",
                 "workspace")

    def __init__(self, stack: "ConstraintStack", block_ids: tuple[int, ...]) -> None:
        n = stack.n
        self.block_ids = np.asarray(block_ids, dtype=np.intp)
        self.names = tuple(stack.block_names[i] for i in block_ids)
        rows = [np.arange(stack.starts[i], stack.starts[i + 1]) for i in block_ids]
        self.rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.intp)
        self.m = int(self.rows.size)
        self.weights_version = -1  # forces a scale refresh on first use
        self.unit_scale = False
        self.scale = np.empty((self.m, n + 1))
        self.inv_sqrt_e = np.empty(self.m)
        self.workspace = None

    def refresh_scale(self, stack: "ConstraintStack") -> None:
        """Rebuild the scaling from the stack's current weights (after a weight changed)."""
        sqrt_e = np.sqrt(stack.task_weights[self.rows])
        self.scale[:, : stack.n] = sqrt_e[:, None] * stack.inv_sqrt_joint_weights[None, :]
        self.scale[:, stack.n] = sqrt_e
        self.inv_sqrt_e[:] = 1.0 / sqrt_e
        self.unit_scale = bool(np.all(self.scale == 1.0))  # all weights 1: scaling is a no-op
        self.weights_version = stack.weights_version


class ConstraintStack:
    """Preallocated stack of named constraint blocks J_i θ̇ = v_i, Eq. (24).

    Parameters
    ----------
    n : int
        Number of unknowns (joint rates θ̇), ≥ 1.
    blocks : mapping of str to int
        Block name → number of rows (≥ 1), in a fixed order; the stacked J of Eq. (21)
        lists the active blocks in this order.
    joint_weights : array (n,), optional
        Diagonal of W in Eq. (22), every entry finite and > 0; default all ones.

    Initially no block is active and every J_i, v_i is zero; call :meth:`set_active`.
    """

    def __init__(self, n: int, blocks: Mapping[str, int], joint_weights: np.ndarray | None = None) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ParameterError(f"n: got {n!r}; must be an integer >= 1 (number of joint rates)")
        self.n = n = int(n)
        if not isinstance(blocks, Mapping) or len(blocks) == 0:
            raise ParameterError(f"blocks: got {blocks!r}; must be a non-empty mapping of block name -> rows")
        sizes = []
        for name, rows in blocks.items():
            if not isinstance(name, str) or not name:
                raise ParameterError(f"blocks: got block name {name!r}; names must be non-empty str")
            if isinstance(rows, bool) or not isinstance(rows, (int, np.integer)) or rows < 1:
                raise ParameterError(f"blocks[{name!r}]: got {rows!r} rows; must be an integer >= 1")
            sizes.append(int(rows))
        self.block_names: tuple[str, ...] = tuple(blocks)
        self._index = {name: i for i, name in enumerate(self.block_names)}
        self.sizes = tuple(sizes)
        self.starts = tuple(int(s) for s in np.concatenate(([0], np.cumsum(sizes))))
        self.n_rows = self.starts[-1]
        # all rows of all blocks: [J | v], so one gather fetches both
        self._M = np.zeros((self.n_rows, n + 1))
        self._J_views = {}
        self._v_views = {}
        for name, i in self._index.items():
            r0, r1 = self.starts[i], self.starts[i + 1]
            self._J_views[name] = self._M[r0:r1, :n]
            self._v_views[name] = self._M[r0:r1, n]
        #: diagonal of E (per row), of W (per joint) and W^-½; ``weights_version`` counts changes
        self.task_weights = np.ones(self.n_rows)
        self.joint_weights = np.ones(n)
        self.inv_sqrt_joint_weights = np.ones(n)
        self.weights_version = 0
        self._scalar_task_w: dict[str, float] = {}  # block -> the float last set for all its rows
        if joint_weights is not None:
            self.set_joint_weights(joint_weights)
        self._cache: dict[tuple, ActiveSet] = {}  # names as passed -> entry
        self._sets: dict[tuple[int, ...], ActiveSet] = {}  # sorted block ids -> entry
        self.active_set: ActiveSet = self._lookup(())
        self._active_key: tuple = ()

    # ------------------------------------------------------------------ blocks
    def index(self, name) -> int:
        """Position of block ``name`` in block order (KeyError naming the valid blocks)."""
        try:
            return self._index[name]
        except (KeyError, TypeError):
            raise KeyError(self._unknown(name)) from None

    def _unknown(self, name) -> str:
        return f"unknown constraint block {name!r}; valid blocks: {', '.join(self.block_names)}"

    def J(self, name: str) -> np.ndarray:
        """Writable (rows × n) view of block ``name``'s Jacobian J_i (Eq. (24)).

        The same view object is returned every call; write into it in place
        (``stack.J('cog')[:] = Jg``). Rows are strided (n+1), not C-contiguous."""
        try:
            return self._J_views[name]
        except (KeyError, TypeError):
            raise KeyError(self._unknown(name)) from None

    def v(self, name: str) -> np.ndarray:
        """Writable (rows,) view of block ``name``'s referential velocity v_i (Eq. (24))."""
        try:
            return self._v_views[name]
        except (KeyError, TypeError):
            raise KeyError(self._unknown(name)) from None

    def rows(self, name: str) -> int:
        """Number of rows of block ``name``."""
        return self.sizes[self.index(name)]

    def first_row(self, name: str) -> int:
        """Index of block ``name``'s first row in :attr:`rows_array`."""
        return self.starts[self.index(name)]

    @property
    def rows_array(self) -> np.ndarray:
        """All rows of all blocks, ``[J | v]`` (n_rows × (n+1)); the views of :meth:`J`
        and :meth:`v` are slices of it (the compiled core writes blocks into it)."""
        return self._M

    # ----------------------------------------------------------------- weights
    @staticmethod
    def _check_weights(param: str, w: np.ndarray) -> None:
        bad = ~(np.isfinite(w) & (w > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ParameterError(f"{param}: got {float(w[i])!r} at index {i}; every weight must be finite and > 0")

    def set_task_weight(self, name: str, w: float | np.ndarray) -> None:
        """Row weight(s) of block ``name`` (diagonal of E; default 1.0).

        ``w`` is a scalar for all rows of the block or an array of the block's row count;
        finite and > 0. Weights only matter where active rows conflict or are unreachable
        (with a feasible full-row-rank stack the solution is Eq. (23))."""
        if type(w) is float and self._scalar_task_w.get(name) == w:
            return  # unchanged: nothing to rebuild
        i = self.index(name)
        r = self.sizes[i]
        arr = np.asarray(w, dtype=float)
        if arr.ndim == 0:
            arr = np.full(r, float(arr))
        elif arr.shape != (r,):
            raise ParameterError(f"task weight of {name!r}: got shape {arr.shape}; must be a scalar or shape ({r},)")
        self._check_weights(f"task weight of {name!r}", arr)
        self.task_weights[self.starts[i]: self.starts[i + 1]] = arr
        self.weights_version += 1
        if type(w) is float:
            self._scalar_task_w[name] = w
        else:
            self._scalar_task_w.pop(name, None)

    def task_weight(self, name: str) -> np.ndarray:
        """Copy of the row weights of block ``name``."""
        i = self.index(name)
        return self.task_weights[self.starts[i]: self.starts[i + 1]].copy()

    def set_joint_weights(self, w) -> None:
        """W = diag(w) of Eq. (22); ``w`` of shape (n,) (or a scalar), finite and > 0."""
        arr = np.asarray(w, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.n, float(arr))
        elif arr.shape != (self.n,):
            raise ParameterError(f"joint_weights: got shape {arr.shape}; must be a scalar or shape ({self.n},)")
        self._check_weights("joint_weights", arr)
        self.joint_weights[:] = arr
        self.inv_sqrt_joint_weights[:] = 1.0 / np.sqrt(arr)
        self.weights_version += 1

    # -------------------------------------------------------------- active set
    def _lookup(self, key: tuple) -> ActiveSet:
        entry = self._cache.get(key)
        if entry is None:
            canon = tuple(sorted({self.index(name) for name in key}))
            entry = self._sets.get(canon)  # the same set, spelled in another order
            if entry is None:
                if len(self._sets) >= 256:  # pathological churn: keep memory bounded
                    self._cache.clear()
                    self._sets.clear()
                entry = self._sets[canon] = ActiveSet(self, canon)
            self._cache[key] = entry
        return entry

    def set_active(self, names: Iterable[str]) -> ActiveSet:
        """Select the active blocks (the contact phase / motion scheme); returns its set.

        Order and duplicates in ``names`` do not matter: active rows are stacked in block
        order. Cheap when the set is unchanged (one tuple comparison) or was seen before
        (one dict lookup); buffers are allocated the first time a set is seen. Block
        *contents* are read at every solve, so they never go stale."""
        key = names if type(names) is tuple else tuple(names)
        if key == self._active_key:
            return self.active_set
        if isinstance(names, str):
            raise ParameterError(f"names: got the string {names!r}; pass an iterable of block names, "
                                 f"e.g. ({names!r},)")
        self.active_set = self._lookup(key)
        self._active_key = key
        return self.active_set

    def active(self) -> tuple[str, ...]:
        """Names of the active blocks, in block order."""
        return self.active_set.names

    def __repr__(self) -> str:
        blocks = ", ".join(f"{b}:{r}" for b, r in zip(self.block_names, self.sizes))
        return f"ConstraintStack(n={self.n}, blocks=[{blocks}], active={self.active()})"
