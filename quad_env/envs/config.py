"""The validated plant configuration of every env: which plant, which vehicle, how integrated."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quad_env.disturbances.family import VehicleFamily
from quad_env.disturbances.randomization import VehicleMix, VehicleRandomization
from quad_env.infra.checks import check_number
from quad_env.sim.params import QuadrotorParams, check_can_hover, coerce_params
from quad_env.sim.plant import PLANTS


@dataclass(frozen=True)
class PlantConfig:
    """Which plant is simulated and how (validated keyword arguments of every env)."""

    plant: str = "full"
    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    """The nominal vehicle."""
    physics_substeps: int = 4
    gyro_noise_std: float = 0.0
    randomize: VehicleRandomization | VehicleFamily | VehicleMix | None = None

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ValueError(f"unknown plant {self.plant!r}; valid plants: {list(PLANTS)}")
        object.__setattr__(self, "params", coerce_params(self.params))
        check_can_hover(self.params)
        substeps = self.physics_substeps
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)):
            raise ValueError(f"physics_substeps must be an integer >= 1, got {substeps!r}")
        if not 1 <= substeps <= 1000:
            raise ValueError(f"physics_substeps must be in [1, 1000], got {substeps}")
        std = check_number("gyro_noise_std", self.gyro_noise_std, 0.0, 1.0, unit="rad/s")
        object.__setattr__(self, "gyro_noise_std", std)
        randomize = VehicleRandomization.coerce(self.randomize)
        if randomize is not None:
            randomize.check(self.params)
        object.__setattr__(self, "randomize", randomize)

    @property
    def motor(self) -> bool:
        """Whether rotor speeds follow the first-order motor model (the ``"full"`` plant)."""
        return self.plant == "full"
