"""The linear programme of Shin's method over the whole grid (Eqs. 48-50), and its infeasibility diagnosis.

Decision variables: phi_k in R^3 at every grid point (rows V, alpha, q of the
null-space term, Eq. 46), t (Eq. 49), and the smoothness bounds eps_V, eps_alpha
of the six parameterised elements (Eq. 50).

Constraints
-----------
* stability@k (every non-reference grid point k where the nonlinear model is
  taken as stable): linear rows in the characteristic-polynomial coefficients
  [a, b, c, d] = g_k [1, phi_k] (``rows``, built by :mod:`design.qlpv.methods`), and
  d_k <= t (Eq. 49, "d minimised"), with t bounded below by ``t_floor``
  (the largest d = det A of the reference Jacobians): minimising t then caps
  d at the physical value instead of driving det A_f down to the margin (a
  near-zero eigenvalue) when no reference point lies on the grid;
* jacobian@k (reference points): A_f equals the Jacobian (Eq. 21); phi_k = 0;
* smoothness (Eq. 50): for every element e in (a11, a12, a21, a22, a31, a32)
  and every pair of neighbouring grid points, the first-order finite
  difference of e in V and in alpha is bounded by eps_V,e and eps_alpha,e.
  The differences are normalised: element values by a scale s_e (largest
  |A_p| entry of that element over the grid), coordinates by the envelope
  ranges, so every eps is dimensionless ("change of the element, in units of
  s_e, per whole envelope"); optional hard caps eps <= cap (group
  max_slope[e, V|alpha]).

Objective (Eq. 48): w_t t / t_scale + sum_e (w_V eps_V,e + w_alpha eps_alpha,e)
+ w_tv sum_e (mean_edges |D_V e| + mean_edges |D_alpha e|). The last, total
variation term is an ADDITION to the paper (weight 0 gives Eq. 48 exactly):
with max-slope bounds only, every edge but the steepest is free and the LP
vertex wanders; the mean over all edges makes every edge count.

Infeasibility diagnosis (:func:`diagnose`)
------------------------------------------
1. Each stability@k is checked alone (3 variables; scipy/HiGHS). A point
   whose rows cannot hold whatever its neighbours do is a conflict by
   itself; a deletion filter over its rows names the rows that conflict.
2. Otherwise the conflict couples points (possible only through hard
   smoothness caps). An elastic LP gives every constraint group one slack
   (rows normalised to unit coefficient norm) and minimises their sum; at its
   optimum the dual multipliers are a Farkas certificate: the groups with a
   positive multiplier form an infeasible subsystem. A deletion filter over
   those groups (drop a group, re-solve, keep it dropped if still
   infeasible) leaves an irreducible infeasible set of groups (IIS).
"""
import contextlib
import ctypes
import math
import os
import sys
import warnings

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

ELEMENTS = (("a11", 0, 0), ("a12", 0, 1), ("a21", 1, 0), ("a22", 1, 1), ("a31", 2, 0), ("a32", 2, 1))
ELEMENT_NAMES = tuple(e[0] for e in ELEMENTS)
DIRECTIONS = ("V", "alpha")
DEFAULT_WEIGHTS = {"t": 1.0, "V": 1.0, "alpha": 1.0, "tv": 1.0}
DEFAULT_SOLVER = "CLARABEL"
FEASIBILITY_SOLVER = "HIGHS"
_OK = ("optimal", "optimal_inaccurate")


class LPInfeasibleError(ValueError):
    """The LP has no solution; ``conflicts`` lists the conflicting groups, the message is one line."""

    def __init__(self, message, conflicts):
        super().__init__(message)
        self.conflicts = conflicts


