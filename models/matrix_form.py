"""Matrix (quasi-LPV-ready) forms of the 6-DOF equations (Shin, Eqs. 42-44, 51-81).

The direct equations of :mod:`models.rigid_body` are rewritten as

    full (Eqs. 42, 69-74)       dX_st/dt  = A(x) X_st + B(x) U + h(x)
    longitudinal (43, 75-77)    dX_lon/dt = A_lon [V, alpha, q, theta - theta0]
                                            + B_lon U_lon + h_lon
    lateral (44, 78-81)         dX_lat/dt = A_lat X_lat + B_lat U_lat (+ h_lat)

Variables (SI units, angles in rad)::

    X_st  = [V alpha beta p q r theta phi]        (theta BEFORE phi, Eq. 42)
    U     = [T de dra dla drf dlf dr]              (= the model's input order)
    X_lon = [V alpha q theta],  U_lon = [T de das dfs],
            das = (dra + dla)/2, dfs = (drf + dlf)/2   (symmetric aileron/flap)
    X_lat = [beta p r phi],     U_lat = [daas dfas dr],
            daas = (dla - dra)/2, dfas = (dlf - drf)/2 (antisymmetric)

so that dra = das - daas, dla = das + daas, drf = dfs - dfas, dlf = dfs + dfas
(:func:`inputs_from_lon_lat`). Aerodynamic derivatives of the combined inputs
follow: C_das = C_dra + C_dla, C_daas = C_dla - C_dra (same for flaps).

What the full form covers
-------------------------
Eight of the twelve states of the direct model. psi, h, north and east are
left out, as in the paper: none of them feeds back into the other eight
except the altitude h, which enters only through the air density and is
therefore an exogenous argument (``altitude``) of every function here;
psi-dot = (q sin(phi) + r cos(phi))/cos(theta) and the navigation rows are
those of :meth:`RigidBodyModel.derivatives`. The kinematic rows (Eq. 71)
are exact; tan(theta) makes them singular at theta = +-90 deg.

Gravity and the trigonometric option
------------------------------------
The gravity vector of Eqs. 33-35 (Eq. 57, second vector; with the sin(theta)
correction, see below) is G(theta, phi) = [g G1, g G2/(V cos beta), g G3/V].
It is split as in Eq. 58,

    G(theta, phi) = G(0, 0) + A_g [theta, phi]^T,
    column theta = (G(theta, 0) - G(0, 0)) / theta,
    column phi   = (G(theta, phi) - G(theta, 0)) / phi,

G(0, 0) = g [S_a C_b, C_a/(V C_b), -S_a S_b/V] being exactly the constant
vector of Eq. 58, which goes into h. This order of the divided differences
(theta at phi = 0 first, then phi at the actual theta) is the one Eqs. 59-64
use (g_alpha_theta has no phi in it, g_alpha_phi has theta in it), and it is
the one that makes the lateral form (Eq. 80, whose beta row keeps only the
phi column) exact. With S1(x) = sin(x)/x and C1(x) = (cos(x) - 1)/x =
-2 sin^2(x/2)/x (limits 1 and 0), evaluated in closed form by :func:`S1`,
:func:`C1`, the columns are (before the factors g, g/(V C_b), g/V)::

    g_v_theta     = -S1(th) C_a C_b + C1(th) S_a C_b
    g_v_phi       = cos(th) [S1(ph) S_b + C1(ph) S_a C_b]
    g_alpha_theta =  S1(th) S_a + C1(th) C_a
    g_alpha_phi   = cos(th) C1(ph) C_a
    g_beta_theta  =  S1(th) C_a S_b - C1(th) S_a S_b
    g_beta_phi    = cos(th) [S1(ph) C_b - C1(ph) S_a S_b]

``trig="exact"`` (default) uses these, so A x + B u + h equals the direct
model to rounding. ``trig="polynomial"`` replaces sin and cos by the
polynomials of Eqs. 58-64, cos x ~ 1 + b1 x^2 + b2 x^4, sin x ~ a1 x + a2 x^3
+ a3 x^5 (default: Taylor values a1 = 1, a2 = -1/6, a3 = 1/120, b1 = -1/2,
b2 = 1/24, which the paper does not give), inside the same structure:
S1 -> a1 + a2 x^2 + a3 x^4, C1 -> b1 x + b2 x^3, cos(th) -> 1 + b1 th^2 +
b2 th^4. The result is the exact divided difference of the polynomial
gravity vector; with the Taylor values its error against the exact one is
bounded by the Taylor remainders |sin x - sin_p x| <= |x|^7/5040 and
|cos x - cos_p x| <= x^6/720 (see :func:`polynomial_gravity_error_bound`).
Only gravity is affected; the kinematic rows stay exact. Eqs. 59-64 as printed
additionally truncate the products (cos(th) S1(ph) etc.) at total degree 4;
:func:`paper_gravity_coefficients` evaluates them as printed or corrected.

Aerodynamics
------------
Every block is built from all 66 entries of K(alpha) (:mod:`models.aero`):
e.g. the beta column of the V row is qS/m [C_b (CX_beta C_a + CZ_beta S_a) +
S_b CY_beta]. The printed blocks keep only the entries that are nonzero for
FASER (CX_beta, CY_o, Cl_o, Cn_o, CY_q, Cl_q, CX_dr, Cl_de, ... are
absent); for the FASER K those entries are zero and the blocks here are the
printed ones entry by entry (checked in tests/test_matrix_form.py); for any
other K they stay exact.

Deviations from the printed equations (each has a test)
-------------------------------------------------------
1. Eq. 35 / Eq. 57 third row: ``sin(beta) cos(theta) cos(alpha)`` must be
   ``sin(beta) sin(theta) cos(alpha)`` (see :mod:`models.rigid_body`). The
   error propagates into Eq. 63, whose first term (b1 th + b2 th^3) C_a S_b
   is the theta-divided difference of the misprinted cos(theta) term; the
   correct term is (a1 + a2 th^2 + a3 th^4) C_a S_b. The printed Eq. 58
   constant -S_a S_b/V agrees with the corrected form only (the misprinted
   term would add C_a S_b/V to it), so Eqs. 57, 58 and 63 as printed are not
   consistent with each other.
2. Eq. 55, B_f2 first row, second column: ``S_beta V C_Y_dra`` must be
   ``S_beta V C_Y_dla`` (invisible for FASER, whose CY_dra = CY_dla = 0).
3. Eq. 60 lacks the a3 phi^4 term that the analogous Eq. 64 has (the
   truncation of ct*S1(phi) at degree 4 keeps it); with it the column error
   of the polynomial form is O(angle^5), without it O(angle^4).
4. Eq. 72 prints the row factors as g/sqrt(C_b) and g/sqrt(V); Eq. 58 (and
   the direct equations) give g/(V C_b) and g/V.
5. Eq. 74: h must contain Eq. 57 with the gravity vector replaced by its
   constant part (Eq. 58), the theta/phi part being in A_g; otherwise gravity
   counts twice. h also depends on the altitude through the density
   (Eq. 69 writes h(V, alpha, beta)); so does B.
6. Eq. 76: the theta column is the first-order Taylor term of gravity about
   theta0 (-g cos(alpha - theta0), g sin(alpha - theta0)/V), not exact.
   Default ``gravity="exact"`` uses the exact divided differences
   g [sin(alpha - theta) - sin(alpha - theta0)]/(theta - theta0) and
   g [cos(alpha - theta) - cos(alpha - theta0)]/((theta - theta0) V); at
   theta = theta0 they equal Eq. 76 (``gravity="paper"``). A_lon depends on
   theta0 (and, exactly, on theta), not on (V, alpha) only as Eq. 43 writes.
7. Eq. 80, B_beta rudder entry: ``C_beta C_Y_dr`` lacks the factor
   qbar S/(m V) (it is copied from Eq. 56, where that factor stands outside
   the matrix; as printed it is dimensionless instead of 1/s); the entry used
   here is qbar S C_b CY_dr/(m V). ``C_beta Y_daas`` means C_beta CY_daas.
8. Eq. 44 writes A_lat(V, alpha, beta, phi), B_lat(V, alpha); Eq. 78 gives
   the right arguments A_lat(V, alpha, beta, theta, phi), B_lat(V, alpha,
   beta) (theta enters through cos(phi) tan(theta) and cos(theta) in
   g_beta_phi; beta through S_b, C_b of B_beta).
9. The lateral form (no h, no longitudinal inputs) is exact only under
   conditions the paper states loosely ("q zero, V, alpha, theta at trim"):
   * q = 0: otherwise the phi row misses q sin(phi) tan(theta), the p, r rows
     miss the gyroscopic terms J_sub^-1 q [Jxz p + (Jyy - Jzz) r,
     (Jxx - Jyy) p - Jxz r] and the beta row the q-derivative force
     -qS S_b cbar/(2 m V^2) (CX_q C_a + CZ_q S_a) q (tiny for FASER, whose
     q force is pure lift at the spline breakpoints);
   * Jxy = Jyz = 0 (J_sub of Eq. 81);
   * the p, r and phi rows are then exact for ANY V, alpha, theta and
     longitudinal inputs (for FASER Cl, Cn do not depend on them);
   * the beta row is exact iff sin(beta) Vdot_lon = 0, where Vdot_lon =
     [(T + qS CX_lon) C_a + qS CZ_lon S_a]/m + g sin(alpha - theta) is the
     wings-level, beta = 0 airspeed rate: the beta-row error is exactly
     -(sin(beta)/V) Vdot_lon. Only the airspeed balance is needed, not the
     alpha or pitch balance. :func:`lateral_offset` returns this term (the
     missing h_lat), so A_lat X_lat + B_lat U_lat + h_lat equals the direct
     model's beta, p, r, phi rows for q = 0 at any longitudinal state/input.
   The assumption "V, alpha, theta frozen" is not a property of the direct
   dynamics: with r, phi != 0, theta-dot = -r sin(phi) and q-dot contains
   p r terms, so the longitudinal states do drift.
10. Eqs. 59-64 truncate the polynomial products at degree 4; trig =
   "polynomial" keeps the full products (it is the exact divided difference
   of the polynomial gravity vector).
"""
import numpy as np

