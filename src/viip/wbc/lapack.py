"""LAPACK ``dposv`` (Cholesky solve of a symmetric positive definite system) for the
Python path of the damped solve (:mod:`viip.wbc.solve`).

``np.linalg`` offers no Cholesky solve; LU (``np.linalg.solve``) of a 20x20 system costs
~3.5 µs through the gufunc versus ~2 µs for an in-place ``dposv`` through ctypes with
prebuilt arguments. The routine comes from the OpenBLAS inside numpy's wheel; only the two
symbol names whose integer width is known are used, and it is checked on a small system
before use. :data:`LINEAR_SOLVER` says which solver the Python path uses;
``VIIP_RESOLVER_NO_CTYPES_LAPACK=1`` switches ``dposv`` off (numpy's LU then).
"""

from __future__ import annotations

import ctypes
import glob
import os

import numpy as np

try:  # the gufunc behind np.linalg.solve, without its ~3.5 µs of Python wrapper
    from numpy.linalg import _umath_linalg as _ul

    _solve1 = _ul.solve1
except (ImportError, AttributeError):  # pragma: no cover - other numpy builds
    _solve1 = None


def load_dposv():
    """``(dposv, integer type)`` from numpy's OpenBLAS (scipy-openblas ILP64 / LP64 builds
    of the numpy wheels), checked on a small system; None if not found or disabled."""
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


class DposvCall:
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
    call = DposvCall(func, c_int, a, 4, 5, b)
    func(*call.args)
    expected = np.linalg.solve(G[:4, :4], rhs)
    return call.info.value == 0 and bool(np.allclose(b, expected, rtol=1e-12, atol=1e-12))


DPOSV = load_dposv()
LINEAR_SOLVER = (
    "LAPACK dposv (numpy's OpenBLAS, ctypes)" if DPOSV is not None
    else "numpy _umath_linalg.solve1 (LU)" if _solve1 is not None
    else "np.linalg.solve (LU)"
)
"""Which SPD solver the hot path uses (informational)."""


def solve_lu(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out ← a⁻¹ b through numpy's LU (a may be a non-contiguous view)."""
    if _solve1 is not None:
        _solve1(a, b, out)
    else:  # pragma: no cover
        out[...] = np.linalg.solve(a, b)
