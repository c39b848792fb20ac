"""Piecewise-cubic functions of one variable, many outputs at once.

:class:`PiecewiseCubic` holds C1 piecewise-cubic interpolants of several
quantities on one common set of breakpoints, so one interval search and one Horner evaluation
give all of them. It accepts complex arguments (the interval is chosen by the
real part), which makes complex-step differentiation through it exact.
"""
import bisect

import numpy as np
from scipy.interpolate import PchipInterpolator


class PiecewiseCubic:
    """Vector of piecewise cubics on shared breakpoints.

    Parameters
    ----------
    breakpoints : array (n,)
        Strictly increasing.
    coefficients : array (n - 1, 4, m)
        For interval i and output k, ``y_k(x) = sum_j c[i, j, k] (x - x_i)^(3 - j)``.
    """

    def __init__(self, breakpoints, coefficients):
        self.breakpoints = np.asarray(breakpoints, dtype=float)
        self.coefficients = np.asarray(coefficients, dtype=float)
        self._bp_list = self.breakpoints.tolist()
        self._last = len(self._bp_list) - 2
        # Derivative coefficients (quadratic pieces) for d/dx.
        c = self.coefficients
        self._dcoefficients = np.stack([3 * c[:, 0], 2 * c[:, 1], c[:, 2]], axis=1)

    @classmethod
    def fit(cls, x, Y):
        """Shape-preserving C1 cubic (PCHIP) through samples ``Y`` (n, m) at ``x`` (n,).

        PCHIP (Fritsch-Carlson) rather than a C2 spline: the tables are sparse
        in the linear range (-3, 2, 7, 12 deg) and dense and wiggly near stall,
        and a C2 spline rings from the stall points back into the envelope
        (overshoots of 20-50 % between 7 and 12 deg were seen); PCHIP does not
        overshoot between samples and keeps first derivatives continuous.
        """
        spline = PchipInterpolator(np.asarray(x, float), np.asarray(Y, float), axis=0)
        # .c has shape (4, n-1, m) in the same power order.
        return cls(spline.x, np.transpose(spline.c, (1, 0, 2)))

    @classmethod
    def merge(cls, pieces):
        """One PiecewiseCubic on the union of the breakpoints of ``pieces``.

        Each piece is re-expanded exactly on the finer intervals, so values
        are unchanged; outputs are concatenated in the order given.
        """
        union = np.unique(np.concatenate([p.breakpoints for p in pieces]))
        blocks = [p._refined(union) for p in pieces]
        return cls(union, np.concatenate(blocks, axis=2))

    def _refined(self, union):
        out = np.empty((len(union) - 1, 4, self.coefficients.shape[2]))
        for i, left in enumerate(union[:-1]):
            j = self.interval(left)
            a, b, c, d = self.coefficients[j]
            h = left - self.breakpoints[j]
            # p(x_j + h + t) expanded in powers of t.
            out[i, 0] = a
            out[i, 1] = 3 * a * h + b
            out[i, 2] = 3 * a * h * h + 2 * b * h + c
            out[i, 3] = ((a * h + b) * h + c) * h + d
        return out

    def interval(self, x):
        """Index i of the interval [x_i, x_(i+1)) holding real scalar ``x``.

        Below the first breakpoint 0, from the last one on n - 2 (the end
        cubics are extrapolated).
        """
        return self.locate(x)[0]

    def locate(self, x):
        """(i, x - x_i): interval index (see :meth:`interval`) and offset into it of scalar ``x``.

        ``x`` may be complex: the interval is chosen by the real part and the
        offset keeps the imaginary part (complex-step differentiation).
        """
        i = bisect.bisect_right(self._bp_list, x.real if isinstance(x, complex) else x) - 1
        i = 0 if i < 0 else (self._last if i > self._last else i)
        return i, x - self._bp_list[i]

    def __call__(self, x):
        """Values of all outputs at scalar ``x`` (real or complex); shape (m,).

        Outside the breakpoints the end cubics are extrapolated.
        """
        i, h = self.locate(x)
        c = self.coefficients[i]
        return ((c[0] * h + c[1]) * h + c[2]) * h + c[3]

    def derivative(self, x):
        """d/dx of all outputs at real scalar ``x``; shape (m,)."""
        i = self.interval(x)
        c = self._dcoefficients[i]
        h = x - self._bp_list[i]
        return (c[0] * h + c[1]) * h + c[2]
