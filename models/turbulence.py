"""Dryden atmospheric turbulence (MIL-F-8785C), as shaping filters driven by white noise.

Spectra (one-sided, per rad/s, so that the variance is the integral over
omega from 0 to infinity; V the airspeed, b the wing span)::

    Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2)
    Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2
    Phi_w(w) = sigma_w^2 (L_w / (pi V)) (1 + 3 (L_w w / V)^2) / (1 + (L_w w / V)^2)^2
    Phi_p(w) = sigma_w^2 (0.8 / V) (pi L_w / (4 b))^(1/3) / (L_w (1 + (4 b w / (pi V))^2))
    Phi_q(w) = (w / V)^2 / (1 + (4 b w / (pi V))^2) Phi_w(w)
    Phi_r(w) = (w / V)^2 / (1 + (3 b w / (pi V))^2) Phi_v(w)

(MIL-F-8785C, section 3.7.2; MIL-HDBK-1797 gives the same forms with
L_v, L_w halved and 2 L in the formulas, the same spectra.) The filters
H_u, H_v, H_w, H_p (|H|^2 = Phi) are driven by four independent white
noises of intensity pi (E[n(t) n(s)] = pi delta(t - s), one-sided spectral
density 1 per rad/s); q_g and r_g are the spatial gradients of w_g and v_g
along the flight path, ``q_g = -(s / V) / (1 + 4 b s / (pi V)) w_g`` and
``r_g = +(s / V) / (1 + 3 b s / (pi V)) v_g``.

Signs: the gusts are velocities of the air mass in body axes (u forward,
v right, w down) and angular velocities of the air mass; the aerodynamic
rates are the body rates minus them (:meth:`models.rigid_body.RigidBodyModel.rates`).
With a frozen field crossed at speed V, the local downwash on a point at
x forward of the centre of gravity is w_g + x dw_g/dx, which acts as a
pitch rate -dw_g/dx of the air (hence the minus sign of q_g); the sidewash
v_g + x dv_g/dx acts as a yaw rate +dv_g/dx.

Intensities and scale lengths (MIL-F-8785C; altitude h above ground in ft):

* low altitude, h < 1000 ft (h floored at 10 ft): L_w = h,
  L_u = L_v = h / (0.177 + 0.000823 h)^1.2, sigma_w = 0.1 W_20,
  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4 with the wind speed
  at 20 ft W_20 = 15 kt (light), 30 kt (moderate), 45 kt (severe);
* medium and high altitude, h >= 2000 ft: L_u = L_v = L_w = 1750 ft and
  sigma_u = sigma_v = sigma_w from the probability-of-exceedance chart
  (Figure 7 of the specification) at 1e-2 (light), 1e-3 (moderate) and
  1e-5 (severe): :data:`HIGH_ALTITUDE_SIGMA_FT_S`;
* between 1000 and 2000 ft every sigma and L is interpolated linearly
  between the two.

The turbulence is given in body axes of an aircraft in level flight along
the mean wind (the specification's low-altitude axes are those of the
mean wind; for a level aircraft the difference is the heading).

Discrete generation (:class:`DrydenGenerator`): the filters' state is
advanced over each step h by the exact discretisation of the continuous
system (x_k+1 = Ad x_k + e_k, e_k normal with covariance
Qd = int_0^h e^(A s) B Q B^T e^(A^T s) ds, Van Loan's method), started in
the stationary distribution; so the samples y_k = C x_k have exactly the
autocovariance of the continuous Dryden processes at the sample times.
The noise comes from :class:`models.random_stream.RandomStream` and the
discretisation, the stationary covariance and their Cholesky factors are
computed in plain floats (:mod:`models.plain_linalg`, no LAPACK), so the
native environment FMU (``fmus/native/c/environment.c``), which repeats
every operation, gives the same numbers bit for bit.
:func:`discretise` and :func:`stationary_covariance` are the scipy
versions of the same quantities (the tests' independent references).
"""
import math

