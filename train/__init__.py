"""Training RL baselines with Stable-Baselines3 (python -m train)."""

__quad_attitude__ = True  # the console scripts tell this package from a namesake
