"""Flight mechanics of the nonlinear model: trim (:mod:`.trim`), complex-step
linearisation (:mod:`.linearize`), longitudinal and lateral modes
(:mod:`.modes`), the Jacobian LPV set along the trim locus (:mod:`.locus`),
Shin's extended local stability test (:mod:`.extended_stability`),
nondimensional stability derivatives at a trim (:mod:`.stability_derivatives`)
and the aerodynamics/locus plots (:mod:`.plots`).

May import: ``models``, ``design.common``, ``design.numerics``.
"""
