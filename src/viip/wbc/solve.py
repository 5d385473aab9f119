r"""The damped solve of the whole-body resolution, Eq. (22)-(23) (Sugihara & Nakamura, Section 3).

The active blocks of a :class:`viip.wbc.stack.ConstraintStack`, stacked in block order,
form Eq. (21), ``J θ̇ = v`` (J: m × n).  Eq. (22) asks for the joint rates of minimum weighted norm
that meet them,

    min ½ θ̇ᵀ W θ̇   subject to   J θ̇ = v,        W = diag(w),  w > 0,

whose solution is Eq. (23):

    θ̇ = W⁻¹ Jᵀ (J W⁻¹ Jᵀ)⁻¹ v.

Eq. (23) needs J of full row rank.  A straight knee, a redundant or conflicting
row, or more rows than unknowns breaks it, so :func:`damped_solve` solves the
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
exceeds ``1/(2√ε)`` (:meth:`Workspace.rate_bound` returns the bound for the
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
All storage is allocated the first time an active set is solved (:class:`Workspace`,
kept on the stack's :class:`~viip.wbc.stack.ActiveSet`): a tick is one row gather, one
scaling multiply, one Gram product (it yields ĴᵀĴ, Ĵᵀv̂ and v̂ᵀv̂ at once when m > n),
one SPD solve and one output scaling -- about 7.5 µs for n = 20, 26 rows on the Python
path (``bench/bench_resolver.py``). The SPD solve is LAPACK ``dposv`` (:mod:`.lapack`)
when available, else numpy's LU. With the compiled core (``core=True``) the same steps
run in ``viip.core`` on the same buffers; for m ≤ n it solves the same system with the
rows that have a single non-zero entry (a posture block's selection rows, Ĵ_i = d_i e_cᵀ on
columns of their own) eliminated in closed form (the Schur complement: with
ω_c = λ/(d_i² + λ) and y0_c = d_i v̂_i/(d_i² + λ), (A Ω Aᵀ + λI) u_A = v̂_A − A y0 and
y = Ω Aᵀ u_A + y0 for the other rows A), which leaves Talos' stand a 12-row system
instead of 32 rows (src/viip/core/solver.hpp; equal to this path in tests/test_core.py). Residuals are computed lazily from the
gathered copy when :meth:`Workspace.residual_array` is read, so they always describe the
last solve even if blocks were rewritten since.
"""

from __future__ import annotations

import math

import numpy as np

from .. import core as _core_mod
from ..errors import NonFiniteInputError, ParameterError
from .lapack import DPOSV, DposvCall, solve_lu
from .stack import ActiveSet, ConstraintStack

DEFAULT_DAMPING_FLOOR = 1e-10
DEFAULT_DAMPING_GAIN = 5e-7

_matmul = np.matmul
_multiply = np.multiply
_add = np.add
_isfinite = math.isfinite
_NAN = float("nan")


