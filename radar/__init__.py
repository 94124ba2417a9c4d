"""radarbrake: radar."""

from radar.dual2f import DualAntennaConfig, DualAntennaRadar
from radar.mfcw import MfcwConfig, MfcwRadar

__all__ = ["DualAntennaConfig", "DualAntennaRadar", "MfcwConfig", "MfcwRadar"]
