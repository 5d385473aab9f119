"""The damped weighted minimum-norm resolution of Eq. (22)-(24) (viip.wbc.solve) on the
constraint stack (viip.wbc.stack), on each back end: the compiled core, LAPACK dposv and
numpy's LU."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viip import core as core_mod
from viip.errors import NonFiniteInputError
from viip.wbc import solve as resolver
from viip.wbc.stack import ConstraintStack


class Stack(ConstraintStack):
    """A stack with the damped solve of the test's back end attached (damping parameters,
    the last solve's results), so each test reads as one object."""

    backend_core = False

    def __init__(self, n, blocks, joint_weights=None, *, damping_floor=resolver.DEFAULT_DAMPING_FLOOR,
                 damping_gain=resolver.DEFAULT_DAMPING_GAIN):
        super().__init__(n, blocks, joint_weights)
        self.damping_floor = damping_floor
        self.damping_gain = damping_gain
        self._ws = None

    @property
    def damping_floor(self):
        return self._floor

    @damping_floor.setter
    def damping_floor(self, value):
        self._floor = resolver.check_damping("damping_floor", value)

    @property
    def damping_gain(self):
        return self._gain

    @damping_gain.setter
    def damping_gain(self, value):
        self._gain = resolver.check_damping("damping_gain", value)

    def solve(self, out=None):
        self._ws = resolver.damped_solve(self, out, damping_floor=self._floor, damping_gain=self._gain,
                                         core=Stack.backend_core)
        return self._ws.theta_dot

    @property
    def last_damping(self):
        return self._ws.damping

    @property
    def residual_array(self):
        if self._ws is None:
            return np.full(len(self.block_names), np.nan)
        return self._ws.residual_array()

    def residuals(self):
        return self._ws.residuals()

    def rate_bound(self):
        return self._ws.rate_bound()


@pytest.fixture(params=["core", "lapack", "lu"], autouse=True)
def linear_solver(request, monkeypatch):
    """Run every test on each back end: the compiled solve, and on the Python path with
    ctypes dposv and with numpy's LU gufunc."""
    if request.param == "core" and not core_mod.AVAILABLE:
        pytest.skip(f"the compiled core is not available ({core_mod.status()})")
    if request.param == "lapack" and resolver.DPOSV is None:
        pytest.skip("numpy's bundled LAPACK not found; only the LU path is in use")
    monkeypatch.setattr(Stack, "backend_core", request.param == "core")
    if request.param == "lu":
        monkeypatch.setattr(resolver, "DPOSV", None)
    return request.param


def eq23(J, w, v):
    """Eq. (23) computed directly: W^-1 J^T (J W^-1 J^T)^-1 v."""
    Wi = np.diag(1.0 / w)
    return Wi @ J.T @ np.linalg.inv(J @ Wi @ J.T) @ v


def make_stack(J_blocks, v_blocks, w=None, **kw):
    """A stack whose blocks b0, b1, ... hold the given rows, all active."""
    n = J_blocks[0].shape[1]
    names = {f"b{i}": Jb.shape[0] for i, Jb in enumerate(J_blocks)}
    st = Stack(n, names, joint_weights=w, **kw)
    for name, Jb, vb in zip(names, J_blocks, v_blocks):
        st.J(name)[:] = Jb
        st.v(name)[:] = vb
    st.set_active(names)
    return st


def split(J, v, sizes):
    cuts = np.cumsum(sizes)[:-1]
    return np.split(J, cuts), np.split(v, cuts)


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def well_conditioned(rng, m, n, kappa=5.0):
    """Random m x n matrix of full rank min(m, n), singular values spread over [1, kappa]."""
    U = np.linalg.qr(rng.standard_normal((m, m)))[0]
    V = np.linalg.qr(rng.standard_normal((n, n)))[0]
    k = min(m, n)
    return U[:, :k] @ np.diag(np.linspace(1.0, kappa, k)) @ V[:, :k].T


