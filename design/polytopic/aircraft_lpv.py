"""Fujimori's descriptor LPV model of the linearised aircraft (Eqs. 24-39, Appendix C).

Longitudinal (Eqs. 28-31), x = [u (m/s), alpha (rad), q (rad/s), theta (rad)], u = [elevator (rad)]:

    E = [[1, 0,              0, 0],        A = [[X_u, X_alpha, X_q,     -g cos Theta0],
         [0, V - Z_alphadot, 0, 0],             [Z_u, Z_alpha, V + Z_q, -g sin Theta0],
         [0, -M_alphadot,    1, 0],             [M_u, M_alpha, M_q,      0],
         [0, 0,              0, 1]]             [0,   0,       1,        0]]
    B = [X_de, Z_de, M_de, 0]^T

Lateral (Eqs. 32-35), x = [beta (rad), p, r (rad/s), phi (rad)], u = [aileron, rudder] (rad):

    E = [[V, 0,          0,          0],   A = [[Y_beta, Y_p, Y_r - V,     g cos Theta0],
         [0, 1,          -Ixz/Ixx,   0],        [L_beta, L_p, L_r,         0],
         [0, -Ixz/Izz,   1,          0],        [N_beta, N_p, N_r,         0],
         [0, 0,          0,          1]]        [0,      1,   tan Theta0,  0]]
    B = [[Y_da, Y_dr], [L_da, L_dr], [N_da, N_dr], [0, 0]]

Dimensional derivatives from the non-dimensional ones by Appendix C, with
rho = rho(H) (ISA) and V the airspeed; every one is rho times V or V^2.

Departures from the printed paper (each one checked by a test against the
complex-step Jacobian of the project's nonlinear model, which the model here
reproduces exactly at the reference point):

* Eq. (30) prints -M_u in A[2, 0]; Eq. (24) moved to the right-hand side
  gives +M_u, like M_alpha and M_q in the same row. +M_u is used.
* Eq. (24), second line, prints +(V + Z_q) q on the left-hand side; Eq. (30)
  (and the physics) have +(V + Z_q) on the right. Eq. (30) is right.
* Eq. (24), third line, lacks the q' term that Eq. (29) (E[2, 2] = 1) has.
* Appendix C prints M_de = rho V^2 S c/(2 m) C_mde; it must be / (2 Iyy), like
  every other moment derivative.
* Generalisations that reduce to the paper when zero: X_q, X_de (paper: 0),
  Z_alphadot in E[1, 1] (paper: V), Y_da (paper: 0). Z_alphadot matters for
  the B747, whose data carry CLalphadot.

Variable transformation (Eqs. 36-37): longitudinal T_x = diag(1, 1/V, 1, 1),
T_u = 1/V; lateral T_x = diag(1/V, 1, 1, 1), T_u = diag(1/V, 1/V). The
transformed matrices (Eq. 38) are multi-affine in rho(H) and V (entries
a + b rho + c V + d rho V), so Theorem 1 applies with f_1 = rho(H), f_2 = V.
"""
import math

import numpy as np

from design.polytopic.polytope import DescriptorLPV, SchedulingParameter
from models.atmosphere import G0, density

AXES = ("longitudinal", "lateral")
STATE_NAMES = {"longitudinal": ("u", "alpha", "q", "theta"), "lateral": ("beta", "p", "r", "phi")}
STATE_UNITS = {"longitudinal": ("m/s", "rad", "rad/s", "rad"), "lateral": ("rad", "rad/s", "rad/s", "rad")}
INPUT_NAMES = {"longitudinal": ("elevator",), "lateral": ("aileron", "rudder")}
# Exponents k of V in the diagonal entries V^k of T_x and T_u (Eqs. 36-37).
TX_EXPONENTS = {"longitudinal": (0, -1, 0, 0), "lateral": (-1, 0, 0, 0)}
TU_EXPONENTS = {"longitudinal": (-1,), "lateral": (-1, -1)}


def dimensional_longitudinal(d, rho, V):
    """Appendix C longitudinal dimensional derivatives (SI) as a dict."""
    mp, c = d.mass, d.lon
    S, cb, m, Iyy = mp.S, mp.cbar, mp.mass, mp.Iyy
    qS = 0.5 * rho * V * V * S
    k1 = rho * V * S / (2.0 * m)          # X_u, Z_u
    kq = rho * V * S * cb / (4.0 * m)     # Z_q, X_q, Z_alphadot
    kmq = rho * V * S * cb * cb / (4.0 * Iyy)
    return {
        "Xu": k1 * (c.Cxu + 2.0 * c.CL * math.tan(d.theta0)),
        "Zu": k1 * (c.Czu - 2.0 * c.CL),
        "Mu": rho * V * S * cb / (2.0 * Iyy) * c.Cmu,
        "Xalpha": qS / m * c.Cxalpha,
        "Zalpha": qS / m * c.Czalpha,
        "Malpha": qS * cb / Iyy * c.Cmalpha,
        "Malphadot": kmq * c.Cmalphadot,
        "Zalphadot": kq * c.Czalphadot,
        "Xq": kq * c.Cxq,
        "Zq": kq * c.Czq,
        "Mq": kmq * c.Cmq,
        "Xde": qS / m * c.Cxde,
        "Zde": qS / m * c.Czde,
        "Mde": qS * cb / Iyy * c.Cmde,      # Appendix C prints / (2 m): misprint
    }


