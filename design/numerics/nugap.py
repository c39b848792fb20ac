"""Vinnicombe's nu-gap metric and the generalised stability margin b_{P,K}.

nu-gap (Fujimori, Eq. 42; Vinnicombe, *Uncertainty and Feedback*, 2001)
---------------------------------------------------------------------
For two linear systems P1, P2 with the same numbers of inputs and outputs,

    delta_nu(P1, P2) = sup_w kappa(P1(jw), P2(jw))   if the winding-number
                                                      condition holds,
                     = 1                              otherwise,

    kappa(X, Y) = sigma_max[(I + Y Y*)^(-1/2) (Y - X) (I + X* X)^(-1/2)]

(the chordal distance; Fujimori's Eq. 42 prints the last exponent as +1/2, a
misprint: with +1/2 the value is not bounded by 1, see
``tests/test_nugap.py::test_printed_eq42_exponent_is_a_misprint``).

How it is computed (no frequency grid):

* Normalised right and left coprime factorisations from the two standard
  Riccati equations (Zhou, Doyle & Glover, Thm 13.37):
  P = N M^-1 = Mt^-1 Nt, with G = [N; M] inner and Gt = [Mt, -Nt] co-inner.
  Then kappa(P1(jw), P2(jw)) = sigma_max(Gt2 G1)(jw), so
  sup_w kappa = ||Gt2 G1||_inf, the H-infinity norm of a *stable* system,
  computed by SLICOT AB13DD (Bruinsma-Steinbuch, relative tolerance 1e-10).
* The winding-number condition in its coprime-factor form (Vinnicombe 2001,
  Sec. 3.3): det(G2~ G1)(jw) != 0 for all w including infinity, and
  wno det(G2~ G1) = 0. Because G1 is stable and G2~ anti-stable, this needs no
  pole counts of the plants and imaginary-axis poles need no indentation. For
  any realisation (A, B, C, D) of Phi = G2~ G1 with D invertible,
  det Phi(s) = det D * det(sI - A + B D^-1 C) / det(sI - A) exactly, so the
  winding number along the imaginary axis is
  (number of right-half-plane eigenvalues of A) - (those of A - B D^-1 C)
  = n2 - #RHP eig(A - B D^-1 C): an exact eigenvalue count. An eigenvalue of
  A - B D^-1 C on the imaginary axis means det Phi(jw) = 0 and gives 1.

The test suite checks this against closed forms, published values, a dense
frequency-grid maximum of kappa computed from the plants' own frequency
responses, and a winding number counted by phase unwrapping of
det(I + P2(jw)* P1(jw)) with the plants' right-half-plane pole counts (the
plant form of the condition).

Stability margin (Fujimori, Eq. 43)
-----------------------------------
For the loop u = -K y around y = P u (static K, the paper's u = -F x with
y = x), ``stability_margin`` returns

    b_{P,K} = 1 / || [P; I] (I + K P)^-1 [K, I] ||_inf   if the loop is stable,
            = 0                                         otherwise,

which is Vinnicombe's b_{P,C} (positive-feedback convention) with C = -K.
Vinnicombe's robust-stability theorem: if K stabilises P0 with margin
b_{P0,K} and delta_nu(P0, P1) < b_{P0,K}, K stabilises P1 too.

Inputs: python-control ``StateSpace`` or ``TransferFunction`` (continuous
time), or a 2-D array (a static gain). Bad input raises :class:`NuGapError`
(a ValueError) with a one-line message naming the argument.
"""
import math

import control
import numpy as np
import scipy.linalg as sla
import slycot

HINF_TOLERANCE = 1e-10
# Relative distance of an eigenvalue of A - B D^-1 C from the imaginary axis
# below which det(G2~ G1) is taken to vanish on it (then the gap is 1).
AXIS_TOLERANCE = 1e-10


class NuGapError(ValueError):
    """Bad input to the nu-gap or stability-margin routines (one-line message)."""