from .atmosphere import G0, density

GRAVITY = G0

XST_NAMES = ("V", "alpha", "beta", "p", "q", "r", "theta", "phi")
XST_UNITS = ("m/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad")
# Indices of X_st in the 12-state vector of models.rigid_body (phi = 6, theta = 7).
XST_FROM_STATE = (0, 1, 2, 3, 4, 5, 7, 6)
XLON_NAMES = ("V", "alpha", "q", "theta")
XLON_FROM_STATE = (0, 1, 4, 7)
ULON_NAMES = ("thrust", "elevator", "aileron_sym", "flap_sym")
XLAT_NAMES = ("beta", "p", "r", "phi")
XLAT_FROM_STATE = (2, 3, 5, 6)
ULAT_NAMES = ("aileron_antisym", "flap_antisym", "rudder")

# U_lon = LON_INPUT_MATRIX @ u, U_lat = LAT_INPUT_MATRIX @ u  (u in the model's order).
LON_INPUT_MATRIX = np.array([
    [1, 0, 0, 0, 0, 0, 0],
    [0, 1, 0, 0, 0, 0, 0],
    [0, 0, 0.5, 0.5, 0, 0, 0],
    [0, 0, 0, 0, 0.5, 0.5, 0]], dtype=float)
LAT_INPUT_MATRIX = np.array([
    [0, 0, -0.5, 0.5, 0, 0, 0],
    [0, 0, 0, 0, -0.5, 0.5, 0],
    [0, 0, 0, 0, 0, 0, 1]], dtype=float)