# --------------------------------------------------------------- Eq. (23) itself
@pytest.mark.parametrize("m,n", [(3, 20), (10, 20), (17, 20), (20, 20), (6, 7), (29, 32)])
@pytest.mark.parametrize("seed", range(3))
def test_equals_eq23_with_damping_at_floor(m, n, seed):
    rng = np.random.default_rng(seed)
    J = well_conditioned(rng, m, n)
    v = rng.standard_normal(m)
    w = rng.uniform(0.5, 2.0, n)
    Jb, vb = split(J, v, [m // 2, m - m // 2])
    ref = eq23(J, w, v)
    # damping at its floor (no error-dependent term)
    st = make_stack(Jb, vb, w, damping_gain=0.0)
    assert rel(st.solve(), ref) <= 1e-6
    # exactly Eq. (23) in the limit
    st0 = make_stack(Jb, vb, w, damping_floor=0.0, damping_gain=0.0)
    assert rel(st0.solve(), ref) <= 1e-10
    assert st0.last_damping == 0.0


@pytest.mark.parametrize("speed", [0.01, 0.1, 1.0])
def test_default_damping_deviates_from_eq23_as_documented(speed):
    """‖W^½(θ̇_λ − θ̇₂₃)‖ ≤ λ/(σ_min² + λ) ‖W^½θ̇₂₃‖ with λ = λ₀ s̄ + ε vᵀEv."""
    rng = np.random.default_rng(7)
    n, m = 20, 12
    J = 0.1 * well_conditioned(rng, m, n)  # a humanoid-sized Jacobian (0.1 m lever arms)
    v = speed * rng.standard_normal(m)
    w = rng.uniform(0.5, 2.0, n)
    st = make_stack([J], [v], w)
    x = st.solve()
    Jh = J / np.sqrt(w)
    s_bar = np.sum(Jh**2) / min(m, n)
    lam = resolver.DEFAULT_DAMPING_FLOOR * s_bar + resolver.DEFAULT_DAMPING_GAIN * v @ v
    assert st.last_damping == pytest.approx(lam, rel=1e-12)
    ref = eq23(J, w, v)
    sigma_min = np.linalg.svd(Jh, compute_uv=False).min()
    sw = np.sqrt(w)
    assert rel(sw * x, sw * ref) <= lam / (sigma_min**2 + lam) * 1.001
    assert rel(x, ref) <= {0.01: 1e-7, 0.1: 1e-5, 1.0: 1e-3}[speed]  # grows as ‖θ̇‖²


def test_task_weights_do_not_change_a_feasible_solution():
    rng = np.random.default_rng(3)
    J = well_conditioned(rng, 9, 20)
    v = rng.standard_normal(9)
    w = rng.uniform(0.5, 2.0, 20)
    st = make_stack(*split(J, v, [4, 5]), w, damping_gain=0.0)
    st.set_task_weight("b0", 100.0)
    st.set_task_weight("b1", np.linspace(0.1, 3.0, 5))
    assert rel(st.solve(), eq23(J, w, v)) <= 1e-6


@pytest.mark.parametrize("m,n", [(4, 12), (25, 20), (38, 32)])
def test_damped_solution_is_the_documented_formula(m, n):
    """m <= n: W^-1 J^T (J W^-1 J^T + λE^-1)^-1 v;  m > n: (J^T E J + λW)^-1 J^T E v."""
    rng = np.random.default_rng(m)
    J = rng.standard_normal((m, n))
    v = 10.0 * rng.standard_normal(m)  # large demand: damping well above the floor
    w = rng.uniform(0.5, 2.0, n)
    e = rng.uniform(0.5, 4.0, m)
    st = make_stack([J], [v], w, damping_gain=1e-3)
    st.set_task_weight("b0", e)
    x = st.solve()
    lam = st.last_damping
    assert lam > 1e-3 * 0.5 * np.sum(v**2)
    Wi = np.diag(1 / w)
    wide = Wi @ J.T @ np.linalg.solve(J @ Wi @ J.T + lam * np.diag(1 / e), v)
    tall = np.linalg.solve(J.T @ np.diag(e) @ J + lam * np.diag(w), J.T @ (e * v))
    assert rel(wide, tall) <= 1e-10  # the push-through identity
    assert rel(x, tall) <= 1e-10


def test_tall_full_column_rank_tends_to_weighted_least_squares():
    rng = np.random.default_rng(11)
    J = rng.standard_normal((26, 20))
    v = rng.standard_normal(26)
    e = rng.uniform(0.5, 2.0, 26)
    st = make_stack([J], [v], rng.uniform(0.5, 2.0, 20), damping_floor=0.0, damping_gain=0.0)
    st.set_task_weight("b0", e)
    ref = np.linalg.solve(J.T @ (e[:, None] * J), J.T @ (e * v))
    assert rel(st.solve(), ref) <= 1e-10


# ------------------------------------------------------ feasibility and minimality
def test_feasible_stack_is_satisfied_with_minimum_w_norm():
    rng = np.random.default_rng(5)
    n = 20
    sizes = [6, 3, 3, 3]
    J = well_conditioned(rng, sum(sizes), n)
    v = rng.standard_normal(sum(sizes))
    w = rng.uniform(0.5, 3.0, n)
    # with the default damping the residual is the documented λ‖(ĴĴᵀ+λI)⁻¹v̂‖
    st = make_stack(*split(J, v, sizes), w)
    x = st.solve()
    sigma_min = np.linalg.svd(J / np.sqrt(w), compute_uv=False).min()
    lam = st.last_damping
    assert np.linalg.norm(J @ x - v) <= lam / (sigma_min**2 + lam) * np.linalg.norm(v) * 1.001
    # without the error-dependent term: met to roundoff
    st = make_stack(*split(J, v, sizes), w, damping_gain=0.0)
    x = st.solve()
    assert np.linalg.norm(J @ x - v) <= 1e-8
    res = st.residuals()
    assert all(r <= 1e-8 for r in res.values())
    np.testing.assert_allclose(st.residual_array, list(res.values()))
    # every other feasible solution x + N z has a larger W-norm
    N = np.linalg.svd(J)[2][J.shape[0] :].T  # null-space basis
    wnorm = math.sqrt(x @ (w * x))
    for _ in range(20):
        other = x + N @ rng.standard_normal(N.shape[1])
        assert np.linalg.norm(J @ other - v) <= 1e-8
        assert math.sqrt(other @ (w * other)) > wnorm
    # equivalently, x is W-orthogonal to the null space (optimality of Eq. (22))
    assert np.abs(N.T @ (w * x)).max() <= 1e-8 * np.linalg.norm(w * x)


def test_heavier_joint_moves_less():
    rng = np.random.default_rng(9)
    J = rng.standard_normal((3, 10))
    v = rng.standard_normal(3)
    w = np.ones(10)
    st = make_stack([J], [v], w, damping_gain=0.0)
    x1 = st.solve()
    w[4] = 100.0
    st.set_joint_weights(w)
    x2 = st.solve()
    assert abs(x2[4]) < abs(x1[4]) / 10
    assert np.linalg.norm(J @ x2 - v) <= 1e-8  # still feasible: weights redistribute only


def test_scale_invariance_of_the_damping():
    """Scaling a stack's J and v by c changes neither θ̇ (floor is relative, gain ~ |v|²)."""
    rng = np.random.default_rng(2)
    J = rng.standard_normal((25, 20))  # tall and damped: λ matters
    v = 50.0 * rng.standard_normal(25)
    st = make_stack([J], [v], damping_gain=1e-3)
    x = st.solve()
    st.J("b0")[:] = 1e-3 * J
    st.v("b0")[:] = 1e-3 * v
    assert rel(st.solve(), x) <= 1e-10


# ------------------------------------------------------------ rank deficiency
def _check_bounded(st, w=None):
    x = st.solve()
    assert np.isfinite(x).all()
    w = np.ones(st.n) if w is None else w
    wnorm = math.sqrt(x @ (w * x))
    bound = st.rate_bound()
    assert wnorm <= bound * (1 + 1e-9)
    if st.damping_gain > 0:
        assert bound <= 1.0 / (2.0 * math.sqrt(st.damping_gain)) * (1 + 1e-12)
    assert np.linalg.norm(x) <= bound / math.sqrt(w.min()) * (1 + 1e-9)
    res = st.residual_array
    assert np.isfinite(res).all()
    return x


def test_duplicate_rows():
    rng = np.random.default_rng(0)
    J = rng.standard_normal((5, 12))
    v = rng.standard_normal(5)
    st = make_stack([J, J], [v, v])  # every row twice, consistent
    x = _check_bounded(st)
    assert np.linalg.norm(J @ x - v) <= 1e-4  # met up to the damping (≈ λ/σ² ‖v‖)
    assert rel(x, eq23(J, np.ones(12), v)) <= 1e-4
    st.damping_gain = 0.0  # floor only: Eq. (23) of the de-duplicated stack
    x = _check_bounded(st)
    assert rel(x, eq23(J, np.ones(12), v)) <= 1e-6


def test_zero_column_joint_is_not_moved():
    rng = np.random.default_rng(1)
    J = rng.standard_normal((6, 10))
    J[:, 3] = 0.0
    w = rng.uniform(0.5, 2, 10)
    st = make_stack([J], [rng.standard_normal(6)], w)
    x = _check_bounded(st, w)
    assert x[3] == 0.0


def test_row_that_is_a_combination():
    rng = np.random.default_rng(2)
    J = rng.standard_normal((4, 10))
    v = rng.standard_normal(4)
    Jc = (J[0] - 2 * J[2])[None]
    vc = np.array([v[0] - 2 * v[2]])  # consistent: feasible but rank deficient
    st = make_stack([J, Jc], [v, vc])
    _check_bounded(st)
    assert st.residuals()["b0"] <= 1e-4 and st.residuals()["b1"] <= 1e-4
    vc[0] += 1.0  # inconsistent now: the combination row conflicts
    st.v("b1")[:] = vc
    _check_bounded(st)
    assert st.residuals()["b1"] > 0.1


def test_conflicting_rows_split_the_difference():
    rng = np.random.default_rng(3)
    row = rng.standard_normal((1, 8))
    st = make_stack([row, row], [np.array([1.0]), np.array([-1.0])])
    x = _check_bounded(st)
    assert abs(row @ x).item() <= 1e-6  # the E-weighted least-squares compromise
    r = st.residuals()
    assert r["b0"] == pytest.approx(1.0, abs=1e-6)
    assert r["b1"] == pytest.approx(1.0, abs=1e-6)


def test_more_rows_than_unknowns_rank_deficient():
    rng = np.random.default_rng(4)
    B = rng.standard_normal((30, 5)) @ rng.standard_normal((5, 12))  # rank 5, 30 x 12
    st = make_stack(*split(B, rng.standard_normal(30), [10, 10, 10]))
    _check_bounded(st)


def planar_leg(q2, l1=0.1, l2=0.1, q1=0.3):
    """Foot position Jacobian of a 2-link planar leg (hip q1, knee q2); singular at q2 = 0."""
    return np.array(
        [
            [-l1 * math.sin(q1) - l2 * math.sin(q1 + q2), -l2 * math.sin(q1 + q2)],
            [l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l2 * math.cos(q1 + q2)],
        ]
    )


@pytest.mark.parametrize("q2", [0.0, 1e-9, 1e-6, 1e-4, 1e-2])
@pytest.mark.parametrize("speed", [0.1, 10.0, 1e6])
def test_straight_knee_stays_bounded(q2, speed):
    """Demand stretching a (nearly) straight leg along its axis: θ̇ stays below 1/(2√ε)."""
    J = planar_leg(q2)
    v = speed * np.array([math.cos(0.3), math.sin(0.3)])  # along the thigh: unreachable at q2=0
    st = make_stack([J], [v])
    x = _check_bounded(st)
    assert np.linalg.norm(x) <= 1.0 / (2.0 * math.sqrt(resolver.DEFAULT_DAMPING_GAIN))


def test_bent_knee_is_eq23_up_to_the_damping():
    J = planar_leg(0.5)
    v = np.array([0.1, -0.05])
    st = make_stack([J], [v])
    x = st.solve()
    sigma_min = np.linalg.svd(J, compute_uv=False).min()
    lam = st.last_damping
    assert rel(x, np.linalg.solve(J, v)) <= lam / (sigma_min**2 + lam) * 1.001
    assert rel(x, np.linalg.solve(J, v)) <= 1e-4
    st.damping_gain = 0.0
    assert rel(st.solve(), np.linalg.solve(J, v)) <= 1e-8


def test_bound_holds_with_gain_only_and_floor_only():
    rng = np.random.default_rng(6)
    J = rng.standard_normal((6, 3)) @ rng.standard_normal((3, 10))  # rank 3
    v = 1e3 * rng.standard_normal(6)
    for kw in ({"damping_floor": 0.0, "damping_gain": 1e-4}, {"damping_gain": 0.0}):
        st = make_stack([J], [v], **kw)
        x = st.solve()
        assert np.isfinite(x).all()
        assert np.linalg.norm(x) <= st.rate_bound() * (1 + 1e-9)
        if st.damping_gain:
            assert st.rate_bound() <= 50.0 * (1 + 1e-12)  # 1 / (2 sqrt(1e-4))


def test_zero_demand_and_zero_jacobian_give_zero():
    st = make_stack([np.zeros((3, 5))], [np.ones(3)], damping_floor=0.0, damping_gain=0.0)
    np.testing.assert_array_equal(st.solve(), 0.0)
    assert st.residuals()["b0"] == pytest.approx(math.sqrt(3))
    J = planar_leg(0.0)
    st = make_stack([J], [np.zeros(2)], damping_floor=0.0, damping_gain=0.0)
    np.testing.assert_array_equal(st.solve(), 0.0)


def test_singular_without_damping_raises():
    J = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])  # exactly singular J W^-1 J^T
    st = make_stack([J], [np.array([0.1, 0.0])], damping_floor=0.0, damping_gain=0.0)
    with pytest.raises(np.linalg.LinAlgError, match="damping_floor > 0"):
        st.solve()


