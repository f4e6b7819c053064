"""Controllers: agents mapping an observation to an action behind one predict() protocol.

``controllers.make(name, env, **kwargs)`` builds one by name (see :data:`CONTROLLERS`).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym

from controllers.base import Controller
from controllers.hover import HoverController


def _env_params(env: gym.Env | None):
    from quad_env import QuadrotorEnv

    base = getattr(env, "unwrapped", None)
    if isinstance(base, QuadrotorEnv):
        return base.params
    single = getattr(base, "single_env", None)
    return single.params if single is not None else None


def _make_hover(env: gym.Env | None, **kwargs: Any) -> Controller:
    return HoverController(_env_params(env), **kwargs)


def _make_tabulated(env: gym.Env | None, **kwargs: Any) -> Controller:
    from controllers.tabulated.controller import make_tabulated

    return make_tabulated(env, **kwargs)


def _make_geometric(env: gym.Env | None, **kwargs: Any) -> Controller:
    from controllers.geometric import GeometricController

    kwargs.setdefault("params", _env_params(env))
    return GeometricController(**kwargs)


def _make_pid(env: gym.Env | None, **kwargs: Any) -> Controller:
    from controllers.pid import PIDController

    kwargs.setdefault("params", _env_params(env))
    return PIDController(**kwargs)


#: Policies shipped in ``models/`` (installed as ``controllers.models``): name → run folder.
SHIPPED = {"ppo": "ppo_flip"}


def shipped_path(name: str) -> Path:
    """The run folder of the shipped policy ``name`` (found in an editable or a plain install)."""
    if name not in SHIPPED:
        raise ValueError(f"no shipped policy {name!r}; shipped: {sorted(SHIPPED)}")
    return Path(str(resources.files("controllers.models") / SHIPPED[name]))


def _make_shipped(name: str) -> Callable[..., Controller]:
    def make_it(env: gym.Env | None, **kwargs: Any) -> Controller:
        from controllers.sb3 import SB3Controller

        return SB3Controller(shipped_path(name), **kwargs)

    return make_it


#: name → factory(env, **kwargs)
CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "geometric": _make_geometric,
    "hover": _make_hover,
    "pid": _make_pid,
    "tabulated": _make_tabulated,
    **{name: _make_shipped(name) for name in SHIPPED},
}


def make(name: str, env: gym.Env | None = None, **kwargs: Any) -> Controller:
    """The controller called ``name`` for ``env`` (its parameters and plant are read from it).

    Names: those of :data:`CONTROLLERS` (``"ppo"`` is the shipped policy, see
    :data:`SHIPPED`), and ``"sb3:PATH"`` for a policy trained by ``python -m train`` (PATH its
    run folder or model ``.zip``). The ``sb3:`` and shipped policies need the ``train`` extra.
    """
    if name.startswith("sb3:"):
        from controllers.sb3 import SB3Controller

        return SB3Controller(name[4:], **kwargs)
    if name not in CONTROLLERS:
        raise ValueError(
            f"unknown controller {name!r}; valid names: {sorted(CONTROLLERS)} or 'sb3:PATH'"
        )
    return CONTROLLERS[name](env, **kwargs)


__all__ = ["CONTROLLERS", "SHIPPED", "Controller", "HoverController", "make", "shipped_path"]
