"""radarbrake: radar.

Importing a radar's module registers it with ``make_radar`` by name.
"""

from radar import testing
from radar.detections import Detections
from radar.fmcw import FmcwDbfConfig, FmcwDbfRadar
from radar.registry import make_radar, radar_names
from radar.scene import Scene, Target

__all__ = [
    "Scene",
    "Target",
    "Detections",
    "make_radar",
    "radar_names",
    "FmcwDbfRadar",
    "FmcwDbfConfig",
    "testing",
]
