"""The one interface every brake controller offers, and the action mapping.

A deployable controller is asked once per radar cycle: ``act(obs) -> action``.
``obs`` is the env's observation vector (layout in ``env.observation``) and
nothing else. The car's nominal capability (``env.vehicle.VehicleCapability``:
the dry-road deceleration limit and the brake's delay, as its designer knows
them) reaches it once, at construction or ``reset(capability)``; it is never
told the road's friction (``controller.capability`` estimates what the brake
really achieves from the car's own measured deceleration).

Only the oracle (``controller.oracle``) reads ground truth, through an
interface of its own (``act_with_truth``); the benchmark gives truth to it
alone.

Action mapping (the env's): the action is a float32 array of shape (1,) in
[-1, 1] and the env applies ``demand = clip(a, 0, 1) * nominal limit``, the
car's nominal (dry-road) brake limit ``VehicleCapability.max_decel_mps2``, the
same on every road; the road then caps the realised deceleration at mu g. So a
controller maps a deceleration to an action with its capability's nominal
limit, which it knows, never with the road's; any a <= 0 means no brake, and
this module returns -1 for "no brake" to keep clear of the boundary.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from env.vehicle import VehicleCapability
from radar.validation import require_positive, require_real

#: The action that applies no brake.
NO_BRAKE = -1.0


def require_capability(owner: str, capability: object) -> VehicleCapability:
    """``capability`` as a VehicleCapability (None = the default car), else a ValueError."""
    if capability is None:
        return VehicleCapability()
    if not isinstance(capability, VehicleCapability):
        raise ValueError(
            f"{owner}.capability must be an env.vehicle.VehicleCapability, got {capability!r}"
        )
    return capability


def decel_to_action(decel_mps2: float, max_brake_mps2: float) -> np.ndarray:
    """The action that demands ``decel_mps2``, where ``max_brake_mps2`` is what the env
    maps an action of 1 to: the car's nominal limit.

    Parameters
    ----------
    decel_mps2 : float
        The demanded deceleration; zero or less is no brake.
    max_brake_mps2 : float
        The nominal brake limit (``VehicleCapability.max_brake_mps2``), > 0.

    Returns
    -------
    numpy.ndarray
        The action, shape (1,), float32: -1 (no brake) or demand / limit, at most 1.

    Examples
    --------
    >>> decel_to_action(4.905, 9.81)
    array([0.5], dtype=float32)
    >>> decel_to_action(0.0, 9.81), decel_to_action(20.0, 9.81)
    (array([-1.], dtype=float32), array([1.], dtype=float32))
    """
    decel = require_real("decel_to_action", "decel_mps2", decel_mps2)
    limit = require_positive("decel_to_action", "max_brake_mps2", max_brake_mps2)
    if decel <= 0.0:
        return np.array([NO_BRAKE], dtype=np.float32)
    return np.array([min(decel / limit, 1.0)], dtype=np.float32)


def action_to_decel(action: np.ndarray, max_brake_mps2: float) -> float:
    """The env's mapping, for checks: clip(a, 0, 1) * max_brake (the nominal limit, as
    the env applies it; the demand, not what a slippery road realises of it)."""
    a = float(np.asarray(action, dtype=float).reshape(-1)[0])
    if not math.isfinite(a):
        raise ValueError(f"action must be finite, got {a!r}")
    return min(max(a, 0.0), 1.0) * float(max_brake_mps2)


class Controller(abc.ABC):
    """A brake controller: ``reset(capability)`` at episode start, ``act(obs)`` every cycle.

    After each ``act`` the attribute ``warning`` says whether the controller is
    warning the driver (forward collision warning / danger alarm); the
    benchmark records it to score warning timing.
    """

    #: Short name used in benchmark tables (the registry name).
    name: str = "controller"
    #: False for a reference that reads ground truth and could not run in a car.
    deployable: bool = True
    #: True only for the oracle: it acts through ``act_with_truth``.
    reads_ground_truth: bool = False

    def __init__(self, capability: VehicleCapability | None = None) -> None:
        self.capability = require_capability(type(self).__name__, capability)
        self.warning = False

    def reset(self, capability: VehicleCapability | None = None) -> None:
        """Forget the previous episode; a new car's nominal capability when given."""
        if capability is not None:
            self.capability = require_capability(type(self).__name__, capability)
        self.warning = False

    @abc.abstractmethod
    def act(self, obs: np.ndarray) -> np.ndarray:
        """This cycle's brake action, from the observation alone.

        Parameters
        ----------
        obs : numpy.ndarray
            The env's observation vector (layout ``env.observation``).

        Returns
        -------
        numpy.ndarray
            Shape (1,), float32, in [-1, 1]: the env demands clip(a, 0, 1) x the
            nominal brake limit.

        Examples
        --------
        >>> import numpy as np
        >>> from controller import make_controller
        >>> from env.brake_env import RadarBrakeEnv
        >>> env = RadarBrakeEnv(scenario="CCRs_50kph_100pct")
        >>> obs, info = env.reset(seed=0)
        >>> rule = make_controller("stopping_distance")
        >>> rule.reset()
        >>> action = rule.act(obs)  # 100 m out at 50 km/h: no brake yet
        >>> action.shape, action.dtype, float(action[0])
        ((1,), dtype('float32'), -1.0)
        """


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
