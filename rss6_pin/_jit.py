"""The compiled algebra every layer's kernels share (Numba): the 3-vector cross product, a small matrix inverse, its
1-norm and a 6 × 6 solve.

On 3-vectors and 6 × 6 matrices NumPy's per-call overhead is most of the cost, so the kernels call these helpers
inside their own compiled loops.  Division follows NumPy's rules (``error_model="numpy"``: x/0 is ±inf or NaN,
never an exception).  The functions are compiled on their first call and cached on disk (``cache=True``); like
every ``*_kernels`` module this one imports Numba, so it is only loaded through the modules that compile with it.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def cross(a, b):
    """a × b of two 3-vectors (3-tuples, or 1-D arrays); returns a 3-tuple.

    Tuples keep the kernels' vectors in registers: a row or slice of an array is a new array whose reference count
    every use updates, which costs more than the arithmetic."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@njit(cache=True, error_model="numpy")
def invert(a, out):
    """out ← a⁻¹ for a square ``a`` (Gauss-Jordan, partial pivoting; ``a`` is not changed); False if singular.

    Row operations skip rows with a zero in the pivot's column, so a block-diagonal or sparse ``a`` is cheap.
    """
    n = a.shape[0]
    work = a.copy()
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for c in range(n):
        pivot = c
        for i in range(c + 1, n):
            if abs(work[i, c]) > abs(work[pivot, c]):
                pivot = i
        if work[pivot, c] == 0.0:
            return False
        for j in range(n):
            work[c, j], work[pivot, j] = work[pivot, j], work[c, j]
            out[c, j], out[pivot, j] = out[pivot, j], out[c, j]
        scale = 1.0 / work[c, c]
        for j in range(n):
            work[c, j] *= scale
            out[c, j] *= scale
        for i in range(n):
            if i != c and work[i, c] != 0.0:
                factor = work[i, c]
                for j in range(n):
                    work[i, j] -= factor * work[c, j]
                    out[i, j] -= factor * out[c, j]
    return True


@njit(cache=True, error_model="numpy")
def one_norm(a):
    """max column sum of |a| (the 1-norm of a matrix)."""
    worst = 0.0
    for j in range(a.shape[1]):
        column = 0.0
        for i in range(a.shape[0]):
            column += abs(a[i, j])
        worst = max(worst, column)
    return worst


@njit(cache=True, error_model="numpy")
def solve6(a, b):
    """x with a x = b for a 6 × 6 ``a`` (LU, partial pivoting, as LAPACK's gesv); ``a``, ``b`` overwritten.

    Returns False if a pivot is exactly zero (where ``numpy.linalg.solve`` raises LinAlgError).
    """
    for c in range(6):
        pivot = c
        for i in range(c + 1, 6):
            if abs(a[i, c]) > abs(a[pivot, c]):
                pivot = i
        if a[pivot, c] == 0.0:
            return False
        if pivot != c:
            for j in range(6):
                a[c, j], a[pivot, j] = a[pivot, j], a[c, j]
            b[c], b[pivot] = b[pivot], b[c]
        for i in range(c + 1, 6):
            factor = a[i, c] / a[c, c]
            for j in range(c + 1, 6):
                a[i, j] -= factor * a[c, j]
            b[i] -= factor * b[c]
    for c in range(5, -1, -1):
        total = b[c]
        for j in range(c + 1, 6):
            total -= a[c, j] * b[j]
        b[c] = total / a[c, c]
    return True
