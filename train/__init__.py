"""Training RL baselines with Stable-Baselines3 (python -m train)."""
