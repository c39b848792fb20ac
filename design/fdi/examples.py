"""Example models and simulation for the geometric LPV FDI filters.

* :data:`APPENDIX_MODEL_PATH`: the worked example of the FDI paper's Appendix A
  (Eq. 31 with lambda = -2, nu = 1, omega = 0.5) in the affine LPV model
  format, copied from ``../shared/data/fdi/appendix_example.json`` (the paper
  gives no parameter range; that file chooses [0, 1]).
* :func:`printed_appendix_filters`: the filters exactly as printed in Eq. 48
  (and the gains of Eqs. 38, 47), transcribed from the paper **only** so tests
  can show which of them are wrong. Never use them as a design.
* :func:`paper_gain_filters`: the filters the algorithm assembles from the
  paper's own printed gains D1 (Eq. 47), i.e. what Eq. 48 should have read.
* :func:`random_solvable_model`: random affine LPV models with a known answer
  (W*, S* of every filter) built in hidden coordinates, for tests and
  benchmarks of any number of parameters.
* :func:`simulate_open_loop`: plant + filter bank with scipy ``solve_ivp``.

Paper naming vs bank naming: the paper's filter ``w_1`` has ``Ker P_1 = S_1*``
(the subspace containing L_1), so it is blind to f1 and detects f2; ``w_2``
is blind to f2 and detects f1. In a bank file the filter for fault ``f1`` is
the paper's ``w_2`` and the filter for ``f2`` is the paper's ``w_1``.
"""
import os

import numpy as np

from design.fdi.affine_lpv import AffineLPVModel, Fault, affine_eval, box_vertices, load_model

APPENDIX_MODEL_PATH = os.path.join(os.path.dirname(__file__), "data", "appendix_example.json")


def appendix_model():
    """The Appendix A example as an :class:`AffineLPVModel` (rho in [0, 1])."""
    return load_model(APPENDIX_MODEL_PATH)


# Eq. 48 as printed (paper's w_1 detects f2, w_2 detects f1); Eq. 38, 47 gains.
PRINTED_D0 = {
    # D0^1 (Eq. 38) is printed as a constant matrix
    "w1": [[[2, 0], [0, 0], [0, 0]], [[0, 0], [0, 0], [0, 0]]],
    # D0^2 printed as [0 0; 0 1; 0 -0.5] + rho [0 0; 0 -rho; 0 -rho]: the inner
    # "rho" makes it quadratic in rho, contradicting Eq. 37 (a misprint); the
    # affine reading [0 0; 0 -1; 0 -1] is used here.
    "w2": [[[0, 0], [0, 1], [0, -0.5]], [[0, 0], [0, -1], [0, -1]]],
}
PRINTED_D1 = {
    "w1": [[[0.5593], [-1.0932]], [[-1.0], [-1.0]]],      # Eq. 47, D_1^1
    "w2": [[[-1.5]], [[0.0]]],                             # Eq. 47, D_1^2
}


def printed_appendix_filters():
    """Eq. 48 exactly as printed, as a filter bank dict (format of :mod:`design.fdi.filter_bank`).

    ``w' = N(rho) w - G(rho) y + F u``, ``r = M w - H y``; the printed
    ``- [1.5 0] y`` of the second filter means ``G = [1.5 0]``.
    """
    w1 = {"fault": "f2", "paper_name": "w_1",
          "N": [[[0.5593, 0.5000], [-1.0932, -1.0000]], [[-1, 0], [-1, 0]]],
          "G": [[[0.5593, 0], [-1.0932, 0]], [[-1, 0], [-1, 0]]],
          "F": [[[0, 1], [0, 0]], [[0, 0], [0, 0]]],
          "M": [[1, 0]], "H": [[0, 1]]}
    w2 = {"fault": "f1", "paper_name": "w_2",
          "N": [[[-3.5]], [[0.0]]],
          "G": [[[1.5, 0]], [[0, 0]]],
          "F": [[[1, 0]], [[0, 0]]],
          "M": [[1]], "H": [[1, 0]]}
    return {"parameters": [{"name": "rho", "min": 0.0, "max": 1.0}], "filters": [w2, w1]}


def paper_gain_filters(model=None):
    """The bank the algorithm assembles with the paper's printed gains D1 (Eq. 47).

    Subspaces, P, H, M, D0 and A0(rho) come from the algorithm
    (:func:`design.fdi.geometric.quotient_pieces`); only D1 is the printed one.
    The P of the algorithm equals the printed P_i (Eq. 35), so the printed D1
    applies without a change of coordinates.

    Returns
    -------
    list of FilterDesign (order of the model's faults: f1 then f2)
    """
    from design.fdi.geometric import assemble, isolation_analysis, quotient_pieces
    model = model or appendix_model()
    designs = []
    for a in isolation_analysis(model):
        d = quotient_pieces(model, a)
        key = "w2" if a.fault == "f1" else "w1"
        assemble(d, np.array(PRINTED_D1[key], dtype=float), model)
        designs.append(d)
    return designs


