"""Controllers: agents mapping an observation to an action behind one predict() protocol.

``controllers.make(name, env, **kwargs)`` builds one by name (see :data:`CONTROLLERS`).
"""

from __future__ import annotations

from collections.abc import Callable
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


#: name → factory(env, **kwargs)
CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "geometric": _make_geometric,
    "hover": _make_hover,
    "pid": _make_pid,
    "tabulated": _make_tabulated,
}


def make(name: str, env: gym.Env | None = None, **kwargs: Any) -> Controller:
    """The controller called ``name`` for ``env`` (its parameters and plant are read from it).

    Names: those of :data:`CONTROLLERS`, and ``"sb3:PATH"`` for a policy trained by
    ``python -m train`` (PATH its run folder or model ``.zip``).
    """
    if name.startswith("sb3:"):
        from controllers.sb3 import SB3Controller

        return SB3Controller(name[4:], **kwargs)
    if name not in CONTROLLERS:
        raise ValueError(
            f"unknown controller {name!r}; valid names: {sorted(CONTROLLERS)} or 'sb3:PATH'"
        )
    return CONTROLLERS[name](env, **kwargs)


__all__ = ["CONTROLLERS", "Controller", "HoverController", "make"]
