"""The ``derivative-table`` aerodynamic model: stability derivatives over the flight condition.

For an aircraft whose data are non-dimensional stability derivatives at a few
flight conditions (the Boeing 747 of NASA CR-2144), every entry ``c`` of the
table (CL0, CLalpha, Cmq, ...) is a function of Mach number and altitude,
``c(M, h)``, interpolated across the tabulated conditions (scheme below), and
the coefficients are affine in the motion and control variables at that
condition (stability axes, angles in rad)::

    CL_w = CL0 + CLalpha alpha                                   wing-body lift
    CL   = CL_w + CLq qhat + CLde de + CLih ih
    CD   = CD0 + CDk CL_w^2                                      parabolic polar
    Cm   = Cm0 + Cmalpha alpha + (Cmq + Cmalphadot) qhat + Cmde de + Cmih ih
    CY   = CYbeta beta + CYdr dr
    Cl_s = Clbeta beta + Clp phat_s + Clr rhat_s + Clda da + Cldr dr
    Cn_s = Cnbeta beta + Cnp phat_s + Cnr rhat_s + Cnda da + Cndr dr

with qhat = q cbar/(2V), phat_s, rhat_s the stability-axis rates (body rates
rotated by alpha) times b/(2V), ih the stabiliser, da = (left - right)/2
aileron and dr = (upper + lower)/2 rudder. Body axes as for every aircraft:
CX = -CD cos(alpha) + CL sin(alpha), CZ = -CD sin(alpha) - CL cos(alpha),
Cl = Cl_s cos(alpha) - Cn_s sin(alpha), Cn = Cl_s sin(alpha) + Cn_s cos(alpha).

Choices the data leave open (each documented in the data file and README):

* alpha-dot: the Cmalphadot term acts on q (alpha-dot = q at constant
  flight-path angle), so the equations stay explicit; CLalphadot, whose sign
  the sources dispute, is left out.
* Mach derivatives (CLM, CDM, CmM) are not added: the interpolation across
  conditions carries the Mach effect.
* Stabiliser derivatives: the elevator's times ``stabilizer_effectiveness_ratio``.

Interpolation: along each tabulated altitude, piecewise linear in Mach
through that altitude's conditions (constant beyond the first and last);
then linear in altitude between the tabulated altitudes (constant above the
highest and below the lowest). An entry a condition lacks was filled when
the model was built by the same scheme over the conditions that have it.
Entries named in ``mach_integrals`` (the 747: Cm0 from CmM) are instead, along
each altitude, the value at the one condition there that gives it plus the
integral in Mach of their derivative entry (piecewise quadratic, C1, with
slope exactly the interpolated derivative; linear beyond the end conditions).
Everything is evaluated with plain arithmetic on real or complex numbers
(complex-step differentiation through Mach and altitude works).
"""
import bisect
import math

import numpy as np

from .atmosphere import isa

ENTRIES = ("CL0", "CLalpha", "CLq", "CLdeltae", "CD0", "CDk", "Cm0", "Cmalpha", "Cmq", "Cmalphadot",
           "Cmdeltae", "CYbeta", "CYdeltar", "Clbeta", "Clp", "Clr", "Cldeltaa", "Cldeltar",
           "Cnbeta", "Cnp", "Cnr", "Cndeltaa", "Cndeltar", "CmM")
SURFACES = ("elevator", "stabilizer", "right_aileron", "left_aileron", "upper_rudder", "lower_rudder")
_E = {name: i for i, name in enumerate(ENTRIES)}


class DerivativeTableError(ValueError):
    """The derivative table cannot define a model; the message names the entry."""


