"""The designs flown with the nonlinear (or LPV) plant in Python, without FMUs.

:mod:`.simulation` (scenarios, the fixed-step closed loop of plant, controller
and filter bank, detection reports and plots, the ``fdi-sim`` command),
:mod:`.hinf_command` (the ``hinf`` command: design, nonlinear step check,
artifact).

May import: everything in ``design`` below it (``control``, ``fdi``,
``flight``, ``common``, ``numerics``) and ``models``.
"""
