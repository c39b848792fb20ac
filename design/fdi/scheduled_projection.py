"""The scheduled projection bank: the full-model FDI residuals, decoupled at the current flight condition.

What the full-model FDI FMU runs (bank file of :mod:`design.fdi.full_bank`,
format ``scheduled-projection-bank``). Model, with C = I (every state
measured, :mod:`design.fdi.full_scheduling`)::

    x' = f(x, h, u_nom) + sum_j L_j(x, h) v_j,     y = x
    x = [V, alpha, beta, p, q, r, phi, theta],  L_j = df/du_j (column j of the input Jacobian)

v_j = delivered - nominal output of channel j (N or rad). f is affine in u,
so the sum is exact, not a linearisation, and L_j does not depend on u.

**The paper's geometric step, at one frozen condition.** For a group g of
channels, Proposition 4 asks for the smallest (C, A)-unobservability
subspace S*_g containing the other groups' directions and for S*_g not to
contain the group's own. With C = I every subspace is a (C, A)-
unobservability subspace (ker C = 0: any output injection is available), so
S*_g = span{L_j : j not in g}, whatever A. A residual generator for g is
the observer error read through a map H_g with ker H_g = S*_g, and its
dynamics on the quotient X / S*_g can be placed anywhere by output
injection. With one residual per group, H_g is one row h_g^T, taken as the
least-norm (SI units) solution of::

    h_g^T L_j = 0  for every j not in g,      h_g^T L_g1 = 1      (g1: the group's first channel)

(unit gain to the group's fault signal; for FASER the members of a group
share one direction up to sign, so the aileron residual measures
v_right - v_left and the flap residual v_right + v_left). With the
observer xi' = f(y, h, u_nom) + lambda (y - xi) the error e = y - xi obeys
e' = -lambda e + sum_j L_j v_j and r_g = lambda h_g^T e is the paper's
residual of that frozen condition: r_g' = -lambda r_g + lambda v_g.

**The LPV extension.** The directions change with the flight condition
(in the fault table's fault-free manoeuvre the elevator's by up to 2.8 %
of its reference value, the thrust's 0.08 %), and the flap group's
direction lies close to the span of the elevator's and the thrust's (sine
0.097 at the reference trim): a projection computed at a reference
condition leaks that change, amplified by 1 / 0.097, into the flap
residual. Here
h_g(x, h) is computed at every step from the directions at the measured
state, and applied to the innovation *before* the filter::

    r_g' = -lambda r_g + lambda h_g(x, h)^T (y' - f(y, h, u_nom))
         = -lambda r_g + lambda v_g                       (exact: h_g^T L_j = 0 at every instant)

For constant directions this is the observer residual above (h_g^T e
with e from the observer obeys the same equation); when they vary, the
observer form r_g = lambda h_g(t)^T e(t) would mix the directions of the
past into the present projection, with the error
lambda |int_0^inf e^(-lambda s) h_g(t)^T (L_j(t - s) - L_j(t)) v_j ds|
<= |h_g| |dL_j/dt| |v_j| / lambda; the innovation form has no such term.
On a simulated open-loop manoeuvre with an elevator fault of 0.02 rad
(tests/test_fdi_full.py) the flap residual's peak was 0.72 x its
threshold (2e-3 rad) in the observer form, 0.018 x in the innovation
form, 20 x with the row frozen at the reference. It needs no derivative of y: over a
communication step [t_k-1, t_k] the mean innovation is
(y_k - y_k-1) / dt - mean of f, and the filter is stepped exactly for
that mean held over the step::

    d_k = (y_k - y_k-1) / dt - f(y_m, h_m, u_m),      y_m = (y_k-1 + y_k) / 2 (h, u likewise)
    r_k = a r_k-1 + (1 - a) H(y_m, h_m) d_k,          a = exp(-lambda dt)

(midpoint rule, second order). What remains: the quadrature error of f
over a step (dt^2 / 24 |f''|) and of the projection held at the step's
middle while the directions move within the step (second order in dt for
a smooth fault, first order in the one step where a fault jumps), both
through |h_g|.

Isolability is checked at every step: the sine of the angle between a
group's own direction and the span of the others' (1 / (|h_g| |L_g1|)) is
kept (:attr:`ScheduledProjectionBank.sines`), and a condition where it falls
below :data:`SINE_FLOOR` is an error (Proposition 4 fails there).

**Wind.** The gust of the environment FMU enters like one more set of
directions, W = df/d(gust) at the measured state
(:meth:`design.fdi.full_scheduling.FullScheduling.gust_directions`); it
spans every dynamic row, so no row is blind to it and to the other groups
(``python -m design fdi-wind``, docs/fdi-in-flight.md). A bank file with a
``wind_weight`` block (gust and sensor-noise standard deviations) takes,
among the rows blind to the other groups, the one of least residual
variance from the gust and the noise (:func:`weighted_projection_rows`,
weight R of :meth:`ScheduledProjectionBank.weight`), recomputed at every
step; without the block, the least-norm rows.

**Air data.** A bank file with an ``air_data`` block takes three more
measurements: airspeed, angle of attack and sideslip relative to the gusting
air (``air.V``, ``air.alpha``, ``air.beta``: a pitot-static probe and vanes).
Body velocity (from the measured V, alpha, beta, relative to the steady air
mass) minus the air-relative velocity is the translational gust
(:func:`design.fdi.full_scheduling.gust_wind`), and f and the fault
directions are evaluated with it, so the innovation no longer contains the
translational gust. The gust is taken from the step's first point: the
co-simulation holds the environment's gust over each communication step,
so that point's air data give the gust the plant flew the step with, and
the residual is exactly decoupled from it (with noise-free air data). The
wind weight then covers the rotational gust (p, q, r), the sensor noise, and
the air-data noise through f::

    R = W_pqr diag(gust_std_pqr^2) W_pqr^T + c_n diag(noise_std^2) + c_a J diag(air_noise_std^2) J^T

J = df/d(air data) (:meth:`~design.fdi.full_scheduling.FullScheduling.air_data_directions`),
c_a = (1 - a) / (1 + a) the variance gain of white noise entering d_k once
(at the step's first point) through the first-order filter.

May import: numpy and :mod:`design.fdi.full_scheduling` (the FMU carries this module).
"""
import math