import numpy as np

from models.plain_linalg import cholesky, expm, matmul, matvec, transpose, zeros

FT = 0.3048                     # m
KNOT = 1852.0 / 3600.0          # m/s
LEVELS = ("none", "light", "moderate", "severe")
WIND_20FT_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
COMPONENTS = ("u", "v", "w", "p", "q", "r")
COMPONENT_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
NOISE_INTENSITY = math.pi       # of each driving white noise (one-sided density 1 per rad/s)

# MIL-F-8785C Figure 7: turbulence intensity (ft/s) against altitude (ft) for the
# probabilities of exceedance 1e-2 (light), 1e-3 (moderate), 1e-5 (severe).
HIGH_ALTITUDE_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0,
                    65000.0, 75000.0, 80000.0)
HIGH_ALTITUDE_SIGMA_FT_S = {
    "light": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    "moderate": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    "severe": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
}


class TurbulenceError(ValueError):
    """Bad turbulence parameters; the message names the parameter."""


def dryden_parameters(altitude_m, level):
    """Intensities (m/s) and scale lengths (m) of MIL-F-8785C Dryden turbulence.

    Parameters
    ----------
    altitude_m : float, m above ground (>= 0; floored at 10 ft)
    level : str, one of LEVELS

    Returns
    -------
    dict with sigma_u, sigma_v, sigma_w (m/s) and L_u, L_v, L_w (m)
    """
    if level not in LEVELS:
        raise TurbulenceError(f"turbulence: level {level!r} is not one of {', '.join(LEVELS)}")
    if not (math.isfinite(altitude_m) and altitude_m >= 0.0):
        raise TurbulenceError(f"turbulence.altitude: must be finite and >= 0, got {altitude_m!r} m")
    if level == "none":
        return {"sigma_u": 0.0, "sigma_v": 0.0, "sigma_w": 0.0, "L_u": 1.0, "L_v": 1.0, "L_w": 1.0}
    h = max(altitude_m / FT, 10.0)
    if h <= 1000.0:
        return _low_altitude(h, level)
    if h >= 2000.0:
        return _high_altitude(h, level)
    lo, hi = _low_altitude(1000.0, level), _high_altitude(2000.0, level)
    a = (h - 1000.0) / 1000.0
    return {k: (1.0 - a) * lo[k] + a * hi[k] for k in lo}


def interpolate(x, xs, ys):
    """Piecewise linear y(x) through the points (xs increasing), held constant outside them.

    Inside interval j (xs[j] <= x < xs[j + 1]): ys[j] at x == xs[j], else
    ((ys[j + 1] - ys[j]) / (xs[j + 1] - xs[j])) * (x - xs[j]) + ys[j]
    (numpy.interp's formula, in this order: the native FMU repeats it).
    """
    if x <= xs[0]:
        return float(ys[0])
    if x >= xs[-1]:
        return float(ys[-1])
    j = 0
    while x >= xs[j + 1]:
        j += 1
    if x == xs[j]:
        return float(ys[j])
    return (ys[j + 1] - ys[j]) / (xs[j + 1] - xs[j]) * (x - xs[j]) + ys[j]


def _low_altitude(h_ft, level):
    k = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * WIND_20FT_KNOTS[level] * KNOT
    sigma_uv = sigma_w / k ** 0.4
    L_uv = h_ft / k ** 1.2 * FT
    return {"sigma_u": sigma_uv, "sigma_v": sigma_uv, "sigma_w": sigma_w,
            "L_u": L_uv, "L_v": L_uv, "L_w": h_ft * FT}


def _high_altitude(h_ft, level):
    sigma = interpolate(h_ft, HIGH_ALTITUDE_FT, HIGH_ALTITUDE_SIGMA_FT_S[level]) * FT
    L = 1750.0 * FT
    return {"sigma_u": sigma, "sigma_v": sigma, "sigma_w": sigma, "L_u": L, "L_v": L, "L_w": L}


