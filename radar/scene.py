"""Ego-frame scene geometry: targets and the point scatterers the radars see.

Frame (DESIGN.md): x forward, y left, metres; vx, vy relative to the ego, m/s;
azimuth atan2(y, x), positive left; range rate negative when closing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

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
        return _layout(np.array([[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, self.width_m]]))[1]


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
        row, x, y, vx, vy, rcs = _scatterers(_target_table([self]))
        return Scatterers(x, y, vx, vy, rcs, row)


class BatchScatterers(NamedTuple):
    """Point scatterers of many scenes as flat arrays; ``frame`` is each one's scene index."""

    frame: np.ndarray
    range_m: np.ndarray
    range_rate_mps: np.ndarray
    azimuth_rad: np.ndarray
    rcs_m2: np.ndarray


def batch_scatterers(scenes: Sequence[Scene]) -> BatchScatterers:
    """The scatterers of every scene of a batch in a few array operations (no per-target loop).

    The same points as each ``Scene.scatterers()`` (one layout, ``_scatterers``),
    in scene order, with range, range rate and azimuth ready for a radar.
    """
    table = _target_table(scenes)
    row, x, y, vx, vy, rcs = _scatterers(table)
    r = np.hypot(x, y)
    return BatchScatterers(table[row, 0].astype(np.int64), r, (x * vx + y * vy) / r,
                           np.arctan2(y, x), rcs)


def _target_table(scenes: Iterable[Scene]) -> np.ndarray:
    """(targets, 7) rows of scene index, x, y, vx, vy, rcs_dbsm, width_m."""
    rows = [(i, t.x, t.y, t.vx, t.vy, t.rcs_dbsm, t.width_m)
            for i, sc in enumerate(scenes) for t in sc.targets]
    return np.array(rows, dtype=float).reshape(-1, 7)


def _layout(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which table row each scatterer comes from, and its lateral offset (m) on the rear face.

    A target ``width_m`` wide is ceil(width / 0.5 m) + 1 points evenly spread
    from -width / 2 to +width / 2; a point target is one point at offset 0.
    """
    width = table[:, 6]
    count = np.where(width > 0.0, np.ceil(width / SCATTERER_SPACING_M) + 1, 1).astype(np.int64)
    row = np.repeat(np.arange(table.shape[0]), count)
    q = np.arange(row.size) - np.repeat(np.cumsum(count) - count, count)
    span = np.where(count > 1, width / np.maximum(count - 1, 1), 0.0)
    return row, -width[row] / 2.0 + q * span[row]


def _scatterers(table: np.ndarray):
    """Row, x, y, vx, vy and RCS (m^2, shared equally) of every scatterer of a target table."""
    row, offset = _layout(table)
    x0, y0 = table[row, 1], table[row, 2]
    # Offsets run across the line of sight, i.e. perpendicular to the bearing.
    az0 = np.arctan2(y0, x0)
    count = np.bincount(row, minlength=table.shape[0])
    rcs = 10.0 ** (table[row, 5] / 10.0) / count[row]
    x, y = x0 - offset * np.sin(az0), y0 + offset * np.cos(az0)
    return row, x, y, table[row, 3], table[row, 4], rcs