# ----------------------------------------------------------------- active set
def humanoid_stack(rng, n=20, damping_gain=0.0, **kw):
    """Blocks with random contents; floor-only damping so that Eq. (23) comparisons are tight."""
    blocks = {"foot_rel": 6, "cog": 3, "attitude": 3, "ang_mom": 3, "arms": 8, "swing": 6}
    st = Stack(
        n, blocks, joint_weights=rng.uniform(0.5, 2.0, n), damping_gain=damping_gain, **kw
    )
    for b, r in blocks.items():
        st.J(b)[:] = rng.standard_normal((r, n))
        st.v(b)[:] = rng.standard_normal(r)
    return st


def test_inactive_blocks_have_no_effect():
    rng = np.random.default_rng(0)
    st = humanoid_stack(rng)
    active = ("foot_rel", "cog", "attitude")
    st.set_active(active)
    x = st.solve()
    # the same with only those blocks, built directly
    J = np.vstack([st.J(b) for b in active])
    v = np.concatenate([st.v(b) for b in active])
    ref = make_stack([J], [v], st.joint_weights, damping_gain=0.0).solve()
    np.testing.assert_allclose(x, ref, rtol=1e-12, atol=1e-14)
    # garbage (even NaN) in inactive blocks changes nothing and raises nothing
    st.J("swing")[:] = np.nan
    st.v("arms")[:] = 1e300
    np.testing.assert_array_equal(st.solve(), x)
    res = st.residual_array
    names = st.block_names
    for i, b in enumerate(names):
        assert math.isnan(res[i]) == (b not in active)
    assert all(math.isnan(st.residuals()[b]) for b in ("ang_mom", "arms", "swing"))


