"""Benchmark: geometric LPV FDI filter bank design time against the number of scheduling parameters.

Run from the repository root:

    PYTHONPATH=. .venv/bin/python benchmarks/fdi_design.py [--max-parameters 9] [--repeat 1]

For N = 1..9 scheduling parameters (2..512 vertices) it generates a random
solvable affine LPV model (design.fdi.examples.random_solvable_model: 7
states, 4 outputs, 2 inputs, 2 faults, one of them with a parameter-dependent
direction, so a bank of two filters of orders 5 and 4) and times the whole
bank design (subspaces, LMI of Eq. 16 with cvxpy/CLARABEL at every vertex,
re-verification, grid check, normalisation), split into the LMI part
(cvxpy compile + solve) and the rest. Prints a table and whether the target
of the FDI issue is met (N = 9 under 30 s), and writes
build/plots/fdi_design_time.png. Asserts nothing: timings depend on the machine.
"""
import argparse
import os
import time

import numpy as np

from design.fdi import geometric as fg
from design.fdi.examples import random_solvable_model

TARGET_N, TARGET_S = 9, 30.0


def time_design(n_parameters, seed=0, decay_rate=0.5):
    model, _ = random_solvable_model(n_parameters, seed)
    t0 = time.perf_counter()
    designs = fg.design_filter_bank(model, decay_rate=decay_rate, progress=False)
    total = time.perf_counter() - t0
    lmi = sum(d.lmi["solve_time_s"] for d in designs)
    worst = max(d.checks["max_real_eig_N"] for d in designs)
    return total, lmi, worst, [d.order for d in designs]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-parameters", type=int, default=9)
    ap.add_argument("--repeat", type=int, default=1, help="designs per N (best time reported)")
    ap.add_argument("--plot-dir", default=os.path.join("build", "plots"))
    args = ap.parse_args(argv)
    Ns = list(range(1, args.max_parameters + 1))
    rows = []
    print(f"{'N':>2} {'vertices':>8} {'total s':>8} {'LMI s':>7} {'other s':>8} {'orders':>8} {'max Re eig N':>13}")
    for N in Ns:
        best = None
        for r in range(args.repeat):
            res = time_design(N, seed=r)
            if best is None or res[0] < best[0]:
                best = res
        total, lmi, worst, orders = best
        rows.append((N, total, lmi))
        print(f"{N:>2} {2 ** N:>8} {total:>8.2f} {lmi:>7.2f} {total - lmi:>8.2f} {str(orders):>8} {worst:>13.4f}",
              flush=True)
    if args.max_parameters >= TARGET_N:
        t9 = rows[TARGET_N - 1][1]
        print(f"target: N = {TARGET_N} ({2 ** TARGET_N} vertices) under {TARGET_S:.0f} s: "
              f"{'MET' if t9 < TARGET_S else 'NOT MET'} ({t9:.2f} s)")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        os.makedirs(args.plot_dir, exist_ok=True)
        fig, ax = plt.subplots(figsize=(6, 4))
        arr = np.array(rows)
        ax.semilogy(arr[:, 0], arr[:, 1], "o-", label="whole bank (2 filters)")
        ax.semilogy(arr[:, 0], arr[:, 2], "s--", label="LMI (cvxpy compile + CLARABEL)")
        ax.axhline(TARGET_S, color="r", lw=0.8, label=f"target {TARGET_S:.0f} s at N = {TARGET_N}")
        ax.set_xlabel("number of scheduling parameters N (2^N vertices)")
        ax.set_ylabel("design time, s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        path = os.path.join(args.plot_dir, "fdi_design_time.png")
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        print(f"wrote {path}")
    except ImportError:
        pass


if __name__ == "__main__":
    main()
