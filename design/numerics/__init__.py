"""Linear-systems numerics used by more than one capability: the Vinnicombe
nu-gap and the stability margin b_{P,K} (:mod:`.nugap`), common quadratic
Lyapunov matrices by LMI (:mod:`.lyapunov`), Routh-Hurwitz conditions and their
linear certificates (:mod:`.routh_hurwitz`).

May import: ``design.common`` and third-party numerics (numpy, scipy, cvxpy,
python-control); nothing aircraft-specific.
"""