def test_order_and_duplicates_of_active_names_do_not_matter():
    rng = np.random.default_rng(1)
    st = humanoid_stack(rng)
    st.set_active(["cog", "foot_rel"])
    x = st.solve()
    assert st.active() == ("foot_rel", "cog")  # block order
    st.set_active(("foot_rel", "cog", "cog"))
    np.testing.assert_array_equal(st.solve(), x)
    st.set_active(iter(["cog", "foot_rel"]))
    np.testing.assert_array_equal(st.solve(), x)


def test_active_set_cache_does_not_go_stale():
    rng = np.random.default_rng(2)
    st = humanoid_stack(rng)
    a = ("foot_rel", "cog", "arms")
    b = ("foot_rel", "attitude", "ang_mom")
    st.set_active(a)
    st.solve()
    # contents change, same active set (a no-op set_active): the new contents are used
    st.J("cog")[:] = rng.standard_normal((3, 20))
    st.v("cog")[:] = rng.standard_normal(3)
    st.set_active(a)
    x = st.solve()
    J = np.vstack([st.J(k) for k in a])
    v = np.concatenate([st.v(k) for k in a])
    assert rel(x, eq23(J, st.joint_weights, v)) <= 1e-6
    # switching away and back, with changes in between, through the cache
    st.set_active(b)
    st.solve()
    st.J("arms")[:] = rng.standard_normal((8, 20))
    st.set_active(list(a))
    x = st.solve()
    J = np.vstack([st.J(k) for k in a])
    assert rel(x, eq23(J, st.joint_weights, v)) <= 1e-6
    # weights changed while another set was active are picked up too
    st.set_active(b)
    st.set_joint_weights(np.linspace(0.5, 5.0, 20))
    st.set_active(a)
    assert rel(st.solve(), eq23(J, np.linspace(0.5, 5.0, 20), v)) <= 1e-6