import numpy as np

FORMAT = "scheduled-projection-bank"
#: smallest sine between a group's own direction and the span of the others' that the bank accepts
SINE_FLOOR = 1e-3


class ScheduledProjectionError(ValueError):
    """A bank file or a condition the scheduled projection bank cannot use; the message names it."""


def projection_rows(directions, groups):
    """The least-norm rows h_g: h_g^T L_j = 0 for j outside group g, h_g^T L_g1 = 1.

    Parameters
    ----------
    directions : ndarray (n, m), column j the direction of channel j (n = 8 states, m = 7 channels)
    groups : sequence of sequences of channel indices (a partition or part of one); the first index of
        a group normalises its row

    Returns
    -------
    H : ndarray (len(groups), n), row g is h_g (per N or per rad of the group's fault signal)
    sines : ndarray (len(groups),), sine of the angle between L_g1 and the span of the other groups'
        directions (0: not isolable here; 1: orthogonal)
    """
    L = np.asarray(directions, dtype=float)
    n, m = L.shape
    if len(groups) == 0:
        return np.zeros((0, n)), np.zeros(0)
    mask, first = _group_masks(m, groups)
    # one batched SVD for every group: the others' directions with the group's own columns zeroed
    # (a zero column adds nothing to the span; the rank cut is relative to the largest singular value)
    Q, s, _ = np.linalg.svd(L * mask, full_matrices=False)             # Q (G, n, k), s (G, k)
    Q = Q * ((s > s[:, :1] * 1e-12) & (s[:, :1] > 0.0))[:, None, :]   # the basis of each group's others' span
    own = L.T[first]                                                    # (G, n)
    p = own - (Q @ (own[:, None, :] @ Q).transpose(0, 2, 1))[:, :, 0]
    pp = (p * p).sum(axis=1)
    norm_own = np.sqrt((own * own).sum(axis=1))
    sines = np.where(norm_own > 0.0, np.sqrt(pp) / np.where(norm_own > 0.0, norm_own, 1.0), 0.0)
    # h^T own = p^T own / |p|^2 = 1 (own - p lies in the others' span)
    H = np.where(pp[:, None] > 0.0, p / np.where(pp > 0.0, pp, 1.0)[:, None], 0.0)
    return H, sines