def _as_state_space(P, name):
    """(A, B, C, D) float arrays of a StateSpace, TransferFunction or static gain."""
    if isinstance(P, control.TransferFunction):
        if not P.isctime():
            raise NuGapError(f"{name}: must be a continuous-time system (dt = {P.dt})")
        try:
            P = control.ss(P)
        except Exception as err:  # slycot / scipy errors from the conversion
            raise NuGapError(f"{name}: cannot realise the transfer function in state space ({err})") from None
    if isinstance(P, control.StateSpace):
        if not P.isctime():
            raise NuGapError(f"{name}: must be a continuous-time system (dt = {P.dt})")
        A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (P.A, P.B, P.C, P.D))
        n = P.nstates
        A = A.reshape(n, n)
        B = B.reshape(n, P.ninputs)
        C = C.reshape(P.noutputs, n)
        D = D.reshape(P.noutputs, P.ninputs)
    elif isinstance(P, (np.ndarray, list, tuple, float, int)):
        D = np.atleast_2d(np.asarray(P, dtype=float))
        if D.ndim != 2:
            raise NuGapError(f"{name}: a static gain must be a 2-D array, got shape {D.shape}")
        A = np.zeros((0, 0))
        B = np.zeros((0, D.shape[1]))
        C = np.zeros((D.shape[0], 0))
    else:
        raise NuGapError(f"{name}: must be a control.StateSpace, control.TransferFunction or 2-D array, "
                         f"got {type(P).__name__}")
    for label, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise NuGapError(f"{name}: matrix {label} holds NaN or infinite entries")
    if D.shape[0] == 0 or D.shape[1] == 0:
        raise NuGapError(f"{name}: has {D.shape[0]} outputs and {D.shape[1]} inputs; both must be >= 1")
    return A, B, C, D


def _inv_sqrt(R):
    """R^(-1/2) of a symmetric positive definite matrix."""
    w, V = np.linalg.eigh(R)
    return (V / np.sqrt(w)) @ V.T


def _hurwitz(A):
    return A.shape[0] == 0 or np.max(np.linalg.eigvals(A).real) < 0.0


def _care_schur(A, B, Q, R, S):
    """Stabilising solution of A^T X + X A - (X B + S) R^-1 (B^T X + S^T) + Q = 0 by Laub's Schur method.

    numpy/LAPACK Schur of the 2n Hamiltonian: for the small systems here it is
    about ten times faster than scipy.linalg.solve_continuous_are (whose
    triangular solves run through a threaded BLAS); the caller falls back to
    scipy when the residual is not small.
    """
    n = A.shape[0]
    Ri = np.linalg.inv(R)
    Ar = A - B @ Ri @ S.T
    G = B @ Ri @ B.T
    Qr = Q - S @ Ri @ S.T
    T, U, sdim = sla.schur(np.block([[Ar, -G], [-Qr, -Ar.T]]), output="real", sort="lhp")
    if sdim != n:
        raise np.linalg.LinAlgError("the Hamiltonian has eigenvalues on the imaginary axis")
    X = np.linalg.solve(U[:n, :n].T, U[n:, :n].T).T
    X = 0.5 * (X + X.T)
    res = Ar.T @ X + X @ Ar - X @ G @ X + Qr
    scale = np.abs(Ar.T @ X).max() + np.abs(X @ G @ X).max() + np.abs(Qr).max() + 1e-300
    if not np.abs(res).max() <= 1e-9 * scale:
        raise np.linalg.LinAlgError("inaccurate Schur solution")
    return X


