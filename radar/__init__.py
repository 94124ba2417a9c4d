"""radarbrake: radar, everything between the scene and the tracks.

Importing a radar's module registers it with ``make_radar`` by name.
"""

# First: importing it points numba's cache at this source version (radar.compile_cache).
import radar.compile_cache  # noqa: F401
from radar import testing
from radar.detections import Detections
from radar.dual2f import DualAntennaConfig, DualAntennaRadar
from radar.faults import FAULT_PRESETS, Interferer, RadarFaults, fault_preset
from radar.fmcw import FmcwDbfConfig, FmcwDbfRadar
from radar.mfcw import MfcwConfig, MfcwRadar
from radar.registry import make_radar, radar_names
from radar.scene import Scene, Target
from radar.tracking import KalmanTracker, TrackerConfig, Tracks

__all__ = [
    "Scene",
    "Target",
    "Detections",
    "make_radar",
    "radar_names",
    "FmcwDbfRadar",
    "FmcwDbfConfig",
    "MfcwRadar",
    "MfcwConfig",
    "DualAntennaRadar",
    "DualAntennaConfig",
    "RadarFaults",
    "Interferer",
    "FAULT_PRESETS",
    "fault_preset",
    "KalmanTracker",
    "TrackerConfig",
    "Tracks",
    "testing",
]
