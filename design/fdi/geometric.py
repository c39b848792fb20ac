"""Geometric LPV fault detection and isolation filter bank.

Implements Section 3 and Appendix A of Szaszi, Marcos, Balas, Bokor, "LPV
Detection Filter Design for a Boeing 747-100/200 Aircraft"
(``../shared/seeds/003_e650e4efadef59ba.txt``) for any affine LPV model

    x' = A(rho) x + B(rho) u + sum_j L_j(rho) v_j,   y = C x (+ D u),
    A(rho) = A_0 + sum_i rho_i A_i  (same for B, L_j),  C, D constant,

over a box of parameters (file format: :mod:`design.fdi.affine_lpv`). One filter
per fault f_i, blind to every other fault (a bank for complete isolation):

1. ``Lbar_i = sum_{j != i} sum_l Im L_{j,l}`` and ``L_i = sum_l Im L_{i,l}``.
2. PVCAISA (Proposition 3): ``W^0 = Lbar_i``,
   ``W^{k+1} = Lbar_i + sum_{l=0..N} A_l (W^k ∩ Ker C)``  -> W_i*.
3. PVUOSA (Proposition 3): ``S^0 = W* + Ker C``,
   ``S^{k+1} = W* + (∩_l A_l^-1 S^k) ∩ Ker C``  -> S_i*.
4. Solvability (Proposition 4): ``S_i* ∩ L_i = 0`` for every i, otherwise
   :class:`IsolationError` naming the faults.
5. ``D_0(rho) = D_00 + sum rho_i D_0i`` with ``(A_l + D_0l C) S* ⊆ S*`` for
   every l (minimum-norm solution, only its S*-perp part matters), so
   ``(A(rho) + D_0(rho) C) S* ⊆ S*`` for every rho.
6. ``P``: rows an orthonormal basis of S*^perp (the projection X -> X/S*);
   ``H`` with ``Ker HC = Ker C + S*`` (``H = Vbar^T C^+``, Eq. 39, Vbar a basis
   of (Ker C + S*)^perp); ``M`` the solution of ``M P = H C`` (``M = H C P^T``).
7. ``A0(rho) = P (A(rho) + D_0(rho) C) P^T`` (the induced map on X/S*),
   ``F(rho) = P B(rho)`` (``+ G(rho) D`` when D != 0).
8. ``D_1(rho) = D_10 + sum rho_i D_1i`` from the vertex LMI of Eq. 16:
   ``X > 0``, ``(A0 + D_1 M)^T X + X (A0 + D_1 M) + 2 a X < 0`` at the 2^N
   vertices (a = decay rate), linearised by ``K_l = X D_1l`` (Eq. 44) and
   solved with cvxpy (CLARABEL, SCS as fallback).
9. ``N = A0 + D_1 M``, ``G = P D_0 + D_1 H``; the residual generator is
   ``w' = N(rho) w - G(rho) y + F(rho) u``, ``r = M w - H y``.

With ``e = P x - w`` one has exactly (for any time variation of rho)
``e' = N(rho) e + P L_i(rho) v_i``, ``r = -M e``: the other faults are gone
because ``P L_j = 0``.

Checks after solving (a design that fails any of them raises
:class:`FDIDesignError`): the LMI matrices re-evaluated from the assembled N
and X have negative eigenvalues at every vertex; N(rho) is Hurwitz at every
vertex and on a dense grid of the box; ``P L_j ≈ 0``, ``M P = H C`` and the
invariance of S* hold to the rank tolerance of :mod:`design.fdi.subspaces`.

Residual normalisation: the steady-state gain from a constant fault v_i to
the residual at frozen rho is ``g(rho) = M N(rho)^-1 P L_i(rho)`` (q x k_i).
The file format has constant M and H, so the output is rescaled once, at a
reference rho (default: the model file's optional ``reference_rho``, e.g. the
trim point, else the centre of the box): ``r <- g(rho_ref)^+ r``, which
gives a residual with one component per fault input whose DC gain to its own
fault is the identity at rho_ref. Away from rho_ref the gain is reported (min
and max over the grid) but not corrected: a parameter-dependent M would be
needed for pointwise normalisation and the format does not carry one.

Errata of the printed Appendix A are shown in :mod:`design.fdi.examples` and
``tests/test_fdi_geometric.py``.
"""
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from design.fdi import subspaces as ss
from design.fdi.affine_lpv import affine_eval, box_grid, box_vertices, load_model
from design.fdi.filter_bank import BANK_FORMAT, BANK_VERSION

LMI_MARGIN = 1e-4
"""Strictness margin of the LMI, relative to the size s = sum_l ||A0_l|| + 2 a of
the problem: ``... + 2 a X <= -LMI_MARGIN * s * I`` with ``X >= I`` (so solver
tolerances of ~1e-8 cannot turn a returned solution into a non-certificate)."""