class Workspace:
    """The preallocated state of the damped solve of one active set, and its last result.

    ``m > n`` ("tall"): the (n+1)² Gram of [Ĵ | v̂] holds ĴᵀĴ (top-left), Ĵᵀv̂ (last row,
    by symmetry also the last column) and v̂ᵀv̂ (corner); the n×n system is solved in
    place with the solution written over the last row. ``m ≤ n``: the m² Gram ĴĴᵀ.

    After a solve: ``damping`` is the λ used, ``y`` holds W^½ θ̇;
    :meth:`residual_array`, :meth:`residuals` and :meth:`rate_bound` describe it.
    """

    __slots__ = ("entry", "n", "n_blocks", "inv_k", "tall", "Ah", "AhT", "Jh", "JhT", "vh", "G", "Gsolve",
                 "rhs", "diag", "ones", "u", "y", "lapack", "r", "block_sum", "sums", "native", "damping",
                 "theta_dot", "_stale", "_residuals", "_last_out", "_block_names")

    def __init__(self, stack: ConstraintStack, entry: ActiveSet, native: bool) -> None:
        n, m = stack.n, entry.m
        self.entry = entry
        self.n = n
        self.n_blocks = len(stack.block_names)
        self._block_names = stack.block_names
        self.inv_k = 1.0 / max(min(m, n), 1)  # s̄ = ‖Ĵ‖²_F / min(m, n)
        self.tall = m > n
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
            self.diag = self.G.reshape(-1)[: n * (n + 2): n + 2]
            self.ones = np.ones(n)
            self.u = None
            if DPOSV is not None:
                self.y = self.rhs  # dposv overwrites the right-hand side with y
                self.lapack = DposvCall(*DPOSV, self.G, n, n + 1, self.rhs)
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
            if DPOSV is not None and m > 0:
                self.lapack = DposvCall(*DPOSV, self.G, m, m, self.u)
        # per-block residual norms (lazy, off the hot path)
        self.r = np.zeros(m)
        self.block_sum = np.zeros((len(entry.block_ids), m))
        r0 = 0
        for j, i in enumerate(entry.block_ids):
            r1 = r0 + stack.sizes[i]
            self.block_sum[j, r0:r1] = 1.0
            r0 = r1
        self.sums = np.zeros(len(entry.block_ids))
        self._residuals = np.full(self.n_blocks, _NAN)
        self._stale = False
        self._last_out = None
        self.damping = _NAN
        self.theta_dot = None
        if native:  # the compiled solve: the same steps, y in a buffer of its own
            self.y = np.zeros(n)
            self.lapack = None  # (the Python path, for the undamped case, then uses LU)
            self.native = _core_mod.make_solver(stack.rows_array, entry.rows, entry.scale, self.Ah, self.y,
                                                stack.inv_sqrt_joint_weights, entry.inv_sqrt_e, entry.block_ids,
                                                [stack.sizes[i] for i in entry.block_ids], n, self.inv_k)

    # ----------------------------------------------------------------- results
    def solved(self, damping: float, theta_dot: np.ndarray) -> None:
        """Record a solve done elsewhere on this workspace's buffers (the compiled
        ``Core.run``): its λ and the array θ̇ went into."""
        self.damping = damping
        self.theta_dot = theta_dot
        self._stale = True

    def residual_array(self) -> np.ndarray:
        """(n_blocks,) ‖J_i θ̇ − v_i‖₂ of the last solve in block order; NaN if inactive.

        Always the same array object, refreshed in place on access (lazily, so the solve
        does not pay for it)."""
        if self._stale:
            self._stale = False
            ra = self._residuals
            if self.native is not None and self.entry.m:  # the same sums, compiled (NaN where inactive)
                self.native.residuals(ra)
                return ra
            ra.fill(_NAN)
            if self.entry.m == 0:
                return ra
            r = self.r
            _matmul(self.Jh, self.y, r)
            np.subtract(r, self.vh, r)  # E^½ (J θ̇ - v)
            _multiply(r, self.entry.inv_sqrt_e, r)
            _multiply(r, r, r)
            _matmul(self.block_sum, r, self.sums)
            np.sqrt(self.sums, self.sums)
            ra[self.entry.block_ids] = self.sums
        return self._residuals

    def residuals(self) -> dict[str, float]:
        """{block: ‖J_i θ̇ − v_i‖₂} of the last solve (unweighted); NaN for inactive blocks."""
        ra = self.residual_array()
        return {name: float(ra[i]) for i, name in enumerate(self._block_names)}

    def rate_bound(self) -> float:
        """Upper bound on ‖W^{1/2}θ̇‖₂ guaranteed for the last solve: ‖E^½v‖/(2√λ).

        ``inf`` if λ was 0; never larger than 1/(2√damping_gain)."""
        if self.entry.m == 0:
            return 0.0
        lam = self.damping
        if lam <= 0.0:
            return math.inf
        return float(np.linalg.norm(self.vh)) / (2.0 * math.sqrt(lam))

    # ------------------------------------------------------------------- solve
    def check_out(self, out) -> None:
        if not isinstance(out, np.ndarray) or out.shape != (self.n,) or out.dtype != np.float64:
            desc = (f"array of shape {out.shape} and dtype {out.dtype}" if isinstance(out, np.ndarray)
                    else type(out).__name__)
            raise ParameterError(f"out: got {desc}; must be a float64 array of shape ({self.n},)")
        if not out.flags.writeable:
            raise ParameterError("out: got a read-only array; must be writable")
        self._last_out = out


