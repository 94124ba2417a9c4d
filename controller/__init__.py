"""radarbrake: controller."""
