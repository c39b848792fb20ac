"""Aircraft data and aerodynamic models read once per process and shared by the slaves' instances.

Reading the aircraft files and reducing the wind-tunnel tables to the
aerodynamic model (:class:`models.rigid_body.RigidBodyModel` builds it) takes about
35 ms; every instantiation of the aircraft FMU and of the FDI filter bank
FMU needs them, and both are immutable, so they are kept per process. The
plant itself (:class:`models.plant.AircraftPlant`) is not shared: its
propulsion solver keeps starting points from its previous calls, and each
instance must see only its own.
"""
import functools

from models.aircraft_data import load_aircraft
from models.plant import AircraftPlant
from models.rigid_body import RigidBodyModel


@functools.lru_cache(maxsize=8)
def aircraft_model(name, inertia_set=None):
    """(AircraftData, AeroModel) of an aircraft name or data file path, read once per process."""
    data = load_aircraft(name, inertia_set=inertia_set)
    return data, RigidBodyModel(data).aero        # the aerodynamic model of the data's kind


def aircraft_plant(name, inertia_set=None):
    """A new AircraftPlant on the shared data and aerodynamic model of ``name``."""
    data, aero = aircraft_model(name, inertia_set)
    return AircraftPlant(data, aero=aero)
