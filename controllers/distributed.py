"""Ray: closed-loop jobs (evaluate's cells, train's seeds) as Ray tasks on a cluster or locally.

``--backend ray`` connects to the cluster at ``--ray-address`` (or ``$RAY_ADDRESS``); without
either it starts a local Ray instance on this machine's loopback. Every task flies its cell
exactly as a local run would (same seeds, same code), so the results are identical; they
come back in the order of the cells. Every node needs this project installed (``pip install
-e .`` in the same environment, or a Ray ``runtime_env``), as the tasks import it.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterator
from typing import Any

from controllers.sb3 import TRUST_ENV


def one_torch_thread() -> None:
    """Compute with one torch thread (PyTorch would use every core in each worker), if torch
    is installed at all: classical and tabulated runs do not need it."""
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)


def import_ray() -> Any:
    """The ``ray`` module, or one ``ImportError`` that says how to install it."""
    try:
        import ray
    except ImportError:
        raise ImportError(
            "--backend ray needs Ray: `make setup` installs it (or pip install -e '.[ray]')"
        ) from None
    return ray


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """``ValueError`` at once when nothing answers at a ``host:port`` address (``ray.init``
    would otherwise wait minutes); ``"auto"`` and other forms are left to Ray."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(
            f"nothing answers at the Ray address {address} ({exc.strerror or exc}): start the "
            f"head there (`ray start --head --port={port}`), or fix --ray-address / "
            "$RAY_ADDRESS (unset both for a local Ray on this machine)"
        ) from None


def connect(address: str | None) -> Any:
    """Ray, initialised: the cluster at ``address`` / ``$RAY_ADDRESS``, else a local one."""
    ray = import_ray()
    if not ray.is_initialized():
        address = address or os.environ.get("RAY_ADDRESS") or None
        if address is not None:
            check_reachable(address)
        # the tasks see the driver's choice to trust pickles (controllers.sb3)
        env_vars = {TRUST_ENV: os.environ[TRUST_ENV]} if TRUST_ENV in os.environ else {}
        runtime_env = {"env_vars": env_vars} if env_vars else None
        if address is None:  # a local instance, reachable from this machine only
            ray.init(
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
                _node_ip_address="127.0.0.1",
                runtime_env=runtime_env,
            )
        else:
            ray.init(
                address=address,
                log_to_driver=False,
                configure_logging=False,
                runtime_env=runtime_env,
            )
    return ray


def ray_map(fn: Callable[[Any], Any], items: list[Any], address: str | None) -> Iterator[Any]:
    """``fn(item)`` for every item as Ray tasks (one CPU each), yielded in order."""
    ray = connect(address)
    task = ray.remote(num_cpus=1)(_call)
    futures = [task.remote(fn, item) for item in items]
    try:
        for f in futures:
            yield ray.get(f)
    except BaseException:
        for f in futures:
            ray.cancel(f, force=True)
        raise


def _call(fn: Callable[[Any], Any], item: Any) -> Any:
    one_torch_thread()
    return fn(item)
