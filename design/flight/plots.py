"""Plots of the foundation results, written as PNG files (matplotlib, Agg backend)."""
import math
import os

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.aero import COEFFICIENTS, REGRESSORS  # noqa: E402


def plot_aero_coefficients(aero, outdir):
    """One figure per coefficient row (CX ... Cn): each alpha function of K(alpha) over its table points.

    Returns the list of files written.
    """
    os.makedirs(outdir, exist_ok=True)
    alpha = np.linspace(aero.alpha_range[0], aero.alpha_range[1], 400)
    K = np.array([aero.matrix(a) for a in alpha])
    files = []
    for i, row in enumerate(COEFFICIENTS):
        cols = [j for j in range(len(REGRESSORS)) if (row, REGRESSORS[j]) in aero.samples]
        fig, axes = plt.subplots(1, len(cols), figsize=(3.2 * len(cols), 3.0), squeeze=False)
        for ax, j in zip(axes[0], cols):
            a_s, v_s = aero.samples[(row, REGRESSORS[j])]
            ax.plot(np.degrees(alpha), K[:, i, j], "-", lw=1.5, label="PCHIP (C1)")
            ax.plot(np.degrees(a_s), v_s, "o", ms=3, label="from tables")
            ax.set_title(f"{row}_{REGRESSORS[j]}" if REGRESSORS[j] != "one" else f"{row}_o", fontsize=9)
            ax.set_xlabel("alpha, deg", fontsize=8)
            ax.set_xlim(np.degrees(aero.alpha_range[0]), np.degrees(aero.alpha_range[1]))
            ax.axvspan(0.5, 10.0, color="0.9", zorder=0)
            ax.tick_params(labelsize=7)
        axes[0][0].legend(fontsize=7)
        fig.suptitle(f"{row}: coefficient functions of alpha (per rad; grey: paper envelope 0.5-10 deg)", fontsize=9)
        fig.tight_layout()
        path = os.path.join(outdir, f"aero_{row}.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files


def plot_trim_locus(points, outdir):
    """Trim alpha, elevator and thrust (with full-throttle thrust) against speed."""
    os.makedirs(outdir, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for h in sorted({p["altitude_m"] for p in points}):
        pts = [p for p in points if p["altitude_m"] == h]
        V = [p["speed_m_s"] for p in pts]
        axes[0].plot(V, [math.degrees(p["alpha_rad"]) for p in pts], ".-", label=f"h = {h:g} m")
        axes[1].plot(V, [math.degrees(p["elevator_rad"]) for p in pts], ".-")
        axes[2].plot(V, [p["thrust_N"] for p in pts], ".-", label=f"required, h = {h:g} m")
        axes[2].plot(V, [p["max_thrust_N"] for p in pts], "--", label=f"full throttle, h = {h:g} m")
    axes[0].set_ylabel("trim alpha, deg")
    axes[1].set_ylabel("trim elevator, deg")
    axes[2].set_ylabel("thrust, N")
    axes[2].set_ylim(bottom=0)
    for ax in axes:
        ax.set_xlabel("airspeed, m/s")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    path = os.path.join(outdir, "trim_locus.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def plot_root_loci(points, outdir):
    """Longitudinal and lateral eigenvalues along the locus, coloured by speed."""
    os.makedirs(outdir, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    V = np.array([p["speed_m_s"] for p in points])
    for ax, key, title in ((axes[0], "lon_modes", "longitudinal (V, alpha, q, theta)"),
                           (axes[1], "lat_modes", "lateral-directional (beta, p, r, phi)")):
        for p in points:
            e = np.array(p[key]["eigenvalues"])
            sc = ax.scatter(e[:, 0], e[:, 1], c=np.full(len(e), p["speed_m_s"]), cmap="viridis",
                            vmin=V.min(), vmax=V.max(), s=12)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel("real, 1/s")
        ax.set_ylabel("imaginary, rad/s")
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
    fig.colorbar(sc, ax=axes, label="airspeed, m/s")
    path = os.path.join(outdir, "root_loci.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
