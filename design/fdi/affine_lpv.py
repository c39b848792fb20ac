"""Affine LPV model files: load, validate, evaluate.

The file format (JSON, see ``../shared/DESIGN.md``, "Affine LPV model file")::

    {
      "description": "...",                       (optional string)
      "parameters": [{"name": "rho1", "min": 0.0, "max": 1.0}, ...],   N entries
      "states":  ["x1", ...],                     n names
      "inputs":  ["u1", ...],                     m names
      "outputs": ["y1", ...],                     p names
      "A": [A0, A1, ..., AN],                     each n x n
      "B": [B0, B1, ..., BN],                     each n x m
      "C": C,                                     p x n, constant
      "D": D,                                     p x m, constant (optional, default 0)
      "faults": [{"name": "f1", "L": [L0, L1, ..., LN]}, ...]    each Lk n x k_f
      "reference_rho": [r1, ..., rN]              optional: a point of the box (e.g. the trim
                                                  point) at which FDI residuals are normalised
    }

meaning ``X(rho) = X0 + sum_i rho_i X_i`` for X in A, B, L over the box
``min_i <= rho_i <= max_i``, and the plant

    x' = A(rho) x + B(rho) u + sum_f L_f(rho) v_f,     y = C x + D u.

Units are whatever the model file uses (SI for the models this project
writes); this module does no conversion.

Bad input raises :class:`ModelFileError` (a ValueError) with a one-line message
that names the key: a missing key, a wrong shape, a wrong number of affine
terms (non-affine input), NaN or infinite entries, an empty or inverted
parameter range, duplicate names.
"""
import itertools
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np


class ModelFileError(ValueError):
    """A malformed affine LPV model file; the message names the key."""


@dataclass
class Fault:
    """One fault of an affine LPV model.

    Attributes
    ----------
    name : str
    L : array (N+1, n, k), affine coefficients of the fault direction L(rho).
    """
    name: str
    L: np.ndarray

    def at(self, rho):
        """L(rho), array (n, k)."""
        return affine_eval(self.L, rho)


@dataclass
class AffineLPVModel:
    """An affine LPV model ``x' = A(rho) x + B(rho) u + sum L_f(rho) v_f, y = C x + D u``.

    Attributes
    ----------
    parameter_names : list of str, N names
    rho_min, rho_max : arrays (N,), the parameter box
    states, inputs, outputs : lists of names (n, m, p)
    A : array (N+1, n, n); B : array (N+1, n, m); C : array (p, n); D : array (p, m)
    faults : list of :class:`Fault`
    description : str
    has_D : bool, whether the file gave D
    """
    parameter_names: list
    rho_min: np.ndarray
    rho_max: np.ndarray
    states: list
    inputs: list
    outputs: list
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    faults: list
    description: str = ""
    has_D: bool = False
    source: dict = field(default_factory=dict)
    reference_rho: np.ndarray = None

    @property
    def n_parameters(self):
        return len(self.parameter_names)

    @property
    def n_states(self):
        return self.A.shape[1]

    def A_at(self, rho):
        """A(rho), array (n, n)."""
        return affine_eval(self.A, rho)

    def B_at(self, rho):
        """B(rho), array (n, m)."""
        return affine_eval(self.B, rho)

    def fault(self, name):
        for f in self.faults:
            if f.name == name:
                return f
        raise KeyError(name)

    def vertices(self):
        """The 2^N corners of the parameter box, array (2^N, N)."""
        return box_vertices(self.rho_min, self.rho_max)

    def to_dict(self):
        """The model in the file format (JSON-ready)."""
        d = {
            "parameters": [{"name": nm, "min": float(lo), "max": float(hi)}
                           for nm, lo, hi in zip(self.parameter_names, self.rho_min, self.rho_max)],
            "states": list(self.states), "inputs": list(self.inputs), "outputs": list(self.outputs),
            "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
            "faults": [{"name": f.name, "L": f.L.tolist()} for f in self.faults],
        }
        if self.has_D:
            d["D"] = self.D.tolist()
        if self.description:
            d["description"] = self.description
        if self.reference_rho is not None:
            d["reference_rho"] = [float(r) for r in self.reference_rho]
        return d


