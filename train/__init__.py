"""radarbrake: train."""