_MASKS = {}


def _group_masks(m, groups):
    """(mask (G, 1, m): 0 at the group's own channels, 1 elsewhere; the groups' first channels (G,) int), kept per
    (m, groups)."""
    key = (m, tuple(map(tuple, groups)))
    masks = _MASKS.get(key)
    if masks is None:
        mask = np.ones((len(groups), 1, m))
        for g, members in enumerate(key[1]):
            mask[g, 0, list(members)] = 0.0
        masks = _MASKS[key] = (mask, np.array([members[0] for members in key[1]], dtype=int))
    return masks


def weighted_projection_rows(directions, groups, R):
    """Rows h_g minimising h^T R h with h^T L_j = 0 (j outside g) and h^T L_g1 = 1.

    With R = U U^T (Cholesky) and h = U^-T k the problem is the least-norm one for the directions U^-1 L
    (:func:`projection_rows`), so h_g = U^-T k_g; R = I gives the least-norm rows themselves. Used with
    ``R = W diag(gust_std^2) W^T + c_n diag(noise_std^2)`` (:meth:`ScheduledProjectionBank.weight`): the row of
    least residual variance from the gust and the sensor noise among those exactly blind to the other groups.

    Parameters
    ----------
    directions : ndarray (n, m); groups : sequence of sequences of channel indices
    R : ndarray (n, n), symmetric positive definite

    Returns
    -------
    ndarray (len(groups), n)
    """
    L = np.asarray(directions, dtype=float)
    U = np.linalg.cholesky(np.asarray(R, dtype=float))
    K, _ = projection_rows(np.linalg.solve(U, L), groups)
    return np.linalg.solve(U.T, K.T).T


def noise_variance_gain(decay_rate, dt):
    """Variance of r_k = a r_k-1 + b (n_k - n_k-1) for unit white n: b^2 2 / (1 + a), b = (1 - a) / dt,
    a = exp(-decay_rate dt): what white noise on a measured state gives the residual through the difference
    quotient of the innovation and the first-order filter (per unit variance of the noise)."""
    a = math.exp(-decay_rate * dt)
    b = (1.0 - a) / dt
    return b * b * 2.0 / (1.0 + a)


def validate_wind_weight(bank, n_states, n_gusts=6):
    """(gust_std (6,), noise_std (n,)) of a bank file's ``wind_weight`` block, or None without one."""
    block = bank.get("wind_weight")
    if block is None:
        return None
    out = []
    for key, size in (("gust_std", n_gusts), ("noise_std", n_states)):
        v = block.get(key) if isinstance(block, dict) else None
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            a = np.zeros(0)
        if a.shape != (size,) or not np.all(np.isfinite(a)) or np.any(a < 0.0):
            raise ScheduledProjectionError(f"wind_weight.{key}: expected {size} finite numbers >= 0, got {v!r}")
        out.append(a)
    if not np.all(out[1] > 0.0):
        raise ScheduledProjectionError("wind_weight.noise_std: every entry must be positive (the weight must be "
                                       "positive definite)")
    return out[0], out[1]


