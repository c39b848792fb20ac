"""FDI filter bank files and their evaluator (NumPy only, so FMUs can import it).

File format (JSON, ``format: "fdi-filter-bank"``, version 1; see
``../shared/DESIGN.md``, "FDI filter bank file")::

    {
      "format": "fdi-filter-bank", "version": 1,
      "parameters": [{"name", "min", "max"}, ...],     the box the bank was designed for
      "states": [...], "inputs": [...], "outputs": [...],   names from the model file
      "filters": [
        {"fault": "f1",                  the fault this residual detects
         "N": [N0, ..., NN],             order x order, affine like A
         "G": [G0, ..., GN],             order x p
         "F": [F0, ..., FN],             order x m
         "M": M,                         q x order (constant)
         "H": H,                         q x p (constant)
         "X": X,                         order x order Lyapunov certificate:
                                         N(rho)^T X + X N(rho) + 2 decay_rate X < 0 at every vertex
         "J": J,                         q x m, ONLY when the model has D != 0 (r = M w - H y + J u)
         "P": P,                         order x n, w tracks P x (initialise w(0) = P x(0)); Ker P = S*
         "PL": [PL0, ..., PLN],          order x k_f, P L_f(rho): with e = P x - w exactly
                                         e' = N(rho) e + P L_f(rho) v_f and r = -M e
         "insensitive_to": [...], "residual_names": [...], "order": k, "decay_rate": a,
         "S_star": basis (n x dim), "dc_gain": {reference_rho, normalized, raw_at_reference,
         at_reference, over_box: {min, max, max_abs_offdiagonal}}, "checks": {...}, "lmi": {...},
         "construction": {A0, D0, D1, M_raw, H_raw, output_map}}
      ],
      "created_by": {...}                provenance: model file, sha256, options
    }

for the residual generators

    w_f' = N_f(rho) w_f - G_f(rho) y + F_f(rho) u,     r_f = M_f w_f - H_f y  (+ J_f u)

(Eqs. 14-15 of the FDI paper). :class:`FilterBank` evaluates the whole bank
with the filter states stacked in file order: one call per integration step,
no Python loop over filters.
"""
import json

import numpy as np

BANK_FORMAT = "fdi-filter-bank"
BANK_VERSION = 1


class FilterBankFileError(ValueError):
    """A malformed filter bank file; the message names the key."""


