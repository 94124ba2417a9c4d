"""radarbrake: radar."""

from radar.tracking import KalmanTracker, TrackerConfig, Tracks  # noqa: F401