def workspace(stack: ConstraintStack, entry: ActiveSet, core: bool | None = None) -> Workspace:
    """The workspace of the active set ``entry`` of ``stack``, made the first time it is
    asked for (``core``: the compiled solve, as :func:`damped_solve` decides it)."""
    if entry.workspace is None:
        entry.workspace = Workspace(stack, entry, _core_mod.wanted(core))
    return entry.workspace


def check_damping(param: str, value) -> float:
    """A damping parameter as a float, finite and >= 0 (ParameterError otherwise)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{param}: got {value!r}; must be a finite float >= 0") from None
    if not (_isfinite(x) and x >= 0.0):
        raise ParameterError(f"{param}: got {value!r}; must be a finite float >= 0")
    return x


def damped_solve(stack: ConstraintStack, out: np.ndarray | None = None, *,
                 damping_floor: float = DEFAULT_DAMPING_FLOOR, damping_gain: float = DEFAULT_DAMPING_GAIN,
                 core: bool | None = None) -> Workspace:
    """θ̇ of the damped Eq. (22)-(23) for the stack's active blocks (see the module docstring).

    Parameters
    ----------
    stack : ConstraintStack
        Its active set (:meth:`~ConstraintStack.set_active`), rows and weights.
    out : array (n,) float64, optional
        θ̇ is written into it (into a new array otherwise); ``Workspace.theta_dot`` is it.
    damping_floor : float
        λ₀ ≥ 0, relative to the mean squared singular value of E^{1/2}JW^{-1/2} (default 1e-10).
    damping_gain : float
        ε ≥ 0 [1/(w·θ̇²), s²/rad² for unit weights]; ‖W^{1/2}θ̇‖ ≤ 1/(2√ε) (default 5e-7).
    core : bool or None
        Solve in the compiled core (True), on the Python path (False), or the core if
        available (None). Decided when an active set is solved for the first time.

    Returns
    -------
    Workspace
        The active set's workspace: ``theta_dot`` (θ̇, the ``out`` array), ``damping`` (λ),
        residuals, rate bound.

    Raises
    ------
    NonFiniteInputError (a FloatingPointError and ValueError)
        An active J_i or v_i contains NaN/inf.
    numpy.linalg.LinAlgError
        Only with damping_floor = damping_gain = 0 and a singular stack.
    """
    if not (damping_floor >= 0.0 and damping_gain >= 0.0 and _isfinite(damping_floor + damping_gain)):
        check_damping("damping_floor", damping_floor)
        check_damping("damping_gain", damping_gain)
    e = stack.active_set
    ws = e.workspace
    if ws is None:
        ws = workspace(stack, e, core)
    if e.weights_version != stack.weights_version:
        e.refresh_scale(stack)
    if out is None:
        out = np.empty(stack.n)
    elif out is not ws._last_out:
        ws.check_out(out)
    ws.theta_dot = out
    nat = ws.native
    if nat is not None:
        lam = nat.solve(damping_floor, damping_gain, e.unit_scale, out)
        if lam >= 0.0:
            ws.damping = lam
            ws._stale = True
            return ws
        if lam != lam:  # NaN: a non-finite active row
            _raise_nonfinite(stack, e)
        # undamped or refused by the Cholesky: the Python path below handles both
    y = ws.y
    if e.m == 0:  # nothing demanded: the minimum-norm rate is zero
        y.fill(0.0)
        lam = 0.0
    else:
        Ah, G, diag = ws.Ah, ws.G, ws.diag
        stack.rows_array.take(e.rows, 0, Ah)
        if not e.unit_scale:
            _multiply(Ah, e.scale, Ah)  # [Ĵ | v̂] = [E^½ J W^-½ | E^½ v]
        # (ndarray methods: ~0.3 µs less dispatch than np.matmul / np.dot)
        if ws.tall:  # m > n: (ĴᵀĴ + λI) y = Ĵᵀv̂
            ws.AhT.dot(Ah, G)
            vv = G.item(-1)
        else:  # m <= n: (ĴĴᵀ + λI) u = v̂,  y = Ĵᵀu
            ws.Jh.dot(ws.JhT, G)
            vv = ws.vh.dot(ws.vh)
        s = diag.dot(ws.ones)  # ‖Ĵ‖²_F (NaN/inf if any active entry is)
        if not _isfinite(s + vv):
            _raise_nonfinite(stack, e)
        lam = damping_floor * ws.inv_k * s + damping_gain * vv
        if vv == 0.0 or s == 0.0:  # v = 0 or J = 0: θ̇ = 0 for every λ
            y.fill(0.0)
        elif lam > 0.0:
            _add(diag, lam, diag)
            call = ws.lapack
            if call is not None:  # Cholesky, in place
                if not ws.tall:
                    ws.u[:] = ws.vh
                call.func(*call.args)
                if call.info.value:  # pragma: no cover - SPD by construction
                    _solve_fallback(ws, lam)
                elif not ws.tall:
                    ws.JhT.dot(ws.u, y)
            elif ws.tall:
                solve_lu(ws.Gsolve, ws.rhs, y)
            else:
                solve_lu(G, ws.vh, ws.u)
                _matmul(ws.JhT, ws.u, y)
        else:
            _solve_undamped(ws)
    ws.damping = float(lam)
    ws._stale = True
    _multiply(y, stack.inv_sqrt_joint_weights, out)  # θ̇ = W^-½ y
    return ws


def _solve_undamped(ws: Workspace) -> None:
    """λ = 0 (damping disabled): plain Eq. (23) / normal equations; fails if singular."""
    with np.errstate(all="ignore"):
        try:
            if ws.tall:
                ws.y[:] = np.linalg.solve(ws.Gsolve, ws.rhs)
            else:
                ws.u[:] = np.linalg.solve(ws.G, ws.vh)
                _matmul(ws.JhT, ws.u, ws.y)
        except np.linalg.LinAlgError:
            ok = False
        else:
            ok = bool(np.isfinite(ws.y).all())
    if not ok:
        raise np.linalg.LinAlgError(
            "singular constraint stack with damping disabled (damping_floor=0, damping_gain=0): "
            "J W^-1 J^T is not invertible; use damping_floor > 0")


def _solve_fallback(ws: Workspace, lam: float) -> None:  # pragma: no cover
    """dposv refused the matrix (cannot happen for λ > 0 and finite input): rebuild, LU."""
    if ws.tall:
        _matmul(ws.AhT, ws.Ah, ws.G)
    else:
        _matmul(ws.Jh, ws.JhT, ws.G)
    _add(ws.diag, lam, ws.diag)
    try:
        if ws.tall:
            ws.y[:] = np.linalg.solve(ws.Gsolve, ws.rhs.copy())
        else:
            ws.u[:] = np.linalg.solve(ws.G, ws.vh)
            _matmul(ws.JhT, ws.u, ws.y)
    except np.linalg.LinAlgError:
        raise np.linalg.LinAlgError(f"damped constraint system not positive definite (lambda={lam:g})") from None


def _raise_nonfinite(stack: ConstraintStack, e: ActiveSet) -> None:
    for name in e.names:
        for what, arr in (("J", stack.J(name)), ("v", stack.v(name))):
            bad = ~np.isfinite(arr)
            if bad.any():
                idx = tuple(int(i) for i in np.argwhere(bad)[0])
                where = f"row {idx[0]}" + (f", column {idx[1]}" if len(idx) == 2 else "")
                raise NonFiniteInputError(
                    f"{what}({name!r}): got {float(arr[idx])!r} at {where}; active constraint rows must be finite")
    raise NonFiniteInputError(
        "active constraint rows overflow: ‖E^½ J W^-½‖² or vᵀEv is inf; rescale the blocks or the weights")