# ------------------------------------------------------------ random models

def _random_orthogonal(rng, n):
    Q, R = np.linalg.qr(rng.standard_normal((n, n)))
    return Q * np.sign(np.diag(R))


def random_solvable_model(n_parameters, seed=0, fault_dims=(2, 1), n_free=2, n_free_outputs=1,
                          n_inputs=2, coupling=0.5, stability_margin=0.5):
    """A random affine LPV model whose isolation problem is solvable, with the known answer.

    Built in hidden coordinates z = [l_1, k_1, l_2, k_2, ..., e] and rotated by a
    random orthogonal T (x = T z), outputs mixed by a random orthogonal R:

    * fault j acts on the block l_j (dimension ``fault_dims[j]``; with 2 its
      direction turns with rho: L_{j,0} and L_{j,1} span the block);
    * C measures every l_j and the first ``n_free_outputs`` of the free
      states e, not the hidden states k_j, so Ker C = span{k_j, e_unmeasured};
    * every A_l maps k_j into span{l_j, k_j}; all other entries are random.

    Then for the filter of fault i: W_i* = sum_{j != i} l_j and
    S_i* = W_i* + span{k_j : j != i} (generically), and S_i* ∩ L_i = 0.
    Parameter ranges are random with magnitudes from 1e-2 to 1e3 (to exercise
    scaling); A_0 is shifted so A(rho) is stable on a grid of the box.

    Parameters
    ----------
    n_parameters : int >= 0
    seed : int
    fault_dims : tuple of int (1 or 2 each), one per fault

    Returns
    -------
    model : AffineLPVModel;  truth : dict with "W_star", "S_star" (dict fault -> basis in x) and "T"
    """
    from design.fdi.geometric import spectral_abscissa
    from design.fdi.affine_lpv import box_grid
    rng = np.random.default_rng(seed)
    nf = len(fault_dims)
    blocks, idx = [], 0
    for d in fault_dims:
        blocks.append((list(range(idx, idx + d)), idx + d))
        idx += d + 1
    e_idx = list(range(idx, idx + n_free))
    n = idx + n_free
    meas = [i for lj, _ in blocks for i in lj] + e_idx[:n_free_outputs]
    p = len(meas)
    Cz = np.zeros((p, n))
    Cz[np.arange(p), meas] = 1.0
    Np = n_parameters
    mags = 10.0 ** rng.uniform(-2, 3, Np)
    lo = mags * rng.uniform(-1.0, 0.5, Np)
    hi = lo + mags * rng.uniform(0.5, 1.5, Np)
    half = 0.5 * (hi - lo)
    Az = rng.standard_normal((Np + 1, n, n)) / np.sqrt(n)
    Az[1:] *= coupling / (half[:, None, None] * max(Np, 1) ** 0.5)
    for lj, kj in blocks:
        keep = lj + [kj]
        mask = np.ones(n, dtype=bool)
        mask[keep] = False
        Az[:, mask, kj] = 0.0
    Bz = rng.standard_normal((Np + 1, n, n_inputs))
    Bz[1:] *= coupling / (half[:, None, None] * max(Np, 1) ** 0.5)
    Lz = []
    for j, (lj, _) in enumerate(blocks):
        L = np.zeros((Np + 1, n, 1))
        L[0, lj, 0] = rng.standard_normal(len(lj)) + 1.0
        if Np:
            if len(lj) > 1:
                L[1, lj, 0] = rng.standard_normal(len(lj)) / half[0]
            else:
                L[1, lj, 0] = 0.3 / half[0]
        elif len(lj) > 1:
            raise ValueError("fault_dims: a 2-dimensional fault needs at least one parameter")
        Lz.append(L)
    T = _random_orthogonal(rng, n)
    R = _random_orthogonal(rng, p)
    A = np.einsum("ij,tjk,lk->til", T, Az, T)
    B = np.einsum("ij,tjk->tik", T, Bz)
    C = R @ Cz @ T.T
    lo_hi = (lo, hi)
    pts = np.concatenate([box_vertices(*lo_hi), box_grid(*lo_hi, budget=2000)])
    shift = spectral_abscissa(A, pts).max() + stability_margin
    A[0] -= max(shift, 0.0) * np.eye(n)
    faults = [Fault(f"f{j + 1}", np.einsum("ij,tjk->tik", T, Lz[j])) for j in range(nf)]
    model = AffineLPVModel([f"rho{i + 1}" for i in range(Np)], lo, hi,
                           [f"x{i + 1}" for i in range(n)], [f"u{i + 1}" for i in range(n_inputs)],
                           [f"y{i + 1}" for i in range(p)], A, B, C, np.zeros((p, n_inputs)), faults,
                           f"random solvable affine LPV model (seed {seed}, {Np} parameters)")
    W_star, S_star = {}, {}
    for i in range(nf):
        cols_w = [c for j, (lj, _) in enumerate(blocks) if j != i for c in lj]
        cols_s = cols_w + [kj for j, (_, kj) in enumerate(blocks) if j != i]
        W_star[f"f{i + 1}"] = T[:, cols_w]
        S_star[f"f{i + 1}"] = T[:, cols_s]
    return model, {"W_star": W_star, "S_star": S_star, "T": T}


