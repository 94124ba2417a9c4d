"""Radars by name, so the environment and the CLI can plug any of them in."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from radar.base import RadarFrontEnd

# name -> factory taking keyword overrides of the radar's config fields.
_FACTORIES: dict[str, Callable[..., RadarFrontEnd]] = {}


def register_radar(name: str, factory: Callable[..., RadarFrontEnd]) -> None:
    """Make ``make_radar(name, **overrides)`` build a radar with ``factory``."""
    _FACTORIES[name] = factory


def radar_names() -> list[str]:
    return sorted(_FACTORIES)


def make_radar(name: str, **overrides: Any) -> RadarFrontEnd:
    """A radar by name (``"fmcw_dbf"``, ...), config fields overridable by keyword."""
    if name not in _FACTORIES:
        raise ValueError(f"unknown radar {name!r}; valid names: {', '.join(radar_names())}")
    return _FACTORIES[name](**overrides)
