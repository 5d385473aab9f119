r"""Whole-body resolution of strict referential velocities (Sugihara & Nakamura, Section 3).

Every motion command and every physical constraint of the VIIP controller is a
*partial constraint* on the joint rates, Eq. (24):

    J_i  θ̇ = v_i            (J_i: r_i × n,  v_i: r_i)

The motion scheme switches them on and off with the contact phase ("the phase is
the active set"); the active blocks, stacked in block order, form Eq. (21),
``J θ̇ = v`` (J: m × n).  Eq. (22) asks for the joint rates of minimum weighted norm
that meet them,

    min ½ θ̇ᵀ W θ̇   subject to   J θ̇ = v,        W = diag(w),  w > 0,

whose solution is Eq. (23):

    θ̇ = W⁻¹ Jᵀ (J W⁻¹ Jᵀ)⁻¹ v.

Eq. (23) needs J of full row rank.  A straight knee, a redundant or conflicting
row, or more rows than unknowns breaks it, so :class:`ConstraintStack` solves the
Levenberg–Marquardt-damped problem of Sugihara (2011, "Solvability-unconcerned
inverse kinematics by the Levenberg–Marquardt method") instead:

    min  ‖E^{1/2} (J θ̇ − v)‖²  +  λ θ̇ᵀ W θ̇,         E = diag(task row weights) > 0,

    λ = λ₀ s̄ + ε vᵀ E v                                                 (damping)

with ``λ₀ = damping_floor`` (dimensionless) and ``ε = damping_gain``: the damping
grows with the demanded error, as in Sugihara (2011), where λ = ½eᵀW_E e + w̄.

Computation
-----------
Substitute ``y = W^{1/2} θ̇`` and write ``Ĵ = E^{1/2} J W^{-1/2}``, ``v̂ = E^{1/2} v``.
The problem becomes ``min ‖Ĵy − v̂‖² + λ‖y‖²`` with the two equivalent solutions

    m ≤ n:  y = Ĵᵀ (Ĵ Ĵᵀ + λ I_m)⁻¹ v̂      i.e.  θ̇ = W⁻¹Jᵀ (J W⁻¹ Jᵀ + λ E⁻¹)⁻¹ v
    m > n:  y = (ĴᵀĴ + λ I_n)⁻¹ Ĵᵀ v̂       i.e.  θ̇ = (Jᵀ E J + λ W)⁻¹ Jᵀ E v

(the push-through identity); the smaller of the two symmetric positive definite
systems is solved.  ``s̄ = ‖Ĵ‖²_F / min(m, n)`` is the mean squared singular value of
Ĵ, so the floor is *relative*: scaling J, W or E by a constant changes nothing
(if Ĵ = 0 or v = 0 the answer is θ̇ = 0).  λ is the same in both forms, so they agree.

Relation to Eq. (23)
--------------------
Let σ_i be the singular values of Ĵ.  In the SVD basis each component of y is
σ_i/(σ_i² + λ) · (Uᵀv̂)_i instead of (Uᵀv̂)_i/σ_i, hence

* λ → 0 with J of full row rank (m ≤ n): the solution tends to Eq. (23) — for any E,
  because E only matters when the rows cannot all be met — with relative error
  ``‖W^{1/2}(θ̇_λ − θ̇₂₃)‖ / ‖W^{1/2}θ̇₂₃‖ ≤ λ / (σ_min² + λ)``.
  With the default floor (λ₀ = 1e-10) and a well-conditioned stack this is
  ≲ 1e-10·κ²(Ĵ) + ε vᵀEv / σ_min².
* λ → 0 with J of full column rank (m > n): the E-weighted least-squares solution.
  With J rank deficient: the W-minimum-norm E-weighted least-squares solution
  ``W^{-1/2} Ĵ⁺ v̂``.
* ``damping_floor=0, damping_gain=0`` is exactly Eq. (23) (a singular stack then
  raises ``numpy.linalg.LinAlgError``).

Bound on θ̇
-----------
Since σ/(σ² + λ) ≤ 1/(2√λ) for every σ ≥ 0,

    ‖W^{1/2} θ̇‖₂  ≤  ‖E^{1/2} v‖₂ / (2√λ)  ≤  min( 1/(2√ε),  ‖E^{1/2} v‖₂ / (2√(λ₀ s̄)) ),

and ``‖θ̇‖₂ ≤ ‖W^{1/2}θ̇‖₂ / √min(w)``.  The first term is independent of J, E and of
the size of the demand: whatever the stack, the W-norm of the joint rates never
exceeds ``1/(2√ε)`` (:meth:`ConstraintStack.rate_bound` returns the bound for the
last solve).  In a direction with σ ≪ √ε‖v̂‖ the rate falls off as σ/(ε‖v̂‖)
instead of blowing up as 1/σ.

Units and defaults
------------------
θ̇ in rad/s (or m/s for prismatic/base coordinates), v_i in the block's own units.
Choose task weights so that E^{1/2}v is commensurable across blocks (e.g. e = 1 for
m/s and rad/s rows); joint weights w are relative costs (dimensionless).
λ has the units of ĴĴᵀ, so ε has units of 1/(w·θ̇²), i.e. s²/rad² for unit w.

* ``damping_floor = 1e-10``: keeps the system numerically positive definite when J is
  singular (a margin of ~100× over the roundoff of forming ĴĴᵀ in double precision)
  while deviating from Eq. (23) by ≈ 1e-10·κ² (≤ 1e-6 up to κ ≈ 100).
* ``damping_gain = 5e-7`` s²/rad²: Sugihara's λ = ½eᵀe applied to the per-tick
  displacement e = v·Δt at Δt = 1 ms (½Δt² = 5e-7).  Bound: ‖W^{1/2}θ̇‖ ≤ 707 rad/s
  (0.707 rad per tick).  Raising ε lowers the bound (ε = 1e-4 → 50 rad/s) at a cost
  of ≈ ε vᵀEv / σ_min² relative deviation from Eq. (23) in well-conditioned stacks.
  A feasible stack is met up to ‖E^½(Jθ̇ − v)‖ = λ‖(ĴĴᵀ+λI)⁻¹v̂‖ ≤ λ/(σ_min²+λ)·‖v̂‖;
  for tracking to roundoff use ``damping_gain=0`` (then only the floor remains).

Real-time use
-------------
All storage is allocated in the constructor or the first time an active set is
seen.  Rows of all blocks live in one (R × (n+1)) array ``[J | v]``; :meth:`J` and
:meth:`v` return cached writable views into it (row stride n+1, not C-contiguous).
Per active set (cached by tuple) the row indices, the scaling matrix
``[E^{1/2}J W^{-1/2} | E^{1/2}v]`` and all work buffers are kept, so a tick is: one
row gather, one scaling multiply, one Gram product (it yields ĴᵀĴ, Ĵᵀv̂ and v̂ᵀv̂
at once when m > n), one SPD solve, one output scaling — about 7.5 µs for n = 20,
26 rows (``bench/bench_resolver.py``).  The SPD solve is LAPACK ``dposv`` from the
OpenBLAS inside numpy, called through ctypes when it is found and passes a self-test
(:data:`LINEAR_SOLVER` tells), else numpy's LU gufunc (~1.5 µs slower).  Changing a
weight costs one rebuild of the scaling at the next solve.  Residuals are computed
lazily from the gathered copy when :meth:`residuals` or :attr:`residual_array` is
read, so they always describe the last solve even if blocks were rewritten since.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from collections.abc import Iterable, Mapping

import numpy as np

from . import core as _core_mod

try:  # the gufunc behind np.linalg.solve, without its ~3.5 µs of Python wrapper
    from numpy.linalg import _umath_linalg as _ul

    _solve1 = _ul.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy builds
    _solve1 = None

__all__ = ["ConstraintStack", "NonFiniteInputError", "LINEAR_SOLVER"]

DEFAULT_DAMPING_FLOOR = 1e-10
DEFAULT_DAMPING_GAIN = 5e-7

_matmul = np.matmul
_multiply = np.multiply
_add = np.add
_isfinite = math.isfinite
_NAN = float("nan")


class NonFiniteInputError(FloatingPointError, ValueError):
    """A NaN or inf in an active J_i or v_i (or an overflow of its scaled square norm)."""


def _load_dposv():
    """LAPACK ``dposv`` (Cholesky solve of an SPD system) from the OpenBLAS that numpy ships.

    ``np.linalg`` offers no Cholesky solve; LU (``np.linalg.solve``) of a 20×20 system
    costs ~3.5 µs through the gufunc versus ~2 µs for an in-place ``dposv`` through
    ctypes with prebuilt arguments.  Only the two symbol names whose integer width
    is known (scipy-openblas ILP64 / LP64 builds of the numpy wheels) are used, and
    the routine is checked on a small system before use; otherwise ``None`` and the
    gufunc is used.  ``VIIP_RESOLVER_NO_CTYPES_LAPACK=1`` disables it.
    """
    if os.environ.get("VIIP_RESOLVER_NO_CTYPES_LAPACK", "") not in ("", "0"):
        return None
    here = os.path.dirname(np.__file__)
    paths = []
    for pattern in (
        os.path.join(here, os.pardir, "numpy.libs", "*openblas*"),  # Linux, Windows wheels
        os.path.join(here, ".dylibs", "*openblas*"),  # macOS wheels
    ):
        paths.extend(sorted(glob.glob(pattern)))
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for symbol, c_int in (
            ("scipy_dposv_64_", ctypes.c_int64),  # ILP64 (the default numpy wheels)
            ("scipy_dposv_", ctypes.c_int32),  # LP64
        ):
            func = getattr(lib, symbol, None)
            if func is None:
                continue
            func.restype = None
            try:
                if _dposv_self_test(func, c_int):
                    return func, c_int
            except Exception:  # pragma: no cover - defensive: any surprise -> numpy path
                pass
    return None


class _DposvCall:
    """Prebuilt ctypes arguments of ``dposv('L', k, 1, A, lda, b, ldb, info)`` on fixed buffers.

    ``A`` is the C-ordered symmetric (k × k) block at the start of ``a_buf`` (row stride
    ``lda``), read as Fortran column-major (the transpose, i.e. the same matrix); ``b``
    is a contiguous length-k vector.  Both are overwritten: b by the solution.
    """

    __slots__ = ("func", "args", "info", "_keep")

    def __init__(self, func, c_int, a_buf: np.ndarray, k: int, lda: int, b: np.ndarray) -> None:
        assert a_buf.dtype == np.float64 and b.dtype == np.float64 and b.flags.c_contiguous
        self.func = func
        self.info = c_int(0)
        uplo, kk, nrhs, ld_a, ld_b = ctypes.c_char(b"L"), c_int(k), c_int(1), c_int(lda), c_int(k)
        self._keep = (a_buf, b, uplo, kk, nrhs, ld_a, ld_b)  # keep buffers and args alive
        self.args = (
            ctypes.byref(uplo), ctypes.byref(kk), ctypes.byref(nrhs),
            ctypes.c_void_p(a_buf.ctypes.data), ctypes.byref(ld_a),
            ctypes.c_void_p(b.ctypes.data), ctypes.byref(ld_b),
            ctypes.byref(self.info), ctypes.c_size_t(1),  # trailing: Fortran length of 'L'
        )


def _dposv_self_test(func, c_int) -> bool:
    rng = np.random.default_rng(12345)
    B = rng.standard_normal((5, 3))
    G = B @ B.T + 0.5 * np.eye(5)  # SPD 5×5; solve the leading 4×4 with lda = 5
    rhs = rng.standard_normal(4)
    a = G.copy()
    b = rhs.copy()
    call = _DposvCall(func, c_int, a, 4, 5, b)
    func(*call.args)
    expected = np.linalg.solve(G[:4, :4], rhs)
    return call.info.value == 0 and bool(np.allclose(b, expected, rtol=1e-12, atol=1e-12))


_DPOSV = _load_dposv()
LINEAR_SOLVER = (
    "LAPACK dposv (numpy's OpenBLAS, ctypes)" if _DPOSV is not None
    else "numpy _umath_linalg.solve1 (LU)" if _solve1 is not None
    else "np.linalg.solve (LU)"
)
"""Which SPD solver the hot path uses (informational)."""


def _solve_lu(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out ← a⁻¹ b through numpy's LU (a may be a non-contiguous view)."""
    if _solve1 is not None:
        _solve1(a, b, out)
    else:  # pragma: no cover
        out[...] = np.linalg.solve(a, b)


