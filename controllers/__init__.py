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
from quad_env.infra.moved import MovedModules

#: Module paths before ``controllers/estimation`` (the model cards quoted them) and now.
MOVED_MODULES = {"tabulated.motor_lag": "estimation.motor_lag", "latency": "estimation.latency"}
__getattr__ = MovedModules("controllers", MOVED_MODULES).install()


def env_model(env: Any) -> tuple[Any, str | None]:
    """The nominal vehicle and plant (``"full"``/``"ideal"``) of ``env``: (None, None) for None.

    Reads a single quad_env env (through any wrappers), the native vector env, and any vector
    env with ``get_attr`` (Gymnasium's ``SyncVectorEnv``/``AsyncVectorEnv``, SB3's VecEnvs)
    whose sub-envs agree; anything else raises ``ValueError`` rather than letting a
    controller silently assume the paper's vehicle.
    """
    from quad_env import QuadrotorEnv, QuadrotorVectorEnv

    if env is None:
        return None, None
    base = getattr(env, "unwrapped", env)
    if isinstance(base, QuadrotorVectorEnv):
        base = base.single_env
    if isinstance(base, QuadrotorEnv):
        return base.params, base.plant
    get_attr = getattr(env, "get_attr", None)
    if callable(get_attr):
        try:
            params, plants = list(get_attr("params")), list(get_attr("plant"))
        except (AttributeError, TypeError):
            params, plants = [], []
        if params and all(p == params[0] for p in params) and len(set(plants)) == 1:
            return params[0], plants[0]
        if params:
            raise ValueError(
                "the sub-envs of this vector env simulate different nominal vehicles or plants; "
                "build one controller per vehicle (pass params=... explicitly)"
            )
    raise ValueError(
        f"cannot read the nominal vehicle from {type(base).__name__}: pass a quad_env env "
        "(single or vector), or None and params=... explicitly"
    )