# u = LON_TO_INPUT @ U_lon + LAT_TO_INPUT @ U_lat.
LON_TO_INPUT = np.array([
    [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 0, 0]],
    dtype=float)
LAT_TO_INPUT = np.array([
    [0, 0, 0], [0, 0, 0], [-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, 1]], dtype=float)

TAYLOR_COEFFICIENTS = {"a1": 1.0, "a2": -1.0 / 6.0, "a3": 1.0 / 120.0, "b1": -0.5, "b2": 1.0 / 24.0}
TRIG_OPTIONS = ("exact", "polynomial")
GRAVITY_OPTIONS = ("exact", "paper")


# ----------------------------------------------------------------------------
# Small helpers
# ----------------------------------------------------------------------------
def S1(x):
    """sin(x)/x, with the limit 1 at x = 0; array_like -> ndarray (same shape)."""
    x = np.asarray(x, dtype=float)
    return np.sinc(x / np.pi)


def C1(x):
    """(cos(x) - 1)/x = -2 sin^2(x/2)/x, limit 0 at x = 0, without cancellation."""
    x = np.asarray(x, dtype=float)
    half = 0.5 * x
    return -np.sin(half) * np.sinc(half / np.pi)


def _poly_trig(x, c):
    """Polynomial S1, C1 and cos of Eqs. 58-64: (a1 + a2 x^2 + a3 x^4, b1 x + b2 x^3, 1 + b1 x^2 + b2 x^4)."""
    x2 = x * x
    s1 = c["a1"] + x2 * (c["a2"] + x2 * c["a3"])
    c1 = x * (c["b1"] + x2 * c["b2"])
    cos = 1.0 + x2 * (c["b1"] + x2 * c["b2"])
    return s1, c1, cos


def _coefficients(coefficients):
    c = dict(TAYLOR_COEFFICIENTS)
    if coefficients is not None:
        unknown = set(coefficients) - set(c)
        if unknown:
            raise ValueError(f"coefficients: unknown keys {sorted(unknown)}; expected a1, a2, a3, b1, b2")
        c.update({k: float(v) for k, v in coefficients.items()})
    return c


def _check_option(name, value, options):
    if value not in options:
        raise ValueError(f"{name}: must be one of {options}, got {value!r}")


def _flat(*args):
    """Broadcast scalar-per-state arguments; return (batch shape, flat float arrays)."""
    arrs = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in args])
    shape = arrs[0].shape
    return shape, [a.reshape(-1) for a in arrs]


def _density(altitude):
    alt = np.asarray(altitude, dtype=float)
    uniq, inv = np.unique(alt, return_inverse=True)
    rho = np.array([density(float(h)) for h in uniq])
    return rho[inv].reshape(alt.shape)


def _aero(model, alpha):
    """K(alpha) for flat alpha (n,) -> (n, 6, 11)."""
    return np.array([model.aero.matrix(float(a)) for a in alpha]).reshape(len(alpha), 6, 11)


def _qS(model, V, altitude):
    return 0.5 * _density(altitude) * V * V * model.S


def _products_of_inertia(J):
    """Shin's (Jxx, Jyy, Jzz, Jxy, Jxz, Jyz) from the inertia matrix J = [[Jxx, -Jxy, -Jxz], ...]."""
    J = np.asarray(J, dtype=float)
    return J[0, 0], J[1, 1], J[2, 2], -J[0, 1], -J[0, 2], -J[1, 2]


def gyroscopic_matrix(J, p, q, r):
    """The matrix of Eq. 29, Omega(p, q, r), with Omega [p q r]^T = -omega x (J omega).

    Parameters
    ----------
    J : array_like (3, 3), kg m^2, inertia matrix (negative off-diagonal products)
    p, q, r : array_like, rad/s, broadcast together (batch shape ``s``)

    Returns
    -------
    ndarray (s + (3, 3)), kg m^2 / s
    """
    shape, (p, q, r) = _flat(p, q, r)
    Jxx, Jyy, Jzz, Jxy, Jzx, Jyz = _products_of_inertia(J)
    Om = np.empty((p.size, 3, 3))
    Om[:, 0, 0] = Jzx * q - Jxy * r
    Om[:, 0, 1] = Jyz * q - Jzz * r
    Om[:, 0, 2] = Jyy * q - Jyz * r
    Om[:, 1, 0] = Jzz * r - Jzx * p
    Om[:, 1, 1] = Jxy * r - Jyz * p
    Om[:, 1, 2] = Jzx * r - Jxx * p
    Om[:, 2, 0] = Jxy * p - Jyy * q
    Om[:, 2, 1] = Jxx * p - Jxy * q
    Om[:, 2, 2] = Jyz * p - Jzx * q
    return Om.reshape(shape + (3, 3))


# ----------------------------------------------------------------------------
# State and input conversions
# ----------------------------------------------------------------------------
def xst_from_state(x):
    """X_st = [V alpha beta p q r theta phi] from the 12-state vector(s) x (..., 12) -> (..., 8)."""
    return np.asarray(x)[..., list(XST_FROM_STATE)]


def xst_derivative(model, x, u):
    """Direct-model derivative reordered as dX_st/dt; x (12,), u (7,) -> (8,)."""
    return np.asarray(model.derivatives(x, u))[list(XST_FROM_STATE)]


def lon_inputs(u):
    """U_lon = [T, de, das, dfs] from u (..., 7) -> (..., 4); N and rad."""
    return np.asarray(u, dtype=float) @ LON_INPUT_MATRIX.T


def lat_inputs(u):
    """U_lat = [daas, dfas, dr] from u (..., 7) -> (..., 3); rad."""
    return np.asarray(u, dtype=float) @ LAT_INPUT_MATRIX.T


