"""Mode analysis of the longitudinal and lateral-directional Jacobians.

Longitudinal (V, alpha, q, theta): the complex pair of highest natural
frequency is the short period, the one of lowest frequency the phugoid.
When a pair has split into two real roots the mode is reported by its real
roots (damping >= 1). Lateral-directional (beta, p, r, phi): the complex
pair is the Dutch roll; of the two real roots the faster is the roll
subsidence and the slower the spiral.

For a root s: natural frequency wn = |s| (rad/s), damping zeta = -Re(s)/|s|,
time constant tau = -1/Re(s) (s; negative means divergent, and then the
time to double is -ln 2 / ... = ln(2)/Re(s)).
"""
import math

import numpy as np

MODE_NAMES_LON = ("short_period", "phugoid")
MODE_NAMES_LAT = ("dutch_roll", "roll", "spiral")


def _root_summary(roots):
    roots = np.atleast_1d(roots)
    s = roots[np.argmax(roots.imag)] if np.any(np.abs(roots.imag) > 0) else roots[0]
    wn = abs(s)
    zeta = -s.real / wn if wn > 0 else float("nan")
    out = {"roots": [[float(r.real), float(r.imag)] for r in roots],
           "natural_frequency_rad_s": float(wn), "damping": float(zeta),
           "stable": bool(np.all(roots.real < 0))}
    if len(roots) == 1 or np.all(np.abs(roots.imag) == 0):
        out["time_constant_s"] = [float(-1.0 / r.real) if r.real != 0 else float("inf") for r in roots]
    if np.any(np.abs(roots.imag) > 0):
        out["period_s"] = float(2 * math.pi / abs(s.imag))
    return out


def _pairs(eigs):
    """Split eigenvalues into complex pairs (upper member) and real roots."""
    eigs = np.asarray(eigs)
    cplx = eigs[eigs.imag > 1e-9]
    real = np.sort(eigs[np.abs(eigs.imag) <= 1e-9].real)
    return cplx, real


def longitudinal_modes(A_lon):
    """Short period and phugoid of a 4 x 4 longitudinal matrix (V, alpha, q, theta)."""
    eigs = np.linalg.eigvals(A_lon)
    cplx, real = _pairs(eigs)
    cplx = cplx[np.argsort(np.abs(cplx))]
    if len(cplx) == 2:
        ph, sp = [np.array([c, np.conj(c)]) for c in cplx]
    elif len(cplx) == 1:
        # One oscillatory pair; the other has split into two real roots.
        pair = np.array([cplx[0], np.conj(cplx[0])])
        reals = real.astype(complex)
        if abs(cplx[0]) > np.max(np.abs(reals)):
            sp, ph = pair, reals
        else:
            sp, ph = reals, pair
    else:
        by_size = real[np.argsort(np.abs(real))].astype(complex)
        ph, sp = by_size[:2], by_size[2:]
    return {"short_period": _root_summary(sp), "phugoid": _root_summary(ph),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in eigs]}


def lateral_modes(A_lat):
    """Dutch roll, roll and spiral of a 4 x 4 lateral matrix (beta, p, r, phi)."""
    eigs = np.linalg.eigvals(A_lat)
    cplx, real = _pairs(eigs)
    out = {"eigenvalues": [[float(e.real), float(e.imag)] for e in eigs]}
    if len(cplx) == 1 and len(real) == 2:
        out["dutch_roll"] = _root_summary(np.array([cplx[0], np.conj(cplx[0])]))
        by_speed = real[np.argsort(np.abs(real))]
        out["spiral"] = _root_summary(by_speed[:1].astype(complex))
        out["roll"] = _root_summary(by_speed[1:].astype(complex))
    else:
        # Unusual structure (coupled roll-spiral oscillation or a split Dutch roll): report raw roots.
        out["unclassified"] = True
    return out


def mode_table_rows(records):
    """Rows (list of dicts) of a mode table, one per locus point.

    records : iterable of dicts with keys speed_m_s, alpha_rad, lon_modes, lat_modes.
    """
    rows = []
    for rec in records:
        lon, lat = rec["lon_modes"], rec["lat_modes"]
        row = {"V_m_s": rec["speed_m_s"], "alpha_deg": math.degrees(rec["alpha_rad"])}
        for key in MODE_NAMES_LON:
            row[f"{key}_wn"] = lon[key]["natural_frequency_rad_s"]
            row[f"{key}_zeta"] = lon[key]["damping"]
        if not lat.get("unclassified"):
            row["dutch_roll_wn"] = lat["dutch_roll"]["natural_frequency_rad_s"]
            row["dutch_roll_zeta"] = lat["dutch_roll"]["damping"]
            row["roll_tau_s"] = lat["roll"]["time_constant_s"][0]
            row["spiral_tau_s"] = lat["spiral"]["time_constant_s"][0]
        rows.append(row)
    return rows


def format_mode_table(rows):
    """Plain-text table of :func:`mode_table_rows` (speed in m/s and ft/s)."""
    header = (f"{'V m/s':>7} {'V ft/s':>7} {'alpha deg':>9} | {'SP wn':>7} {'SP zeta':>7} | "
              f"{'PH wn':>7} {'PH zeta':>7} | {'DR wn':>7} {'DR zeta':>7} | {'roll tau':>8} {'spiral tau':>10}")
    lines = [header, "-" * len(header)]
    for r in rows:
        lines.append(
            f"{r['V_m_s']:7.2f} {r['V_m_s'] / 0.3048:7.1f} {r['alpha_deg']:9.2f} | "
            f"{r['short_period_wn']:7.3f} {r['short_period_zeta']:7.3f} | "
            f"{r['phugoid_wn']:7.3f} {r['phugoid_zeta']:7.3f} | "
            f"{r.get('dutch_roll_wn', float('nan')):7.3f} {r.get('dutch_roll_zeta', float('nan')):7.3f} | "
            f"{r.get('roll_tau_s', float('nan')):8.3f} {r.get('spiral_tau_s', float('nan')):10.2f}")
    lines.append("wn in rad/s, tau in s (negative spiral tau = divergent, time to double = -0.69 tau)")
    return "\n".join(lines)