CHECK_RTOL = 100 * ss.RANK_RTOL
"""Relative size under which the algebraic consistency checks (P L_j = 0,
M P = H C, invariance of S*) pass; above it the design is rejected."""


class FDIDesignError(ValueError):
    """The filter bank cannot be designed or fails its checks; one-line message."""


class IsolationError(FDIDesignError):
    """Proposition 4 fails: some fault meets the unobservability subspace of the others."""


# ------------------------------------------------------------ geometric algorithms

def fault_subspace(L):
    """Sum of the images of the affine terms of a fault direction.

    Parameters
    ----------
    L : array (N+1, n, k), coefficients L_0..L_N

    Returns
    -------
    array (n, d), orthonormal basis of sum_l Im L_l
    """
    L = np.asarray(L, dtype=float)
    return ss.subspace_sum(*[ss.image(Ll) for Ll in L], n=L.shape[1])


def pvcaisa(A, C, L, return_history=False):
    """Minimal parameter-varying (C, A)-invariant subspace containing Im L (Proposition 3).

    ``W^0 = L``, ``W^{k+1} = L + sum_l A_l (W^k ∩ Ker C)``, iterated until the
    dimension stops growing (at most n steps).

    Parameters
    ----------
    A : array (N+1, n, n), affine coefficients A_0..A_N
    C : array (p, n)
    L : array (n, k), spanning matrix of the subspace to contain

    Returns
    -------
    W : array (n, d), orthonormal basis; with ``return_history`` also the list of dims.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[1]
    Lb = ss.image(L) if np.size(L) else np.zeros((n, 0))
    ker_c = ss.kernel(C)
    W = Lb
    dims = [W.shape[1]]
    for _ in range(n + 1):
        WK = ss.intersection(W, ker_c)
        W_new = ss.subspace_sum(Lb, *[ss.apply(Al, WK) for Al in A], n=n)
        dims.append(W_new.shape[1])
        if W_new.shape[1] == W.shape[1]:
            W = W_new
            break
        W = W_new
    return (W, dims) if return_history else W


def pvuosa(A, C, W, return_history=False):
    """Minimal parameter-varying unobservability subspace containing W* (Proposition 3).

    ``S^0 = W* + Ker C``, ``S^{k+1} = W* + (∩_l A_l^-1 S^k) ∩ Ker C``, iterated
    until the dimension stops shrinking (at most n steps).

    Parameters
    ----------
    A : array (N+1, n, n)
    C : array (p, n)
    W : array (n, d), basis of the minimal PV (C, A)-invariant subspace (from :func:`pvcaisa`)

    Returns
    -------
    S : array (n, s), orthonormal basis; with ``return_history`` also the list of dims.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[1]
    ker_c = ss.kernel(C)
    S = ss.subspace_sum(W, ker_c, n=n)
    dims = [S.shape[1]]
    for _ in range(n + 1):
        inv = ss.intersection(*[ss.inverse_image(Al, S) for Al in A])
        S_new = ss.subspace_sum(W, ss.intersection(inv, ker_c), n=n)
        dims.append(S_new.shape[1])
        if S_new.shape[1] == S.shape[1]:
            S = S_new
            break
        S = S_new
    return (S, dims) if return_history else S


def unobservability_subspace(A, C, L):
    """``(W*, S*)``: the minimal PV (C,A)-invariant and unobservability subspaces containing Im L."""
    W = pvcaisa(A, C, L)
    return W, pvuosa(A, C, W)


@dataclass
class IsolationAnalysis:
    """Subspaces of one filter of the bank (Proposition 4).

    Attributes
    ----------
    fault : str, the fault the filter detects
    others : list of str, the faults it must ignore
    L_own : (n, d_i) basis of L_i;  L_others : (n, d) basis of Lbar_i
    W_star, S_star : bases; overlap : basis of S* ∩ L_i (empty if solvable)
    """
    fault: str
    others: list
    L_own: np.ndarray
    L_others: np.ndarray
    W_star: np.ndarray
    S_star: np.ndarray
    overlap: np.ndarray

    @property
    def solvable(self):
        return self.overlap.shape[1] == 0


def isolation_analysis(model):
    """Proposition 4 for every fault of ``model``: list of :class:`IsolationAnalysis`."""
    n = model.n_states
    spaces = {f.name: fault_subspace(f.L) for f in model.faults}
    out = []
    for f in model.faults:
        others = [g.name for g in model.faults if g.name != f.name]
        Lbar = ss.subspace_sum(*[spaces[o] for o in others], n=n)
        W, S = unobservability_subspace(model.A, model.C, Lbar)
        out.append(IsolationAnalysis(f.name, others, spaces[f.name], Lbar,
                                     ss.canonical_basis(W), ss.canonical_basis(S),
                                     ss.intersection(S, spaces[f.name])))
    return out


