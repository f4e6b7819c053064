"""What nobody commanded: wind, kicks and the drawn true vehicle (domain randomisation)."""

from quad_env.disturbances.batch import Disturbances
from quad_env.disturbances.family import VehicleFamily
from quad_env.disturbances.kicks import KickModel
from quad_env.disturbances.randomization import VehicleMix, VehicleRandomization
from quad_env.disturbances.wind import WindModel

__all__ = [
    "Disturbances",
    "KickModel",
    "VehicleFamily",
    "VehicleMix",
    "VehicleRandomization",
    "WindModel",
]
