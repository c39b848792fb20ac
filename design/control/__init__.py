"""Controllers: the LTI H-infinity gamma/speed tracking design (:mod:`.hinf`)
with its weights, margins and the ``lti-controller`` file (``LTIController``
evaluates one).

May import: ``models``, ``design.common``, ``design.numerics``, ``design.flight``.
Closed-loop simulation of a controller is in :mod:`design.closed_loop`.
"""
