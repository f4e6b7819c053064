"""Shared test settings: a hypothesis profile without deadlines, the tests' map/plan cache, and
Ctrl-C as a terminal delivers it."""

import os
import signal
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "project", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("project")


def test_cache_dir() -> Path:
    """``$QUAD_TEST_CACHE_DIR``, else ``quad_attitude-tests`` in the user's cache folder.

    The prediction maps and flip plans are keyed by everything they depend on and checksummed
    (a stale or damaged entry is rebuilt, never trusted), so test sessions share one cache and
    only the first builds them. Tests of the cache itself give their own empty folder.
    """
    env = os.environ.get("QUAD_TEST_CACHE_DIR")
    if env:
        return Path(env)
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "quad_attitude-tests"


test_cache_dir.__test__ = False  # type: ignore[attr-defined]  # a helper, not a test


def pytest_configure(config: pytest.Config) -> None:
    # Set before any test module is imported, in the controller and in each xdist worker, so
    # everything a test builds lands in the tests' cache and never in the user's.
    path = test_cache_dir()
    path.mkdir(parents=True, exist_ok=True)
    os.environ["QUAD_CACHE_DIR"] = str(path)
    if not hasattr(config, "workerinput"):
        # numba's cache is dropped and rewritten when the sources change: do it once here,
        # before the xdist workers start, so two workers never race on it.
        import controllers.tabulated  # noqa: F401
        import quad_env  # noqa: F401


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_the_session_temp(tmp_path_factory: pytest.TempPathFactory) -> None:
    """The tests' own SB3 models log nowhere, but SB3 still makes a folder for it: in this
    session's temporary folder, not in the system's (``$SB3_LOGDIR``)."""
    os.environ.setdefault("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3-logs")))


_DEFAULT_SIGINT = signal.getsignal(signal.SIGINT)


def _terminal_signals() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT, signal.SIGTERM])


@pytest.fixture
def terminal_signals():
    """The ``preexec_fn`` of a subprocess that a test interrupts: Ctrl-C handled and not
    blocked, as a command started from a terminal has it (whatever the test process has)."""
    return _terminal_signals


@pytest.fixture(autouse=True)
def _sigint_left_as_it_was(request: pytest.FixtureRequest):
    """A test that leaves SIGINT ignored, handled otherwise or blocked in its process is named
    in a warning, and the default is put back (subprocesses inherit an ignored or blocked
    Ctrl-C, so a later test that interrupts one would see it run on)."""
    yield
    handler = signal.getsignal(signal.SIGINT)
    blocked = signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    if handler is not _DEFAULT_SIGINT or blocked:
        signal.signal(signal.SIGINT, _DEFAULT_SIGINT)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])
        warnings.warn(
            f"{request.node.nodeid} left SIGINT {'blocked' if blocked else handler!r}; the "
            "default handler is restored",
            stacklevel=1,
        )