# ------------------------------------------------------------ simulation

def simulate_open_loop(model, bank, t_end, rho_fn, u_fn, v_fn, x0=None, n_out=2001,
                       rtol=1e-11, atol=1e-13, method="DOP853"):
    """Simulate plant + filter bank: ``x' = A x + B u + sum L_j v_j``, ``y = C x + D u``, bank on (rho, y, u).

    Parameters
    ----------
    model : AffineLPVModel
    bank : FilterBank or filter bank dict
    t_end : float, s
    rho_fn, u_fn : callables t -> array (N,), array (m,)
    v_fn : callable t -> array (sum of fault widths,), the fault signals stacked in model order
    x0 : array (n,), default zeros; the filters start at w = P x0 when P is known, else 0

    Returns
    -------
    dict with t (T,), x (T, n), w (T, n_w), r (T, n_r), rho (T, N), v (T, nv), y (T, p)
    """
    from scipy.integrate import solve_ivp
    from design.fdi.filter_bank import FilterBank
    fb = bank if isinstance(bank, FilterBank) else FilterBank(bank)
    n = model.n_states
    Ls = [f.L for f in model.faults]
    Lall = np.concatenate(Ls, axis=2)             # (N+1, n, nv)
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, float)
    w0 = fb.initial_state(x0) if fb.P is not None else np.zeros(fb.n_w)
    D = model.D

    def rhs(t, z):
        x, w = z[:n], z[n:]
        rho, u, v = rho_fn(t), u_fn(t), v_fn(t)
        xd = affine_eval(model.A, rho) @ x + affine_eval(model.B, rho) @ u + affine_eval(Lall, rho) @ v
        y = model.C @ x + D @ u
        wd, _ = fb.derivatives(rho, w, y, u)
        return np.concatenate((xd, wd))

    t_eval = np.linspace(0.0, t_end, n_out)
    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate((x0, w0)), method=method, t_eval=t_eval,
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"simulate_open_loop: {sol.message}")
    X, W = sol.y[:n].T, sol.y[n:].T
    rhos = np.array([rho_fn(t) for t in sol.t]).reshape(len(sol.t), -1)
    us = np.array([u_fn(t) for t in sol.t]).reshape(len(sol.t), -1)
    vs = np.array([v_fn(t) for t in sol.t]).reshape(len(sol.t), -1)
    Y = X @ model.C.T + us @ D.T
    R = np.array([fb.derivatives(rh, w, y, u)[1] for rh, w, y, u in zip(rhos, W, Y, us)])
    return {"t": sol.t, "x": X, "w": W, "r": R, "rho": rhos, "u": us, "v": vs, "y": Y}


def smooth_signal(rng, n_channels, amplitude=1.0, n_terms=4, f_max=1.0):
    """A random smooth signal t -> array (n_channels,): sums of sinusoids (frequencies up to f_max Hz)."""
    f = rng.uniform(0.05, f_max, (n_channels, n_terms))
    ph = rng.uniform(0, 2 * np.pi, (n_channels, n_terms))
    a = rng.standard_normal((n_channels, n_terms)) * amplitude / np.sqrt(n_terms)

    def signal(t):
        return np.sum(a * np.sin(2 * np.pi * f * t + ph), axis=1)
    return signal


def box_trajectory(rng, rho_min, rho_max, f_max=0.5):
    """A smooth t -> rho(t) that sweeps the box (stays strictly inside, reaches 95 % of each half-width)."""
    lo, hi = np.asarray(rho_min, float), np.asarray(rho_max, float)
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    N = lo.size
    f = rng.uniform(0.1, f_max, (N, 2))
    ph = rng.uniform(0, 2 * np.pi, (N, 2))

    def rho(t):
        s = 0.5 * np.sin(2 * np.pi * f[:, 0] * t + ph[:, 0]) + 0.5 * np.sin(2 * np.pi * f[:, 1] * t + ph[:, 1])
        return c + 0.95 * h * s
    return rho


