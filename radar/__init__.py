"""radarbrake: radar."""
