"""Small dense linear algebra in plain Python floats, every operation in a fixed, documented order.

The native environment FMU (``fmus/native/c/environment.c``) repeats these
loops operation for operation (C99 doubles, no fused multiply-add), so the
turbulence of both backends comes out bit for bit the same: numpy's BLAS
would sum in an order (and with fused multiply-adds) that C cannot follow.
Matrices are lists of row lists of floats; sums run from 0.0 over the
inner index in increasing order.

* :func:`matmul`, :func:`matvec`: the plain triple and double loop;
* :func:`expm`: scaling and squaring of the Taylor series: halve the
  1-norm until <= 0.5 (s halvings), X = M 2^-s, E = sum_{k=0}^{18} X^k / k!
  (each term T_k = (T_{k-1} X) / k; the truncation is below 1e-22 of the
  norm), then s squarings;
* :func:`cholesky`: lower-triangular L with L L^T = S, column by column;
  a pivot at or below ``CHOLESKY_FLOOR`` times its diagonal entry (a
  direction S does not excite, to rounding) gives a zero column.
"""
import math

TAYLOR_TERMS = 18
CHOLESKY_FLOOR = 1e-14


def zeros(rows, cols):
    """rows x cols matrix of 0.0."""
    return [[0.0] * cols for _ in range(rows)]


def identity(n):
    out = zeros(n, n)
    for i in range(n):
        out[i][i] = 1.0
    return out


def transpose(A):
    return [list(col) for col in zip(*A)]


def matmul(A, B):
    """A B: c_ij = sum_k a_ik b_kj (k increasing)."""
    Bt = transpose(B)
    out = []
    for row in A:
        out_row = []
        for col in Bt:
            acc = 0.0
            for a, b in zip(row, col):
                acc += a * b
            out_row.append(acc)
        out.append(out_row)
    return out


def matvec(A, x):
    """A x: y_i = sum_j a_ij x_j (j increasing)."""
    out = []
    for row in A:
        acc = 0.0
        for a, b in zip(row, x):
            acc += a * b
        out.append(acc)
    return out


def expm(M):
    """e^M of a square matrix (list of lists); see the module text for the algorithm."""
    n = len(M)
    norm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(M[i][j])
        if col > norm:
            norm = col
    s = 0
    while norm > 0.5:
        norm *= 0.5
        s += 1
    scale = math.ldexp(1.0, -s)
    X = [[v * scale for v in row] for row in M]
    E = identity(n)
    T = identity(n)
    for k in range(1, TAYLOR_TERMS + 1):
        P = matmul(T, X)
        T = [[v / k for v in row] for row in P]
        E = [[e + t for e, t in zip(er, tr)] for er, tr in zip(E, T)]
    for _ in range(s):
        E = matmul(E, E)
    return E


def cholesky(S):
    """Lower-triangular L (list of lists) with L L^T = S for a symmetric positive semi-definite S."""
    n = len(S)
    L = zeros(n, n)
    for j in range(n):
        acc = 0.0
        for k in range(j):
            acc += L[j][k] * L[j][k]
        d = S[j][j] - acc
        if not d > CHOLESKY_FLOOR * S[j][j]:
            continue                    # column j stays zero
        ljj = math.sqrt(d)
        L[j][j] = ljj
        for i in range(j + 1, n):
            acc = 0.0
            for k in range(j):
                acc += L[i][k] * L[j][k]
            L[i][j] = (S[i][j] - acc) / ljj
    return L