def air_data_noise_gain(decay_rate, dt):
    """Variance of r_k = a r_k-1 + (1 - a) n_k-1 for unit white n: (1 - a) / (1 + a), a = exp(-decay_rate dt):
    what white noise on an air-data signal gives the residual through f (per unit variance of its effect on f)."""
    a = math.exp(-decay_rate * dt)
    return (1.0 - a) / (1.0 + a)


def air_data_inputs(bank):
    """The air-data inputs of a bank file (its ``air_data.inputs``, default all of
    :data:`design.fdi.full_scheduling.AIR_DATA_INPUTS`), or () without an ``air_data`` block. air.V and air.alpha
    are needed, air.beta optional (a longitudinal bank: then beta_air = beta, no lateral gust)."""
    from design.fdi.full_scheduling import AIR_DATA_INPUTS
    block = bank.get("air_data")
    if block is None:
        return ()
    names = block.get("inputs", list(AIR_DATA_INPUTS)) if isinstance(block, dict) else None
    if not isinstance(names, (list, tuple)) or list(names) not in (list(AIR_DATA_INPUTS), list(AIR_DATA_INPUTS[:2])):
        raise ScheduledProjectionError(f"air_data.inputs: expected {list(AIR_DATA_INPUTS)} or "
                                       f"{list(AIR_DATA_INPUTS[:2])}, got {names!r}")
    return tuple(names)


def validate_air_data(bank):
    """noise_std (n_air,) of a bank file's ``air_data`` block (per :func:`air_data_inputs` entry: air.V m/s,
    air.alpha, air.beta rad), or None without."""
    block = bank.get("air_data")
    if block is None:
        return None
    n = len(air_data_inputs(bank))
    v = block.get("noise_std") if isinstance(block, dict) else None
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise ScheduledProjectionError(f"air_data.noise_std: expected {n} finite numbers >= 0, got {v!r}")
    return a


def validate_bank(bank):
    """Check a bank file dict; returns (group names, group channel-index lists, decay rate 1/s). The channel
    indices are into the bank's ``channels`` (default FASER's seven, :func:`design.fdi.full_scheduling.bank_lists`)."""
    from design.fdi.full_scheduling import bank_lists
    CHANNEL_INPUTS = bank_lists(bank)[1]
    if bank.get("format") != FORMAT:
        raise ScheduledProjectionError(f"format: expected {FORMAT!r}, got {bank.get('format')!r}")
    try:
        groups = bank["groups"]
        rate = float(bank["decay_rate_1_s"])
    except KeyError as err:
        raise ScheduledProjectionError(f"{err.args[0]}: missing") from None
    if not (math.isfinite(rate) and rate > 0.0):
        raise ScheduledProjectionError(f"decay_rate_1_s: must be positive, got {rate!r}")
    names, members, seen = [], [], set()
    for k, g in enumerate(groups):
        chans = g.get("channels") or []
        bad = [c for c in chans if c not in CHANNEL_INPUTS]
        if not chans or bad:
            raise ScheduledProjectionError(f"groups[{k}].channels: expected channels of {', '.join(CHANNEL_INPUTS)}, "
                                           f"got {chans!r}")
        if seen & set(chans):
            raise ScheduledProjectionError(f"groups[{k}].channels: {sorted(seen & set(chans))} in two groups")
        seen |= set(chans)
        names.append(g.get("name", "+".join(chans)))
        members.append([CHANNEL_INPUTS.index(c) for c in chans])
    return names, members, rate