def test_residuals_describe_the_last_solve():
    rng = np.random.default_rng(3)
    st = humanoid_stack(rng)
    assert np.isnan(st.residual_array).all()  # nothing solved yet
    st.set_active(("foot_rel", "cog", "attitude", "ang_mom", "arms", "swing"))  # 29 > 20
    x = st.solve()
    expected = {b: np.linalg.norm(st.J(b) @ x - st.v(b)) for b in st.block_names}
    for b, r in st.residuals().items():
        assert r == pytest.approx(expected[b], rel=1e-10, abs=1e-12)
    arr = st.residual_array
    assert arr is st.residual_array  # one array, updated in place
    before = arr.copy()
    st.J("cog")[:] = 0.0  # rewriting blocks or switching sets does not alter them
    st.set_active(("cog",))
    np.testing.assert_array_equal(st.residual_array, before)
    st.solve()
    assert math.isnan(st.residual_array[st.block_names.index("arms")])
    assert st.residuals()["cog"] == pytest.approx(np.linalg.norm(st.v("cog")))


def test_empty_active_set():
    st = humanoid_stack(np.random.default_rng(4))
    st.set_active(())
    out = np.full(20, 7.0)
    assert st.solve(out) is out
    np.testing.assert_array_equal(out, 0.0)
    assert np.isnan(st.residual_array).all()
    assert st.active() == ()


