"""Shin's quasi-LPV representation over the non-trim region (NASA CR-2007-213926).

:mod:`.grid` (the (V, alpha) grid, equilibria and references), :mod:`.lp`
(the Routh-Hurwitz / smoothness linear program), :mod:`.methods` (Jacobian
set, single reference, Shin's method; artifact and the ``qlpv`` command),
:mod:`.sim` (time responses against the nonlinear model), :mod:`.lateral`
(Eq. 44 checks), :mod:`.plots`.

May import: ``models``, ``design.common``, ``design.numerics``, ``design.flight``.
"""