class ScheduledProjectionBank:
    """The residuals r_g of the module docstring, one communication point at a time.

    Parameters
    ----------
    bank : dict, the bank file (format ``scheduled-projection-bank``)
    scheduling : :class:`design.fdi.full_scheduling.FullScheduling`, f and the directions of the aircraft

    Use: :meth:`reset` at the initial point, then per point :meth:`residuals` (the outputs at that point,
    as often as the inputs change) and :meth:`advance` (when the step from that point is taken).
    """

    def __init__(self, bank, scheduling):
        from design.fdi.full_scheduling import bank_lists
        self.faults, self.groups, self.decay_rate = validate_bank(bank)
        #: the innovation rows, the fault channels (directions) and the measured states of the bank file
        self.rows, self.channels, self.states = bank_lists(bank)
        self.scheduling = scheduling.with_lists(self.rows, self.channels, self.states)
        self._pick = None if self.states == self.rows else np.array([self.states.index(r) for r in self.rows])
        self.wind_weight = validate_wind_weight(bank, len(self.rows))
        #: the air-data inputs (() without) and their noise std (None: a bank without air data)
        self.air_inputs = air_data_inputs(bank)
        self.air_noise_std = validate_air_data(bank)
        self._beta = self.states.index("beta") if "beta" in self.states else None
        self.reset()

    def native_constants(self):
        """The bank's constants as the native backend's C full bank takes them (fmus/native/codegen.py), plain
        data: {``faults``: list of str (one name per group), ``groups``: list of lists of channel indices
        (into ``channels``), ``rows``: list of str, the innovation rows, ``states``: list of str, the measured
        states (the inputs, rows among them), ``channels``: list of str, the fault
        channels, ``inputs``: list of str, the actuator inputs u (thrust and the aircraft's surfaces),
        ``air_inputs``: list of str, the air-data inputs ([] without), ``decay_rate``: float, 1/s, ``wind_weight``: None, or (gust_std (6,), noise_std
        (n,)) as lists of float, the gust (m/s, rad/s) and sensor-noise standard deviations of the weight,
        ``air_noise_std``: None, or air.V, air.alpha, air.beta noise std (3,) as a list of float, m/s and rad}."""
        weight = None if self.wind_weight is None else tuple([float(v) for v in a] for a in self.wind_weight)
        return {"faults": list(self.faults), "groups": [list(g) for g in self.groups],
                "rows": list(self.rows), "states": list(self.states), "channels": list(self.channels), "inputs": list(self.scheduling.inputs),
                "air_inputs": list(self.air_inputs), "decay_rate": float(self.decay_rate), "wind_weight": weight,
                "air_noise_std": None if self.air_noise_std is None else [float(v) for v in self.air_noise_std]}

    def weight(self, y, h, u, dt, air_point=None, base=None):
        """R at a point: W diag(gust_std^2) W^T + c_n(dt) diag(noise_std^2) (W the gust directions there);
        with ``air_point`` = (y_air, air), the measured state and air data of the step's first point, the
        rotational gust directions at the gust they show, plus c_a(dt) J diag(air_noise_std^2) J^T (module
        docstring). ``base``: the rigid-body rates (12,) at the point and that gust, when the caller has them
        (:meth:`~design.fdi.full_scheduling.FullScheduling.rates_and_directions` with ``full``)."""
        gust_std, noise_std = self.wind_weight
        cn = noise_variance_gain(self.decay_rate, dt)
        if air_point is None:
            W = np.array(self.scheduling.gust_directions(y, h, u, base=base)).T * gust_std
            return W @ W.T + np.diag(cn * noise_std ** 2)
        y_air, air = air_point
        W = np.array(self.scheduling.gust_directions(y, h, u, self.scheduling.gust_wind(y_air, air),
                                                     (3, 4, 5), base)).T * gust_std[3:]
        J = np.array(self.scheduling.air_data_directions(y, h, u, air, y_air, range(len(self.air_inputs)),
                                                         base)).T * self.air_noise_std
        return W @ W.T + np.diag(cn * noise_std ** 2) + air_data_noise_gain(self.decay_rate, dt) * (J @ J.T)

    def _air3(self, y, air):
        """V_air, alpha_air, beta_air (3 floats) from the bank's air-data inputs ``air``: without air.beta,
        beta_air = the measured beta (0 when beta is not a row: a longitudinal bank, no lateral gust)."""
        air = [float(v) for v in air]
        if len(air) != len(self.air_inputs):
            raise ScheduledProjectionError(f"air data: expected {len(self.air_inputs)} values "
                                           f"({', '.join(self.air_inputs)}), got {len(air)}")
        if len(air) == 2:
            air.append(0.0 if self._beta is None else float(y[self._beta]))
        return air

    def reset(self):
        """Residuals zero, no previous point (the first point's residuals are zero)."""
        self.r = np.zeros(len(self.groups))
        self.sines = np.ones(len(self.groups))
        self._previous = None        # (y, h, u, air) of the previous point
        self._step = None            # the step from it, s

    def residuals(self, y, h, u, air=None):
        """r at the point with measured state y (len(states),), altitude h (m) and nominal actuator outputs u (7,
        thrust and the aircraft's surfaces).

        ``air``: the air data (len(air_inputs),) at the point (a bank with an ``air_data`` block; the step uses the previous
        point's).

        Returns
        -------
        ndarray (n_groups,), N or rad (the groups' fault signals, unit gain at DC)

        Raises
        ------
        ScheduledProjectionError
            A group's direction within :data:`SINE_FLOOR` of the span of the others' at the step's middle.
        FullSchedulingError
            A non-finite signal or V <= 0.
        """
        if self._previous is None:
            return self.r.copy()
        y0, h0, u0, air0 = self._previous
        dt = self._step
        y = np.asarray(y, dtype=float)
        ym = 0.5 * (y0 + y)
        hm = 0.5 * (h0 + h)
        um = 0.5 * (u0 + np.asarray(u, dtype=float))
        if air0 is not None:         # the translational gust of the step, from its first point's air data
            f, directions, full = self.scheduling.rates_and_directions(ym, hm, um, self.scheduling.gust_wind(y0, air0),
                                                                       full=True)
        else:
            f, directions, full = self.scheduling.rates_and_directions(ym, hm, um, full=True)
        L = np.array(directions).T
        H, sines = projection_rows(L, self.groups)
        self.sines = sines
        low = int(np.argmin(sines))
        if sines[low] < SINE_FLOOR:
            raise ScheduledProjectionError(
                f"isolation: the {self.faults[low]} direction is within sine {sines[low]:.2g} of the other groups' "
                f"span at V = {ym[0]:.4g} m/s, alpha = {ym[1]:.4g} rad (Proposition 4 fails there)")
        if self.wind_weight is not None:         # the least-variance rows (wind and noise) among the blind ones
            air_point = None if air0 is None else (y0, air0)
            try:
                H = weighted_projection_rows(L, self.groups, self.weight(ym, hm, um, dt, air_point, full))
            except np.linalg.LinAlgError:
                raise ScheduledProjectionError(f"wind weight: not positive definite at V = {ym[0]:.4g} m/s, "
                                               f"alpha = {ym[1]:.4g} rad") from None
        if self._pick is None:
            d = (y - y0) / dt - np.asarray(f)
        else:                       # the rows among the measured states
            d = (y[self._pick] - y0[self._pick]) / dt - np.asarray(f)
        a = math.exp(-self.decay_rate * dt)
        return a * self.r + (1.0 - a) * (H @ d)

    def advance(self, y, h, u, step_size, residuals=None, air=None):
        """Commit the point (its residuals become the state) and take the step of ``step_size`` s from it.

        ``residuals``: the point's :meth:`residuals` if already computed (the same inputs), else computed here;
        ``air``: the point's air data (a bank with an ``air_data`` block).
        """
        if (air is None) != (self.air_noise_std is None):
            raise ScheduledProjectionError("air data: " + ("the bank has an air_data block; give the air data"
                                           if air is None else "given to a bank without an air_data block"))
        self.r = np.array(residuals, dtype=float) if residuals is not None else self.residuals(y, h, u, air)
        self._previous = (np.array(y, dtype=float), float(h), np.array(u, dtype=float),
                          None if air is None else self._air3(y, air))
        self._step = float(step_size)