class _ActiveSet:
    """Row indices and preallocated buffers of one active set (built once, reused).

    ``m > n`` ("tall"): the (n+1)² Gram of [Ĵ | v̂] holds ĴᵀĴ (top-left), Ĵᵀv̂ (last
    row, by symmetry also the last column) and v̂ᵀv̂ (corner); the n×n system is solved
    in place with the solution written over the last row.  ``m ≤ n``: the m² Gram ĴĴᵀ.
    """

    __slots__ = (
        "names", "block_ids", "rows", "m", "inv_k", "ones", "tall", "weights_version",
        "scale", "inv_sqrt_e", "Ah", "AhT", "Jh", "JhT", "vh",
        "G", "Gsolve", "rhs", "diag", "u", "y", "lapack", "r", "block_sum", "sums", "unit_scale", "native",
    )

    def __init__(self, stack: "ConstraintStack", block_ids: tuple[int, ...]) -> None:
        n = stack.n
        self.block_ids = np.asarray(block_ids, dtype=np.intp)
        self.names = tuple(stack.block_names[i] for i in block_ids)
        rows = [np.arange(stack._starts[i], stack._starts[i + 1]) for i in block_ids]
        self.rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.intp)
        m = self.m = int(self.rows.size)
        self.inv_k = 1.0 / max(min(m, n), 1)  # s̄ = ‖Ĵ‖²_F / min(m, n)
        self.tall = m > n
        self.weights_version = -1  # forces a scale refresh on first solve
        self.unit_scale = False
        self.scale = np.empty((m, n + 1))
        self.inv_sqrt_e = np.empty(m)
        self.Ah = np.zeros((m, n + 1))  # gathered, then scaled: [Ĵ | v̂]
        self.AhT = self.Ah.T
        self.Jh = self.Ah[:, :n]
        self.JhT = self.Jh.T
        self.vh = self.Ah[:, n]
        self.lapack = None
        self.native = None
        if self.tall:
            self.G = np.zeros((n + 1, n + 1))
            self.Gsolve = self.G[:n, :n]
            self.rhs = self.G[n, :n]
            self.diag = self.G.reshape(-1)[: n * (n + 2) : n + 2]
            self.ones = np.ones(n)
            self.u = None
            if _DPOSV is not None:
                self.y = self.rhs  # dposv overwrites the right-hand side with y
                self.lapack = _DposvCall(*_DPOSV, self.G, n, n + 1, self.rhs)
            else:
                self.y = np.zeros(n)
        else:
            self.G = np.zeros((m, m))
            self.Gsolve = self.G
            self.rhs = self.vh
            self.diag = self.G.reshape(-1)[:: m + 1]
            self.ones = np.ones(m)
            self.u = np.zeros(m)
            self.y = np.zeros(n)
            if _DPOSV is not None and m > 0:
                self.lapack = _DposvCall(*_DPOSV, self.G, m, m, self.u)
        # per-block residual norms (lazy, off the hot path)
        self.r = np.zeros(m)
        self.block_sum = np.zeros((len(block_ids), m))
        r0 = 0
        for j, i in enumerate(block_ids):
            r1 = r0 + stack._sizes[i]
            self.block_sum[j, r0:r1] = 1.0
            r0 = r1
        self.sums = np.zeros(len(block_ids))
        if stack._use_core:  # the compiled solve: the same steps, y in a buffer of its own
            self.y = np.zeros(n)
            self.lapack = None  # (the Python path, for the undamped case, then uses LU)
            self.native = _core_mod.make_solver(stack._M, self.rows, self.scale, self.Ah, self.y,
                                                stack._inv_sqrt_w, self.inv_sqrt_e, self.block_ids,
                                                [stack._sizes[i] for i in block_ids], n, self.inv_k)

    def refresh_scale(self, stack: "ConstraintStack") -> None:
        sqrt_e = np.sqrt(stack._task_w[self.rows])
        self.scale[:, : stack.n] = sqrt_e[:, None] * stack._inv_sqrt_w[None, :]
        self.scale[:, stack.n] = sqrt_e
        self.inv_sqrt_e[:] = 1.0 / sqrt_e
        self.unit_scale = bool(np.all(self.scale == 1.0))  # all weights 1: scaling is a no-op
        self.weights_version = stack._weights_version