class ShinLP:
    """Data of the LP (shapes: N grid points, R stability rows).

    Parameters
    ----------
    grid_shape : (nV, nA); speeds (nV,), alphas (nA,): axes, m/s and rad
    A_p : (N, 4, 4); n : (N, 2), null-space vector (zero at reference points)
    g : (N, 4, 4), coefficient vectors, [a b c d] = g @ [1, phi]
    is_reference : (N,) bool
    rows : (N, R, 5), rows over [1, a, b, c, d] (each row >= 0), ``row_mask`` (N, R) bool, ``row_names`` (R,)
    weights : dict t, V, alpha, tv
    max_slope : dict {(element, direction): cap} of normalised hard caps
    element_floor : (6,), lower bounds of the element scales s_e (for elements that vanish on the grid)
    """

    def __init__(self, grid_shape, speeds, alphas, A_p, n, g, is_reference, rows, row_mask, row_names,
                 weights=None, max_slope=None, solver=DEFAULT_SOLVER, describe=None, element_floor=None,
                 t_floor=None):
        self.describe = describe
        self.shape = tuple(grid_shape)
        self.N = self.shape[0] * self.shape[1]
        self.A_p = np.asarray(A_p, dtype=float)
        self.n = np.asarray(n, dtype=float)
        self.g = np.asarray(g, dtype=float)
        self.is_reference = np.asarray(is_reference, dtype=bool)
        self.rows = np.asarray(rows, dtype=float)
        self.row_mask = np.asarray(row_mask, dtype=bool)
        self.row_names = tuple(row_names)
        self.weights = dict(DEFAULT_WEIGHTS, **(weights or {}))
        self.max_slope = dict(max_slope or {})
        for (e, d), v in self.max_slope.items():
            if e not in ELEMENT_NAMES or d not in DIRECTIONS or not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"max_slope: bad entry {(e, d)!r}: {v!r}")
        self.solver = solver
        # Rows in phi space: [1, phi] coefficients.
        G = np.concatenate([np.zeros((self.N, 1, 4)), self.g], axis=1)          # (N, 5, 4) over [1 a b c d]
        G[:, 0, 0] = 1.0
        self.rows_phi = np.einsum("nrm,nmk->nrk", self.rows, G)                   # (N, R, 4)
        norms = np.linalg.norm(self.rows_phi, axis=2)
        self.rows_phi_unit = self.rows_phi / np.where(norms > 0, norms, 1.0)[:, :, None]
        self.constrained = np.any(self.row_mask, axis=1) & ~self.is_reference
        self.edges, self.D = grid_differences(speeds, alphas)
        self.scale = element_scales(self.A_p, element_floor) if element_floor is not None else \
            element_scales(self.A_p, np.zeros(len(ELEMENTS)))
        ref_d = self.g[self.is_reference, 3, 0]
        floors = [float(np.max(ref_d))] if ref_d.size else []
        if t_floor is not None:
            floors.append(float(t_floor))
        self.t_floor = max(floors) if floors else None
        self.t_scale = abs(self.t_floor) if self.t_floor else 1.0
        self.ref_points = np.nonzero(self.is_reference)[0]

    # ------------------------------------------------------------------ groups
    def groups(self):
        """All constraint groups (ids)."""
        out = [("stability", int(k)) for k in np.nonzero(self.constrained)[0]]
        out += [("jacobian", int(k)) for k in self.ref_points]
        out += [("max_slope", e, d) for (e, d) in sorted(self.max_slope)]
        return out

    # ------------------------------------------------------------------ build
    def build(self, enforce=None, elastic=False, objective=True):
        """cvxpy problem; ``enforce`` = set of group ids kept (default all); ``elastic`` adds one slack per group.

        Returns (problem, variables dict, group -> list of constraints).
        """
        enforce = set(self.groups()) if enforce is None else set(enforce)
        N = self.N
        phi = cp.Variable((N, 3), name="phi")
        t = cp.Variable(name="t")
        eps = {d: cp.Variable(len(ELEMENTS), nonneg=True, name=f"eps_{d}") for d in DIRECTIONS}
        cons, by_group, slacks = [], {}, []

        def slack(gid):
            if not elastic:
                return 0.0
            s = cp.Variable(nonneg=True, name=f"s_{'_'.join(map(str, gid))}")
            slacks.append(s)
            return s

        # Stability rows (one group per point, vectorised when not elastic).
        stab_pts = [k for k in np.nonzero(self.constrained)[0] if ("stability", int(k)) in enforce]
        if stab_pts:
            P = np.asarray(stab_pts)
            M = self.row_mask[P]
            Q = self.rows_phi_unit[P]
            if elastic:
                s_stab = cp.Variable(len(P), nonneg=True, name="s_stability")
                slacks.append(s_stab)
            for r in range(Q.shape[1]):
                sel = np.nonzero(M[:, r])[0]
                if sel.size == 0:
                    continue
                expr = Q[sel, r, 0] + cp.sum(cp.multiply(Q[sel, r, 1:], phi[P[sel]]), axis=1)
                c = expr + (s_stab[sel] if elastic else 0.0) >= 0.0
                cons.append(c)
                for m, k in enumerate(P[sel]):
                    by_group.setdefault(("stability", int(k)), []).append((c, m))
            dcoef = self.g[P, 3, 0] + cp.sum(cp.multiply(self.g[P, 3, 1:], phi[P]), axis=1)
            cons.append(dcoef <= t)
        if self.t_floor is not None:
            cons.append(t >= self.t_floor)
        # Element values; references fixed to the Jacobian unless their group is dropped or elastic.
        refs = self.ref_points
        free_refs = [k for k in refs if ("jacobian", int(k)) not in enforce]
        use_delta = elastic or bool(free_refs)
        delta = cp.Variable((len(refs), len(ELEMENTS)), name="delta") if use_delta and refs.size else None
        if refs.size:
            cons.append(phi[refs] == 0.0)
        if delta is not None:
            for m, k in enumerate(refs):
                gid = ("jacobian", int(k))
                if gid in enforce:
                    if elastic:
                        s = slack(gid)
                        c1 = delta[m] <= s
                        c2 = -delta[m] <= s
                        cons += [c1, c2]
                        by_group[gid] = [(c1, None), (c2, None)]
                    else:
                        c = delta[m] == 0.0
                        cons.append(c)
                        by_group[gid] = [(c, None)]
            scatter = sp.csr_matrix((np.ones(len(refs)), (refs, np.arange(len(refs)))), shape=(N, len(refs)))
        tv = 0.0
        w = self.weights
        for e, (name, i, j) in enumerate(ELEMENTS):
            v = (self.A_p[:, i, j] + cp.multiply(self.n[:, j], phi[:, i])) / self.scale[e]
            if delta is not None:
                v = v + scatter @ delta[:, e] / self.scale[e]
            for d in DIRECTIONS:
                diff = self.D[d] @ v
                u = cp.Variable(self.edges[d].shape[0], nonneg=True, name=f"u_{name}_{d}")
                cons += [diff <= u, -diff <= u, u <= eps[d][e]]
                tv = tv + cp.sum(u) / max(u.size, 1)
                gid = ("max_slope", name, d)
                if gid in enforce:
                    c = eps[d][e] <= self.max_slope[(name, d)] + slack(gid)
                    cons.append(c)
                    by_group[gid] = [(c, None)]
        if elastic:
            total = cp.sum(slacks[0]) if slacks else 0.0
            for s in slacks[1:]:
                total = total + cp.sum(s)
            obj = cp.Minimize(total)
        elif objective:
            obj = cp.Minimize(w["t"] * t / self.t_scale + w["V"] * cp.sum(eps["V"]) + w["alpha"] * cp.sum(eps["alpha"])
                              + w["tv"] * tv)
        else:
            obj = cp.Minimize(0.0)
        variables = {"phi": phi, "t": t, "eps": eps, "delta": delta, "slacks": slacks}
        return cp.Problem(obj, cons), variables, by_group

    # ------------------------------------------------------------------ solve
    def solve(self):
        """Solve the LP; returns dict phi (N, 3), t, eps_V (6,), eps_alpha (6,), status, solver, objective.

        Raises LPInfeasibleError (with the diagnosis) when no solution exists.
        """
        prob, var, _ = self.build()
        status, used = self._solve(prob, self.solver)
        if status not in _OK:
            # Confirm with the simplex solver before diagnosing (interior point may stall).
            prob, var, _ = self.build()
            status, used = self._solve(prob, FEASIBILITY_SOLVER)
        if status not in _OK:
            if status in ("infeasible", "infeasible_inaccurate"):
                conflicts = self.diagnose()
                raise LPInfeasibleError(format_conflicts(conflicts, self, self.describe), conflicts)
            raise ValueError(f"lp: solver returned {status!r}")
        phi = np.asarray(var["phi"].value)
        phi[self.is_reference] = 0.0
        return {"phi": phi, "t": float(var["t"].value), "eps_V": np.asarray(var["eps"]["V"].value),
                "eps_alpha": np.asarray(var["eps"]["alpha"].value), "status": status, "solver": used,
                "objective": float(prob.value)}

    @staticmethod
    def _solve(prob, solver):
        try:
            with warnings.catch_warnings(), _quiet_stdout():   # inaccuracy: the status says it; HiGHS banner
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=solver)
        except cp.error.SolverError as err:
            return f"solver_error: {str(err).splitlines()[0] if str(err) else ''}", solver
        return prob.status, solver

    def feasible(self, enforce):
        prob, _, _ = self.build(enforce=enforce, objective=False)
        status, _ = self._solve(prob, FEASIBILITY_SOLVER)
        return status in _OK

    # ------------------------------------------------------------------ diagnosis
    def point_rows_feasible(self, k, rows=None):
        """Whether the stability rows of point k (a subset ``rows`` of row indices) can hold alone."""
        rows = np.nonzero(self.row_mask[k])[0] if rows is None else np.asarray(rows, dtype=int)
        if rows.size == 0:
            return True
        Q = self.rows_phi_unit[k, rows]
        res = linprog(np.zeros(3), A_ub=-Q[:, 1:], b_ub=Q[:, 0], bounds=[(None, None)] * 3, method="highs")
        return res.status == 0

    def point_iis(self, k):
        """Deletion filter over the rows of point k: indices of an irreducible infeasible row set."""
        keep = list(np.nonzero(self.row_mask[k])[0])
        for r in list(keep):
            trial = [q for q in keep if q != r]
            if not self.point_rows_feasible(k, trial):
                keep = trial
        return keep

    def diagnose(self, max_points=None):
        """Conflicting groups (list of dicts: groups, points, rows); see the module docstring."""
        conflicts = []
        for k in np.nonzero(self.constrained)[0]:
            if not self.point_rows_feasible(k):
                rows = self.point_iis(k)
                conflicts.append({"groups": [("stability", int(k))], "points": [int(k)],
                                  "rows": [self.row_names[r] for r in rows]})
                if max_points is not None and len(conflicts) >= max_points:
                    break
        if conflicts:
            return conflicts
        prob, var, by_group = self.build(elastic=True)
        status, _ = self._solve(prob, DEFAULT_SOLVER)
        if status not in _OK:
            status, _ = self._solve(prob, FEASIBILITY_SOLVER)
        candidates = []
        if status in _OK:
            scores = {}
            for gid, items in by_group.items():
                best = 0.0
                for c, m in items:
                    dv = c.dual_value
                    if dv is None:
                        continue
                    dv = np.abs(np.atleast_1d(dv))
                    best = max(best, float(dv[m] if m is not None else dv.max()))
                scores[gid] = best
            top = max(scores.values()) if scores else 0.0
            candidates = [gid for gid, s in scores.items() if s > 1e-6 * max(top, 1e-300)]
        if not candidates or self.feasible(candidates):
            candidates = self.groups()
        iis = list(candidates)
        for gid in list(iis):
            trial = [h for h in iis if h != gid]
            if not self.feasible(trial):
                iis = trial
        points = sorted({gid[1] for gid in iis if gid[0] in ("stability", "jacobian")})
        return [{"groups": iis, "points": points, "rows": []}]


