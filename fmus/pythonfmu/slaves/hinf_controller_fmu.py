"""FMU slave: the H-infinity longitudinal controller (LTI artifact ``artifacts/hinf_controller.json``).

Written by ``python -m design hinf``; see :mod:`fmus.pythonfmu.lti_slave` for the
variables and the timing. Inputs are the artifact's ``inputs`` (references
``<signal>_ref`` and measured aircraft signals, same names as the aircraft
FMU outputs); outputs its ``outputs`` (``thrust_cmd``, ``elevator_cmd``).
"""
from fmus.pythonfmu.lti_slave import LtiControllerSlave


class HinfControllerFmu(LtiControllerSlave):
    """H-infinity controller (pythonfmu slave)."""

    description = "H-infinity longitudinal controller: continuous LTI, exact ZOH step inside the FMU"
    artifact_file = "hinf_controller.json"