class ConstraintStack:
    """Preallocated stack of named constraint blocks J_i θ̇ = v_i, Eq. (24), and their
    singularity-robust weighted minimum-norm resolution, Eq. (22)-(23).

    See the module docstring for the mathematics, the damping and the bound on θ̇.

    Parameters
    ----------
    n : int
        Number of unknowns (joint rates θ̇), ≥ 1.
    blocks : mapping of str to int
        Block name → number of rows (≥ 1), in a fixed order; the stacked J of Eq. (21)
        lists the active blocks in this order.
    joint_weights : array (n,), optional
        Diagonal of W in Eq. (22), every entry finite and > 0; default all ones.
    damping_floor : float, keyword
        λ₀ ≥ 0, relative to the mean squared singular value of E^{1/2}JW^{-1/2}
        (default 1e-10).
    damping_gain : float, keyword
        ε ≥ 0 [1/(w·θ̇²), s²/rad² for unit weights]; ‖W^{1/2}θ̇‖ ≤ 1/(2√ε)
        (default 5e-7).

    Notes
    -----
    Initially no block is active and every J_i, v_i is zero; call :meth:`set_active`.
    """

    def __init__(
        self,
        n: int,
        blocks: Mapping[str, int],
        joint_weights: np.ndarray | None = None,
        *,
        damping_floor: float = DEFAULT_DAMPING_FLOOR,
        damping_gain: float = DEFAULT_DAMPING_GAIN,
        core: bool | None = None,
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n: got {n!r}; must be an integer >= 1 (number of joint rates)")
        self.n = n = int(n)
        if not isinstance(blocks, Mapping) or len(blocks) == 0:
            raise ValueError(
                f"blocks: got {blocks!r}; must be a non-empty mapping of block name -> rows"
            )
        sizes = []
        for name, rows in blocks.items():
            if not isinstance(name, str) or not name:
                raise ValueError(f"blocks: got block name {name!r}; names must be non-empty str")
            if isinstance(rows, bool) or not isinstance(rows, (int, np.integer)) or rows < 1:
                raise ValueError(
                    f"blocks[{name!r}]: got {rows!r} rows; must be an integer >= 1"
                )
            sizes.append(int(rows))
        self.block_names: tuple[str, ...] = tuple(blocks)
        self._index = {name: i for i, name in enumerate(self.block_names)}
        self._sizes = tuple(sizes)
        self._starts = tuple(int(s) for s in np.concatenate(([0], np.cumsum(sizes))))
        self.n_rows = self._starts[-1]

        self._floor = self._check_damping("damping_floor", damping_floor)
        self._gain = self._check_damping("damping_gain", damping_gain)

        # all rows of all blocks: [J | v], so one gather fetches both
        self._M = np.zeros((self.n_rows, n + 1))
        self._J_views = {}
        self._v_views = {}
        for name, i in self._index.items():
            r0, r1 = self._starts[i], self._starts[i + 1]
            self._J_views[name] = self._M[r0:r1, :n]
            self._v_views[name] = self._M[r0:r1, n]

        self._task_w = np.ones(self.n_rows)
        self._scalar_task_w: dict[str, float] = {}  # block -> the float last set for all its rows
        self._inv_sqrt_w = np.ones(n)
        self._w = np.ones(n)
        self._weights_version = 0
        if joint_weights is not None:
            self.set_joint_weights(joint_weights)

        self._last_out = None  # last `out` array validated by solve
        #: whether solves go through the compiled core (viip.core); False: the Python path
        self._use_core = _core_mod.wanted(core)

        self._cache: dict[tuple, _ActiveSet] = {}  # names as passed -> entry
        self._sets: dict[tuple[int, ...], _ActiveSet] = {}  # sorted block ids -> entry
        self._entry = self._lookup(())
        self._active_key: tuple = ()
        self._last_entry: _ActiveSet | None = None
        self._residuals_stale = False
        self._residual_array = np.full(len(self.block_names), _NAN)
        self.last_damping: float = _NAN

    # ------------------------------------------------------------------ blocks
    def _block(self, name) -> int:
        try:
            return self._index[name]
        except (KeyError, TypeError):
            raise KeyError(self._unknown(name)) from None

    def _unknown(self, name) -> str:
        return f"unknown constraint block {name!r}; valid blocks: {', '.join(self.block_names)}"

    def J(self, name: str) -> np.ndarray:
        """Writable (rows × n) view of block ``name``'s Jacobian J_i (Eq. (24)).

        The same view object is returned every call; write into it in place
        (``stack.J('cog')[:] = Jg``).  Rows are strided (n+1), not C-contiguous.
        """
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
        return self._sizes[self._block(name)]

    def first_row(self, name: str) -> int:
        """Index of block ``name``'s first row in :attr:`rows_array`."""
        return self._starts[self._block(name)]

    @property
    def rows_array(self) -> np.ndarray:
        """All rows of all blocks, ``[J | v]`` (n_rows × (n+1)); the views of :meth:`J`
        and :meth:`v` are slices of it (the compiled core writes blocks into it)."""
        return self._M

    @property
    def uses_core(self) -> bool:
        """Whether :meth:`solve` runs in the compiled core (``viip.core``)."""
        return self._use_core

    # ----------------------------------------------------------------- weights
    @staticmethod
    def _check_damping(param: str, value) -> float:
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{param}: got {value!r}; must be a finite float >= 0") from None
        if not (_isfinite(x) and x >= 0.0):
            raise ValueError(f"{param}: got {value!r}; must be a finite float >= 0")
        return x

    @staticmethod
    def _check_weights(param: str, w: np.ndarray) -> None:
        bad = ~(np.isfinite(w) & (w > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{param}: got {float(w[i])!r} at index {i}; every weight must be finite and > 0"
            )

    @property
    def damping_floor(self) -> float:
        """λ₀: damping floor relative to the mean squared singular value of Ĵ (≥ 0)."""
        return self._floor

    @damping_floor.setter
    def damping_floor(self, value: float) -> None:
        self._floor = self._check_damping("damping_floor", value)

    @property
    def damping_gain(self) -> float:
        """ε: damping per unit vᵀEv (≥ 0); ‖W^{1/2}θ̇‖ ≤ 1/(2√ε)."""
        return self._gain

    @damping_gain.setter
    def damping_gain(self, value: float) -> None:
        self._gain = self._check_damping("damping_gain", value)

    def set_task_weight(self, name: str, w: float | np.ndarray) -> None:
        """Row weight(s) of block ``name`` (diagonal of E; default 1.0).

        ``w`` is a scalar for all rows of the block or an array of the block's row count;
        finite and > 0.  Weights only matter where active rows conflict or are
        unreachable (with a feasible full-row-rank stack the solution is Eq. (23)).
        """
        if type(w) is float and self._scalar_task_w.get(name) == w:
            return  # unchanged (a scheme may set it every tick): nothing to rebuild
        i = self._block(name)
        r = self._sizes[i]
        arr = np.asarray(w, dtype=float)
        if arr.ndim == 0:
            arr = np.full(r, float(arr))
        elif arr.shape != (r,):
            raise ValueError(
                f"task weight of {name!r}: got shape {arr.shape}; must be a scalar or shape ({r},)"
            )
        self._check_weights(f"task weight of {name!r}", arr)
        self._task_w[self._starts[i] : self._starts[i + 1]] = arr
        self._weights_version += 1
        if type(w) is float:
            self._scalar_task_w[name] = w
        else:
            self._scalar_task_w.pop(name, None)

    def task_weight(self, name: str) -> np.ndarray:
        """Copy of the row weights of block ``name``."""
        i = self._block(name)
        return self._task_w[self._starts[i] : self._starts[i + 1]].copy()

    def set_joint_weights(self, w) -> None:
        """W = diag(w) of Eq. (22); ``w`` of shape (n,) (or a scalar), finite and > 0."""
        arr = np.asarray(w, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.n, float(arr))
        elif arr.shape != (self.n,):
            raise ValueError(
                f"joint_weights: got shape {arr.shape}; must be a scalar or shape ({self.n},)"
            )
        self._check_weights("joint_weights", arr)
        self._w[:] = arr
        self._inv_sqrt_w[:] = 1.0 / np.sqrt(arr)
        self._weights_version += 1

    @property
    def joint_weights(self) -> np.ndarray:
        """Copy of the diagonal of W."""
        return self._w.copy()

    # -------------------------------------------------------------- active set
    def _lookup(self, key: tuple) -> _ActiveSet:
        entry = self._cache.get(key)
        if entry is None:
            canon = tuple(sorted({self._block(name) for name in key}))
            entry = self._sets.get(canon)  # the same set, spelled in another order
            if entry is None:
                if len(self._sets) >= 256:  # pathological churn: keep memory bounded
                    self._cache.clear()
                    self._sets.clear()
                entry = self._sets[canon] = _ActiveSet(self, canon)
            self._cache[key] = entry
        return entry

    def set_active(self, names: Iterable[str]) -> None:
        """Select the active blocks (the contact phase / motion scheme).

        Order and duplicates in ``names`` do not matter: active rows are stacked in
        block order.  Cheap when the set is unchanged (one tuple comparison) or was seen
        before (one dict lookup); buffers are allocated the first time a set is seen.
        Block *contents* are read at every :meth:`solve`, so they never go stale.
        """
        key = names if type(names) is tuple else tuple(names)
        if key == self._active_key:
            return
        if isinstance(names, str):
            raise ValueError(
                f"names: got the string {names!r}; pass an iterable of block names, "
                f"e.g. ({names!r},)"
            )
        self._entry = self._lookup(key)
        self._active_key = key

    def active(self) -> tuple[str, ...]:
        """Names of the active blocks, in block order."""
        return self._entry.names

    # ------------------------------------------------------------------- solve
    def solve(self, out: np.ndarray | None = None) -> np.ndarray:
        """θ̇ of the damped Eq. (22)-(23) for the active blocks (see module docstring).

        Parameters
        ----------
        out : array (n,) float64, optional
            Written in place and returned; without it a new array is returned.

        Raises
        ------
        NonFiniteInputError (a FloatingPointError and ValueError)
            An active J_i or v_i contains NaN/inf.
        numpy.linalg.LinAlgError
            Only with damping_floor = damping_gain = 0 and a singular stack.
        """
        e = self._entry
        if e.weights_version != self._weights_version:
            e.refresh_scale(self)
        nat = e.native
        if nat is not None:
            if out is None:
                out = np.empty(self.n)
            elif out is not self._last_out:
                self._check_out(out)
            lam = nat.solve(self._floor, self._gain, e.unit_scale, out)
            if lam >= 0.0:
                self.last_damping = lam
                self._last_entry = e
                self._residuals_stale = True
                return out
            if lam != lam:  # NaN: a non-finite active row
                self._raise_nonfinite(e)
            # undamped or refused by the Cholesky: the Python path below handles both
        y = e.y
        if e.m == 0:  # nothing demanded: the minimum-norm rate is zero
            y.fill(0.0)
            lam = 0.0
        else:
            Ah = e.Ah
            G = e.G
            diag = e.diag
            self._M.take(e.rows, 0, Ah)
            if not e.unit_scale:
                _multiply(Ah, e.scale, Ah)  # [Ĵ | v̂] = [E^½ J W^-½ | E^½ v]
            # (ndarray methods: ~0.3 µs less dispatch than np.matmul / np.dot)
            if e.tall:  # m > n: (ĴᵀĴ + λI) y = Ĵᵀv̂
                e.AhT.dot(Ah, G)
                vv = G.item(-1)
            else:  # m <= n: (ĴĴᵀ + λI) u = v̂,  y = Ĵᵀu
                e.Jh.dot(e.JhT, G)
                vv = e.vh.dot(e.vh)
            s = diag.dot(e.ones)  # ‖Ĵ‖²_F (NaN/inf if any active entry is)
            if not _isfinite(s + vv):
                self._raise_nonfinite(e)
            lam = self._floor * e.inv_k * s + self._gain * vv
            if vv == 0.0 or s == 0.0:  # v = 0 or J = 0: θ̇ = 0 for every λ
                y.fill(0.0)
            elif lam > 0.0:
                _add(diag, lam, diag)
                call = e.lapack
                if call is not None:  # Cholesky, in place
                    if not e.tall:
                        e.u[:] = e.vh
                    call.func(*call.args)
                    if call.info.value:  # pragma: no cover - SPD by construction
                        self._solve_fallback(e, lam)
                    elif not e.tall:
                        e.JhT.dot(e.u, y)
                elif e.tall:
                    _solve_lu(e.Gsolve, e.rhs, y)
                else:
                    _solve_lu(G, e.vh, e.u)
                    _matmul(e.JhT, e.u, y)
            else:
                self._solve_undamped(e)
        self.last_damping = float(lam)
        self._last_entry = e
        self._residuals_stale = True
        if out is None:
            return _multiply(y, self._inv_sqrt_w)  # θ̇ = W^-½ y
        if out is not self._last_out:
            self._check_out(out)
        _multiply(y, self._inv_sqrt_w, out)
        return out

    def _check_out(self, out) -> None:
        if not isinstance(out, np.ndarray) or out.shape != (self.n,) or out.dtype != np.float64:
            desc = (
                f"array of shape {out.shape} and dtype {out.dtype}"
                if isinstance(out, np.ndarray)
                else type(out).__name__
            )
            raise ValueError(f"out: got {desc}; must be a float64 array of shape ({self.n},)")
        if not out.flags.writeable:
            raise ValueError("out: got a read-only array; must be writable")
        self._last_out = out

    def _solve_undamped(self, e: _ActiveSet) -> None:
        """λ = 0 (damping disabled): plain Eq. (23) / normal equations; fails if singular."""
        with np.errstate(all="ignore"):
            try:
                if e.tall:
                    e.y[:] = np.linalg.solve(e.Gsolve, e.rhs)
                else:
                    e.u[:] = np.linalg.solve(e.G, e.vh)
                    _matmul(e.JhT, e.u, e.y)
            except np.linalg.LinAlgError:
                ok = False
            else:
                ok = bool(np.isfinite(e.y).all())
        if not ok:
            raise np.linalg.LinAlgError(
                "singular constraint stack with damping disabled (damping_floor=0, "
                "damping_gain=0): J W^-1 J^T is not invertible; use damping_floor > 0"
            )

    def _solve_fallback(self, e: _ActiveSet, lam: float) -> None:  # pragma: no cover
        """dposv refused the matrix (cannot happen for λ > 0 and finite input): rebuild, LU."""
        if e.tall:
            _matmul(e.AhT, e.Ah, e.G)
        else:
            _matmul(e.Jh, e.JhT, e.G)
        _add(e.diag, lam, e.diag)
        try:
            if e.tall:
                e.y[:] = np.linalg.solve(e.Gsolve, e.rhs.copy())
            else:
                e.u[:] = np.linalg.solve(e.G, e.vh)
                _matmul(e.JhT, e.u, e.y)
        except np.linalg.LinAlgError:
            raise np.linalg.LinAlgError(
                f"damped constraint system not positive definite (lambda={lam:g})"
            ) from None

    def _raise_nonfinite(self, e: _ActiveSet) -> None:
        for name in e.names:
            for what, arr in (("J", self._J_views[name]), ("v", self._v_views[name])):
                bad = ~np.isfinite(arr)
                if bad.any():
                    idx = tuple(int(i) for i in np.argwhere(bad)[0])
                    where = f"row {idx[0]}" + (f", column {idx[1]}" if len(idx) == 2 else "")
                    raise NonFiniteInputError(
                        f"{what}({name!r}): got {float(arr[idx])!r} at {where}; active "
                        "constraint rows must be finite"
                    )
        raise NonFiniteInputError(
            "active constraint rows overflow: ‖E^½ J W^-½‖² or vᵀEv is inf; rescale the "
            "blocks or the weights"
        )

    # --------------------------------------------------------------- residuals
    def _refresh_residuals(self) -> None:
        self._residuals_stale = False
        ra = self._residual_array
        ra.fill(_NAN)
        e = self._last_entry
        if e is None or e.m == 0:
            return
        if e.native is not None:  # the same sums, compiled
            e.native.residuals(ra)
            return
        r = e.r
        _matmul(e.Jh, e.y, r)
        np.subtract(r, e.vh, r)  # E^½ (J θ̇ - v)
        _multiply(r, e.inv_sqrt_e, r)
        _multiply(r, r, r)
        _matmul(e.block_sum, r, e.sums)
        np.sqrt(e.sums, e.sums)
        ra[e.block_ids] = e.sums

    @property
    def residual_array(self) -> np.ndarray:
        """(n_blocks,) ‖J_i θ̇ − v_i‖₂ of the last solve in block order; NaN if inactive.

        Always the same array object, refreshed in place on access (lazily, so solve
        does not pay for it).  Read the attribute after each solve rather than keeping
        the reference across solves.
        """
        if self._residuals_stale:
            self._refresh_residuals()
        return self._residual_array

    def residuals(self) -> dict[str, float]:
        """{block: ‖J_i θ̇ − v_i‖₂} of the last solve (unweighted); NaN for inactive blocks."""
        ra = self.residual_array
        return {name: float(ra[i]) for i, name in enumerate(self.block_names)}

    def rate_bound(self) -> float:
        """Upper bound on ‖W^{1/2}θ̇‖₂ guaranteed for the last solve: ‖E^½v‖/(2√λ).

        ``inf`` if λ was 0; never larger than 1/(2√damping_gain).
        """
        e = self._last_entry
        if e is None or e.m == 0:
            return 0.0
        lam = self.last_damping
        if lam <= 0.0:
            return math.inf
        return float(np.linalg.norm(e.vh)) / (2.0 * math.sqrt(lam))

    def __repr__(self) -> str:
        blocks = ", ".join(f"{b}:{r}" for b, r in zip(self.block_names, self._sizes))
        return (
            f"ConstraintStack(n={self.n}, blocks=[{blocks}], active={self.active()}, "
            f"damping_floor={self.damping_floor:g}, damping_gain={self.damping_gain:g})"
        )