@contextlib.contextmanager
def _quiet_stdout():
    """Silence file descriptor 1 (HiGHS prints a banner from C++ the first time it runs)."""
    try:
        sys.stdout.flush()
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):       # stdout replaced (captured): nothing to do
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            try:
                yield
            finally:
                _flush_c_stdout()              # the C-level buffer still holds the banner: into /dev/null
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def _flush_c_stdout():
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def element_scales(A_p, floor):
    """s_e = max(max over the grid of |A_p[:, i, j]|, floor_e) for the six elements; (6,)."""
    s = np.array([np.abs(np.asarray(A_p)[:, i, j]).max() for _, i, j in ELEMENTS])
    s = np.maximum(s, np.asarray(floor, dtype=float))
    if np.any(s <= 0.0):
        raise ValueError("element scale: an element is zero over the whole grid and has no floor")
    return s


def grid_differences(speeds, alphas):
    """Neighbour pairs and first-order difference operators of a speed-major (V, alpha) grid.

    Coordinates are normalised by the envelope ranges, so (D[d] @ v)[m] is
    (v[k'] - v[k]) / ((x_d[k'] - x_d[k]) / range_d) for edge m = (k, k').

    Returns
    -------
    edges : dict {"V": (mV, 2), "alpha": (mA, 2)} int arrays of flat indices
    D : dict of sparse (m_d, N) matrices
    """
    speeds, alphas = np.asarray(speeds, float), np.asarray(alphas, float)
    nV, nA = len(speeds), len(alphas)
    N = nV * nA
    idx = np.arange(N).reshape(nV, nA)
    edges = {"V": np.c_[idx[:-1].ravel(), idx[1:].ravel()],
             "alpha": np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()]}
    h = {"V": np.repeat(np.diff(speeds), nA) / (speeds[-1] - speeds[0]),
         "alpha": np.tile(np.diff(alphas), nV) / (alphas[-1] - alphas[0])}
    return edges, {d: _difference_matrix(edges[d], h[d], N) for d in DIRECTIONS}


