"""Tests of the train command and the shipped policy."""