def inputs_from_lon_lat(U_lon, U_lat):
    """u (..., 7) from U_lon (..., 4) and U_lat (..., 3); inverse of :func:`lon_inputs`/:func:`lat_inputs`."""
    return np.asarray(U_lon, dtype=float) @ LON_TO_INPUT.T + np.asarray(U_lat, dtype=float) @ LAT_TO_INPUT.T


# ----------------------------------------------------------------------------
# Gravity (Eqs. 57-64, 72)
# ----------------------------------------------------------------------------
def gravity_vector(V, alpha, beta, theta, phi):
    """Gravity terms of [Vdot, alphadot, betadot] (Eqs. 33-35, sin(theta) corrected).

    Parameters
    ----------
    V : m/s; alpha, beta, theta, phi : rad (array_like, broadcast; batch shape ``s``)

    Returns
    -------
    ndarray (s + (3,)): [m/s^2, rad/s, rad/s]
    """
    shape, (V, a, b, th, ph) = _flat(V, alpha, beta, theta, phi)
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    st, ct, sp, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    g = GRAVITY
    out = np.stack([
        g * (ct * sp * sb - st * ca * cb + ct * cp * sa * cb),
        g * (ca * ct * cp + st * sa) / (V * cb),
        g * (ct * sp * cb + sb * st * ca - ct * cp * sa * sb) / V], axis=-1)
    return out.reshape(shape + (3,))


def _gravity_flat(V, a, b, th, ph, trig, coefficients):
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    if trig == "exact":
        s1t, c1t, ct = S1(th), C1(th), np.cos(th)
        s1p, c1p = S1(ph), C1(ph)
    else:
        c = _coefficients(coefficients)
        s1t, c1t, ct = _poly_trig(th, c)
        s1p, c1p, _ = _poly_trig(ph, c)
    g = GRAVITY
    kV, ka, kb = g, g / (V * cb), g / V
    Ag = np.empty((V.size, 3, 2))
    Ag[:, 0, 0] = kV * (-s1t * ca * cb + c1t * sa * cb)
    Ag[:, 0, 1] = kV * ct * (s1p * sb + c1p * sa * cb)
    Ag[:, 1, 0] = ka * (s1t * sa + c1t * ca)
    Ag[:, 1, 1] = ka * ct * c1p * ca
    Ag[:, 2, 0] = kb * (s1t * ca * sb - c1t * sa * sb)
    Ag[:, 2, 1] = kb * ct * (s1p * cb - c1p * sa * sb)
    g0 = np.stack([kV * sa * cb, ka * ca, -kb * sa * sb], axis=-1)
    return Ag, g0


def gravity_block(V, alpha, beta, theta, phi, trig="exact", coefficients=None):
    """A_g of Eq. 72 and the constant gravity vector of Eq. 58.

    ``gravity_vector(...) == A_g @ [theta, phi] + g0`` exactly for
    ``trig="exact"``; see the module docstring for the columns.

    Parameters
    ----------
    V : m/s; alpha, beta, theta, phi : rad (array_like, broadcast; batch shape ``s``)
    trig : {"exact", "polynomial"}
    coefficients : dict, optional
        a1, a2, a3, b1, b2 of the polynomial option (default Taylor values).

    Returns
    -------
    A_g : ndarray (s + (3, 2)); rows [Vdot, alphadot, betadot], columns
        [theta, phi]; units m/s^2/rad, 1/s, 1/s
    g0 : ndarray (s + (3,)); [m/s^2, rad/s, rad/s], = g [S_a C_b, C_a/(V C_b), -S_a S_b/V]
    """
    _check_option("trig", trig, TRIG_OPTIONS)
    shape, (V, a, b, th, ph) = _flat(V, alpha, beta, theta, phi)
    Ag, g0 = _gravity_flat(V, a, b, th, ph, trig, coefficients)
    return Ag.reshape(shape + (3, 2)), g0.reshape(shape + (3,))


def paper_gravity_coefficients(alpha, beta, theta, phi, coefficients=None, as_printed=True):
    """g_v_theta ... g_beta_phi of Eqs. 59-64 (dimensionless), as printed or corrected.

    The A_g of the paper is ``[[g g_vt, g g_vp], [g/(V C_b) g_at, g/(V C_b) g_ap],
    [g/V g_bt, g/V g_bp]]``. ``as_printed=False`` applies the two corrections of
    the module docstring: a3 phi^4 added to Eq. 60, and the first term of
    Eq. 63 (b1 th + b2 th^3) C_a S_b replaced by (a1 + a2 th^2 + a3 th^4) C_a S_b.

    Parameters
    ----------
    alpha, beta, theta, phi : rad (array_like, broadcast; batch shape ``s``)
    coefficients : dict, optional, a1..b2 (default Taylor values)
    as_printed : bool

    Returns
    -------
    ndarray (s + (3, 2)): [[g_vt, g_vp], [g_at, g_ap], [g_bt, g_bp]]
    """
    c = _coefficients(coefficients)
    a1, a2, a3, b1, b2 = (c[k] for k in ("a1", "a2", "a3", "b1", "b2"))
    shape, (a, b, th, ph) = _flat(alpha, beta, theta, phi)
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    t2, p2 = th * th, ph * ph
    s1t = a1 + a2 * t2 + a3 * t2 * t2
    c1t = b1 * th + b2 * th * t2
    a3p4 = 0.0 if as_printed else a3 * p2 * p2
    out = np.empty((a.size, 3, 2))
    out[:, 0, 0] = -s1t * ca * cb + c1t * sa * cb                                       # Eq. 59
    out[:, 0, 1] = (a1 + a2 * (1 + b1 * t2) * p2 + a3p4 + a1 * b1 * t2 + a1 * b2 * t2 * t2) * sb \
        + ((b1 + b1 ** 2 * t2) * ph + b2 * ph * p2) * sa * cb                            # Eq. 60
    out[:, 1, 0] = s1t * sa + c1t * ca                                                   # Eq. 61
    out[:, 1, 1] = (b1 * ph + b2 * ph * p2 + b1 ** 2 * t2 * ph) * ca                    # Eq. 62
    first = c1t if as_printed else s1t
    out[:, 2, 0] = first * ca * sb - c1t * sa * sb                                      # Eq. 63
    out[:, 2, 1] = (a1 + a2 * (1 + b1 * t2) * p2 + a3 * p2 * p2 + a1 * b1 * t2 + a1 * b2 * t2 * t2) * cb \
        - (b1 * ph + b2 * ph * p2 + b1 ** 2 * t2 * ph) * sa * sb                         # Eq. 64
    return out.reshape(shape + (3, 2))