def _are(A, B, Q, R, S, name, which):
    try:
        return _care_schur(A, B, Q, R, S)
    except np.linalg.LinAlgError:
        pass
    try:
        X = sla.solve_continuous_are(A, B, Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise NuGapError(
            f"{name}: no normalised {which} coprime factorisation ({err}); the realisation has an "
            f"imaginary-axis or unstable mode that is uncontrollable or unobservable: pass a minimal "
            f"realisation (control.minreal)") from None
    return X


def right_graph_symbol(A, B, C, D, name="P"):
    """Normalised right graph symbol G = [N; M] of P = N M^-1 (stable and inner).

    Parameters
    ----------
    A (n, n), B (n, m), C (p, n), D (p, m) : arrays, a realisation of P that is
        stabilisable and detectable.

    Returns
    -------
    (AF, BG, CG, DG) : realisation of G, inputs m, outputs p + m (N stacked on M).
    """
    n, m = B.shape
    p = C.shape[0]
    R = np.eye(m) + D.T @ D
    if n:
        X = _are(A, B, C.T @ C, R, C.T @ D, name, "right")
        F = -np.linalg.solve(R, B.T @ X + D.T @ C)
    else:
        F = np.zeros((m, 0))
    Rh = _inv_sqrt(R)
    AF = A + B @ F
    if not _hurwitz(AF):
        raise NuGapError(f"{name}: the right coprime factorisation is not stable; pass a minimal realisation")
    return AF, B @ Rh, np.vstack([C + D @ F, F]), np.vstack([D, np.eye(m)]) @ Rh


def left_graph_symbol(A, B, C, D, name="P"):
    """Normalised left graph symbol Gt = [Mt, -Nt] of P = Mt^-1 Nt (stable, co-inner).

    Returns
    -------
    (AL, BG, CG, DG) : realisation of Gt, inputs p + m, outputs p.
    """
    n, m = B.shape
    p = C.shape[0]
    Rt = np.eye(p) + D @ D.T
    if n:
        Y = _are(A.T, C.T, B @ B.T, Rt, B @ D.T, name, "left")
        L = -np.linalg.solve(Rt, (B @ D.T + Y @ C.T).T).T
    else:
        L = np.zeros((0, p))
    Rh = _inv_sqrt(Rt)
    AL = A + L @ C
    if not _hurwitz(AL):
        raise NuGapError(f"{name}: the left coprime factorisation is not stable; pass a minimal realisation")
    return AL, np.hstack([L, -(B + L @ D)]), Rh @ C, Rh @ np.hstack([np.eye(p), -D])


def hinf_norm(A, B, C, D):
    """H-infinity (L-infinity) norm of C (sI - A)^-1 B + D; A must have no imaginary-axis eigenvalue.

    Returns
    -------
    (norm, peak frequency in rad/s)
    """
    n, m = B.shape
    p = C.shape[0]
    if n == 0:
        return float(np.linalg.norm(D, 2)), 0.0
    gpeak, fpeak = slycot.ab13dd("C", "I", "N", "D", n, m, p, A, np.eye(n), B, C, D, HINF_TOLERANCE)
    return float(gpeak), float(fpeak)


def _series(first, second):
    """Realisation of second * first (first's outputs feed second's inputs)."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]])
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


class Realisation:
    """A bare state-space realisation (A, B, C, D) of float arrays, accepted wherever a system is.

    Cheaper than a control.StateSpace in loops over thousands of grid points;
    the arrays are checked for shape and finiteness like any other input.
    """

    def __init__(self, A, B, C, D, name="P"):
        A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
        n = A.shape[0]
        if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
            raise NuGapError(f"{name}: shapes A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape} do not fit together")
        for label, M in (("A", A), ("B", B), ("C", C), ("D", D)):
            if not np.all(np.isfinite(M)):
                raise NuGapError(f"{name}: matrix {label} holds NaN or infinite entries")
        self.matrices = (A, B, C, D)


class GraphSymbols:
    """Both normalised graph symbols of one plant, reusable across many nu-gaps.

    Parameters
    ----------
    P : StateSpace, TransferFunction or 2-D array
    name : str, used in error messages
    """

    def __init__(self, P, name="P"):
        self.name = name
        self.realisation = P.matrices if isinstance(P, Realisation) else _as_state_space(P, name)
        A, B, C, D = self.realisation
        self.n = A.shape[0]
        self.shape = D.shape        # (outputs, inputs)
        self.right = right_graph_symbol(A, B, C, D, name)
        self.left = left_graph_symbol(A, B, C, D, name)


def _symbols(P, name):
    return P if isinstance(P, GraphSymbols) else GraphSymbols(P, name)


def nugap_details(P1, P2):
    """The nu-gap with its parts.

    Parameters
    ----------
    P1, P2 : StateSpace, TransferFunction, 2-D array, :class:`Realisation` or :class:`GraphSymbols`

    Returns
    -------
    dict with ``gap`` (float in [0, 1]), ``chordal_sup`` (sup_w kappa,
    = ||Gt2 G1||_inf), ``peak_frequency`` (rad/s), ``winding_number``
    (of det(G2~ G1), None if det vanishes on the axis) and
    ``condition_holds`` (bool).
    """
    g1, g2 = _symbols(P1, "P1"), _symbols(P2, "P2")
    if g1.shape != g2.shape:
        raise NuGapError(f"P2: has {g2.shape[0]} outputs and {g2.shape[1]} inputs, "
                         f"P1 has {g1.shape[0]} outputs and {g1.shape[1]} inputs")
    # sup_w kappa = || Gt2 G1 ||_inf, a stable system.
    psi = _series(g1.right, g2.left)
    sup_kappa, w_peak = hinf_norm(*psi)
    sup_kappa = min(sup_kappa, 1.0)
    # Winding-number condition on det(G2~ G1).
    AF2, BG2, CG2, DG2 = g2.right
    adjoint = (-AF2.T, -CG2.T, BG2.T, DG2.T)          # G2~(s) = G2(-s)^T
    A, B, C, D = _series(g1.right, adjoint)
    holds, wno = _winding_condition(A, B, C, D, n_antistable=g2.n)
    gap = sup_kappa if holds else 1.0
    return {"gap": float(gap), "chordal_sup": float(sup_kappa), "peak_frequency": w_peak,
            "winding_number": wno, "condition_holds": bool(holds)}


def _winding_condition(A, B, C, D, n_antistable):
    """(holds, winding number) of det Phi, Phi = C (sI - A)^-1 B + D square.

    A has ``n_antistable`` eigenvalues in the open right half plane and the
    rest in the open left half plane (Phi = G2~ G1).
    """
    smin = np.linalg.svd(D, compute_uv=False).min()
    if smin < AXIS_TOLERANCE:
        return False, None                       # det Phi(j inf) = 0
    if A.shape[0] == 0:
        return True, 0
    Ax = A - B @ np.linalg.solve(D, C)
    zeros = np.linalg.eigvals(Ax)
    scale = 1.0 + np.abs(zeros)
    if np.any(np.abs(zeros.real) < AXIS_TOLERANCE * scale):
        return False, None                       # det Phi(jw) = 0 for some finite w
    wno = int(n_antistable - np.count_nonzero(zeros.real > 0.0))
    return wno == 0, wno


def nugap(P1, P2):
    """Vinnicombe nu-gap delta_nu(P1, P2), a float in [0, 1].

    Parameters
    ----------
    P1, P2 : control.StateSpace or control.TransferFunction (continuous
        time, stable or not, any number of inputs and outputs, the same for
        both), a 2-D array (static gain), or :class:`GraphSymbols`.
        A StateSpace realisation must be stabilisable and detectable (no
        hidden unstable mode).

    Returns
    -------
    float
        sup_w kappa(P1(jw), P2(jw)) when the winding-number condition holds,
        else 1.0. See the module docstring for the method.

    Raises
    ------
    NuGapError
        Unsupported type, discrete time, NaN entries, mismatched dimensions,
        a realisation with hidden unstable modes.
    """
    return nugap_details(P1, P2)["gap"]


def chordal_distance(X, Y):
    """Pointwise chordal distance kappa(X, Y) of two complex matrices of equal shape (p, m)."""
    X = np.atleast_2d(np.asarray(X, dtype=complex))
    Y = np.atleast_2d(np.asarray(Y, dtype=complex))
    p, m = X.shape
    left = _inv_sqrt_herm(np.eye(p) + Y @ Y.conj().T)
    right = _inv_sqrt_herm(np.eye(m) + X.conj().T @ X)
    return float(np.linalg.norm(left @ (Y - X) @ right, 2))


def _inv_sqrt_herm(R):
    w, V = np.linalg.eigh(R)
    return (V / np.sqrt(w)) @ V.conj().T


def closed_loop(A, B, C, D, K):
    """Realisation of [P; I](I + K P)^-1 [K, I] for u = -K y, static K (m, p).

    Returns
    -------
    (A_cl, B_cl, C_cl, D_cl) : inputs p + m, outputs p + m.
    """
    p, m = D.shape
    W = np.linalg.inv(np.eye(m) + K @ D)
    WKC = W @ K @ C
    A_cl = A - B @ WKC
    KI = np.hstack([K, np.eye(m)])
    B_cl = B @ W @ KI
    C_cl = np.vstack([C - D @ WKC, -WKC])
    D_cl = np.vstack([D @ W, W]) @ KI
    return A_cl, B_cl, C_cl, D_cl


def stability_margin(P, K):
    """Generalised stability margin b_{P,K} of the loop u = -K y (Eq. 43), in [0, 1].

    Parameters
    ----------
    P : StateSpace, TransferFunction, 2-D array or Realisation, p outputs, m inputs
    K : array (m, p), static feedback gain; for the paper's state feedback
        u = -F x use P = (sE - A)^-1 B with C = I and K = F.

    Returns
    -------
    float
        1 / ||[P; I](I + K P)^-1 [K, I]||_inf if the closed loop of this
        realisation is stable, else 0.0.
    """
    A, B, C, D = P.matrices if isinstance(P, Realisation) else _as_state_space(P, "P")
    p, m = D.shape
    K = np.atleast_2d(np.asarray(K, dtype=float))
    if K.shape != (m, p):
        raise NuGapError(f"K: must have shape {(m, p)} (inputs x outputs of P), got {K.shape}")
    if not np.all(np.isfinite(K)):
        raise NuGapError("K: holds NaN or infinite entries")
    if abs(np.linalg.det(np.eye(m) + K @ D)) < 1e-14:
        return 0.0                                 # ill-posed loop
    A_cl, B_cl, C_cl, D_cl = closed_loop(A, B, C, D, K)
    if not _hurwitz(A_cl):
        return 0.0
    norm, _ = hinf_norm(A_cl, B_cl, C_cl, D_cl)
    return float(1.0 / norm) if math.isfinite(norm) and norm > 0 else 0.0