def affine_eval(coeffs, rho):
    """``X0 + sum_i rho_i X_i`` for coefficients of shape (N+1, r, c)."""
    coeffs = np.asarray(coeffs, dtype=float)
    rho = np.asarray(rho, dtype=float).reshape(-1)
    if rho.size != coeffs.shape[0] - 1:
        raise ValueError(f"rho: expected {coeffs.shape[0] - 1} parameters, got {rho.size}")
    # the product np.tensordot(rho, coeffs[1:], axes=1) computes (the same numbers), without its set-up per call
    # (the simulations call this per right-hand side)
    flat = coeffs[1:].reshape(rho.size, coeffs[0].size)
    return coeffs[0] + np.dot(rho.reshape(1, rho.size), flat).reshape(coeffs.shape[1:])


def box_vertices(lo, hi):
    """Corners of the box [lo, hi] (arrays (N,)): array (2^N, N), the first parameter varying slowest."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if lo.size == 0:
        return np.zeros((1, 0))
    corners = np.array(list(itertools.product((0, 1), repeat=lo.size)), dtype=float)
    return lo + corners * (hi - lo)


def box_grid(lo, hi, budget=20000):
    """A tensor grid inside the box with at most about ``budget`` points (>= 3 per axis, <= 101).

    Returns array (n_points, N), including the vertices and the centre.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    N = lo.size
    if N == 0:
        return np.zeros((1, 0))
    k = int(np.clip(math.floor(budget ** (1.0 / N) + 1e-9), 3, 101))
    if k % 2 == 0:
        k -= 1 if k > 3 else -1     # odd, so the centre is on the grid
    axes = [np.linspace(l, h, k) for l, h in zip(lo, hi)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.reshape(-1) for m in mesh], axis=1)


# ---------------------------------------------------------------- validation

def _require(d, key, where=""):
    if not isinstance(d, dict) or key not in d:
        raise ModelFileError(f"{where}{key}: missing key")
    return d[key]


def _names(d, key):
    v = _require(d, key)
    if not isinstance(v, list) or not all(isinstance(s, str) and s for s in v):
        raise ModelFileError(f"{key}: expected a list of non-empty strings")
    if len(set(v)) != len(v):
        dup = sorted({s for s in v if v.count(s) > 1})
        raise ModelFileError(f"{key}: duplicate names {dup}")
    return v


