"""Write models/data/b747.json from the shared CR-2144 transcription file.

Usage::

    python scripts/make_b747_data.py SHARED/data/b747/b747_heffley_jewell.json > models/data/b747.json

The shared file (``shared/data/b747/``, Heffley & Jewell, NASA CR-2144,
Section IX, through the public transcriptions it credits) is in US units and
keeps nulls where no source gave a number. This script converts what the
``derivative-table`` aerodynamic model needs to SI, keeps the cruise
(clean) conditions FC3-FC10 (FC1 and FC2 are landing and power-approach
configurations: flaps and gear down), and records, per entry, what was
derived here rather than transcribed:

* ``CL_trim`` where the table has none (FC3, 4, 6, 8): W / (q S), level flight;
* ``CL0 = CL_trim - CLalpha * alpha_trim`` (CR-2144 tabulates no zero-alpha lift);
* the parabolic polar ``CD = CD0 + k CL_w^2`` through the tabulated trim drag
  and drag slope: ``k = CDalpha / (2 CL_trim CLalpha)``, ``CD0 = CD_trim - k CL_trim^2``
  (only where CD_trim and CDalpha are both tabulated: FC5, 7, 9, 10);
* ``Cm0 = -Cmalpha * alpha_trim`` at one anchor condition per altitude (the
  one nearest the cruise Mach 0.8: FC4, FC7, FC9): its tabulated trim taken
  as balanced with the stabiliser and elevator at zero (CR-2144's stabiliser
  trim settings were not found, see the shared README). At the other
  conditions Cm0 is left null: the model integrates the tabulated CmM along
  Mach from the anchor, so that dCm/dM is the data's (taking every trim as
  balanced at zero stabiliser instead would make dCm/dM follow the trim-alpha
  change with speed, strongly negative, and the phugoid unstable).

Nothing else is invented here; the choices the data cannot make (stabiliser
effectiveness, engine thrust, actuator limits) are fields of the output with
a note each, set below.
"""
import json
import math
import sys

FT = 0.3048
LB = 4.4482216152605          # N per lbf
SLUG_FT2 = 14.593902937 * FT * FT   # kg m^2 per slug ft^2
G0 = 9.80665
CLEAN = range(3, 11)          # FC3..FC10
CM_ANCHORS = (4, 7, 9)        # per altitude, the condition nearest Mach 0.8
# Entries of the derivative tables (stability axes, per rad; rates per unit q c/2V, p b/2V, r b/2V).
LON_KEYS = ("CLalpha", "CLq", "CLdeltae", "Cmalpha", "Cmq", "Cmalphadot", "Cmdeltae", "CmM")
LAT_KEYS = ("CYbeta", "CYdeltar", "Clbeta", "Clp", "Clr", "Cldeltaa", "Cldeltar",
            "Cnbeta", "Cnp", "Cnr", "Cndeltaa", "Cndeltar")