def polynomial_gravity_error_bound(V, alpha, beta, theta, phi):
    """Bound on |gravity(trig="polynomial", Taylor values) - gravity(exact)| per row.

    From the Taylor remainders e_s(x) = |x|^7/5040 >= |sin x - sin_p x| and
    e_c(x) = x^6/720 >= |cos x - cos_p x| (Lagrange form, valid for all x) and
    |a_p b_p - a b| <= |a_p - a| |b_p| + |a| |b_p - b| with |sin|, |cos| <= 1:

        E(ct sp) <= e_c(th) (1 + e_s(ph)) + e_s(ph)
        E(st)    <= e_s(th)
        E(ct cp) <= e_c(th) (1 + e_c(ph)) + e_c(ph)

    Row V:     g [E(ct sp)|S_b| + E(st)|C_a C_b| + E(ct cp)|S_a C_b|]
    Row alpha: g/(V C_b) [E(ct cp)|C_a| + E(st)|S_a|]
    Row beta:  g/V [E(ct sp)|C_b| + E(st)|C_a S_b| + E(ct cp)|S_a S_b|]

    Returns
    -------
    ndarray (s + (3,)): [m/s^2, rad/s, rad/s]
    """
    shape, (V, a, b, th, ph) = _flat(V, alpha, beta, theta, phi)
    sa, ca, sb, cb = np.abs(np.sin(a)), np.abs(np.cos(a)), np.abs(np.sin(b)), np.abs(np.cos(b))
    es = lambda x: np.abs(x) ** 7 / 5040.0
    ec = lambda x: x ** 6 / 720.0
    e_ctsp = ec(th) * (1 + es(ph)) + es(ph)
    e_st = es(th)
    e_ctcp = ec(th) * (1 + ec(ph)) + ec(ph)
    g = GRAVITY
    out = np.stack([
        g * (e_ctsp * sb + e_st * ca * cb + e_ctcp * sa * cb),
        g / (V * cb) * (e_ctcp * ca + e_st * sa),
        g / V * (e_ctsp * cb + e_st * ca * sb + e_ctcp * sa * sb)], axis=-1)
    return out.reshape(shape + (3,))


# ----------------------------------------------------------------------------
# Blocks of Appendix A
# ----------------------------------------------------------------------------
def _wind_projection(V, a, b):
    """W (n, 3, 3): [Vdot, alphadot, betadot] = W [X, Y, Z]/m (body forces, N)."""
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    W = np.empty((V.size, 3, 3))
    W[:, 0, 0], W[:, 0, 1], W[:, 0, 2] = ca * cb, sb, sa * cb
    W[:, 1, 0], W[:, 1, 1], W[:, 1, 2] = -sa / (V * cb), 0.0, ca / (V * cb)
    W[:, 2, 0], W[:, 2, 1], W[:, 2, 2] = -ca * sb / V, cb / V, -sa * sb / V
    return W


def _force_flat(model, V, a, b, K, qS):
    n = V.size
    m = model.mass
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    W = _wind_projection(V, a, b)
    P = (qS / m)[:, None, None] * np.einsum("nij,njk->nik", W, K[:, :3, :])   # (n, 3, 11)
    kb = (model.b / (2.0 * V))[:, None]
    kc = (model.cbar / (2.0 * V))[:, None]
    A = np.zeros((n, 3, 6))
    A[:, :, 2] = P[:, :, 1]
    A[:, :, 3] = P[:, :, 2] * kb
    A[:, :, 4] = P[:, :, 3] * kc
    A[:, :, 5] = P[:, :, 4] * kb
    # Kinematic (non-aerodynamic) terms of Eqs. 34-35.
    A[:, 1, 3] += -ca * sb / cb
    A[:, 1, 4] += 1.0
    A[:, 1, 5] += -sa * sb / cb
    A[:, 2, 3] += sa
    A[:, 2, 5] += -ca
    B = np.empty((n, 3, 7))
    B[:, :, 0] = W[:, :, 0] / m
    B[:, :, 1:] = P[:, :, 5:]
    h_aero = P[:, :, 0]
    return A, B, h_aero


def force_blocks(model, V, alpha, beta, altitude):
    """A_force (Eq. 52), B_force (Eqs. 53-56) and h_force (Eq. 57, gravity part = Eq. 58 constant).

    dot[V, alpha, beta] = A_force [V alpha beta p q r] + B_force U + h_force
    + A_g [theta phi] (the last from :func:`gravity_block`).

    Parameters
    ----------
    model : RigidBodyModel
    V : m/s; alpha, beta : rad; altitude : m (array_like, broadcast; batch shape ``s``)

    Returns
    -------
    A_force : ndarray (s + (3, 6)); columns V, alpha (zero), beta, p, q, r
    B_force : ndarray (s + (3, 7)); columns T (per N), de ... dr (per rad)
    h_force : ndarray (s + (3,)); [m/s^2, rad/s, rad/s], aerodynamic "one" column
        plus g0 of Eq. 58
    """
    shape, (V, a, b, alt) = _flat(V, alpha, beta, altitude)
    K = _aero(model, a)
    A, B, h_aero = _force_flat(model, V, a, b, K, _qS(model, V, alt))
    _, g0 = _gravity_flat(V, a, b, np.zeros_like(V), np.zeros_like(V), "exact", None)
    return A.reshape(shape + (3, 6)), B.reshape(shape + (3, 7)), (h_aero + g0).reshape(shape + (3,))