def dryden_psd(component, omega, airspeed, params, span):
    """Analytic one-sided Dryden PSD of one component, per rad/s.

    Parameters
    ----------
    component : str, one of COMPONENTS
    omega : array_like, rad/s
    airspeed : float, m/s
    params : dict from :func:`dryden_parameters`
    span : float, wing span b, m

    Returns
    -------
    ndarray like omega: (m/s)^2 / (rad/s) for u, v, w; (rad/s)^2 / (rad/s) for p, q, r
    """
    w = np.asarray(omega, dtype=float)
    V, b = float(airspeed), float(span)

    def lateral(sigma, L):
        x = (L * w / V) ** 2
        return sigma ** 2 * (L / (math.pi * V)) * (1.0 + 3.0 * x) / (1.0 + x) ** 2

    if component == "u":
        L = params["L_u"]
        return params["sigma_u"] ** 2 * (2.0 * L / (math.pi * V)) / (1.0 + (L * w / V) ** 2)
    if component == "v":
        return lateral(params["sigma_v"], params["L_v"])
    if component == "w":
        return lateral(params["sigma_w"], params["L_w"])
    if component == "p":
        L = params["L_w"]
        return params["sigma_w"] ** 2 * (0.8 / V) * (math.pi * L / (4.0 * b)) ** (1.0 / 3.0) \
            / (L * (1.0 + (4.0 * b * w / (math.pi * V)) ** 2))
    if component == "q":
        return (w / V) ** 2 / (1.0 + (4.0 * b * w / (math.pi * V)) ** 2) * lateral(params["sigma_w"], params["L_w"])
    if component == "r":
        return (w / V) ** 2 / (1.0 + (3.0 * b * w / (math.pi * V)) ** 2) * lateral(params["sigma_v"], params["L_v"])
    raise TurbulenceError(f"component: {component!r} is not one of {', '.join(COMPONENTS)}")


def dryden_state_space(airspeed, params, span):
    """Continuous shaping filters (A (8, 8), B (8, 4), C (6, 8)) of u, v, w, p, q, r.

    States: u (1), v (2, controllable form), w (2), p (1), the lag of q_g
    (1), the lag of r_g (1). Inputs: four white noises of intensity
    NOISE_INTENSITY (for u, v, w, p). Outputs: COMPONENTS order.
    """
    V, b = float(airspeed), float(span)
    if not (math.isfinite(V) and V > 0.0):
        raise TurbulenceError(f"turbulence.airspeed: must be positive, got {airspeed!r} m/s")
    if not (math.isfinite(b) and b > 0.0):
        raise TurbulenceError(f"turbulence.span: must be positive, got {span!r} m")
    A = np.zeros((8, 8))
    B = np.zeros((8, 4))
    C = np.zeros((6, 8))
    # u: H = sigma sqrt(2 L / (pi V)) / (1 + T s), T = L / V
    T = params["L_u"] / V
    A[0, 0] = -1.0 / T
    B[0, 0] = params["sigma_u"] * math.sqrt(2.0 * params["L_u"] / (math.pi * V)) / T
    C[0, 0] = 1.0
    # v, w: H = K (1 + sqrt(3) T s) / (1 + T s)^2 = (K / T^2) (1 + sqrt(3) T s) / (s^2 + 2 s / T + 1 / T^2)
    for row, (i, sigma, L) in enumerate(((1, params["sigma_v"], params["L_v"]),
                                         (3, params["sigma_w"], params["L_w"])), start=1):
        T = L / V
        K = sigma * math.sqrt(L / (math.pi * V))
        A[i, i + 1] = 1.0
        A[i + 1, i] = -1.0 / T ** 2
        A[i + 1, i + 1] = -2.0 / T
        B[i + 1, row] = 1.0
        C[row, i] = K / T ** 2
        C[row, i + 1] = K * math.sqrt(3.0) / T
    # p: H = sigma_w sqrt(0.8 / V) (pi / (4 b))^(1/6) / (L_w^(1/3) (1 + T_p s)), T_p = 4 b / (pi V)
    T = 4.0 * b / (math.pi * V)
    A[5, 5] = -1.0 / T
    B[5, 3] = params["sigma_w"] * math.sqrt(0.8 / V) * (math.pi / (4.0 * b)) ** (1.0 / 6.0) \
        / params["L_w"] ** (1.0 / 3.0) / T
    C[3, 5] = 1.0
    # q_g = -(s / V) / (1 + T_q s) w_g = -(w_g - z) / (V T_q), z' = (w_g - z) / T_q
    # r_g = +(s / V) / (1 + T_r s) v_g
    for row, i, src, T, sign in ((4, 6, 2, 4.0 * b / (math.pi * V), -1.0), (5, 7, 1, 3.0 * b / (math.pi * V), 1.0)):
        A[i, :] += C[src, :] / T
        A[i, i] -= 1.0 / T
        C[row, :] = sign * C[src, :] / (V * T)
        C[row, i] -= sign / (V * T)
    return A, B, C


