"""Fujimori's exact descriptor polytopic model and gain-scheduled state feedback.

:mod:`.polytope` (Theorem 1 for E, A, B affine in functions of single
parameters), :mod:`.aircraft_lpv` (the descriptor LPV aircraft, Eqs. 24-37),
:mod:`.synthesis` (the LMIs of Eqs. 15-23), :mod:`.design` (GS-dsc, GS-ss,
Fix-LQR for one axis), :mod:`.maps` (nu-gap, margin and robust-stability
maps), :mod:`.cli` (the ``polytopic`` command and its artifact).

May import: ``models``, ``design.common``, ``design.numerics``, ``design.flight``.
"""