def _moment_flat(model, V, p, q, r, K, qS):
    n = V.size
    D = np.array([model.b, model.cbar, model.b])
    PM = qS[:, None, None] * D[None, :, None] * K[:, 3:, :]    # (n, 3, 11), N m per regressor
    Om = gyroscopic_matrix(model.J, p, q, r).reshape(n, 3, 3)
    kb = (model.b / (2.0 * V))[:, None]
    kc = (model.cbar / (2.0 * V))[:, None]
    A = np.zeros((n, 3, 6))
    A[:, :, 2] = PM[:, :, 1]
    A[:, :, 3] = PM[:, :, 2] * kb + Om[:, :, 0]
    A[:, :, 4] = PM[:, :, 3] * kc + Om[:, :, 1]
    A[:, :, 5] = PM[:, :, 4] * kb + Om[:, :, 2]
    B = np.zeros((n, 3, 7))
    B[:, :, 1:] = PM[:, :, 5:]
    return A, B, PM[:, :, 0]


def moment_blocks(model, V, alpha, p, q, r, altitude):
    """A_m (Eq. 66), B_m (Eq. 67), h_m (Eq. 68), before J^-1.

    dot[p, q, r] = J^-1 (A_m [V alpha beta p q r] + B_m U + h_m)  (Eq. 65).

    Parameters
    ----------
    model : RigidBodyModel
    V : m/s; alpha : rad; p, q, r : rad/s; altitude : m (broadcast; batch ``s``)

    Returns
    -------
    A_m : ndarray (s + (3, 6)), N m per state unit (gyroscopic terms in the p, q, r columns)
    B_m : ndarray (s + (3, 7)), N m per input unit (thrust column zero)
    h_m : ndarray (s + (3,)), N m
    """
    shape, (V, a, p, q, r, alt) = _flat(V, alpha, p, q, r, altitude)
    K = _aero(model, a)
    A, B, h = _moment_flat(model, V, p, q, r, K, _qS(model, V, alt))
    return A.reshape(shape + (3, 6)), B.reshape(shape + (3, 7)), h.reshape(shape + (3,))


def kinematic_block(theta, phi):
    """A_tp of Eq. 71: rows [theta-dot, phi-dot], columns [V alpha beta p q r]; shape s + (2, 6)."""
    shape, (th, ph) = _flat(theta, phi)
    sp, cp, tt = np.sin(ph), np.cos(ph), np.tan(th)
    A = np.zeros((th.size, 2, 6))
    A[:, 0, 4], A[:, 0, 5] = cp, -sp
    A[:, 1, 3], A[:, 1, 4], A[:, 1, 5] = 1.0, sp * tt, cp * tt
    return A.reshape(shape + (2, 6))


# ----------------------------------------------------------------------------
# Full form (Eqs. 42, 69-74)
# ----------------------------------------------------------------------------
def full_matrices(model, x_st, altitude, trig="exact", coefficients=None):
    """A(x), B(x), h(x) of Eq. 69: dX_st/dt = A X_st + B U + h.

    Parameters
    ----------
    model : RigidBodyModel
    x_st : array_like (..., 8), [V alpha beta p q r theta phi] (m/s, rad, rad/s)
    altitude : array_like, m, broadcast against ``x_st[..., 0]`` (density only)
    trig : {"exact", "polynomial"}, gravity partition (module docstring)
    coefficients : dict, optional, a1..b2 for ``trig="polynomial"``

    Returns
    -------
    A : ndarray (... , 8, 8)
    B : ndarray (... , 8, 7), inputs [T de dra dla drf dlf dr] (N, rad)
    h : ndarray (... , 8)

    ``A @ x_st + B @ u + h`` equals ``RigidBodyModel.derivatives(x, u)`` at
    the indices XST_FROM_STATE (exactly, up to rounding, for trig="exact").
    """
    _check_option("trig", trig, TRIG_OPTIONS)
    x_st = np.asarray(x_st, dtype=float)
    if x_st.shape[-1] != 8:
        raise ValueError(f"x_st: last axis must have length 8, got shape {x_st.shape}")
    shape, (V, a, b, p, q, r, th, ph, alt) = _flat(*(x_st[..., i] for i in range(8)), altitude)
    n = V.size
    K = _aero(model, a)
    qS = _qS(model, V, alt)
    Af, Bf, hf = _force_flat(model, V, a, b, K, qS)
    Am, Bm, hm = _moment_flat(model, V, p, q, r, K, qS)
    Ag, g0 = _gravity_flat(V, a, b, th, ph, trig, coefficients)
    Atp = kinematic_block(th, ph).reshape(n, 2, 6)
    Jinv = model.Jinv
    A = np.zeros((n, 8, 8))
    A[:, 0:3, 0:6] = Af
    A[:, 0:3, 6:8] = Ag
    A[:, 3:6, 0:6] = np.einsum("ij,njk->nik", Jinv, Am)
    A[:, 6:8, 0:6] = Atp
    B = np.zeros((n, 8, 7))
    B[:, 0:3] = Bf
    B[:, 3:6] = np.einsum("ij,njk->nik", Jinv, Bm)
    h = np.zeros((n, 8))
    h[:, 0:3] = hf + g0
    h[:, 3:6] = hm @ Jinv.T
    return A.reshape(shape + (8, 8)), B.reshape(shape + (8, 7)), h.reshape(shape + (8,))


