"""Shared test settings: a hypothesis profile without deadlines (numba compiles on first call)."""

import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "project", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("project")


@pytest.fixture(scope="session", autouse=True)
def _map_cache(tmp_path_factory):
    """Prediction maps are built once per test session into a fresh folder."""
    path = tmp_path_factory.mktemp("map-cache")
    old = os.environ.get("QUAD_CACHE_DIR")
    os.environ["QUAD_CACHE_DIR"] = str(path)
    yield path
    if old is None:
        os.environ.pop("QUAD_CACHE_DIR", None)
    else:
        os.environ["QUAD_CACHE_DIR"] = old