def discretise(A, B, h, intensity=NOISE_INTENSITY):
    """(Ad, Qd): exact discretisation of x' = A x + B n over a step h, n white of the given intensity."""
    from scipy.linalg import expm
    n = A.shape[0]
    Q = intensity * B @ B.T
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = Q
    M[n:, n:] = A.T
    F = expm(M * h)
    Ad = F[n:, n:].T
    Qd = Ad @ F[:n, n:]
    return Ad, 0.5 * (Qd + Qd.T)


def stationary_covariance(A, B, intensity=NOISE_INTENSITY):
    """P with A P + P A^T + intensity B B^T = 0 (the stationary state covariance)."""
    from scipy.linalg import solve_continuous_lyapunov
    P = solve_continuous_lyapunov(A, -intensity * B @ B.T)
    return 0.5 * (P + P.T)


# ---------------------------------------------------------------------- the sampled filters
#: Largest number of doublings of :func:`stationary_covariance_doubling` (the filters settle in far fewer).
MAX_DOUBLINGS = 200
#: The doubling stops once every entry of the transition matrix is below this (its terms are then negligible).
SETTLED = 1e-18


def van_loan(A, B, step, intensity=NOISE_INTENSITY):
    """(Ad, Qd) of x' = A x + B n over ``step`` s (n white of the given intensity), lists of lists.

    Van Loan's method with :func:`models.plain_linalg.expm` (the native FMU repeats every operation):
    Q = intensity (B B^T) (the sum over the noises in order, then the product), M = [[-A, Q], [0, A^T]] h
    (each entry times h), F = e^M, Ad = F22^T, Qd = Ad F12, symmetrised as (Qd + Qd^T) / 2 entry by entry.
    """
    n, m = len(A), len(B[0])
    Q = zeros(n, n)
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(m):
                acc += B[i][k] * B[j][k]
            Q[i][j] = intensity * acc
    M = zeros(2 * n, 2 * n)
    for i in range(n):
        for j in range(n):
            M[i][j] = -A[i][j] * step
            M[i][n + j] = Q[i][j] * step
            M[n + i][n + j] = A[j][i] * step
    F = expm(M)
    Ad = [[F[n + j][n + i] for j in range(n)] for i in range(n)]
    Qd = matmul(Ad, [row[n:] for row in F[:n]])
    return Ad, _symmetric(Qd)


def _symmetric(S):
    n = len(S)
    return [[0.5 * (S[i][j] + S[j][i]) for j in range(n)] for i in range(n)]