def _matrix(value, key, rows, cols, row_label, col_label):
    """A finite float matrix of the given shape; ``cols`` None accepts any width >= 1."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelFileError(f"{key}: not a numeric matrix (ragged rows or non-numbers)") from None
    if arr.ndim != 2:
        raise ModelFileError(f"{key}: expected a {rows} x {cols if cols is not None else 'k'} matrix "
                             f"({row_label} x {col_label}), got an array of shape {arr.shape}")
    if arr.shape[0] != rows or (cols is not None and arr.shape[1] != cols) or arr.shape[1] == 0:
        want = f"{rows} x {cols if cols is not None else 'k (k >= 1)'}"
        raise ModelFileError(f"{key}: expected a {want} matrix ({row_label} x {col_label}), "
                             f"got {arr.shape[0]} x {arr.shape[1]}")
    if not np.all(np.isfinite(arr)):
        i, j = np.argwhere(~np.isfinite(arr))[0]
        raise ModelFileError(f"{key}: entry [{i}][{j}] is {arr[i, j]} (must be finite)")
    return arr


def _affine(value, key, n_terms, rows, cols, row_label, col_label):
    if not isinstance(value, list) or (value and not isinstance(value[0], list)):
        raise ModelFileError(f"{key}: expected a list of {n_terms} matrices [{key}0, ..., {key}{n_terms - 1}]")
    if len(value) != n_terms:
        raise ModelFileError(f"{key}: expected {n_terms} affine terms [X0, X1, ..., X{n_terms - 1}] "
                             f"(1 + number of parameters), got {len(value)} (not affine in the {n_terms - 1} parameters)")
    mats = []
    for k, X in enumerate(value):
        m = _matrix(X, f"{key}[{k}]", rows, cols, row_label, col_label)
        if cols is None:
            cols = m.shape[1]
        mats.append(m)
    return np.stack(mats)


def validate_model_dict(d, source=None):
    """Validate a model dictionary and return an :class:`AffineLPVModel`.

    Parameters
    ----------
    d : dict, the parsed JSON
    source : dict, optional provenance (e.g. ``{"path": ..., "sha256": ...}``)

    Raises
    ------
    ModelFileError naming the first bad key.
    """
    if not isinstance(d, dict):
        raise ModelFileError("model: expected a JSON object at the top level")
    params = _require(d, "parameters")
    if not isinstance(params, list):
        raise ModelFileError("parameters: expected a list of {name, min, max}")
    names, lo, hi = [], [], []
    for i, p in enumerate(params):
        where = f"parameters[{i}]."
        nm = _require(p, "name", where)
        if not isinstance(nm, str) or not nm:
            raise ModelFileError(f"parameters[{i}].name: expected a non-empty string")
        vals = []
        for key in ("min", "max"):
            v = _require(p, key, where)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ModelFileError(f"parameters[{i}].{key}: expected a finite number, got {v!r}")
            vals.append(float(v))
        if not vals[0] < vals[1]:
            raise ModelFileError(f"parameters[{i}] ({nm}): min {vals[0]} must be less than max {vals[1]}")
        names.append(nm)
        lo.append(vals[0])
        hi.append(vals[1])
    if len(set(names)) != len(names):
        raise ModelFileError(f"parameters: duplicate names {sorted({s for s in names if names.count(s) > 1})}")
    states = _names(d, "states")
    inputs = _names(d, "inputs")
    outputs = _names(d, "outputs")
    n, m, p = len(states), len(inputs), len(outputs)
    if n == 0:
        raise ModelFileError("states: the model needs at least one state")
    if p == 0:
        raise ModelFileError("outputs: the model needs at least one output")
    T = len(names) + 1
    A = _affine(_require(d, "A"), "A", T, n, n, "states", "states")
    if m:
        B = _affine(_require(d, "B"), "B", T, n, m, "states", "inputs")
    else:
        Bv = _require(d, "B")
        if not isinstance(Bv, list) or len(Bv) != T:
            raise ModelFileError(f"B: expected {T} affine terms, got {len(Bv) if isinstance(Bv, list) else Bv!r}")
        B = np.zeros((T, n, 0))
    C = _matrix(_require(d, "C"), "C", p, n, "outputs", "states")
    has_D = "D" in d and d["D"] is not None
    D = _matrix(d["D"], "D", p, m, "outputs", "inputs") if (has_D and m) else np.zeros((p, m))
    faults_v = _require(d, "faults")
    if not isinstance(faults_v, list) or not faults_v:
        raise ModelFileError("faults: expected a non-empty list of {name, L}")
    faults = []
    for i, f in enumerate(faults_v):
        nm = _require(f, "name", f"faults[{i}].")
        if not isinstance(nm, str) or not nm:
            raise ModelFileError(f"faults[{i}].name: expected a non-empty string")
        L = _affine(_require(f, "L", f"faults[{i}]."), f"faults[{i}].L", T, n, None, "states", "fault inputs")
        if not np.any(L):
            raise ModelFileError(f"faults[{i}].L ({nm}): the fault direction is zero for every rho")
        faults.append(Fault(nm, L))
    fnames = [f.name for f in faults]
    if len(set(fnames)) != len(fnames):
        raise ModelFileError(f"faults: duplicate names {sorted({s for s in fnames if fnames.count(s) > 1})}")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise ModelFileError("description: expected a string")
    ref = None
    if d.get("reference_rho") is not None:
        r = d["reference_rho"]
        if (not isinstance(r, list) or len(r) != len(names)
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in r)):
            raise ModelFileError(f"reference_rho: expected a list of {len(names)} finite numbers")
        ref = np.array(r, dtype=float)
        if np.any(ref < np.array(lo)) or np.any(ref > np.array(hi)):
            i = int(np.argmax((ref < np.array(lo)) | (ref > np.array(hi))))
            raise ModelFileError(f"reference_rho: {names[i]} = {ref[i]} is outside [{lo[i]}, {hi[i]}]")
    return AffineLPVModel(names, np.array(lo), np.array(hi), states, inputs, outputs,
                          A, B, C, D, faults, desc, has_D, dict(source or {}), ref)


def load_model(path):
    """Load and validate an affine LPV model file.

    Parameters
    ----------
    path : str, JSON file

    Returns
    -------
    AffineLPVModel (``source`` holds the path and the sha256 of the bytes read)

    Raises
    ------
    ModelFileError with a one-line message (unreadable file, invalid JSON, bad key).
    """
    import hashlib
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as err:
        raise ModelFileError(f"{path}: cannot read: {err.strerror}") from None
    try:
        d = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelFileError(f"{path}: not valid JSON: {str(err).splitlines()[0]}") from None
    source = {"path": os.path.abspath(path), "sha256": hashlib.sha256(raw).hexdigest()}
    return validate_model_dict(d, source)