# ------------------------------------------------------------ Appendix A reproduction

def appendix_report(decay_rate=0.5, plot_path=None, seed=0):
    """Reproduce Appendix A: print subspaces, P, H, M, gains, filters; simulate printed vs designed filters.

    Parameters
    ----------
    decay_rate : float, for the designed bank
    plot_path : str or None, PNG of residuals (printed Eq. 48 vs corrected vs designed)

    Returns
    -------
    dict bank label -> dict fault -> {"own", "leak", "fault_free"}: relative residual sizes
    (leak and fault_free relative to the response to the own fault).
    """
    from design.fdi.geometric import bank_to_dict, design_filter_bank, isolation_analysis, quotient_pieces
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    model = appendix_model()
    print("Appendix A (lambda=-2, nu=1, omega=0.5, rho in [0, 1]); bank filter 'f1' = paper w_2, 'f2' = paper w_1")
    for a in isolation_analysis(model):
        d = quotient_pieces(model, a)
        print(f"filter for {a.fault}: W* = span{a.W_star.T.tolist()}  S* = span{a.S_star.T.tolist()}  "
              f"S* ∩ L = dim {a.overlap.shape[1]}")
        print(f"  P = {d.P.tolist()}  H = {d.H.tolist()}  M = {d.M.tolist()}")
        print(f"  A0(rho) = {d.A0[0].tolist()} + rho {d.A0[1].tolist()}")
    designs = design_filter_bank(model, decay_rate=decay_rate, progress=False)
    for d in designs:
        print(f"designed '{d.fault}' (decay rate {decay_rate}): D1 = {d.D1[0].tolist()} + rho {d.D1[1].tolist()}; "
              f"N = {d.N[0].tolist()} + rho {d.N[1].tolist()}; G = {d.G[0].tolist()} + rho {d.G[1].tolist()}")
    corrected = paper_gain_filters(model)
    for d in corrected:
        d.X = np.eye(d.order)
        print(f"Eq. 48 corrected (printed D1) '{d.fault}': N = {d.N[0].tolist()} + rho {d.N[1].tolist()}; "
              f"G = {d.G[0].tolist()} + rho {d.G[1].tolist()}; F = {d.F[0].tolist()}")
    banks = {"Eq. 48 as printed": printed_appendix_filters(),
             "Eq. 48 corrected (printed D1)": bank_to_dict(corrected, model),
             f"designed (decay {decay_rate})": bank_to_dict(designs, model)}
    rng = np.random.default_rng(seed)
    rho = box_trajectory(rng, model.rho_min, model.rho_max)
    u = smooth_signal(rng, 2)
    fs = smooth_signal(rng, 2)
    signals = {"no fault": lambda t: np.zeros(2),
               "f1 only": lambda t: np.array([0.5 + fs(t)[0], 0.0]),
               "f2 only": lambda t: np.array([0.0, 0.5 + fs(t)[1]])}
    sims = {b: {c: simulate_open_loop(model, bank, 20.0, rho, u, v) for c, v in signals.items()}
            for b, bank in banks.items()}
    table = {}
    for b, cases in sims.items():
        table[b] = {}
        for k, f in enumerate(["f1", "f2"]):
            base = cases["no fault"]["r"][:, k]
            own = np.abs(cases[f"{f} only"]["r"][:, k] - base).max()
            other = "f2" if f == "f1" else "f1"
            leak = np.abs(cases[f"{other} only"]["r"][:, k] - base).max()
            table[b][f] = {"own": float(own), "leak": float(leak / own), "fault_free": float(np.abs(base).max() / own)}
        print(f"{b:34s} " + "  ".join(f"r_{f}: leak {v['leak']:.1e}, fault-free {v['fault_free']:.1e}"
                                      for f, v in table[b].items()))
    if plot_path:
        from design.fdi.plots import plot_residual_cases
        print("wrote", plot_residual_cases(sims, ["f1", "f2"], plot_path,
                                           "Appendix A: residuals with rho(t) sweeping [0, 1] and random inputs"))
    return table


if __name__ == "__main__":
    import argparse
    ap = argparse.ArgumentParser(description="Reproduce the FDI paper's Appendix A example")
    ap.add_argument("--decay-rate", type=float, default=0.5)
    ap.add_argument("--plot", default=os.path.join("build", "plots", "fdi_appendix_residuals.png"))
    args = ap.parse_args()
    appendix_report(args.decay_rate, args.plot)