def check_isolation(model):
    """Raise :class:`IsolationError` (one line naming the faults) unless every fault can be isolated."""
    analyses = isolation_analysis(model)
    bad = [a for a in analyses if not a.solvable]
    if bad:
        if len(model.faults) == 1:
            raise IsolationError(f"detection impossible: fault '{bad[0].fault}' lies in the unobservable "
                                 f"subspace S* (dim S* ∩ L = {bad[0].overlap.shape[1]}), Proposition 4")
        names = ", ".join(f"'{a.fault}'" for a in bad)
        detail = "; ".join(f"'{a.fault}' vs {', '.join(repr(o) for o in a.others)}: dim(S* ∩ L) = "
                           f"{a.overlap.shape[1]}" for a in bad)
        raise IsolationError(f"isolation impossible for fault{'s' if len(bad) > 1 else ''} {names}: "
                             f"the direction meets the smallest unobservability subspace S* containing the "
                             f"other faults (Proposition 4, S* ∩ L != 0; {detail})")
    return analyses


# ------------------------------------------------------------ filter matrices

def _pinv(M, scale):
    """Pseudo-inverse with the rank decision of :mod:`design.fdi.subspaces` relative to ``scale``."""
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    keep = s > ss.RANK_RTOL * scale if scale > 0 else np.zeros_like(s, dtype=bool)
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


