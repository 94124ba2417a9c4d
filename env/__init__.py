"""radarbrake: env."""
