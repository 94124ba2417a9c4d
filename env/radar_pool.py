"""Radar instances for an environment, by the scenario's noise-figure offset.

A scenario may raise or lower the radar's noise figure
(``Scenario.noise_figure_offset_db``); the pool builds one radar per offset on
demand from a registered name and keeps it. Environments that share a pool
share the instances, which lets a batched environment synthesise all their
scenes in one ``observe_batch`` call.
"""

from __future__ import annotations

import math
from typing import Any

import radar as _radar_pkg  # noqa: F401  (importing the package registers its radars)
from env.observation import EMPTY_RANGE_M
from radar.base import MeasurementNoise, RadarFrontEnd
from radar.faults import RadarFaults
from radar.registry import make_radar


class RadarPool:
    """Radar instances by noise-figure offset, built on demand from a registered name.

    A scenario's ``noise_figure_offset_db`` is added to the radar's configured
    ``noise_figure_db``. A pool made from an instance uses it as is (noise
    offsets are not applied). ``max_range_m`` and ``fov_half_rad`` bound the
    scene the environment builds; ``measurement_noise`` is what the radar
    declares for the tracker; ``stateful`` is True when the radar keeps state
    across cycles (it overrides ``reset``, or its faults have memory), so
    environments must not share it. ``faults`` (``radar.RadarFaults``) are
    given to every radar the pool builds.
    """

    def __init__(self, radar: str | RadarFrontEnd = "fmcw_dbf",
                 overrides: dict[str, Any] | None = None,
                 faults: RadarFaults | None = None) -> None:
        self.overrides = dict(overrides or {})
        if faults is not None and not isinstance(faults, RadarFaults):
            raise ValueError(f"radar_faults must be a radar.RadarFaults, got {faults!r}")
        self.faults = faults or RadarFaults()
        self._by_key: dict[tuple[float, RadarFaults], RadarFrontEnd] = {}
        if isinstance(radar, RadarFrontEnd):
            self.name = type(radar).__name__
            self._fixed: RadarFrontEnd | None = radar
            base = radar
        elif isinstance(radar, str):
            self.name = radar
            self._fixed = None
            base = make_radar(radar, faults=self.faults, **self.overrides)
            self._by_key[(0.0, self.faults)] = base
        else:
            raise ValueError(f"radar must be a registered name or a RadarFrontEnd, got {radar!r}")
        cfg = getattr(base, "config", None)
        self.base_noise_figure_db = getattr(cfg, "noise_figure_db", None)
        self.max_range_m = float(getattr(cfg, "max_range_m", EMPTY_RANGE_M))
        # FMCW-DBF names its half angle fov_half_angle_deg; the CW radars fov_deg.
        fov = getattr(cfg, "fov_half_angle_deg", getattr(cfg, "fov_deg", None))
        self.fov_half_rad = math.radians(float(fov)) if fov is not None else math.pi / 2
        self.measurement_noise: MeasurementNoise = base.measurement_noise()
        self.stateful = base.keeps_state

    def get(self, noise_figure_offset_db: float = 0.0,
            faults: RadarFaults | None = None) -> RadarFrontEnd:
        """The radar for a scenario's noise-figure offset (dB) and faults, built on first use.

        ``faults`` None: the pool's own (the env's ``radar_faults``).
        """
        if self._fixed is not None:
            if faults is not None and faults != self._fixed.faults:
                raise ValueError(
                    f"the scenario's radar_faults need a radar built by name; the env was given "
                    f"the instance {self.name} (build it with faults=... instead)")
            return self._fixed
        offset = float(noise_figure_offset_db)
        faults = self.faults if faults is None else faults
        key = (offset, faults)
        if key not in self._by_key:
            if offset != 0.0 and self.base_noise_figure_db is None:
                raise ValueError(
                    f"radar {self.name!r} has no config.noise_figure_db, so the scenario's "
                    f"noise_figure_offset_db = {offset:g} cannot be applied"
                )
            extra = {} if offset == 0.0 else {"noise_figure_db": self.base_noise_figure_db + offset}
            radar = make_radar(self.name, faults=faults, **{**self.overrides, **extra})
            self.stateful = self.stateful or radar.keeps_state
            self._by_key[key] = radar
        return self._by_key[key]