def invariance_gain(A, C, S):
    """Minimum-norm ``D_l`` with ``(A_l + D_l C) S ⊆ S`` for each affine term (Eq. 36-37).

    Solves ``P D_l (C S) = -P A_l S`` (P an annihilator of S) by
    ``D_l = -P^T P A_l S (C S)^+``; this is exact because S is (C, A_l)-invariant
    (``A_l (S ∩ Ker C) ⊆ S``), which PVUOSA guarantees.

    Parameters
    ----------
    A : array (N+1, n, n); C : array (p, n); S : array (n, s) orthonormal basis

    Returns
    -------
    D0 : array (N+1, n, p)
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[1]
    p = C.shape[0]
    if S.shape[1] == 0:
        return np.zeros((A.shape[0], n, p))
    Pp = ss.annihilator(S, n)
    CS_pinv = _pinv(C @ S, np.linalg.norm(C, 2))
    return np.stack([-(Pp.T @ (Pp @ Al @ S)) @ CS_pinv for Al in A])


def output_mixing(C, S):
    """H with ``Ker H C = Ker C + S`` (Eq. 39): ``H = Vbar^T C^+``.

    Parameters
    ----------
    C : array (p, n); S : array (n, s)

    Returns
    -------
    H : array (q, p), q = n - dim(Ker C + S); rows independent, ``H C = Vbar^T``.
    """
    n = C.shape[1]
    Vbar = ss.canonical_basis(ss.orth_complement(ss.subspace_sum(ss.kernel(C), S, n=n)))
    return Vbar.T @ _pinv(C, np.linalg.norm(C, 2))


@dataclass
class FilterDesign:
    """One residual generator of the bank and everything that led to it.

    Arrays with a leading (N+1) axis are affine coefficients in rho.

    Attributes
    ----------
    fault, insensitive_to : names
    W_star, S_star : (n, .) bases;  P : (k, n);  H : (q, p);  M : (q, k)
    D0 : (N+1, n, p);  A0 : (N+1, k, k) (the paper's A_0(rho));  D1 : (N+1, k, q);  X : (k, k)
    N : (N+1, k, k);  G : (N+1, k, p);  F : (N+1, k, m);  J : (q, m)  (raw, un-normalised outputs)
    output_map : (r, q), the normalisation (identity when not normalised)
    checks, dc_gain, lmi : dicts of figures
    """
    fault: str
    insensitive_to: list
    W_star: np.ndarray
    S_star: np.ndarray
    P: np.ndarray
    H: np.ndarray
    M: np.ndarray
    D0: np.ndarray
    A0: np.ndarray
    D1: np.ndarray = None
    X: np.ndarray = None
    N: np.ndarray = None
    G: np.ndarray = None
    F: np.ndarray = None
    J: np.ndarray = None
    output_map: np.ndarray = None
    checks: dict = field(default_factory=dict)
    dc_gain: dict = field(default_factory=dict)
    lmi: dict = field(default_factory=dict)

    @property
    def order(self):
        return self.P.shape[0]

    @property
    def M_out(self):
        return self.output_map @ self.M

    @property
    def H_out(self):
        return self.output_map @ self.H

    @property
    def J_out(self):
        return self.output_map @ self.J


def quotient_pieces(model, analysis):
    """Steps 5-7: D0, P, H, M and A0(rho) for one filter (before the LMI).

    Returns
    -------
    FilterDesign with D1, X, N, G, F still unset.
    """
    S = analysis.S_star
    n = model.n_states
    P = ss.canonical_basis(ss.orth_complement(S, n)).T
    H = output_mixing(model.C, S)
    M = H @ model.C @ P.T
    D0 = invariance_gain(model.A, model.C, S)
    A0 = np.stack([P @ (Al + D0l @ model.C) @ P.T for Al, D0l in zip(model.A, D0)])
    if H.shape[0] == 0:
        raise FDIDesignError(f"filter for fault '{analysis.fault}': Ker C + S* is the whole state space, "
                             f"no output combination is blind to the other faults")
    return FilterDesign(analysis.fault, analysis.others, analysis.W_star, S, P, H, M, D0, A0)


def assemble(design, D1, model):
    """Step 9: N, G, F (and J when D != 0) from D1 (array (N+1, k, q)); returns ``design`` updated."""
    D1 = np.asarray(D1, dtype=float)
    design.D1 = D1
    design.N = design.A0 + D1 @ design.M
    design.G = np.stack([design.P @ D0l for D0l in design.D0]) + D1 @ design.H
    design.F = np.stack([design.P @ Bl for Bl in model.B]) + design.G @ model.D
    design.J = design.H @ model.D
    if design.output_map is None:
        design.output_map = np.eye(design.H.shape[0])
    return design


# ------------------------------------------------------------ LMI (Eq. 16)

def _normalized_box(rho_min, rho_max):
    c = 0.5 * (np.asarray(rho_min, float) + np.asarray(rho_max, float))
    h = 0.5 * (np.asarray(rho_max, float) - np.asarray(rho_min, float))
    return c, h


MAX_PARAMETERS = 12
"""Most scheduling parameters a design takes: 2^12 = 4096 LMI vertices, and the check grid has at least
3 points per parameter (3^12 = 531441 points; 22 parameters asked for 3^22, a 234 GiB allocation)."""
MAX_LMI_ROWS = 100_000
"""Most scalar rows of one vertex LMI, vertices x n(n+1)/2 with n the number of states (the filter order is at
most n). Measured on 2 cores: 19 states and 16 vertices (3040 rows) 37 s for two filters, FASER (5 states,
512 vertices, 7680 rows) 3 s; the limit is about 20 minutes; 30 states over 512 vertices would be 238080."""


def lmi_rows(n_vertices, n):
    """Scalar rows of the vertex LMI: n_vertices blocks of the symmetric n x n."""
    return n_vertices * n * (n + 1) // 2


def check_design_size(model):
    """Refuse, before any work, a model whose design would not end: FDIDesignError naming what is too large."""
    p, n = model.n_parameters, model.n_states
    if p > MAX_PARAMETERS:
        raise FDIDesignError(f"model: {p} scheduling parameters give 2^{p} = {2 ** p} LMI vertices and a check "
                             f"grid of 3^{p} points; the limit is {MAX_PARAMETERS} parameters "
                             f"({2 ** MAX_PARAMETERS} vertices)")
    rows = lmi_rows(2 ** p, n)
    if rows > MAX_LMI_ROWS:
        raise FDIDesignError(f"model: {n} states over {2 ** p} vertices: the vertex LMI would have {rows} scalar rows "
                             f"({2 ** p} x {n}*{n + 1}/2); the limit is {MAX_LMI_ROWS} (about 20 minutes on 2 cores)")


def stabilizing_gain(A0, M, rho_min, rho_max, decay_rate=0.0, solver=None, log=None, label="filter"):
    """Affine ``D1(rho)`` and ``X`` from the vertex LMI of Eq. 16 (Eqs. 43-46).

    Solved in normalised parameters ``delta_i = (rho_i - c_i)/h_i`` in [-1, 1]
    (c the centre, h the half-width of the box; better conditioned when the
    ranges differ by orders of magnitude) with ``K_l = X D1_l``::

        minimise  t + (||K_0 M||_F + sum_{l>=1} ||X A0_l + K_l M||_F) / s
        s.t.      I <= X <= t I,
                  (X A0_v + K_v M) + (.)^T + 2 a X <= -LMI_MARGIN * s * I   at every vertex v,

    s = sum_l ||A0_l|| (normalised terms) + 2 a, so margin and weights scale
    with the dynamics. The objective is a choice among the feasible gains (the paper
    asks only for feasibility): t keeps X well conditioned; ``K_0 M`` keeps
    the central gain small; ``X A0_l + K_l M = X N_l`` is zero exactly when the
    l-th parameter drops out of N(rho), so the filter is made as
    parameter-independent as the output map allows (which also makes its
    steady-state gain, and so the normalisation, vary less over the box).

    Parameters
    ----------
    A0 : array (N+1, k, k);  M : array (q, k);  rho_min, rho_max : arrays (N,)
    decay_rate : float >= 0, a (1/s in the model's time unit)
    solver : cvxpy solver name, default CLARABEL (then SCS)
    log : text stream, optional: a line saying what is solved and how big before the solve, and its time after
    label : str, what the LMI is for (in the log lines)

    Returns
    -------
    D1 : array (N+1, k, q) in the original parameters;  X : array (k, k);  info : dict
    """
    import cvxpy as cp
    A0 = np.asarray(A0, dtype=float)
    T, k, _ = A0.shape
    q = M.shape[0]
    c, h = _normalized_box(rho_min, rho_max)
    At = np.empty_like(A0)
    At[0] = A0[0] + np.tensordot(c, A0[1:], axes=1)
    At[1:] = h[:, None, None] * A0[1:]
    s = sum(np.linalg.norm(a, 2) for a in At) + 2.0 * decay_rate
    if s == 0.0:
        s = 1.0
    X = cp.Variable((k, k), symmetric=True)
    K = [cp.Variable((k, q)) for _ in range(T)]
    t = cp.Variable()
    E = [X @ At[l] + K[l] @ M for l in range(T)]
    I = np.eye(k)
    # all 2^N vertex LMIs as one batched PSD constraint on an (n_vertices, k, k)
    # expression: vertex weights [1, delta] times the stacked E_l + E_l^T. cvxpy
    # compiles this ~40x faster than 2^N separate constraints.
    weights = np.hstack([np.ones((2 ** (T - 1), 1)), box_vertices(-np.ones(T - 1), np.ones(T - 1))])
    sym = cp.vstack([cp.vec(E[l] + E[l].T, order="C") for l in range(T)])            # (T, k*k)
    const = cp.reshape(cp.vec(2.0 * decay_rate * X + LMI_MARGIN * s * I, order="C"), (1, k * k), order="C")
    vertex = cp.reshape(weights @ sym + np.ones((weights.shape[0], 1)) @ const, (weights.shape[0], k, k),
                        order="C")
    cons = [X >> I, X << t * I, cp.constraints.PSD(-vertex)]
    spread = cp.norm(K[0] @ M, "fro") + sum(cp.norm(E[l], "fro") for l in range(1, T))
    prob = cp.Problem(cp.Minimize(t + spread / s), cons)
    solvers = [solver] if solver else ["CLARABEL", "SCS"]
    n_vertices = 2 ** (T - 1)
    if log is not None:
        log.write(f"{label}: vertex LMI (Eq. 16): {n_vertices} vertices of {k}x{k}, {lmi_rows(n_vertices, k)} scalar "
                  f"rows, {k * (k + 1) // 2 + T * k * q + 1} unknowns; solving with {' then '.join(solvers)} ...\n")
        log.flush()
    status, used, t0 = None, None, time.perf_counter()
    for name in solvers:
        try:
            prob.solve(solver=name, canon_backend=cp.SCIPY_CANON_BACKEND)
        except (cp.error.SolverError, ValueError):
            continue
        status, used = prob.status, name
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE, cp.UNBOUNDED):
            break          # a definite answer; only errors and inaccurate failures try the next solver
    if log is not None:
        log.write(f"{label}: {status} ({used}) in {time.perf_counter() - t0:.2f} s\n")
        log.flush()
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or X.value is None:
        raise FDIDesignError(f"LMI (Eq. 16) infeasible (status {status}) at decay rate {decay_rate:g}: "
                             f"no affine D1(rho) makes A0(rho) + D1(rho) M quadratically stable over the "
                             f"{2 ** (T - 1)} vertices")
    Xv = 0.5 * (X.value + X.value.T)
    Dt = np.stack([np.linalg.solve(Xv, Kl.value) for Kl in K])
    D1 = np.empty_like(Dt)
    D1[1:] = Dt[1:] / h[:, None, None]
    D1[0] = Dt[0] - np.tensordot(c, D1[1:], axes=1)
    info = {"status": status, "solver": used, "decay_rate": float(decay_rate), "t": float(t.value),
            "margin": LMI_MARGIN * s,
            "n_vertices": 2 ** (T - 1)}
    return D1, Xv, info


# ------------------------------------------------------------ checks

def lmi_vertex_eigenvalues(N, X, rho_min, rho_max, decay_rate=0.0):
    """Largest eigenvalue of ``N_v^T X + X N_v + 2 a X`` at every vertex (array (2^N,)); < 0 certifies."""
    V = box_vertices(rho_min, rho_max)
    Nv = N[0] + np.tensordot(V, N[1:], axes=1)
    L = np.transpose(Nv, (0, 2, 1)) @ X + X @ Nv + 2.0 * decay_rate * X
    return np.linalg.eigvalsh(0.5 * (L + np.transpose(L, (0, 2, 1))))[:, -1]


def spectral_abscissa(N, rhos):
    """``max Re eig N(rho)`` at each row of ``rhos`` (array (G, Np)) -> array (G,)."""
    Ng = N[0] + np.tensordot(rhos, N[1:], axes=1)
    return np.linalg.eigvals(Ng).real.max(axis=1)


def check_points(rho_min, rho_max, budget=20000, n_random=1000, seed=0):
    """Vertices, a tensor grid and uniform random points of the box (array (G, Np))."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(rho_min, float), np.asarray(rho_max, float)
    pts = [box_vertices(lo, hi), box_grid(lo, hi, budget)]
    if lo.size:
        pts.append(lo + rng.random((n_random, lo.size)) * (hi - lo))
    return np.concatenate(pts)


def dc_gains(design, model, rhos):
    """Raw steady-state gains ``M N(rho)^-1 P L_i(rho)`` at each rho (array (G, q, k_i))."""
    L = model.fault(design.fault).L
    PL = np.einsum("kn,tnj->tkj", design.P, L)
    Ng = design.N[0] + np.tensordot(rhos, design.N[1:], axes=1)
    PLg = PL[0] + np.tensordot(rhos, PL[1:], axes=1)
    return design.M @ np.linalg.solve(Ng, PLg)


def _check_algebra(design, model):
    """Decoupling and invariance identities; raises FDIDesignError if any fails."""
    P, S = design.P, design.S_star
    worst = 0.0
    for g in model.faults:
        if g.name == design.fault:
            continue
        for Ll in g.L:
            nl = np.linalg.norm(Ll, 2)
            if nl > 0:
                worst = max(worst, np.linalg.norm(P @ Ll, 2) / nl)
    inv = 0.0
    for Al, D0l in zip(model.A, design.D0):
        Acl = Al + D0l @ model.C
        scale = np.linalg.norm(Al, 2) + np.linalg.norm(D0l, 2) * np.linalg.norm(model.C, 2)
        if scale > 0 and S.shape[1]:
            inv = max(inv, np.linalg.norm(P @ Acl @ S, 2) / scale)
    mp = np.linalg.norm(design.M @ P - design.H @ model.C, 2) / max(np.linalg.norm(design.H @ model.C, 2), 1e-300)
    design.checks.update({"static_leakage": worst, "invariance_residual": inv, "MP_minus_HC": mp})
    for key, val in (("P L_j (other faults)", worst), ("invariance of S*", inv), ("M P = H C", mp)):
        if val > CHECK_RTOL:
            raise FDIDesignError(f"filter for fault '{design.fault}': {key} fails, relative error {val:.2e} "
                                 f"> {CHECK_RTOL:.0e} (numerically ill-conditioned model)")


def _normalize(design, model, reference_rho):
    """Set ``design.output_map = g(rho_ref)^+`` (unit DC gain to the own fault at rho_ref); returns g(rho_ref)."""
    g_ref = dc_gains(design, model, reference_rho[None, :])[0]
    Nref = affine_eval(design.N, reference_rho)
    L = model.fault(design.fault).L
    PLref = design.P @ affine_eval(L, reference_rho)
    scale = np.linalg.norm(design.M, 2) * np.linalg.norm(np.linalg.inv(Nref), 2) * np.linalg.norm(PLref, 2)
    sv = np.linalg.svd(g_ref, compute_uv=False)
    if sv.size < g_ref.shape[1] or sv[-1] <= ss.RANK_RTOL * max(scale, 1e-300):
        raise FDIDesignError(f"filter for fault '{design.fault}': its steady-state gain to its own fault is "
                             f"rank deficient at the reference rho {reference_rho.tolist()} (the fault shows "
                             f"only in transients); design without normalisation (--no-normalize)")
    design.output_map = np.linalg.pinv(g_ref)
    return g_ref


def _summarize_gain(G):
    """min/max of the diagonal and max |off-diagonal| of stacked square gains (G, k, k)."""
    k = G.shape[1]
    diag = np.stack([G[:, i, i] for i in range(k)], axis=1)
    off = G - np.einsum("gi,ij->gij", diag, np.eye(k))
    return {"min": diag.min(axis=0).tolist(), "max": diag.max(axis=0).tolist(),
            "max_abs_offdiagonal": float(np.abs(off).max()) if k > 1 else 0.0}


# ------------------------------------------------------------ the bank

def design_filter(model, analysis, decay_rate=0.0, normalize=True, reference_rho=None, solver=None,
                  points=None, log=None):
    """Design and check the residual generator of one fault (steps 5-9 and the checks).

    Parameters
    ----------
    model : AffineLPVModel
    analysis : IsolationAnalysis of that fault (solvable)
    decay_rate : float >= 0, guaranteed decay rate of N(rho) (Eq. 16 with ``+ 2 a X``)
    normalize : bool, rescale the residual to unit DC gain at ``reference_rho``
    reference_rho : array (N,), default the model file's ``reference_rho`` if given, else the centre of the box
    solver : cvxpy solver name or None
    points : array (G, N) of check points, default :func:`check_points`
    log : text stream for the LMI's size and time (see :func:`stabilizing_gain`), optional

    Returns
    -------
    FilterDesign
    """
    if not analysis.solvable:
        raise IsolationError(f"fault '{analysis.fault}' cannot be isolated (S* ∩ L != 0)")
    lo, hi = model.rho_min, model.rho_max
    if reference_rho is not None:
        ref = np.asarray(reference_rho, dtype=float)
    elif model.reference_rho is not None:
        ref = np.asarray(model.reference_rho, dtype=float)
    else:
        ref = 0.5 * (lo + hi)
    design = quotient_pieces(model, analysis)
    D1, X, info = stabilizing_gain(design.A0, design.M, lo, hi, decay_rate, solver, log=log,
                                   label=f"filter '{design.fault}'")
    try:
        assemble(design, D1, model)
    except np.linalg.LinAlgError as err:
        raise FDIDesignError(f"filter for fault '{design.fault}': {err}") from None
    design.X = X
    design.lmi = info
    _check_algebra(design, model)
    # re-verify the certificate from the assembled N (original parameters) and X
    xeig = np.linalg.eigvalsh(X)
    lmi_eigs = lmi_vertex_eigenvalues(design.N, X, lo, hi, decay_rate)
    if xeig[0] <= 0 or np.max(lmi_eigs) >= 0:
        raise FDIDesignError(f"filter for fault '{design.fault}': the LMI certificate fails re-verification "
                             f"(min eig X {xeig[0]:.3e}, max vertex LMI eig {np.max(lmi_eigs):.3e}; "
                             f"solver {info['solver']} status {info['status']})")
    pts = check_points(lo, hi) if points is None else points
    abscissa = spectral_abscissa(design.N, pts)
    if np.max(abscissa) >= 0 or (decay_rate > 0 and np.max(abscissa) > -decay_rate * (1 - 1e-6)):
        raise FDIDesignError(f"filter for fault '{design.fault}': N(rho) has an eigenvalue with real part "
                             f"{np.max(abscissa):.3e} on the check grid (decay rate asked {decay_rate:g})")
    design.checks.update({"min_eig_X": float(xeig[0]), "cond_X": float(xeig[-1] / xeig[0]),
                          "max_vertex_lmi_eig": float(np.max(lmi_eigs)),
                          "max_real_eig_N": float(np.max(abscissa)), "n_check_points": int(len(pts))})
    g_raw_ref = dc_gains(design, model, ref[None, :])[0]
    if normalize:
        _normalize(design, model, ref)
    G = np.einsum("rq,gqj->grj", design.output_map, dc_gains(design, model, pts))
    design.dc_gain = {"reference_rho": ref.tolist(), "normalized": bool(normalize),
                      "raw_at_reference": g_raw_ref.tolist(),
                      "at_reference": (design.output_map @ g_raw_ref).tolist()}
    if G.shape[1] == G.shape[2]:
        design.dc_gain["over_box"] = _summarize_gain(G)
    return design


def balance_states(model):
    """Diagonal state scaling (powers of 2, so exact) that balances A(rho) over the box.

    ``x = T x~`` with ``T = diag(d)`` from ``scipy.linalg.matrix_balance`` of
    ``sum_l |A~_l|`` (A~_l the terms in normalised parameters). Models in
    physical units (m, m/s, rad) have entries spread over many decades; rank
    decisions relative to ``||A||`` are then made on balanced data. The filter
    (N, G, F, M, H, X) does not depend on the state coordinates; only P, the
    bases and D0 do, and :func:`design_filter_bank` maps them back.

    Returns
    -------
    d : array (n,), the scaling;  scaled : AffineLPVModel in the coordinates x~ = x / d
    """
    import copy
    import scipy.linalg
    c, h = _normalized_box(model.rho_min, model.rho_max)
    mag = np.abs(model.A[0] + np.tensordot(c, model.A[1:], axes=1)) + np.tensordot(h, np.abs(model.A[1:]), axes=1)
    if not np.any(mag):
        return np.ones(model.n_states), model
    _, (d, _) = scipy.linalg.matrix_balance(mag, permute=False, separate=True)
    scaled = copy.copy(model)
    scaled.A = model.A * d[None, None, :] / d[None, :, None]
    scaled.B = model.B / d[None, :, None]
    scaled.C = model.C * d[None, :]
    scaled.faults = [type(f)(f.name, f.L / d[None, :, None]) for f in model.faults]
    return d, scaled


def _unscale(design, d):
    """Map a design made on the balanced model back to the original state coordinates."""
    design.P = design.P / d[None, :]
    design.S_star = ss.canonical_basis(d[:, None] * design.S_star) if design.S_star.shape[1] else design.S_star
    design.W_star = ss.canonical_basis(d[:, None] * design.W_star) if design.W_star.shape[1] else design.W_star
    design.D0 = design.D0 * d[None, :, None]
    design.checks["state_scaling"] = d.tolist()
    return design


def design_filter_bank(model, decay_rate=0.0, normalize=True, reference_rho=None, solver=None, progress=True,
                       balance=True, log=None):
    """Design the whole bank: one filter per fault, each blind to all other faults.

    Parameters
    ----------
    model : AffineLPVModel (see :func:`design.fdi.affine_lpv.load_model`)
    decay_rate, normalize, reference_rho, solver : see :func:`design_filter`
    progress : bool, progress bar on stderr
    balance : bool, design on the state-balanced model (:func:`balance_states`), default True
    log : text stream for each filter's LMI size and solve time, optional

    Returns
    -------
    list of FilterDesign, in the order of ``model.faults``, in the model's own state coordinates

    Raises
    ------
    IsolationError (Proposition 4 fails), FDIDesignError (LMI infeasible, failed checks, a model too large:
    :func:`check_design_size`, before any work).
    """
    from design.common.progress import ProgressBar
    check_design_size(model)
    if not np.isfinite(decay_rate) or decay_rate < 0:
        raise FDIDesignError(f"decay_rate: must be a finite number >= 0, got {decay_rate}")
    if reference_rho is not None:
        ref = np.asarray(reference_rho, dtype=float).reshape(-1)
        if ref.size != model.n_parameters or not np.all(np.isfinite(ref)):
            raise FDIDesignError(f"reference_rho: expected {model.n_parameters} finite values, got {ref.tolist()}")
        if np.any(ref < model.rho_min) or np.any(ref > model.rho_max):
            raise FDIDesignError(f"reference_rho: {ref.tolist()} is outside the parameter box")
        reference_rho = ref
    d, work = balance_states(model) if balance else (np.ones(model.n_states), model)
    analyses = check_isolation(work)
    pts = check_points(model.rho_min, model.rho_max)
    designs = []
    # progress only on a terminal, so a failing CLI run leaves exactly one line on stderr
    bar = ProgressBar(len(analyses), "fdi filters", stream=sys.stderr if progress and sys.stderr.isatty() else None)
    with bar:
        for a in analyses:
            designs.append(_unscale(design_filter(work, a, decay_rate, normalize, reference_rho, solver, pts,
                                                  log=log), d))
            bar.update()
    return designs


def _residual_names(design):
    r = design.output_map.shape[0]
    return [f"r_{design.fault}"] if r == 1 else [f"r_{design.fault}_{i}" for i in range(r)]


def bank_to_dict(designs, model, options=None):
    """The filter bank file (JSON-ready dict) for ``designs`` (see :mod:`design.fdi.filter_bank`)."""
    filters = []
    for d in designs:
        entry = {
            "fault": d.fault, "insensitive_to": list(d.insensitive_to), "order": d.order,
            "residual_names": _residual_names(d),
            "N": d.N.tolist(), "G": d.G.tolist(), "F": d.F.tolist(),
            "M": d.M_out.tolist(), "H": d.H_out.tolist(), "X": d.X.tolist(),
            "P": d.P.tolist(), "S_star": d.S_star.tolist(),
            "decay_rate": d.lmi.get("decay_rate"),
            "dc_gain": d.dc_gain, "checks": d.checks,
            "lmi": {k: v for k, v in d.lmi.items()},
            "construction": {"A0": d.A0.tolist(), "D0": d.D0.tolist(), "D1": d.D1.tolist(),
                             "M_raw": d.M.tolist(), "H_raw": d.H.tolist(),
                             "output_map": d.output_map.tolist()},
        }
        if model.has_D and np.any(model.D):
            entry["J"] = d.J_out.tolist()
        # P L_i(rho): the own fault as seen by the filter (e' = N e + P L_i v_i, r = -M e), so
        # users can evaluate the frozen-rho DC gain M N(rho)^-1 P L_i(rho) pointwise (FilterBank.dc_gain)
        entry["PL"] = np.einsum("kn,tnj->tkj", d.P, model.fault(d.fault).L).tolist()
        filters.append(entry)
    return {
        "format": BANK_FORMAT, "version": BANK_VERSION,
        "description": "Geometric LPV FDI filter bank (Szaszi, Marcos, Balas, Bokor): one residual per fault, "
                       "blind to all other faults; w' = N(rho) w - G(rho) y + F(rho) u, r = M w - H y",
        "parameters": [{"name": nm, "min": float(lo), "max": float(hi)}
                       for nm, lo, hi in zip(model.parameter_names, model.rho_min, model.rho_max)],
        "states": list(model.states), "inputs": list(model.inputs), "outputs": list(model.outputs),
        "filters": filters,
        "created_by": {"tool": "design.fdi.geometric", "command": "python -m design fdi",
                       "model_file": _file_name(model.source.get("path")), "model_sha256": model.source.get("sha256"),
                       "model_description": model.description,
                       "options": dict(options or {}),
                       "rank_rtol": ss.RANK_RTOL, "lmi_margin": LMI_MARGIN},
    }


def _file_name(path):
    """The model file's name without its folder (the bank is embedded in FMUs: no absolute path, see sha256)."""
    return None if path is None else os.path.basename(path)


# ------------------------------------------------------------ command line