# ----------------------------------------------------------------------------
# Longitudinal form (Eqs. 43, 75-77)
# ----------------------------------------------------------------------------
def longitudinal_state(V, alpha, q, theta, theta0):
    """[V, alpha, q, theta - theta0], the vector A_lon multiplies; shape s + (4,)."""
    shape, (V, a, q, th, th0) = _flat(V, alpha, q, theta, theta0)
    return np.stack([V, a, q, th - th0], axis=-1).reshape(shape + (4,))


def longitudinal_matrices(model, V, alpha, theta, theta0, altitude, gravity="exact"):
    """A_lon, B_lon, h_lon of Eqs. 75-77 (beta = p = r = phi = 0, Jxy = Jyz = 0).

    d[V, alpha, q, theta]/dt = A_lon [V, alpha, q, theta - theta0] + B_lon U_lon + h_lon,
    U_lon = [T, de, das, dfs]. The first two columns of A_lon are zero; its
    q column is that of Eq. 76; its theta column is the gravity term:

    * ``gravity="exact"`` (default): the exact divided differences, with
      D = theta - theta0 and a0 = alpha - theta0,
      V row  g [sin(alpha - theta) - sin(a0)]/D = g [sin(a0) C1(D) - cos(a0) S1(D)],
      alpha row g [cos(alpha - theta) - cos(a0)]/(D V) = g [cos(a0) C1(D) + sin(a0) S1(D)]/V,
      so the form equals the direct model exactly at any theta;
    * ``gravity="paper"``: Eq. 76 as printed, -g cos(a0) and g sin(a0)/V, the
      first-order Taylor terms (error O(D^2)).

    At theta = theta0 (D = 0: S1 = 1, C1 = 0) the exact column equals Eq. 76.
    The pitch row uses 1/Jyy (Jxy = Jyz = 0 assumed, as the paper does; FASER
    satisfies it). Symmetric-surface derivatives: C_das = C_dra + C_dla,
    C_dfs = C_drf + C_dlf.

    Parameters
    ----------
    model : RigidBodyModel
    V : m/s; alpha, theta, theta0 : rad; altitude : m (broadcast; batch ``s``)
    gravity : {"exact", "paper"}

    Returns
    -------
    A_lon : ndarray (s + (4, 4)); B_lon : ndarray (s + (4, 4)); h_lon : ndarray (s + (4,))
    """
    _check_option("gravity", gravity, GRAVITY_OPTIONS)
    shape, (V, a, th, th0, alt) = _flat(V, alpha, theta, theta0, altitude)
    n = V.size
    K = _aero(model, a)
    qS = _qS(model, V, alt)
    m, c, Jyy = model.mass, model.cbar, model.J[1, 1]
    sa, ca = np.sin(a), np.cos(a)
    CX, CZ, Cm = K[:, 0, :], K[:, 2, :], K[:, 4, :]
    # Columns of U_lon (T has no aerodynamic coefficient): de, das, dfs.
    Clon = lambda C: np.stack([C[:, 5], C[:, 6] + C[:, 7], C[:, 8] + C[:, 9]], axis=-1)
    CXu, CZu, Cmu = Clon(CX), Clon(CZ), Clon(Cm)
    a0 = a - th0
    g = GRAVITY
    if gravity == "exact":
        D = th - th0
        s1, c1 = S1(D), C1(D)
        gV = g * (np.sin(a0) * c1 - np.cos(a0) * s1)
        ga = g * (np.cos(a0) * c1 + np.sin(a0) * s1) / V
    else:
        gV = -g * np.cos(a0)
        ga = g * np.sin(a0) / V
    A = np.zeros((n, 4, 4))
    A[:, 0, 2] = qS * c / (2 * m * V) * (CX[:, 3] * ca + CZ[:, 3] * sa)
    A[:, 0, 3] = gV
    A[:, 1, 2] = 1.0 + qS * c / (2 * m * V * V) * (CZ[:, 3] * ca - CX[:, 3] * sa)
    A[:, 1, 3] = ga
    A[:, 2, 2] = qS * c * c / (2 * V * Jyy) * Cm[:, 3]
    A[:, 3, 2] = 1.0
    B = np.zeros((n, 4, 4))
    B[:, 0, 0] = ca / m
    B[:, 1, 0] = -sa / (m * V)
    B[:, 0, 1:] = (qS / m)[:, None] * (CXu * ca[:, None] + CZu * sa[:, None])
    B[:, 1, 1:] = (qS / (m * V))[:, None] * (CZu * ca[:, None] - CXu * sa[:, None])
    B[:, 2, 1:] = (qS * c / Jyy)[:, None] * Cmu
    h = np.zeros((n, 4))
    h[:, 0] = qS / m * (CX[:, 0] * ca + CZ[:, 0] * sa) + g * np.sin(a0)
    h[:, 1] = qS / (m * V) * (CZ[:, 0] * ca - CX[:, 0] * sa) + g * np.cos(a0) / V
    h[:, 2] = qS * c / Jyy * Cm[:, 0]
    return A.reshape(shape + (4, 4)), B.reshape(shape + (4, 4)), h.reshape(shape + (4,))


# ----------------------------------------------------------------------------
# Lateral-directional form (Eqs. 44, 78-81)
# ----------------------------------------------------------------------------
def _jsub_inv(model):
    """J_sub^-1 of Eq. 81, J_sub = [[Jxx, -Jxz], [-Jxz, Jzz]] (Jxy = Jyz = 0 assumed)."""
    J = model.J
    return np.linalg.inv(np.array([[J[0, 0], J[0, 2]], [J[2, 0], J[2, 2]]]))


def _lat_coeffs(K):
    """Aerodynamic columns of U_lat: daas = dla - dra, dfas = dlf - drf, dr -> (n, 6, 3)."""
    return np.stack([K[:, :, 7] - K[:, :, 6], K[:, :, 9] - K[:, :, 8], K[:, :, 10]], axis=-1)