def test_out_argument():
    st = humanoid_stack(np.random.default_rng(5))
    st.set_active(("cog", "arms"))
    out = np.empty(20)
    r1 = st.solve(out)
    assert r1 is out
    r2 = st.solve()
    assert r2 is not out
    np.testing.assert_array_equal(r2, out)


# --------------------------------------------------------------- task weights
def test_raising_a_block_weight_lowers_its_residual():
    rng = np.random.default_rng(6)
    n = 6
    A = rng.standard_normal((4, n))
    B = A[:3] + 0.01 * rng.standard_normal((3, n))  # nearly the same rows ...
    st = make_stack([A, B], [rng.standard_normal(4), rng.standard_normal(3)])  # ... other v
    last = math.inf
    for wa in (0.1, 1.0, 10.0, 100.0):
        st.set_task_weight("b0", wa)
        st.solve()
        r = st.residuals()
        assert r["b0"] < last
        last = r["b0"]
    assert r["b0"] < 0.05 * r["b1"]
    np.testing.assert_array_equal(st.task_weight("b0"), 100.0)


# ----------------------------------------------------------------- bad inputs
def test_unknown_block_names_list_the_valid_ones():
    st = Stack(4, {"cog": 3, "foot": 6})
    for call in (
        lambda: st.J("knee"),
        lambda: st.v("knee"),
        lambda: st.set_task_weight("knee", 1.0),
        lambda: st.set_active(["cog", "knee"]),
    ):
        with pytest.raises(KeyError, match=r"'knee'.*valid blocks: cog, foot"):
            call()
    assert st.active() == ()  # a failed set_active leaves the active set alone


