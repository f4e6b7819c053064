"""Comparison of controllers on the paper tests and flips (python -m evaluate)."""

__quad_attitude__ = True  # the console scripts tell this package from a namesake
