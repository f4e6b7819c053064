"""Tests of the tabulated prediction-map controller."""
