"""The one interface every brake controller offers, and the action mapping.

A controller is asked once per radar cycle: ``act(obs, info) -> action``.
``obs`` is the env's observation vector (layout in ``env.observation``);
``info`` is the env's info dict from the previous ``reset``/``step``.
Deployable controllers read only ``obs`` (plus the car's own brake
capability from ``info["ego_vehicle"].params``, which a real car knows about
itself); only the oracle reads ``info["truth"]``.

Action mapping (INTERFACES.md): the action is a float32 array of shape (1,) in
[-1, 1] and the env applies ``demand = clip(a, 0, 1) * max_brake``; so any
a <= 0 means no brake, and this module returns -1 for "no brake" to keep clear
of the boundary.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from radar.validation import require_positive, require_real

#: The action that applies no brake.
NO_BRAKE = -1.0


def max_brake_from_info(info: Mapping[str, Any] | None, setting: float | None = None) -> float:
    """The largest deceleration (m/s^2) the env maps action +1 to.

    ``setting`` (a controller's configured value) wins when given; otherwise the
    ego vehicle's own brake limit ``info["ego_vehicle"].params.brake_limit_mps2``
    (min of the actuator cap and mu * g) is used.
    """
    if setting is not None:
        return require_positive("controller", "max_brake_mps2", setting)
    vehicle = None if info is None else info.get("ego_vehicle")
    params = getattr(vehicle, "params", None)
    limit = getattr(params, "brake_limit_mps2", None)
    if limit is None:
        raise ValueError(
            "controller.max_brake_mps2 is not set and info has no ego_vehicle with "
            "params.brake_limit_mps2; pass max_brake_mps2 or the env's info dict"
        )
    return require_positive("controller", "max_brake_mps2", limit)


def brake_delay_from_info(info: Mapping[str, Any] | None, setting: float | None = None) -> float:
    """How long (s) the ego's brake takes to deliver a demand: dead time + lag constant.

    ``setting`` wins when given; otherwise ``info["ego_vehicle"].params``
    (``dead_time_s + actuator_tau_s``: a first-order lag covers most of a step
    in one time constant), which a real car knows about itself; 0 when the
    info has no vehicle.
    """
    if setting is not None:
        return require_real("controller", "brake_delay_s", setting)
    vehicle = None if info is None else info.get("ego_vehicle")
    params = getattr(vehicle, "params", None)
    if params is None:
        return 0.0
    dead = float(getattr(params, "dead_time_s", 0.0))
    return dead + float(getattr(params, "actuator_tau_s", 0.0))


def decel_to_action(decel_mps2: float, max_brake_mps2: float) -> np.ndarray:
    """The action that demands ``decel_mps2`` (>= 0; saturates at max_brake).

    Zero (or less) demand maps to -1, i.e. no brake.
    """
    decel = require_real("decel_to_action", "decel_mps2", decel_mps2)
    limit = require_positive("decel_to_action", "max_brake_mps2", max_brake_mps2)
    if decel <= 0.0:
        return np.array([NO_BRAKE], dtype=np.float32)
    return np.array([min(decel / limit, 1.0)], dtype=np.float32)


def action_to_decel(action: np.ndarray, max_brake_mps2: float) -> float:
    """The env's mapping, for checks: clip(a, 0, 1) * max_brake."""
    a = float(np.asarray(action, dtype=float).reshape(-1)[0])
    if not math.isfinite(a):
        raise ValueError(f"action must be finite, got {a!r}")
    return min(max(a, 0.0), 1.0) * float(max_brake_mps2)


class Controller(abc.ABC):
    """A brake controller: ``reset()`` at episode start, ``act`` every cycle.

    After each ``act`` the attribute ``warning`` says whether the controller is
    warning the driver (forward collision warning / danger alarm); the
    benchmark records it to score warning timing.
    """

    #: Short name used in benchmark tables (the registry name).
    name: str = "controller"
    #: False for a reference that reads ground truth and could not run in a car.
    deployable: bool = True

    def __init__(self) -> None:
        self.warning = False

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget everything from the previous episode."""

    @abc.abstractmethod
    def act(self, obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        """Action of shape (1,), float32, in [-1, 1]."""


_REGISTRY: dict[str, Callable[..., Controller]] = {}


def register_controller(name: str, factory: Callable[..., Controller]) -> None:
    """Make ``make_controller(name, **kw)`` call ``factory(**kw)``."""
    _REGISTRY[name] = factory


def controller_names() -> tuple[str, ...]:
    _load_builtin()
    return tuple(sorted(_REGISTRY))


def make_controller(name: str, **kwargs: Any) -> Controller:
    """A controller by name: "stopping_distance", "ttc", "oracle", "learned".

    Keyword arguments go to the controller's config (``learned`` takes
    ``path`` and the options of ``LearnedController.load``).
    """
    _load_builtin()
    if name not in _REGISTRY:
        raise ValueError(
            f"controller name must be one of {', '.join(sorted(_REGISTRY))}, got {name!r}"
        )
    return _REGISTRY[name](**kwargs)


def _load_builtin() -> None:
    # Importing a module registers its controller; imported lazily so that the
    # rule-based controllers never pay for torch / stable-baselines3.
    if {"stopping_distance", "ttc", "oracle", "learned"} <= _REGISTRY.keys():
        return
    import controller.oracle  # noqa: F401
    import controller.stopping_distance  # noqa: F401
    import controller.ttc  # noqa: F401

    if "learned" not in _REGISTRY:

        def _learned(**kwargs: Any) -> Controller:
            from controller.learned import LearnedController

            return LearnedController.load(**kwargs)

        register_controller("learned", _learned)
