"""The descriptor LPV model (design/aircraft_lpv.py) and its derivative sets (design/stability_derivatives.py).

Truths used: the complex-step Jacobian of the project's nonlinear FASER model
(design/linearize.py), CR-2144's own modal characteristics of the B747 at FC9
(Tables IX-5, IX-9, IX-10, stored in models/data/b747_fc9.json), Etkin & Reid's
independent SI inertias, and the shared data file the B747 numbers were copied from.
"""
import json
import math
import os

import numpy as np
import pytest

from design.polytopic.aircraft_lpv import (dimensional_longitudinal, lateral_matrices, longitudinal_matrices, lpv_system,
                                 transformed_lpv_system)
from design.flight.linearize import jacobians, lateral, longitudinal
from design.polytopic.polytope import Theorem1AssumptionError, check_assumptions
from design.flight.stability_derivatives import (B747_FILE, DEFAULT_REGIONS, FT, FlightRegion, RegionError, b747_derivatives,
                                          check_region, faser_derivatives, load_b747_raw)
from design.flight.trim import trim
from models.atmosphere import density

SHARED_B747 = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "b747", "b747_heffley_jewell.json")


def _lateral_body_to_stability(alpha0):
    """x_s = T x_b for (beta, p, r, phi): rates rotated by alpha0, phi_s = cos(alpha0) phi_b."""
    c, s = math.cos(alpha0), math.sin(alpha0)
    return np.array([[1, 0, 0, 0], [0, c, s, 0], [0, -s, c, 0], [0, 0, 0, c]])


@pytest.mark.parametrize("altitude,speed", [(1500.0, 24.5), (0.0, 18.0), (3000.0, 32.0)])
def test_faser_lpv_equals_jacobian_at_its_reference(faser, altitude, speed):
    d = faser_derivatives(faser, altitude, speed)
    point = trim(faser, speed, altitude)
    J, JB = jacobians(faser, point.x, point.u)
    A_lon, B_lon = longitudinal(J, JB)              # states V, alpha, q, theta; u = Delta V to first order
    E, A, B = longitudinal_matrices(d, density(altitude), speed)
    assert np.allclose(np.linalg.solve(E, A), A_lon, rtol=1e-10, atol=1e-12)
    assert np.allclose(np.linalg.solve(E, B)[:, 0], B_lon[:, 1], rtol=1e-10, atol=1e-12)   # elevator column
    A_lat, B_lat = lateral(J, JB)                   # body rates; the model uses stability axes
    T = _lateral_body_to_stability(point.alpha)
    E, A, B = lateral_matrices(d, density(altitude), speed)
    assert np.allclose(np.linalg.solve(E, A), T @ A_lat @ np.linalg.inv(T), rtol=1e-10, atol=1e-12)
    assert np.allclose(np.linalg.solve(E, B), T @ B_lat[:, [0, 2]], rtol=1e-10, atol=1e-12)  # aileron, rudder


def test_paper_misprints_against_the_jacobian(faser):
    """Eq. (24) line 2 sign of (V + Z_q) q and Appendix C's M_de = ... / (2 m) contradict the Jacobian."""
    h, v = 1500.0, 24.5
    d = faser_derivatives(faser, h, v)
    point = trim(faser, v, h)
    J, JB = jacobians(faser, point.x, point.u)
    A_lon, B_lon = longitudinal(J, JB)
    k = dimensional_longitudinal(d, density(h), v)
    # alpha-dot = ... + (V + Z_q)/V q: Eq. (30)'s sign. Eq. (24) as printed, +(V + Z_q) q on the left, gives the opposite.
    assert A_lon[1, 2] == pytest.approx((v + k["Zq"]) / v, rel=1e-12)
    assert A_lon[1, 2] > 0.5
    # q-dot per elevator: qbar S c Cm_de / Iyy, not the printed qbar S c Cm_de / m.
    qS = 0.5 * density(h) * v * v * d.mass.S
    printed = qS * d.mass.cbar / d.mass.mass * d.lon.Cmde
    assert B_lon[2, 1] == pytest.approx(k["Mde"], rel=1e-12)
    assert abs(printed / B_lon[2, 1]) == pytest.approx(d.mass.Iyy / d.mass.mass, rel=1e-12)
    assert abs(printed - B_lon[2, 1]) > 0.5 * abs(B_lon[2, 1])


def b747_modes(axis, flip_mu=False, clalphadot=None):
    d = b747_derivatives(clalphadot=clalphadot)
    raw = load_b747_raw()
    rc = raw["reference_condition"]
    V = rc["tas_ft_s"] * FT
    rho = 2 * rc["dynamic_pressure_lb_ft2"] * 47.88025898033584 / V ** 2   # CR-2144's own qbar
    E, A, B = (longitudinal_matrices if axis == "lon" else lateral_matrices)(d, rho, V)
    if flip_mu:
        A = A.copy()
        A[2, 0] = -A[2, 0]                           # Eq. (30) as printed: -M_u
    ev = np.linalg.eigvals(np.linalg.solve(E, A))
    osc = sorted([(abs(e), -e.real / abs(e)) for e in ev if e.imag > 1e-9])
    real = sorted([-e.real for e in ev if abs(e.imag) <= 1e-9])
    return osc, real, raw["reference_modes"]


def test_b747_longitudinal_modes_match_cr2144_and_refute_printed_minus_mu():
    (phug, sp), _, ref = b747_modes("lon")
    assert sp[0] == pytest.approx(ref["short_period_wn_rad_s"], rel=0.01)
    assert sp[1] == pytest.approx(ref["short_period_zeta"], rel=0.01)
    assert phug[0] == pytest.approx(ref["phugoid_wn_rad_s"], rel=0.08)     # Mach derivatives spread 20-60%
    assert phug[1] == pytest.approx(ref["phugoid_zeta"], rel=0.08)
    (phug_printed, _), _, _ = b747_modes("lon", flip_mu=True)
    assert abs(phug_printed[0] / ref["phugoid_wn_rad_s"] - 1) > 0.25       # Eq. (30)'s -M_u: 0.045 rad/s


