"""Common quadratic Lyapunov function over a grid (Shin, Lemma 1, Eq. 7).

Find P = P^T > 0 with A_k^T P + P A_k < 0 for every grid matrix A_k. The LMI
is homogeneous in P, so it is normalised as the SDP

    minimise t   subject to   I <= P <= kappa I,   A_k^T P + P A_k <= t I   (all k)

(cvxpy, CLARABEL, fallback SCS); a common P exists with condition number
<= kappa iff t* < 0. The states are first scaled, A_s = S A S^-1 with
S = diag(1/10 m/s, 1/0.1 rad, 1/(1 rad/s), 1/0.1 rad) for [V, alpha, q, theta]
(stability and the existence of a common P are invariant under this
similarity; it only conditions the problem). The answer is not taken from
the solver's word: ``feasible`` is true only if numpy's eigenvalues confirm
max_k lambda_max(A_k^T P + P A_k) < 0 and lambda_min(P) > 0 for the returned P
(in the scaled coordinates; ``P`` in the result is mapped back to SI,
P_SI = S^T P S). Identical matrices are solved once. When some A_k is not
Hurwitz no P can exist; the SDP is then skipped and the result says why.
"""
import time
import warnings

import cvxpy as cp
import numpy as np

DEFAULT_SCALING = np.array([1.0 / 10.0, 1.0 / 0.1, 1.0, 1.0 / 0.1])
DEFAULT_KAPPA = 1e6


def common_lyapunov(A, scaling=DEFAULT_SCALING, kappa=DEFAULT_KAPPA, solver="CLARABEL"):
    """Lemma 1 over a stack of matrices; returns a JSON-ready dict.

    Parameters
    ----------
    A : array (K, n, n)
    scaling : (n,), diagonal of S (module docstring); None for no scaling
    kappa : float, bound on the condition number of P

    Returns
    -------
    dict: feasible (bool), reason, t (SDP optimum), max_eig_lyapunov (max over k of
    lambda_max(A_k^T P + P A_k), scaled coordinates), min_eig_P, cond_P, P (SI, n x n list),
    n_matrices, n_distinct, n_not_hurwitz, solver, status, time_s
    """
    start = time.perf_counter()
    A = np.asarray(A, dtype=float)
    K, n, _ = A.shape
    S = np.diag(scaling) if scaling is not None else np.eye(n)
    As = np.einsum("ij,kjl,lm->kim", S, A, np.linalg.inv(S))
    distinct = np.unique(np.round(As, 12).reshape(K, -1), axis=0).reshape(-1, n, n)
    max_re = np.linalg.eigvals(distinct).real.max(axis=1)
    out = {"n_matrices": int(K), "n_distinct": int(distinct.shape[0]), "n_not_hurwitz": int(np.sum(max_re >= 0.0)),
           "kappa": kappa, "scaling": None if scaling is None else list(map(float, scaling))}
    if out["n_not_hurwitz"]:
        out.update(feasible=False, reason=f"{out['n_not_hurwitz']} grid matrices are not Hurwitz; "
                                          f"no common Lyapunov function can exist", t=None, P=None,
                   solver=None, status="skipped", time_s=time.perf_counter() - start)
        return out
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    I = np.eye(n)
    cons = [P >> I, P << kappa * I]
    cons += [Ak.T @ P + P @ Ak << t * I for Ak in distinct]
    prob = cp.Problem(cp.Minimize(t), cons)
    status, used = None, None
    for s in (solver, "SCS"):
        try:
            with warnings.catch_warnings():      # accuracy is judged by the eigenvalue check below
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=s)
            status, used = prob.status, s
        except cp.error.SolverError as err:
            status, used = f"solver_error: {str(err).splitlines()[0] if str(err) else ''}", s
        if status in ("optimal", "optimal_inaccurate"):
            break
    out.update(solver=used, status=status, time_s=time.perf_counter() - start)
    if P.value is None:
        out.update(feasible=False, reason=f"SDP status {status}", t=None, P=None)
        return out
    Pv = 0.5 * (P.value + P.value.T)
    lyap = np.einsum("kji,jl->kil", distinct, Pv) + np.einsum("ij,kjl->kil", Pv, distinct)
    max_eig = float(np.linalg.eigvalsh(lyap).max())
    eigP = np.linalg.eigvalsh(Pv)
    feasible = bool(max_eig < 0.0 and eigP.min() > 0.0)
    out.update(feasible=feasible, t=float(t.value), max_eig_lyapunov=max_eig, min_eig_P=float(eigP.min()),
               cond_P=float(eigP.max() / eigP.min()) if eigP.min() > 0 else None,
               P=(S.T @ Pv @ S).tolist(),
               reason="P verified by eigenvalues" if feasible else
               f"no P with condition number <= {kappa:g}: best max eigenvalue of A^T P + P A is {max_eig:.3g}")
    return out
