"""Comparison of controllers on the paper tests and flips (python -m evaluate)."""