def lateral_matrices(model, V, alpha, beta, theta, phi, altitude, trig="exact", coefficients=None):
    """A_lat(V, alpha, beta, theta, phi), B_lat(V, alpha, beta) of Eqs. 78-81.

    dX_lat/dt = A_lat X_lat + B_lat U_lat (+ :func:`lateral_offset`), X_lat =
    [beta p r phi], U_lat = [daas dfas dr]. With q = 0 and Jxy = Jyz = 0 the p,
    r and phi rows equal the direct model exactly; the beta row does when
    sin(beta) Vdot_lon = 0 (trimmed airspeed; see the module docstring, item 9).

    Rows: beta (Eq. 80 A_beta, B_beta with the rudder entry qbar S C_b CY_dr/(m V)
    instead of the printed C_b CY_dr), p and r (J_sub^-1 times the moment rows),
    phi ([0 1 cos(phi) tan(theta) 0], B_phi = 0). The phi column of the beta
    row is (g/V) g_beta_phi, the phi column of the full A_g (``trig`` as there).

    Parameters
    ----------
    model : RigidBodyModel
    V : m/s; alpha, beta, theta, phi : rad; altitude : m (broadcast; batch ``s``)
    trig : {"exact", "polynomial"}; coefficients : dict, optional

    Returns
    -------
    A_lat : ndarray (s + (4, 4)); B_lat : ndarray (s + (4, 3))
    """
    _check_option("trig", trig, TRIG_OPTIONS)
    shape, (V, a, b, th, ph, alt) = _flat(V, alpha, beta, theta, phi, altitude)
    n = V.size
    K = _aero(model, a)
    qS = _qS(model, V, alt)
    m, span = model.mass, model.b
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    W = _wind_projection(V, a, b)
    Pb = (qS / m)[:, None] * np.einsum("nj,njk->nk", W[:, 2, :], K[:, :3, :])   # beta row, (n, 11)
    kb = span / (2.0 * V)
    Ag, _ = _gravity_flat(V, a, b, th, ph, trig, coefficients)
    Ji = _jsub_inv(model)
    Klat = _lat_coeffs(K)
    A = np.zeros((n, 4, 4))
    A[:, 0, 0] = Pb[:, 1]
    A[:, 0, 1] = sa + Pb[:, 2] * kb
    A[:, 0, 2] = -ca + Pb[:, 4] * kb
    A[:, 0, 3] = Ag[:, 2, 1]
    Mlr = np.stack([K[:, 3, :], K[:, 5, :]], axis=1) * (qS * span)[:, None, None]   # (n, 2, 11), N m
    Mcols = np.stack([Mlr[:, :, 1], Mlr[:, :, 2] * kb[:, None], Mlr[:, :, 4] * kb[:, None]], axis=-1)
    A[:, 1:3, 0:3] = np.einsum("ij,njk->nik", Ji, Mcols)
    A[:, 3, 1] = 1.0
    A[:, 3, 2] = np.cos(ph) * np.tan(th)
    B = np.zeros((n, 4, 3))
    B[:, 0, :] = (qS / m)[:, None] * np.einsum("nj,njk->nk", W[:, 2, :], Klat[:, :3, :])
    B[:, 1:3, :] = (qS * span)[:, None, None] * np.einsum("ij,njk->nik", Ji, Klat[:, [3, 5], :])
    return A.reshape(shape + (4, 4)), B.reshape(shape + (4, 3))


def lateral_offset(model, V, alpha, beta, theta, U_lon, altitude):
    """h_lat: what Eq. 78 leaves out at q = 0, so that the lateral rows become exact.

    A_lat X_lat + B_lat U_lat + h_lat equals the direct model's
    [beta-dot, p-dot, r-dot, phi-dot] at q = 0 for any V, alpha, theta and
    longitudinal inputs (Jxy = Jyz = 0). Components:

    beta:  (1/(m V)) [C_b Y_r - S_b (C_a X_r + S_a Z_r)] - (g/V) S_b sin(alpha - theta),
           X_r = T + qS CX_r, Y_r = qS CY_r, Z_r = qS CZ_r from the "one" column
           and the U_lon columns of K; for FASER (CY_r = 0) this is
           -(sin(beta)/V) Vdot_lon, zero in an airspeed trim;
    p, r:  J_sub^-1 qS b [Cl_r, Cn_r] (zero for FASER); phi: 0.

    Parameters
    ----------
    model : RigidBodyModel
    V : m/s; alpha, beta, theta : rad; altitude : m (broadcast; batch ``s``)
    U_lon : array_like (..., 4), [T (N), de, das, dfs (rad)], broadcast against ``s``

    Returns
    -------
    ndarray (s + (4,)): [rad/s, rad/s^2, rad/s^2, rad/s]
    """
    U_lon = np.asarray(U_lon, dtype=float)
    shape, flat = _flat(V, alpha, beta, theta, altitude, *(U_lon[..., i] for i in range(4)))
    V, a, b, th, alt, T, de, das, dfs = flat
    n = V.size
    K = _aero(model, a)
    qS = _qS(model, V, alt)
    m = model.mass
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    Cr = K[:, :, 0] + K[:, :, 5] * de[:, None] + (K[:, :, 6] + K[:, :, 7]) * das[:, None] \
        + (K[:, :, 8] + K[:, :, 9]) * dfs[:, None]                                     # (n, 6)
    X, Y, Z = T + qS * Cr[:, 0], qS * Cr[:, 1], qS * Cr[:, 2]
    out = np.zeros((n, 4))
    out[:, 0] = (cb * Y - sb * (ca * X + sa * Z)) / (m * V) - GRAVITY * sb * np.sin(a - th) / V
    out[:, 1:3] = (qS * model.b)[:, None] * (Cr[:, [3, 5]] @ _jsub_inv(model).T)
    return out.reshape(shape + (4,))
