"""Plots of the quasi-LPV models (Shin, Figs. 2-6), PNG files, matplotlib Agg backend."""
import math
import os

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from design.qlpv.grid import STATE_NAMES  # noqa: E402

_DEG = 180.0 / math.pi


def _save(fig, outdir, name):
    os.makedirs(outdir, exist_ok=True)
    path = os.path.join(outdir, name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_grid(q, outdir, filename=None):
    """Fig. 2: grid points, the numbered equilibria, the Eq. 4 assignment, reference points on the grid."""
    filename = filename or f"qlpv_grid_{q.method}.png"
    g = q.grid
    fig, ax = plt.subplots(figsize=(8.0, 5.6))
    ref = g.eq_x1[q.ref_index]
    for (V, a), (Vr, ar) in zip(g.x1, ref):
        ax.plot([V, Vr], [a * _DEG, ar * _DEG], "-", color="0.8", lw=0.6, zorder=1)
    ax.scatter(g.x1[:, 0], g.x1[:, 1] * _DEG, s=10, c="0.35", zorder=2, label=f"grid points ({g.n_points})")
    on = q.is_reference
    ax.scatter(g.x1[on, 0], g.x1[on, 1] * _DEG, s=60, facecolors="none", edgecolors="tab:red", zorder=4,
               label=f"grid points that are references ({int(on.sum())})")
    ax.plot(g.eq_x1[:, 0], g.eq_x1[:, 1] * _DEG, "-", color="tab:blue", lw=1.0, zorder=3, label="equilibrium locus")
    for e, (V, a) in enumerate(g.eq_x1):
        ax.annotate(str(e + 1), (V, a * _DEG), textcoords="offset points", xytext=(3, 4), fontsize=7,
                    color="tab:blue")
    ax.set_xlabel("V, m/s")
    ax.set_ylabel("alpha, deg")
    ax.set_title(f"Grid {g.shape[0]}x{g.shape[1]}, numbered equilibria (thrust free), Eq. 4 references "
                 f"({q.method})", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(True, alpha=0.3)
    return _save(fig, outdir, filename)


def plot_eigenvalues(q, outdir, filename=None):
    """Fig. 3: eigenvalues of A_p (left, Shin's method) and of the model's A (right) at every grid point.

    Second row: the same, zoomed onto the phugoid region |Re| <= 0.5 1/s, |Im| <= 1 rad/s.
    """
    filename = filename or f"qlpv_eigenvalues_{q.method}.png"
    mats = [("A_p (particular solution, Eq. 20)", q.A_p)] if q.A_p is not None else []
    mats.append((f"A ({q.method})", q.A))
    fig, axes = plt.subplots(2, len(mats), figsize=(6.0 * len(mats), 8.4), squeeze=False)
    for col, (title, A) in enumerate(mats):
        ev_pts = np.linalg.eigvals(A)
        ev = ev_pts.ravel()
        bad = ev.real >= -1e-9
        n_bad = int(np.sum(np.max(ev_pts.real, axis=1) >= -1e-9))
        n_pos = int(np.sum(np.max(ev_pts.real, axis=1) > 1e-9))
        for row in (0, 1):
            ax = axes[row][col]
            ax.plot(ev.real[~bad], ev.imag[~bad], ".", ms=3, color="tab:blue", label="Re < 0")
            ax.plot(ev.real[bad], ev.imag[bad], "x", ms=4, color="tab:red", label="Re >= 0")
            ax.axvline(0.0, color="k", lw=0.7)
            ax.set_xlabel("real, 1/s")
            ax.set_ylabel("imag, rad/s")
            ax.grid(True, alpha=0.3)
            if row == 0:
                ax.set_title(f"{title}: {n_bad} of {A.shape[0]} points not Hurwitz ({n_pos} with Re > 0)",
                             fontsize=9)
                ax.legend(fontsize=7)
            else:
                ax.set_xlim(-0.5, 0.5)
                ax.set_ylim(-1.0, 1.0)
                ax.set_title("zoom: phugoid region", fontsize=9)
    fig.tight_layout()
    return _save(fig, outdir, filename)


def plot_a11(q, outdir, filename="qlpv_a11.png"):
    """Fig. 4: the a11 element of A_f over (V, alpha), next to that of A_p."""
    g = q.grid
    nV, nA = g.shape
    Vg, Ag = np.meshgrid(g.speeds, g.alphas * _DEG, indexing="ij")
    mats = [("A_f (LP solution)", q.A)] + ([("A_p (particular solution)", q.A_p)] if q.A_p is not None else [])
    fig = plt.figure(figsize=(6.0 * len(mats), 4.8))
    for m, (title, A) in enumerate(mats):
        ax = fig.add_subplot(1, len(mats), m + 1, projection="3d")
        ax.plot_surface(Vg, Ag, A[:, 0, 0].reshape(nV, nA), cmap="viridis", linewidth=0.2, edgecolor="k")
        ax.set_xlabel("V, m/s", fontsize=8)
        ax.set_ylabel("alpha, deg", fontsize=8)
        ax.set_zlabel("a11, 1/s", fontsize=8)
        ax.set_title(f"a11 of {title}", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    return _save(fig, outdir, filename)


def plot_responses(result, outdir, filename=None):
    """Figs. 5-6: nonlinear and quasi-LPV time responses of one manoeuvre, with the input history."""
    filename = filename or f"qlpv_response_{result['manoeuvre']}.png"
    t = result["t"]
    conv = (1.0, _DEG, _DEG, _DEG)
    units = ("m/s", "deg", "deg/s", "deg")
    fig, axes = plt.subplots(5, 1, figsize=(8.0, 11.0), sharex=True)
    for s in range(4):
        ax = axes[s]
        ax.plot(t, result["nonlinear"][:, s] * conv[s], "k-", lw=2.0, label="nonlinear")
        for label, X in result["responses"].items():
            e = result["errors"][label]
            ax.plot(t, X[:, s] * conv[s], "--", lw=1.2,
                    label=f"{label} (max err {e['max'][s] * conv[s]:.3g}, rms {e['rms'][s] * conv[s]:.3g})")
        ax.set_ylabel(f"{STATE_NAMES[s]}, {units[s]}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    u = result["u"]
    ax = axes[4]
    if result["manoeuvre"] == "thrust_doublet":
        ax.plot(t, u[:, 0], "k-")
        ax.set_ylabel("thrust, N")
    else:
        ax.plot(t, u[:, 1] * _DEG, "k-")
        ax.set_ylabel("elevator, deg")
    ax.set_xlabel("t, s")
    ax.grid(True, alpha=0.3)
    axes[0].set_title(result["description"], fontsize=9)
    fig.tight_layout()
    return _save(fig, outdir, filename)


def plot_model(q, outdir):
    """Grid, eigenvalue and (for function-substitution models) a11 plots; returns the files written."""
    files = [plot_grid(q, outdir), plot_eigenvalues(q, outdir)]
    if q.method == "shin":
        files.append(plot_a11(q, outdir))
    return files