def test_b747_lateral_modes_match_cr2144():
    (dutch,), (spiral, roll), ref = b747_modes("lat")
    assert dutch[0] == pytest.approx(ref["dutch_roll_wn_rad_s"], rel=0.01)
    assert dutch[1] == pytest.approx(ref["dutch_roll_zeta"], rel=0.03)
    assert roll == pytest.approx(ref["roll_inv_T_1_s"], rel=0.01)
    assert spiral == pytest.approx(ref["spiral_inv_T_1_s"], rel=0.03)


def test_b747_zalphadot_sign_is_cr2144s():
    d = b747_derivatives()
    raw = load_b747_raw()
    zwdot_table = raw["cr2144_table_IX4_body_axes"]["values"]["Zwdot"]
    rho, V = density(d.reference["altitude_m"]), d.reference["speed_m_s"]
    zwdot_model = d.mass.S * d.mass.cbar * rho * d.lon.Czalphadot / (4 * d.mass.mass)   # Z_alphadot / V
    assert np.sign(zwdot_model) == np.sign(zwdot_table) == 1
    assert zwdot_model == pytest.approx(zwdot_table, rel=0.25)       # 0.0066 vs 0.00556: known FC9 conflict
    assert b747_derivatives(clalphadot=5.91).lon.Czalphadot < 0      # Caughey's sign would flip it


def test_b747_inertias_rotate_to_etkins_stability_axis_values():
    d = b747_derivatives()
    # Etkin & Reid's SI set (an independent transcription): 2.47e7, 4.49e7, 6.73e7, -2.12e6 kg m^2
    assert d.mass.Ixx == pytest.approx(2.47e7, rel=0.005)
    assert d.mass.Iyy == pytest.approx(4.49e7, rel=0.005)
    assert d.mass.Izz == pytest.approx(6.73e7, rel=0.005)
    assert d.mass.Ixz == pytest.approx(-2.12e6, rel=0.01)
    assert d.mass.S == pytest.approx(511.0, rel=0.001) and d.mass.cbar == pytest.approx(8.324, rel=0.001)


def test_b747_file_matches_the_shared_transcription():
    if not os.path.exists(SHARED_B747):
        pytest.skip("shared/data/b747 not beside the repository")
    shared = json.load(open(SHARED_B747))
    fc9 = next(c for c in shared["conditions"] if c["id"] == 9)
    ours = json.load(open(B747_FILE))
    for block in ("longitudinal", "lateral"):
        for key, value in ours[block].items():
            assert fc9[block][key] == value, f"{block}.{key}"
    assert ours["trim"] == {"CL": fc9["trim"]["CL"], "CD": fc9["trim"]["CD"]}
    assert ours["reference_condition"]["inertia_body_slug_ft2"] == {k: fc9["inertia_slug_ft2"][k]
                                                                     for k in ("Ixx", "Iyy", "Izz", "Ixz")}
    assert ours["reference_modes"] == fc9["reference_modes_bare_airframe"]
    assert ours["CLalphadot_sign"]["value_used_by_the_model"] == -abs(fc9["longitudinal"]["CLalphadot"])
    for key in ("transcription_sources",):
        for sid, entry in ours["credit"][key].items():
            assert shared["transcription_sources"][sid] == entry


def test_transformed_system_is_multiaffine_not_affine_and_the_original_is_neither(faser):
    region = DEFAULT_REGIONS["faser"]
    d = faser_derivatives(faser, *region.center)
    for axis in ("longitudinal", "lateral"):
        tr, _, _ = transformed_lpv_system(d, region, axis)
        check_assumptions(tr)                       # passes: multi-affine in rho(H), V
        # but not affine in the sense of Eq. (A.1): the mixed difference (rho V term) is not zero
        corners = [tr(np.array(c))[1] for c in region.corners()]   # (Hlo,Vlo), (Hlo,Vhi), (Hhi,Vlo), (Hhi,Vhi)
        mixed = corners[0] - corners[1] - corners[2] + corners[3]
        assert np.abs(mixed).max() > 1e-3
        with pytest.raises(Theorem1AssumptionError, match=r"\(a1-i\) fails: [EAB]\(theta\) is not affine in V"):
            check_assumptions(lpv_system(d, region, axis))


def test_region_errors_are_one_line(faser):
    with pytest.raises(RegionError, match=r"FASER cannot fly level at H = 0 m, V = 35 m/s \(thrust") as e:
        check_region("faser", FlightRegion(0.0, 1000.0, 20.0, 40.0), faser)
    assert "\n" not in str(e.value)
    with pytest.raises(RegionError, match=r"FASER cannot fly level at H = 0 m, V = 12 m/s \(lift"):
        check_region("faser", FlightRegion(0.0, 3000.0, 12.0, 30.0), faser)
    with pytest.raises(RegionError, match="outside the B747 data"):
        check_region("b747", FlightRegion(0.0, 12192.0, 150.0, 250.0))
    with pytest.raises(RegionError, match="h_min must be a finite number"):
        FlightRegion(float("nan"), 1.0, 10.0, 20.0)
    with pytest.raises(RegionError, match="v_min"):
        FlightRegion(0.0, 1.0, 30.0, 20.0)
    with pytest.raises(RegionError, match="unknown aircraft"):
        check_region("cessna", DEFAULT_REGIONS["faser"])
    check_region("b747", DEFAULT_REGIONS["b747"])
    check_region("faser", DEFAULT_REGIONS["faser"], faser)
