"""radarbrake: who decides to brake.

Every deployable controller offers ``reset(capability)`` and ``act(obs) ->
action`` (shape (1,), float32, in [-1, 1]; demand = clip(a, 0, 1) * the car's
nominal brake limit, which the road caps at mu g): it sees the observation
only, and the car's nominal capability (``env.vehicle.VehicleCapability``)
once. Only the oracle reads ground truth,
through ``OracleController.act_with_truth``; it is a reference, never deployable.
"""

from controller.base import (
    NO_BRAKE,
    Controller,
    action_to_decel,
    controller_names,
    decel_to_action,
    make_controller,
    register_controller,
    require_capability,
)
from controller.capability import BrakeCapabilityEstimate, BrakeResponseEstimate
from controller.latch import BrakeLatch, LatchConfig
from controller.oracle import OracleConfig, OracleController
from controller.persistence import Persistence, PersistenceConfig
from controller.stopping_distance import (
    StoppingDistanceConfig,
    StoppingDistanceController,
    contact_offset_sigma,
    in_path,
    stopping_distance,
)
from controller.ttc import TtcAebConfig, TtcAebController

__all__ = [
    "NO_BRAKE",
    "BrakeCapabilityEstimate",
    "BrakeResponseEstimate",
    "BrakeLatch",
    "Controller",
    "LatchConfig",
    "OracleConfig",
    "OracleController",
    "Persistence",
    "PersistenceConfig",
    "StoppingDistanceConfig",
    "StoppingDistanceController",
    "TtcAebConfig",
    "TtcAebController",
    "action_to_decel",
    "contact_offset_sigma",
    "controller_names",
    "decel_to_action",
    "in_path",
    "make_controller",
    "register_controller",
    "require_capability",
    "stopping_distance",
]


def __getattr__(name: str):  # LearnedController imports torch: only on demand
    if name == "LearnedController":
        from controller.learned import LearnedController

        return LearnedController
    raise AttributeError(f"module 'controller' has no attribute {name!r}")
