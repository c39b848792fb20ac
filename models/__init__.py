"""Aircraft models: atmosphere, aircraft data, aerodynamics, 6-DOF equations,
their matrix forms, actuators, propulsion, faults and the assembled plant.

Everything inside this package works in SI units (m, s, kg, N, rad). The raw
wind-tunnel tables are in degrees; they are converted once, in
:mod:`models.aero`, when the aerodynamic model is built.

May import: the standard library, numpy and scipy only; never ``design``,
``fmus`` or ``harness`` (``tests/test_import_layers.py``).
"""
