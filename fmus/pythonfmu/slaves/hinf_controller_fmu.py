"""FMU slave: the H-infinity longitudinal controller (LTI artifact ``artifacts/hinf_controller.json``).

Written by ``python -m design hinf``; see :mod:`fmus.pythonfmu.lti_slave` for the
variables and the timing. Inputs are the artifact's ``inputs`` (references
``<signal>_ref`` and measured aircraft signals, same names as the aircraft
FMU outputs); outputs its ``outputs`` (``thrust_cmd``, ``elevator_cmd``).
"""
from fmus.pythonfmu.lti_slave import LtiControllerSlave as Fmi2Slave
from fmus.pythonfmu.slave_base import keep_module_globals

keep_module_globals(globals())     # pythonfmu 0.7.0 reference-count workaround, see fmus.pythonfmu.slave_base


class HinfControllerFmu(Fmi2Slave):
    """H-infinity controller (pythonfmu slave)."""

    description = "H-infinity longitudinal controller: continuous LTI, exact ZOH step inside the FMU"
    artifact_file = "hinf_controller.json"