def with_env_model(env: Any, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``kwargs`` with ``params`` and ``plant`` defaulting to those of ``env`` (when given)."""
    params, plant = env_model(env)
    if params is not None:
        kwargs.setdefault("params", params)
        kwargs.setdefault("plant", plant)
    return kwargs


def _env_params(env: Any) -> Any:
    return env_model(env)[0]


def build(cls: type, *args: Any, **kwargs: Any) -> Any:
    """``cls(*args, **kwargs)``, a keyword ``cls`` does not take refused first with one
    TypeError that names the keywords it does take (and the closest one)."""
    import difflib
    import inspect

    taken = inspect.signature(cls).parameters
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in taken.values()):
        names = [k for k, p in taken.items() if p.kind is not inspect.Parameter.VAR_POSITIONAL]
        unknown = [k for k in kwargs if k not in taken]
        if unknown:
            close = difflib.get_close_matches(unknown[0], names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise TypeError(
                f"{cls.__name__} takes no keyword argument {unknown[0]!r}{hint}; "
                f"it takes {', '.join(names)}"
            )
    return cls(*args, **kwargs)


def _make_hover(env: gym.Env | None, **kwargs: Any) -> Controller:
    return build(HoverController, _env_params(env), **kwargs)


def _make_tabulated(env: gym.Env | None, **kwargs: Any) -> Controller:
    from controllers.tabulated.controller import make_tabulated

    return make_tabulated(env, **kwargs)


def _make_mpc(env: gym.Env | None, **kwargs: Any) -> Controller:
    from controllers.mpc import make_mpc

    return make_mpc(env, **kwargs)


def _make_geometric(env: gym.Env | None, **kwargs: Any) -> Controller:
    from controllers.geometric import GeometricController

    kwargs.setdefault("params", _env_params(env))
    return build(GeometricController, **kwargs)


def _make_pid(env: gym.Env | None, **kwargs: Any) -> Controller:
    from controllers.pid import PIDController

    kwargs.setdefault("params", _env_params(env))
    return build(PIDController, **kwargs)


#: Policies shipped in ``models/`` (installed as ``controllers.models``): name → run folder.
SHIPPED = {
    "ppo": "ppo_flip",
    "ppo-general": "ppo_general",
    "ppo-student": "ppo_student",
    "ppo-student-small": "ppo_student_small",
}


def shipped_path(name: str) -> Path:
    """The run folder of the shipped policy ``name`` (found in an editable or a plain install)."""
    if name not in SHIPPED:
        raise ValueError(f"no shipped policy {name!r}; shipped: {sorted(SHIPPED)}")
    return Path(str(resources.files("controllers.models") / SHIPPED[name]))


def _make_sb3(path: str | Path, env: gym.Env | None, **kwargs: Any) -> Controller:
    """A trained policy; its delay predictor's nominal vehicle is the env's when given."""
    from controllers.sb3 import SB3Controller

    kwargs.setdefault("params", _env_params(env))
    return build(SB3Controller, path, **kwargs)


def _make_shipped(name: str) -> Callable[..., Controller]:
    def make_it(env: gym.Env | None, **kwargs: Any) -> Controller:
        return _make_sb3(shipped_path(name), env, **kwargs)

    return make_it


#: The prefix of a learned policy acting alone (no delay predictor): ``alone:sb3:PATH``.
ALONE = "alone:"


def alone_policy(name: str) -> str:
    """The learned policy that ``"alone:POLICY"`` names (``sb3:PATH`` or a shipped name); a
    ValueError for anything else."""
    policy = name.removeprefix(ALONE)
    if not (policy.startswith("sb3:") or policy in SHIPPED):
        raise ValueError(
            f"{name!r}: {ALONE!r} takes a learned policy (sb3:PATH or one of "
            f"{sorted(SHIPPED)}), which then acts without the delay predictor; got {policy!r}"
        )
    return policy


#: name → factory(env, **kwargs)
CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "geometric": _make_geometric,
    "hover": _make_hover,
    "mpc": _make_mpc,
    "pid": _make_pid,
    "tabulated": _make_tabulated,
    **{name: _make_shipped(name) for name in SHIPPED},
}


def make(name: str, env: gym.Env | None = None, **kwargs: Any) -> Controller:
    """The controller called ``name`` for ``env`` (its parameters and plant are read from it).

    Names: those of :data:`CONTROLLERS` (``"ppo"``, ``"ppo-general"``, ``"ppo-student"`` and
    ``"ppo-student-small"`` are the shipped policies, see :data:`SHIPPED`), and
    ``"sb3:PATH"`` for a policy trained by ``python -m train`` (PATH its run folder or model
    ``.zip``) or a zip of plain SB3 / rl-zoo3 (:mod:`controllers.sb3`: nothing in it is
    unpickled unless ``trust_pickle=True``).
    The ``sb3:`` and shipped policies need the ``train`` extra. ``"c:DIR"`` is a controller
    exported as C by ``python -m controllers.export`` into DIR, compiled for this machine
    (:mod:`controllers.export.host`); it must have been exported for the env's nominal vehicle.
    ``"c:geometric"``, ``"c:pid"``, ``"c:ppo-general"``, ``"c:sb3:PATH"`` (no such folder)
    export that controller for the env's nominal vehicle into the cache first
    (``"c:geometric-double"``: in double precision). ``"alone:POLICY"`` (POLICY ``sb3:PATH``
    or a shipped name) is that policy acting on the observation as measured, without the
    delay predictor that the learned policies otherwise act through.
    """
    if not isinstance(name, str):
        raise ValueError(
            f"controller name must be a string, got {name!r}; valid names: "
            f"{sorted(CONTROLLERS)}, 'sb3:PATH' or 'c:DIR'"
        )
    if name.startswith(ALONE):
        from controllers.estimation.motor_lag import MotorLagObserver

        kwargs.setdefault("latency", MotorLagObserver(enabled=False))
        return make(alone_policy(name), env, **kwargs)
    if name.startswith("sb3:"):
        return _make_sb3(name[4:], env, **kwargs)
    if name.startswith("c:"):
        from controllers.export import on_the_fly
        from controllers.export.host import cached_export, load
        from quad_env.sim.params import coerce_params

        unknown = sorted(set(kwargs) - {"params", "plant"})
        if unknown:
            raise TypeError(
                f"a c: controller takes no keyword argument {unknown[0]!r}; it takes params, "
                "plant (its settings are in the export: export again with `python -m "
                "controllers.export` to change them)"
            )
        params, plant = env_model(env)
        kwargs.setdefault("params", params)
        kwargs.setdefault("plant", plant)
        target = name[2:]
        named = on_the_fly(target)
        if named is not None:  # exported for the env's vehicle (and plant) on first use
            vehicle = coerce_params(kwargs["params"])
            target = str(cached_export(named[0], vehicle, named[1], kwargs["plant"]))
        return load(target, **kwargs)
    if name not in CONTROLLERS:
        raise ValueError(
            f"unknown controller {name!r}; valid names: {sorted(CONTROLLERS)}, 'sb3:PATH' or "
            "'c:DIR'"
        )
    return CONTROLLERS[name](env, **kwargs)


__all__ = [
    "CONTROLLERS",
    "SHIPPED",
    "Controller",
    "HoverController",
    "env_model",
    "make",
    "shipped_path",
    "with_env_model",
]