def _difference_matrix(edges, h, N):
    m = edges.shape[0]
    r = np.arange(m)
    data = np.r_[-1.0 / h, 1.0 / h]
    return sp.csr_matrix((data, (np.r_[r, r], np.r_[edges[:, 0], edges[:, 1]])), shape=(m, N))


def group_label(gid, describe):
    """Human-readable name of a group id; ``describe(k)`` names grid point k."""
    if gid[0] == "stability":
        return f"stability rows at {describe(gid[1])}"
    if gid[0] == "jacobian":
        return f"Jacobian limit (Eq. 21) at reference {describe(gid[1])}"
    return f"max_slope[{gid[1]}, {gid[2]}]"


def format_conflicts(conflicts, lp, describe=None, limit=3):
    """One line naming the conflicting groups (and rows) of a diagnosis."""
    if describe is None:
        nA = lp.shape[1]

        def describe(k):
            return f"grid point (i={k // nA}, j={k % nA})"
    parts = []
    for c in conflicts[:limit]:
        names = "; ".join(group_label(g, describe) for g in c["groups"])
        if c["rows"]:
            names += f" (rows {', '.join(c['rows'])} conflict)"
        elif len(c["groups"]) == 1 and c["groups"][0][0] == "max_slope":
            names += " (alone: the element differences fixed by the data, Eq. 16 and the Jacobian limits, exceed it)"
        parts.append(names)
    more = f"; and {len(conflicts) - limit} more conflicting points" if len(conflicts) > limit else ""
    return f"lp: infeasible: {' | '.join(parts)}{more}"
