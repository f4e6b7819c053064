"""Tests of the evaluate CLI and its metrics."""