class DerivativeTableAero:
    """Coefficients from stability derivatives interpolated over (Mach, altitude).

    Parameters
    ----------
    conditions : list of dict
        Each with ``altitude_m``, ``mach`` and every name of ENTRIES (a
        number, or None where the data have none).
    b, cbar : float, span and chord, m
    stabilizer_ratio : float, stabiliser derivatives / elevator derivatives
    alpha_range : (float, float), rad, where the model is trusted

    Attributes
    ----------
    levels : ndarray (nlev,), m, the tabulated altitudes
    mach : list of ndarray, the Mach numbers of each level's conditions
    values : list of ndarray (n_at_level, len(ENTRIES)), the entries there (filled)
    alpha_range : (float, float), rad
    """

    kind = "derivative-table"

    def __init__(self, conditions, b, cbar, stabilizer_ratio, alpha_range, mach_integrals=None):
        self.b, self.cbar = float(b), float(cbar)
        self.stabilizer_ratio = float(stabilizer_ratio)
        self.alpha_range = (float(alpha_range[0]), float(alpha_range[1]))
        alts = sorted({float(c["altitude_m"]) for c in conditions})
        raw = []
        for h in alts:
            rows = sorted((c for c in conditions if float(c["altitude_m"]) == h), key=lambda c: c["mach"])
            raw.append((np.array([float(c["mach"]) for c in rows]),
                        np.array([[np.nan if c[k] is None else float(c[k]) for k in ENTRIES] for c in rows])))
        self.levels = np.array(alts)
        self.mach = [m for m, _ in raw]
        self.values = []
        self.mach_integrals = dict(mach_integrals or {})
        for name, deriv in self.mach_integrals.items():
            if name not in _E or deriv not in _E:
                raise DerivativeTableError(f"derivative_table.mach_integrals.{name}: unknown entry {name} or {deriv}")
            for h, (m, v) in zip(alts, raw):
                if np.isfinite(v[:, _E[name]]).sum() != 1:
                    raise DerivativeTableError(
                        f"derivative_table.conditions: {name} must be given at exactly one condition of altitude {h:g} m "
                        "(the anchor of its Mach integral)")
        for j, k in enumerate(ENTRIES):
            if not any(np.isfinite(v[:, j]).any() for _, v in raw):
                raise DerivativeTableError(f"derivative_table.conditions: no condition gives {k}")
        for lev, (m, v) in enumerate(raw):
            filled = v.copy()
            for i in range(len(m)):
                for j in range(len(ENTRIES)):
                    if not np.isfinite(filled[i, j]):
                        filled[i, j] = _sparse_value(raw, self.levels, j, m[i], self.levels[lev])
            for name, deriv in self.mach_integrals.items():
                j, jd = _E[name], _E[deriv]
                a = int(np.nonzero(np.isfinite(v[:, j]))[0][0])
                # Trapezoid sums of the (linear) derivative from the anchor: exact node values.
                cum = np.concatenate([[0.0], np.cumsum(0.5 * (filled[1:, jd] + filled[:-1, jd]) * np.diff(m))])
                filled[:, j] = v[a, j] + cum - cum[a]
            self.values.append(filled)
        self._integrals = [(_E[n], _E[d]) for n, d in self.mach_integrals.items()]
        self._lists = [(m.tolist(), [row for row in v]) for m, v in zip(self.mach, self.values)]
        self._level_list = self.levels.tolist()

    def native_constants(self):
        """The table the native backend's C derivative-table model evaluates (fmus/native/codegen.py), as plain
        data.

        Returns
        -------
        dict
            ``kind``: ``"derivative-table"``; ``levels``: ndarray (n_levels,), m, the altitudes; ``mach``: list
            (n_levels) of ndarray (n_mach_k,), the Mach numbers of each level; ``values``: list (n_levels) of ndarray
            (n_mach_k, len(ENTRIES)), the filled table of each level; ``integrals``: list of (entry index, index of
            its Mach derivative) of the entries integrated along Mach; ``stabilizer_ratio``: float.
        """
        return {"kind": "derivative-table", "levels": self.levels.copy(), "mach": [m.copy() for m in self.mach],
                "values": [v.copy() for v in self.values], "integrals": list(self._integrals),
                "stabilizer_ratio": self.stabilizer_ratio}

    # ------------------------------------------------------------------ table
    def entries(self, mach, altitude):
        """All ENTRIES at (mach, altitude), ndarray (len(ENTRIES),) (real or complex)."""
        levels = self.levels
        hr = altitude.real if isinstance(altitude, complex) else altitude
        if hr <= levels[0]:
            return self._at_level(0, mach)
        if hr >= levels[-1]:
            return self._at_level(len(levels) - 1, mach)
        k = bisect.bisect_right(self._level_list, hr) - 1          # np.searchsorted(levels, hr, "right") - 1
        w = (altitude - levels[k]) / (levels[k + 1] - levels[k])
        return (1.0 - w) * self._at_level(k, mach) + w * self._at_level(k + 1, mach)

    def _at_level(self, lev, mach):
        m, rows = self._lists[lev]
        mr = mach.real if isinstance(mach, complex) else mach
        if len(m) == 1 or mr <= m[0] or mr >= m[-1]:
            end = 0 if (len(m) == 1 or mr <= m[0]) else len(m) - 1
            out = rows[end] + 0.0 * mach
            for j, jd in self._integrals:            # linear beyond the ends, slope the end derivative
                out[j] = rows[end][j] + rows[end][jd] * (mach - m[end])
            return out
        i = 0
        while mr >= m[i + 1]:
            i += 1
        d = mach - m[i]
        w = d / (m[i + 1] - m[i])
        out = (1.0 - w) * rows[i] + w * rows[i + 1]
        for j, jd in self._integrals:                # integral of the linear derivative from node i
            out[j] = rows[i][j] + d * (rows[i][jd] + 0.5 * w * (rows[i + 1][jd] - rows[i][jd]))
        return out

    def entry(self, name, mach, altitude):
        """One entry by name at (mach, altitude)."""
        return self.entries(mach, altitude)[_E[name]]

    # ------------------------------------------------------------------ coefficients
    def state_coefficients(self, x, u):
        """Body-axis coefficients and dynamic pressure at state ``x`` with inputs ``u``.

        Parameters
        ----------
        x : list, the rigid-body state (V, alpha, beta, p, q, r, ..., h at index 9)
        u : list (7,), thrust (N) and the surfaces of SURFACES (rad)

        Returns
        -------
        C : list of 6, [CX, CY, CZ, Cl, Cm, Cn]
        qbar : Pa
        """
        V, alpha, beta, p, q, r, h = x[0], x[1], x[2], x[3], x[4], x[5], x[9]
        _, _, rho, a = isa(h)
        mach = V / a
        c = self.entries(mach, h).tolist()
        cplx = isinstance(sum(x[:6], h) + sum(u), complex)      # complex if any of them is (complex-step)
        if cplx:
            import cmath as lib
        else:
            lib = math
        ca, sa = lib.cos(alpha), lib.sin(alpha)
        k = 0.5 / V
        qhat = q * self.cbar * k
        ps = (p * ca + r * sa) * self.b * k
        rs = (r * ca - p * sa) * self.b * k
        de, ih = u[1], u[2]
        da = 0.5 * (u[4] - u[3])
        dr = 0.5 * (u[5] + u[6])
        E = _E
        ratio = self.stabilizer_ratio
        CLw = c[E["CL0"]] + c[E["CLalpha"]] * alpha
        CL = CLw + c[E["CLq"]] * qhat + c[E["CLdeltae"]] * (de + ratio * ih)
        CD = c[E["CD0"]] + c[E["CDk"]] * CLw * CLw
        Cm = c[E["Cm0"]] + c[E["Cmalpha"]] * alpha + (c[E["Cmq"]] + c[E["Cmalphadot"]]) * qhat \
            + c[E["Cmdeltae"]] * (de + ratio * ih)
        CY = c[E["CYbeta"]] * beta + c[E["CYdeltar"]] * dr
        Cls = c[E["Clbeta"]] * beta + c[E["Clp"]] * ps + c[E["Clr"]] * rs + c[E["Cldeltaa"]] * da \
            + c[E["Cldeltar"]] * dr
        Cns = c[E["Cnbeta"]] * beta + c[E["Cnp"]] * ps + c[E["Cnr"]] * rs + c[E["Cndeltaa"]] * da \
            + c[E["Cndeltar"]] * dr
        CX = -CD * ca + CL * sa
        CZ = -CD * sa - CL * ca
        return [CX, CY, CZ, Cls * ca - Cns * sa, Cm, Cls * sa + Cns * ca], 0.5 * rho * V * V


def _sparse_value(raw, levels, j, mach, altitude):
    """Entry j at (mach, altitude) by the module's scheme over the conditions that have it."""
    known = []
    for h, (m, v) in zip(levels, raw):
        ok = np.isfinite(v[:, j])
        if ok.any():
            known.append((h, np.interp(mach, m[ok], v[ok, j])))   # np.interp holds the end values
    hs = np.array([h for h, _ in known])
    vs = np.array([v for _, v in known])
    return float(np.interp(altitude, hs, vs))


def build_derivative_table_aero(data):
    """The model of an AircraftData whose ``aero_kind`` is ``derivative-table``."""
    table = data.derivative_table
    lo, hi = table["alpha_range_deg"]
    return DerivativeTableAero(table["conditions"], data.b, data.cbar,
                               table["stabilizer_effectiveness_ratio"], (math.radians(lo), math.radians(hi)),
                               table.get("mach_integrals"))
