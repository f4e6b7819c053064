"""The plant: parameters, rotations, dynamics, the compiled kernel, sensors, observation, reward."""