def test_bad_joint_weights():
    msg = r"joint_weights: got -1\.0 at index 3; every weight must be finite and > 0"
    with pytest.raises(ValueError, match=msg):
        Stack(5, {"a": 1}, joint_weights=[1, 1, 1, -1, 1])
    st = Stack(5, {"a": 1})
    with pytest.raises(ValueError, match=r"joint_weights: got 0\.0 at index 0"):
        st.set_joint_weights(np.zeros(5))
    with pytest.raises(ValueError, match=r"joint_weights: got nan at index 2"):
        st.set_joint_weights([1, 1, np.nan, 1, 1])
    msg = r"joint_weights: got shape \(4,\); must be a scalar or shape \(5,\)"
    with pytest.raises(ValueError, match=msg):
        st.set_joint_weights(np.ones(4))


def test_bad_task_weights():
    st = Stack(5, {"a": 2, "b": 3})
    with pytest.raises(ValueError, match=r"task weight of 'b': got 0\.0 at index 1"):
        st.set_task_weight("b", [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match=r"task weight of 'a': got inf"):
        st.set_task_weight("a", np.inf)
    msg = r"task weight of 'a': got shape \(3,\); must be a scalar or shape \(2,\)"
    with pytest.raises(ValueError, match=msg):
        st.set_task_weight("a", np.ones(3))


def test_writing_a_wrong_shape_into_a_block_raises():
    st = Stack(4, {"cog": 3})
    with pytest.raises(ValueError, match="broadcast"):
        st.J("cog")[:] = np.ones((2, 4))
    with pytest.raises(ValueError, match="broadcast"):
        st.v("cog")[:] = np.ones(4)
    assert st.J("cog").shape == (3, 4) and st.v("cog").shape == (3,)
    assert st.J("cog") is st.J("cog")  # one cached view, no per-call allocation


def test_bad_construction_and_arguments():
    with pytest.raises(ValueError, match=r"n: got 0"):
        Stack(0, {"a": 1})
    with pytest.raises(ValueError, match=r"blocks\['a'\]: got 0 rows"):
        Stack(3, {"a": 0})
    with pytest.raises(ValueError, match=r"blocks: got \{\}"):
        Stack(3, {})
    with pytest.raises(ValueError, match=r"damping_floor: got -1"):
        Stack(3, {"a": 1}, damping_floor=-1)
    with pytest.raises(ValueError, match=r"damping_gain: got nan"):
        Stack(3, {"a": 1}, damping_gain=float("nan"))
    st = Stack(3, {"cog": 1})
    with pytest.raises(ValueError, match=r"names: got the string 'cog'"):
        st.set_active("cog")
    st.set_active(["cog"])
    with pytest.raises(ValueError, match=r"out: got array of shape \(4,\)"):
        st.solve(np.empty(4))
    with pytest.raises(ValueError, match=r"out: got array of shape \(3,\) and dtype float32"):
        st.solve(np.empty(3, dtype=np.float32))
    with pytest.raises(ValueError, match=r"damping_gain: got -0.5"):
        st.damping_gain = -0.5


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # inf * 0 in the Gram
@pytest.mark.parametrize("where", ["J", "v"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("m", [3, 25])  # both forms (m <= n and m > n)
def test_non_finite_active_input_raises(where, bad, m):
    rng = np.random.default_rng(0)
    st = Stack(20, {"ok": m - 2, "cog": 2})
    st.J("ok")[:] = rng.standard_normal((m - 2, 20))
    st.J("cog")[:] = rng.standard_normal((2, 20))
    st.set_active(("ok", "cog"))
    st.solve()
    if where == "J":
        st.J("cog")[1, 7] = bad
        pattern = rf"J\('cog'\): got {bad!r} at row 1, column 7"
    else:
        st.v("cog")[1] = bad
        pattern = rf"v\('cog'\): got {bad!r} at row 1;"
    with pytest.raises(NonFiniteInputError, match=pattern) as info:
        st.solve()
    assert isinstance(info.value, FloatingPointError) and isinstance(info.value, ValueError)


def test_overflowing_input_raises_instead_of_returning_nan():
    st = Stack(3, {"a": 2})
    st.J("a")[:] = 1e200
    st.v("a")[:] = 1.0
    st.set_active(["a"])
    with np.errstate(over="ignore"), pytest.raises(FloatingPointError, match="overflow"):
        st.solve()