def _arr(value, key, shape=None, ndim=2):
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise FilterBankFileError(f"{key}: not a numeric array") from None
    if a.ndim != ndim:
        raise FilterBankFileError(f"{key}: expected {ndim} dimensions, got shape {a.shape}")
    if shape is not None:
        for k, (got, want) in enumerate(zip(a.shape, shape)):
            if want is not None and got != want:
                raise FilterBankFileError(f"{key}: expected shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise FilterBankFileError(f"{key}: contains NaN or infinite entries")
    return a


class FilterBank:
    """Stacked evaluator of an FDI filter bank.

    Parameters
    ----------
    bank : dict, the parsed filter bank file

    Attributes
    ----------
    faults : list of str, one per filter
    n_parameters, n_outputs (p), n_inputs (m) : int
    state_slices : list of slice, filter k's states in the stacked w
    residual_slices : list of slice, filter k's residuals in the stacked r
    residual_names : list of str, stacked
    n_w, n_r : int, sizes of the stacked state and residual
    """

    def __init__(self, bank):
        if not isinstance(bank, dict):
            raise FilterBankFileError("filter bank: expected a JSON object")
        for key in ("parameters", "filters"):
            if key not in bank:
                raise FilterBankFileError(f"{key}: missing key")
        params = bank["parameters"]
        if not isinstance(params, list):
            raise FilterBankFileError("parameters: expected a list of {name, min, max}")
        try:
            self.parameter_names = [str(p["name"]) for p in params]
            self.rho_min = np.array([float(p["min"]) for p in params])
            self.rho_max = np.array([float(p["max"]) for p in params])
        except (KeyError, TypeError, ValueError):
            raise FilterBankFileError("parameters: each entry needs name, min, max") from None
        T = len(params) + 1
        filters = bank["filters"]
        if not isinstance(filters, list) or not filters:
            raise FilterBankFileError("filters: expected a non-empty list")
        self.faults, self.state_slices, self.residual_slices, self.residual_names = [], [], [], []
        Ns, Gs, Fs, Ms, Hs, Js = [], [], [], [], [], []
        p = m = None
        iw = ir = 0
        for k, f in enumerate(filters):
            where = f"filters[{k}]"
            for key in ("fault", "N", "G", "F", "M", "H"):
                if not isinstance(f, dict) or key not in f:
                    raise FilterBankFileError(f"{where}.{key}: missing key")
            N = _arr(f["N"], f"{where}.N", (T, None, None), 3)
            nk = N.shape[1]
            if N.shape[2] != nk:
                raise FilterBankFileError(f"{where}.N: matrices must be square, got {N.shape[1:]}")
            G = _arr(f["G"], f"{where}.G", (T, nk, p), 3)
            F = _arr(f["F"], f"{where}.F", (T, nk, m), 3)
            p, m = G.shape[2], F.shape[2]
            M = _arr(f["M"], f"{where}.M", (None, nk))
            q = M.shape[0]
            H = _arr(f["H"], f"{where}.H", (q, p))
            J = _arr(f["J"], f"{where}.J", (q, m)) if f.get("J") is not None else np.zeros((q, m))
            self.faults.append(str(f["fault"]))
            names = f.get("residual_names") or ([f"r_{f['fault']}"] if q == 1
                                                 else [f"r_{f['fault']}_{i}" for i in range(q)])
            self.residual_names.extend(names)
            self.state_slices.append(slice(iw, iw + nk))
            self.residual_slices.append(slice(ir, ir + q))
            iw += nk
            ir += q
            Ns.append(N); Gs.append(G); Fs.append(F); Ms.append(M); Hs.append(H); Js.append(J)
        self.n_w, self.n_r = iw, ir
        self.n_parameters, self.n_outputs, self.n_inputs = T - 1, p, m
        self.N = np.zeros((T, iw, iw))
        self.M = np.zeros((ir, iw))
        for sw, sr, N, M in zip(self.state_slices, self.residual_slices, Ns, Ms):
            self.N[:, sw, sw] = N
            self.M[sr, sw] = M
        self.G = np.concatenate(Gs, axis=1)
        self.F = np.concatenate(Fs, axis=1)
        self.H = np.concatenate(Hs, axis=0)
        self.J = np.concatenate(Js, axis=0)
        self.PL = [(_arr(f["PL"], f"filters[{k}].PL", (T, sw.stop - sw.start, None), 3) if "PL" in f else None)
                   for k, (f, sw) in enumerate(zip(filters, self.state_slices))]
        self._M_blocks = Ms
        self.state_names = bank.get("states")
        self.input_names = bank.get("inputs")
        self.output_names = bank.get("outputs")
        self.P = None
        if all("P" in f for f in filters):
            self.P = np.concatenate([_arr(f["P"], f"filters[{k}].P", (None, None)) for k, f in enumerate(filters)])
        self._coef = np.ones(T)
        # one stacked affine operator [N | -G | F] acting on [w; y; u]
        self._NGF = np.concatenate([self.N, -self.G, self.F], axis=2)

    def derivatives(self, rho, w, y, u):
        """Right-hand side and residuals of the whole bank.

        Parameters
        ----------
        rho : array (N,), scheduling parameters (units of the model file)
        w : array (n_w,), stacked filter states
        y : array (p,), plant outputs
        u : array (m,), plant inputs

        Returns
        -------
        w_dot : array (n_w,)
        r : array (n_r,), stacked residuals
        """
        self._coef[1:] = rho
        z = np.concatenate((w, y, u))
        w_dot = self._coef @ (self._NGF @ z)
        r = self.M @ w - self.H @ y + self.J @ u
        return w_dot, r

    def initial_state(self, x0):
        """Filter states consistent with plant state x0 (w = P x0, so the residuals start at 0)."""
        if self.P is None:
            raise FilterBankFileError("filters[].P: missing key (needed for initial_state)")
        return self.P @ np.asarray(x0, dtype=float)

    def dc_gain(self, k, rho):
        """Frozen-parameter steady-state gain ``M N(rho)^-1 P L(rho)`` of residual ``k`` to its own fault.

        With ``e = P x - w``: ``e' = N e + P L v``, ``r = -M e`` (+ the normalisation
        already in M), so a constant fault v at frozen rho gives ``r = M N(rho)^-1 P L(rho) v``.
        Dividing the residual by this gain pointwise gives a fault estimate that is
        exact in steady state at every rho (the bank file's constant M only makes it
        exact at the reference rho). Needs the ``PL`` key.

        Returns
        -------
        array (q_k, k_f)
        """
        if self.PL[k] is None:
            raise FilterBankFileError(f"filters[{k}].PL: missing key (needed for dc_gain)")
        coef = np.concatenate(([1.0], np.asarray(rho, dtype=float)))
        N, _, _ = self.matrices_at(k, rho)
        PL = np.tensordot(coef, self.PL[k], axes=1)
        return self._M_blocks[k] @ np.linalg.solve(N, PL)

    def matrices_at(self, k, rho):
        """Frozen-parameter matrices (N, G, F) of filter ``k`` at ``rho``."""
        coef = np.concatenate(([1.0], np.asarray(rho, dtype=float)))
        sw = self.state_slices[k]
        return (np.tensordot(coef, self.N[:, sw, sw], axes=1),
                np.tensordot(coef, self.G[:, sw, :], axes=1),
                np.tensordot(coef, self.F[:, sw, :], axes=1))


def filter_bank_rhs(bank, rho, w, y, u):
    """``(w_dot, r)`` of a filter bank given as a dict or a :class:`FilterBank` (see there)."""
    if not isinstance(bank, FilterBank):
        bank = FilterBank(bank)
    return bank.derivatives(rho, w, y, u)


def load_filter_bank(path):
    """Read a filter bank JSON file and return a :class:`FilterBank`."""
    try:
        with open(path) as fh:
            d = json.load(fh)
    except OSError as err:
        raise FilterBankFileError(f"{path}: cannot read: {err.strerror}") from None
    except json.JSONDecodeError as err:
        raise FilterBankFileError(f"{path}: not valid JSON: {str(err).splitlines()[0]}") from None
    return FilterBank(d)