def stationary_covariance_doubling(A, B, intensity=NOISE_INTENSITY):
    """The stationary state covariance P (lists of lists) by doubling, the same operations as the native FMU.

    From (F, P) = :func:`van_loan` at the base step h0 = 0.5 / max_i |A_ii| (a quarter of the fastest
    filter time constant, so that Van Loan's e^(-A h0) stays small), repeat P <- sym(F P F^T + P),
    F <- F F (P is then the covariance after twice the time) until every |F_ij| < SETTLED; P is the
    sum of the series F^k Qd F^kT, the solution of A P + P A^T + intensity B B^T = 0 (checked against
    scipy's Lyapunov solver by the tests).
    """
    n = len(A)
    h0 = 0.5 / max(abs(A[i][i]) for i in range(n))
    F, P = van_loan(A, B, h0, intensity)
    for _ in range(MAX_DOUBLINGS):
        if max(abs(v) for row in F for v in row) < SETTLED:
            return P
        FP = matmul(F, P)
        FPFt = matmul(FP, transpose(F))
        P = _symmetric([[a + b for a, b in zip(ra, rb)] for ra, rb in zip(FPFt, P)])
        F = matmul(F, F)
    raise TurbulenceError(f"turbulence: the shaping filters do not settle within {MAX_DOUBLINGS} doublings")


class DrydenGenerator:
    """Sampled Dryden turbulence: :meth:`value` at the current point, :meth:`advance` by a step.

    Parameters
    ----------
    airspeed : float, m/s (the filters are fixed at this speed)
    altitude : float, m above ground
    level : str, one of LEVELS
    span : float, wing span, m
    stream : :class:`models.random_stream.RandomStream`, the source of the initial state and of the
        driving noise (anything with ``normals(n)`` returning n standard normal floats)

    The initial state is L0 z with z the first 8 normals of ``stream`` and L0
    the :func:`models.plain_linalg.cholesky` factor of the stationary
    covariance (:func:`stationary_covariance_doubling`); each :meth:`advance`
    by h is x <- Ad x + Ld n with the next 8 normals n, Ad and the factor Ld
    of Qd from :func:`van_loan` (computed once per step size), the two
    products summed separately and then added; the value is C x. Level
    ``none`` draws nothing and gives zeros. Everything runs in plain floats
    (:mod:`models.plain_linalg`), so the native environment FMU gives the
    same bits.
    """

    def __init__(self, airspeed, altitude, level, span, stream):
        self.params = dryden_parameters(altitude, level)
        self.level = level
        self.stream = stream
        self._discrete = {}
        if level == "none":
            self.x = None
            self._value = [0.0] * 6
            return
        A, B, C = dryden_state_space(airspeed, self.params, span)
        self.A, self.B, self.C = A.tolist(), B.tolist(), C.tolist()
        L0 = cholesky(stationary_covariance_doubling(self.A, self.B))
        self.n = len(self.A)
        self.x = matvec(L0, stream.normals(self.n))
        self._value = matvec(self.C, self.x)

    def value(self):
        """The six gust components now, a list of floats (COMPONENTS order; zeros for level none)."""
        return self._value

    def advance(self, step):
        """Move the filters on by ``step`` seconds (exact discretisation); returns :meth:`value`."""
        if self.x is None:
            return self._value
        pair = self._discrete.get(step)
        if pair is None:
            if not (math.isfinite(step) and step > 0.0):
                raise TurbulenceError(f"step: must be positive, got {step!r} s")
            Ad, Qd = van_loan(self.A, self.B, step)
            pair = self._discrete[step] = (Ad, cholesky(Qd))
        Ad, Ld = pair
        drift = matvec(Ad, self.x)
        shock = matvec(Ld, self.stream.normals(self.n))
        self.x = [a + b for a, b in zip(drift, shock)]
        self._value = matvec(self.C, self.x)
        return self._value

    def series(self, n, step):
        """ndarray (n, 6): the current value and n - 1 values each ``step`` later."""
        out = [self.value()]
        for _ in range(n - 1):
            out.append(self.advance(step))
        return np.array(out)