def dimensional_lateral(d, rho, V):
    """Appendix C lateral dimensional derivatives (SI) as a dict."""
    mp, c = d.mass, d.lat
    S, b, m = mp.S, mp.b, mp.mass
    qS = 0.5 * rho * V * V * S
    kr = rho * V * S * b / 4.0
    return {
        "Ybeta": qS / m * c.CYbeta, "Lbeta": qS * b / mp.Ixx * c.Clbeta, "Nbeta": qS * b / mp.Izz * c.Cnbeta,
        "Yp": kr / m * c.CYp, "Lp": kr * b / mp.Ixx * c.Clp, "Np": kr * b / mp.Izz * c.Cnp,
        "Yr": kr / m * c.CYr, "Lr": kr * b / mp.Ixx * c.Clr, "Nr": kr * b / mp.Izz * c.Cnr,
        "Yda": qS / m * c.CYda, "Lda": qS * b / mp.Ixx * c.Clda, "Nda": qS * b / mp.Izz * c.Cnda,
        "Ydr": qS / m * c.CYdr, "Ldr": qS * b / mp.Ixx * c.Cldr, "Ndr": qS * b / mp.Izz * c.Cndr,
    }


def longitudinal_matrices(d, rho, V):
    """(E, A, B) of Eqs. (29)-(31) at density rho (kg/m^3) and airspeed V (m/s); shapes (4,4), (4,4), (4,1)."""
    k = dimensional_longitudinal(d, rho, V)
    g, t0 = G0, d.theta0
    E = np.array([[1.0, 0.0, 0.0, 0.0],
                  [0.0, V - k["Zalphadot"], 0.0, 0.0],
                  [0.0, -k["Malphadot"], 1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0]])
    A = np.array([[k["Xu"], k["Xalpha"], k["Xq"], -g * math.cos(t0)],
                  [k["Zu"], k["Zalpha"], V + k["Zq"], -g * math.sin(t0)],
                  [k["Mu"], k["Malpha"], k["Mq"], 0.0],
                  [0.0, 0.0, 1.0, 0.0]])
    B = np.array([[k["Xde"]], [k["Zde"]], [k["Mde"]], [0.0]])
    return E, A, B


def lateral_matrices(d, rho, V):
    """(E, A, B) of Eqs. (33)-(35) at density rho and airspeed V; shapes (4,4), (4,4), (4,2)."""
    k = dimensional_lateral(d, rho, V)
    mp, g, t0 = d.mass, G0, d.theta0
    E = np.array([[V, 0.0, 0.0, 0.0],
                  [0.0, 1.0, -mp.Ixz / mp.Ixx, 0.0],
                  [0.0, -mp.Ixz / mp.Izz, 1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0]])
    A = np.array([[k["Ybeta"], k["Yp"], k["Yr"] - V, g * math.cos(t0)],
                  [k["Lbeta"], k["Lp"], k["Lr"], 0.0],
                  [k["Nbeta"], k["Np"], k["Nr"], 0.0],
                  [0.0, 1.0, math.tan(t0), 0.0]])
    B = np.array([[k["Yda"], k["Ydr"]], [k["Lda"], k["Ldr"]], [k["Nda"], k["Ndr"]], [0.0, 0.0]])
    return E, A, B


MATRICES = {"longitudinal": longitudinal_matrices, "lateral": lateral_matrices}


def scheduling_parameters(region):
    """(H with f = rho(H) ISA, V with f = V) over ``region`` (a FlightRegion)."""
    return (SchedulingParameter("H", region.h_min, region.h_max, density, "rho(H)", "m"),
            SchedulingParameter("V", region.v_min, region.v_max, lambda v: v, "V", "m/s"))


def _check_axis(axis):
    if axis not in AXES:
        raise ValueError(f"axis: must be one of {', '.join(AXES)}, got {axis!r}")


def lpv_system(derivatives, region, axis="longitudinal"):
    """The descriptor LPV system (Eq. 27) over ``region``; theta = (H m, V m/s).

    Parameters
    ----------
    derivatives : AircraftDerivatives
    region : FlightRegion
    axis : "longitudinal" or "lateral"

    Returns
    -------
    DescriptorLPV
    """
    _check_axis(axis)
    fn = MATRICES[axis]

    def matrices(theta):
        return fn(derivatives, density(theta[0]), theta[1])
    return DescriptorLPV(matrices, scheduling_parameters(region), STATE_NAMES[axis], INPUT_NAMES[axis])


def transformation(axis="longitudinal"):
    """(T_x, T_u) of Eqs. (36)-(37) as callables theta -> matrix."""
    _check_axis(axis)
    ex, eu = np.array(TX_EXPONENTS[axis], float), np.array(TU_EXPONENTS[axis], float)
    return (lambda theta: np.diag(theta[1] ** ex)), (lambda theta: np.diag(theta[1] ** eu))


def transformed_lpv_system(derivatives, region, axis="longitudinal"):
    """Eq. (38): the LPV system in x~ = T_x^-1 x, u~ = T_u^-1 u; returns (DescriptorLPV, T_x, T_u)."""
    Tx, Tu = transformation(axis)
    return lpv_system(derivatives, region, axis).transformed(Tx, Tu), Tx, Tu
