"""Ego-frame scene geometry: targets and the point scatterers the radars see.

Frame (DESIGN.md): x forward, y left, metres; vx, vy relative to the ego, m/s;
azimuth atan2(y, x), positive left; range rate negative when closing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from radar.validation import require_range, require_real

#: Lateral spacing of the scatterers that stand for a wide target's rear face.
SCATTERER_SPACING_M = 0.5


@dataclass(frozen=True)
class Target:
    """One road user or object, seen from the ego radar.

    ``width_m`` > 0 spreads the target over several point scatterers across its
    rear face (spacing about 0.5 m, RCS shared equally), so a car covers adjacent
    beams the way a real one does. ``width_m`` = 0 is a point target.
    """

    x: float
    y: float
    vx: float
    vy: float
    rcs_dbsm: float
    width_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "vx", "vy", "rcs_dbsm", "width_m"):
            object.__setattr__(self, name, require_real("Target", name, getattr(self, name)))
        require_range("Target", "rcs_dbsm", self.rcs_dbsm, -60.0, 60.0)
        require_range("Target", "width_m", self.width_m, 0.0, 30.0)
        if math.hypot(self.x, self.y) < 0.1:
            raise ValueError(
                f"Target (x, y) must be at least 0.1 m from the radar, got ({self.x!r}, {self.y!r})"
            )

    @property
    def range_m(self) -> float:
        return math.hypot(self.x, self.y)

    @property
    def range_rate_mps(self) -> float:
        """dR/dt, negative when closing."""
        return (self.x * self.vx + self.y * self.vy) / self.range_m

    @property
    def azimuth_rad(self) -> float:
        return math.atan2(self.y, self.x)

    def scatterer_offsets(self) -> np.ndarray:
        """Lateral offsets (m) of the point scatterers across the rear face."""
        if self.width_m <= 0.0:
            return np.zeros(1)
        n = int(math.ceil(self.width_m / SCATTERER_SPACING_M)) + 1
        return np.linspace(-self.width_m / 2.0, self.width_m / 2.0, n)


@dataclass(frozen=True)
class Scatterers:
    """Point scatterers of a scene as flat arrays (struct of arrays).

    ``target_index`` maps each scatterer back to its ``Target`` in the scene.
    """

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    rcs_m2: np.ndarray
    target_index: np.ndarray

    def __len__(self) -> int:
        return int(self.x.size)

    @property
    def range_m(self) -> np.ndarray:
        return np.hypot(self.x, self.y)

    @property
    def range_rate_mps(self) -> np.ndarray:
        return (self.x * self.vx + self.y * self.vy) / self.range_m

    @property
    def azimuth_rad(self) -> np.ndarray:
        return np.arctan2(self.y, self.x)


class Scene:
    """The targets around the ego at one instant, in the ego frame."""

    def __init__(self, targets: Iterable[Target] = ()) -> None:
        self.targets: tuple[Target, ...] = tuple(targets)
        for i, t in enumerate(self.targets):
            if not isinstance(t, Target):
                raise ValueError(f"Scene.targets[{i}] must be a Target, got {type(t).__name__}")

    def __len__(self) -> int:
        return len(self.targets)

    def __iter__(self):
        return iter(self.targets)

    def __repr__(self) -> str:
        return f"Scene({list(self.targets)!r})"

    def scatterers(self) -> Scatterers:
        """All point scatterers; a wide target contributes one per 0.5 m of width."""
        xs, ys, vxs, vys, rcs, idx = [], [], [], [], [], []
        for i, t in enumerate(self.targets):
            offsets = t.scatterer_offsets()
            # Offsets run across the line of sight, i.e. perpendicular to the bearing.
            az = t.azimuth_rad
            xs.append(t.x - offsets * math.sin(az))
            ys.append(t.y + offsets * math.cos(az))
            vxs.append(np.full(offsets.size, t.vx))
            vys.append(np.full(offsets.size, t.vy))
            rcs.append(np.full(offsets.size, 10.0 ** (t.rcs_dbsm / 10.0) / offsets.size))
            idx.append(np.full(offsets.size, i))
        if not xs:
            empty = np.zeros(0)
            return Scatterers(empty, empty, empty, empty, empty, np.zeros(0, dtype=int))
        return Scatterers(
            np.concatenate(xs),
            np.concatenate(ys),
            np.concatenate(vxs),
            np.concatenate(vys),
            np.concatenate(rcs),
            np.concatenate(idx),
        )