def main(path):
    src = json.load(open(path))
    geo = src["geometry"]
    S = geo["S_ft2"] * FT * FT
    conditions = []
    weights, inertias = set(), set()
    for c in src["conditions"]:
        if c["id"] not in CLEAN:
            continue
        weights.add(c["weight_lb"])
        i = c["inertia_slug_ft2"]
        inertias.add((i["Ixx"], i["Iyy"], i["Izz"], round(i["Ixz"], -4)))
        h = c["altitude_ft"] * FT
        V = c["tas_ft_s"] * FT
        q = c["dynamic_pressure_lb_ft2"] * LB / (FT * FT)
        W = c["weight_lb"] * LB
        alpha = math.radians(c["trim"]["alpha_deg"])
        lon, lat = c["longitudinal"], c["lateral"]
        derived = []
        CL_trim = c["trim"]["CL"]
        if CL_trim is None:
            CL_trim = W / (q * S)
            derived.append("CL_trim = W/(q S)")
        entry = {"id": c["id"], "label": c["label"], "altitude_m": round(h, 4), "mach": c["mach"],
                 "speed_m_s": round(V, 4), "dynamic_pressure_Pa": round(q, 3),
                 "alpha_trim_rad": alpha, "CL_trim": CL_trim,
                 "CL0": CL_trim - lon["CLalpha"] * alpha,
                 "Cm0": -lon["Cmalpha"] * alpha if c["id"] in CM_ANCHORS else None}
        derived += ["CL0 = CL_trim - CLalpha alpha_trim"]
        if c["id"] in CM_ANCHORS:
            derived.append("Cm0 = -Cmalpha alpha_trim (anchor of the Mach integral of CmM)")
        CD, CDa = c["trim"]["CD"], lon["CDalpha"]
        if CD is not None and CDa is not None:
            k = CDa / (2.0 * CL_trim * lon["CLalpha"])
            entry["CD_trim"] = CD
            entry["CDk"] = k
            entry["CD0"] = CD - k * CL_trim ** 2
            derived.append("CDk = CDalpha/(2 CL_trim CLalpha), CD0 = CD_trim - CDk CL_trim^2")
        else:
            entry["CD0"] = None
            entry["CDk"] = None
        for key in LON_KEYS:
            entry[key] = lon[key]
        for key in LAT_KEYS:
            entry[key] = lat[key]
        entry["derived_here"] = derived
        entry["confidence"] = c["confidence"]
        conditions.append(entry)
    assert len(weights) == 1 and len(inertias) == 1, (weights, inertias)
    W = weights.pop() * LB
    Ixx, Iyy, Izz, Ixz = (v * SLUG_FT2 for v in inertias.pop())
    out = {
        "name": "b747",
        "description": "Boeing 747-100, clean cruise configuration, W 636,636 lb, cg 0.25 cbar, after Heffley & "
                       "Jewell, NASA CR-2144 (1972), Section IX, flight conditions 3-10. Units SI unless a key says otherwise.",
        "source": "Heffley, R. K. and Jewell, W. F., Aircraft Handling Qualities Data, NASA CR-2144, December 1972, "
                  "Section IX (Boeing 747), through the public transcriptions credited in shared/data/b747 "
                  "(MatusGib/AtiSim, TensorAeroSpace/TensorAeroSpace, Caughey's Cornell MAE 5070 notes, Etkin & Reid); "
                  "converted by scripts/make_b747_data.py (entries listed under each condition's derived_here were "
                  "computed there, not transcribed).",
        "aero_model": "derivative-table",
        "mass_kg": W / G0,
        "geometry": {"wing_area_m2": S, "span_m": geo["b_ft"] * FT, "chord_m": geo["cbar_ft"] * FT},
        "inertia_set": "cr2144_cruise",
        "inertia_sets": {
            "cr2144_cruise": {
                "note": "Table IX-3, FC3-10 (body axes, Ixz as tabulated, taken as the integral of x z dm).",
                "Ixx_kgm2": Ixx, "Iyy_kgm2": Iyy, "Izz_kgm2": Izz, "Ixz_kgm2": Ixz,
                "Ixy_kgm2": 0.0, "Iyz_kgm2": 0.0}},
        "inertia_convention": "J = [[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz], [-Ixz, -Iyz, Izz]]",
        "actuators": {
            "surfaces": ["elevator", "stabilizer", "right_aileron", "left_aileron", "upper_rudder", "lower_rudder"],
            "surfaces_note": "Seven input channels as for every aircraft: thrust and six surfaces. The four elevator "
                             "segments move and fail together (the FDI paper). Aileron: CR-2144's total deflection "
                             "da = (left - right)/2 (left trailing edge down positive); rudder: the two segments "
                             "deflect together, dr = (upper + lower)/2.",
            "per_surface": {
                "elevator": {"time_constant_s": 1.0 / 27.0, "position_limit_deg": 20.0, "rate_limit_deg_s": 100.0},
                "stabilizer": {"time_constant_s": 2.0, "position_limit_deg": 12.0, "rate_limit_deg_s": 100.0},
                "right_aileron": {"time_constant_s": 1.0 / 27.0, "position_limit_deg": 20.0, "rate_limit_deg_s": 100.0},
                "left_aileron": {"time_constant_s": 1.0 / 27.0, "position_limit_deg": 20.0, "rate_limit_deg_s": 100.0},
                "upper_rudder": {"time_constant_s": 1.0 / 27.0, "position_limit_deg": 25.0, "rate_limit_deg_s": 100.0},
                "lower_rudder": {"time_constant_s": 1.0 / 27.0, "position_limit_deg": 25.0, "rate_limit_deg_s": 100.0}},
            "note": "Elevator 27/(s+27) and stabiliser 1/(2s+1) are the FDI paper's actuator models (Szaszi et al., "
                    "Section 5); ailerons and rudder take the elevator's. The paper gives no limits: the position "
                    "limits are round numbers of the 747's travel and the 100 deg/s rate limit is above anything "
                    "the paper's manoeuvres ask, so the actuators stay linear there."},
        "engines": {
            "kind": "turbofan",
            "count": 4,
            "time_constant_s": 2.0,
            "static_thrust_per_engine_N": 200000.0,
            "density_lapse_exponent": 0.75,
            "thrust_inclination_deg": geo["thrust_inclination_XI_deg"],
            "thrust_moment_arm_m": geo["thrust_moment_arm_LTH_ft"] * FT,
            "note": "Engine lag 1/(2s+1) per engine (the FDI paper); the four engines take the same command, so one "
                    "state holds their total thrust. Thrust line: CR-2144 inclination XI (nose up) and arm LTH "
                    "(below the centre of gravity, nose-up moment). Full-throttle thrust count * T0 * "
                    "(rho/rho0)^0.75 with T0 200 kN (JT9D class, an assumption: CR-2144 has no thrust data); "
                    "throttle = thrust / full-throttle thrust."},
        "trim_surface": "stabilizer",
        "controller": {
            "note": "Design choices of the H-infinity controller (design/control/hinf.py) for this aircraft: the FDI "
                    "paper's point (7000 m, 241 m/s), its five measurements (gamma, Vdot/g, theta, q, V), the "
                    "elevator held at its trim elevator 0.0348 rad (the stabiliser trims), and weights for its "
                    "settling-time targets, 15 s in gamma and 45 s in V (the paper's weights, in Ganguli et al., "
                    "are not reproduced there).",
            "reference": {"speed_m_s": 241.0, "altitude_m": 7000.0},
            "held": {"elevator": 0.0348},
            "acceleration": True,
            "check_duration_s": 150.0,
            "weights": {
                "reference_scaling": {"gamma_rad": 0.05, "speed_m_s": 10.0,
                                      "why": "the commands flown: 0.05 rad climb, 10 m/s speed step"},
                "ideal_model_gamma": {"omega_rad_s": 0.35, "zeta": 0.9,
                                      "why": "second order settling (2 %) in about 13 s, inside the 15 s target"},
                "ideal_model_speed": {"tau_s": 10.0, "why": "first order settling (2 %) in 39 s, inside the 45 s target"},
                "performance_gamma": {"bandwidth_rad_s": 0.3, "why": "near-integral action below 0.3 rad/s"},
                "performance_speed": {"bandwidth_rad_s": 0.1, "why": "near-integral action below 0.1 rad/s"},
                "performance_scaling": {"gamma_rad": 0.05, "speed_m_s": 10.0, "why": "as the command scaling"},
                "control_thrust": {"per_N": 3.0e-6, "why": "330 kN of thrust (about two thirds of what the four "
                                                           "engines give at 7000 m) counts as a unit effort; "
                                                           "1e-5 leaves the speed channel too slow (71 s)"},
                "input_disturbance": {"thrust_N": 5000.0, "why": "thrust disturbance about 3 % of trim thrust"},
                "noise": {"Vdot_g": 0.005, "why": "accelerometer noise, 0.005 g; the other sensors as FASER's"}}},
        "derivative_table": {
            "scheme": "each entry linear in Mach along each tabulated altitude (0, 6096, 12192 m) through the "
                      "conditions that have it, constant beyond the end conditions; then linear in altitude between "
                      "those levels, constant above and below. A condition missing an entry is filled by the same "
                      "scheme applied to the conditions that have it.",
            "mach_integrals": {"Cm0": "CmM"},
            "mach_integrals_note": "Cm0 along each altitude: the anchor condition's value plus the integral in Mach "
                                   "of CmM (itself interpolated linearly), so dCm0/dM = CmM everywhere.",
            "stabilizer_effectiveness_ratio": 1.0 / 0.45,
            "stabilizer_effectiveness_note": "No stabiliser derivatives in CR-2144: CL and Cm per rad of stabiliser "
                                             "are the elevator's divided by the elevator effectiveness tau = 0.45 "
                                             "(elevator chord about a quarter of the tail chord).",
            "alpha_range_deg": [-5.0, 12.0],
            "alpha_range_note": "Lift, moment and polar are linear (polar quadratic) in alpha: no stall. The model "
                                "is trusted over the FDI paper's envelope, alpha -2..10 deg, with a margin.",
            "conditions": conditions},
    }
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main(sys.argv[1])
