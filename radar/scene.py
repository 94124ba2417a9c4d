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
#: Depth spacing of the scatterer rows of a target with ``depth_m`` > 0.
DEPTH_SPACING_M = 0.5
#: Share of an extended target's RCS in one steady dominant scatterer at its face
#: centre (licence plate, bumper corners); the rest fluctuates (random phases).
DOMINANT_RCS_FRACTION = 0.5
#: Height (m above the road) of a car's return centre and its body's vertical extent:
#: the body spans 0 to 1.0 m, the return centre sits at the bumper and lamps.
CAR_RETURN_HEIGHT_M = 0.5
CAR_BODY_HEIGHT_M = 1.0
#: Default radar mount height (m above the road) for slant range, elevation and occlusion.
DEFAULT_MOUNT_HEIGHT_M = 0.5
#: Soft edge of a shadow (m at the occluder, across the line of sight): partial overlap
#: gives partial shadowing, ramping over this width (about a Fresnel zone at 20 m).
SHADOW_EDGE_M = 0.25


@dataclass(frozen=True)
class Target:
    """One road user or object, seen from the ego radar.

    ``width_m`` > 0 spreads the target over several point scatterers across its
    rear face (spacing about 0.5 m, RCS shared equally), so a car covers adjacent
    beams the way a real one does; ``depth_m`` > 0 adds rows of them behind the
    face (0.5 m apart). A target with width or depth is *extended*: half its
    RCS (``DOMINANT_RCS_FRACTION``) sits in one steady dominant scatterer at
    the face centre (licence plate, bumper corners), the other half is spread
    over the face and depth grid, whose scatterers get an independent random
    phase in every radar cycle (their relative phases change with
    millimetre-scale aspect and body motion between cycles, 4 mm being one
    wavelength). Its return then fluctuates like a Rician target with K = 0 dB
    (a steady part plus an equal-power complex Gaussian part, close to
    Swerling 3), new each cycle, with the radar equation's mean; its apparent
    angle wanders (glint) about the face. ``width_m`` = ``depth_m`` = 0 is a
    steady point target (Swerling 0).

    Height: ``z_m`` is the height of the return centre above the road (the
    radar's elevation beam weighs it, and range is the slant range from the
    radar's mount); ``height_m`` is the body's vertical extent, centred on
    ``z_m`` and clipped at the road, which is what shadows objects behind it
    (occlusion, ``batch_scatterers``). Defaults suit a car: return at 0.5 m,
    body 1.0 m tall. A gantry is ``z_m`` = 5.5 (say), a steel road plate
    ``z_m`` = 0 with ``height_m`` = 0.02.
    """

    x: float
    y: float
    vx: float
    vy: float
    rcs_dbsm: float
    width_m: float = 0.0
    z_m: float = CAR_RETURN_HEIGHT_M
    height_m: float = CAR_BODY_HEIGHT_M
    depth_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "vx", "vy", "rcs_dbsm", "width_m", "z_m", "height_m", "depth_m"):
            object.__setattr__(self, name, require_real("Target", name, getattr(self, name)))
        require_range("Target", "rcs_dbsm", self.rcs_dbsm, -60.0, 60.0)
        require_range("Target", "width_m", self.width_m, 0.0, 30.0)
        require_range("Target", "z_m", self.z_m, -5.0, 50.0)
        require_range("Target", "height_m", self.height_m, 0.0, 50.0)
        require_range("Target", "depth_m", self.depth_m, 0.0, 30.0)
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

    @property
    def extended(self) -> bool:
        """Several scatterers (width or depth): a fluctuating (Swerling 1) return."""
        return self.width_m > 0.0 or self.depth_m > 0.0

    def scatterer_offsets(self) -> np.ndarray:
        """Lateral offsets (m) of the point scatterers across the rear face (an extended
        target's dominant scatterer last, at 0)."""
        return _layout(_target_table([Scene([self])]))[1]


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
        row, x, y, vx, vy, rcs, _ = _scatterers(_target_table([self]))
        return Scatterers(x, y, vx, vy, rcs, row)


class BatchScatterers(NamedTuple):
    """Point scatterers of many scenes as flat arrays; ``frame`` is each one's scene index.

    ``range_m`` is the slant range from the radar's mount, ``elevation_rad`` the
    angle above the mount's horizontal, ``rcs_m2`` includes the occlusion
    shadowing, and ``fluctuating`` marks the fluctuating scatterers of extended
    targets (a random phase per radar cycle; not the steady dominant one).
    """

    frame: np.ndarray
    range_m: np.ndarray
    range_rate_mps: np.ndarray
    azimuth_rad: np.ndarray
    rcs_m2: np.ndarray
    elevation_rad: np.ndarray
    fluctuating: np.ndarray


def batch_scatterers(scenes: Sequence[Scene],
                     mount_height_m: float = DEFAULT_MOUNT_HEIGHT_M) -> BatchScatterers:
    """The scatterers of every scene of a batch in a few array operations (no per-target loop).

    The same points as each ``Scene.scatterers()`` (one layout, ``_scatterers``),
    in scene order, with slant range, range rate, azimuth and elevation from a
    radar ``mount_height_m`` above the road, and each scatterer's RCS times its
    occlusion transmission (``shadow_transmission``).
    """
    table = _target_table(scenes)
    row, x, y, vx, vy, rcs, fluct = _scatterers(table)
    dz = table[row, 7] - mount_height_m
    ground = np.hypot(x, y)
    r = np.hypot(ground, dz)
    rcs = rcs * shadow_transmission(table, row, x, y, mount_height_m) ** 2
    return BatchScatterers(table[row, 0].astype(np.int64), r, (x * vx + y * vy) / r,
                           np.arctan2(y, x), rcs, np.arctan2(dz, ground), fluct)


def shadow_transmission(table: np.ndarray, row: np.ndarray, x: np.ndarray, y: np.ndarray,
                        mount_height_m: float) -> np.ndarray:
    """Amplitude transmission (0 shadowed .. 1 clear) of each scatterer past nearer targets.

    Occlusion model: a target with a width is an opaque box face seen from the
    radar, spanning its width across the line of sight and its body from
    ``z_m - height_m / 2`` (clipped at the road) to ``z_m + height_m / 2``. A
    scatterer of another target more than 0.5 m farther away is shadowed when
    its line of sight passes through that face; the shadow's edges ramp over
    ``SHADOW_EDGE_M`` (at the occluder) in azimuth and in elevation, so a
    partly covered target keeps its uncovered scatterers and a scatterer on the
    edge half its amplitude. Shadows of several occluders multiply. Point
    targets (no width) shadow nothing; diffraction and multipath under a car
    are not modelled.
    """
    out = np.ones(row.size)
    frame = table[:, 0].astype(np.int64)
    occ = np.nonzero(table[:, 6] > 0.0)[0]
    if occ.size == 0 or row.size == 0:
        return out
    # Candidate (scatterer, occluder) pairs of the same frame.
    s_idx, o_idx = np.nonzero(frame[row][:, None] == frame[occ][None, :])
    o = occ[o_idx]
    keep = o != row[s_idx]
    s_idx, o = s_idx[keep], o[keep]
    r_o = np.hypot(table[o, 1], table[o, 2])
    r_s = np.hypot(x[s_idx], y[s_idx])
    behind = r_s > r_o + 0.5
    s_idx, o, r_o = s_idx[behind], o[behind], r_o[behind]
    if s_idx.size == 0:
        return out
    edge = SHADOW_EDGE_M / r_o
    # Azimuth: half width of the face, seen from the radar, against the scatterer's offset.
    az_off = np.abs(np.angle(np.exp(1j * (np.arctan2(y[s_idx], x[s_idx])
                                          - np.arctan2(table[o, 2], table[o, 1])))))
    half_az = 0.5 * table[o, 6] / r_o
    in_az = np.clip((half_az - az_off) / edge + 0.5, 0.0, 1.0)
    # Elevation: the scatterer's line of sight at the occluder's range, against its body.
    z_s = table[row[s_idx], 7]
    z_los = mount_height_m + (z_s - mount_height_m) * r_o / np.hypot(x[s_idx], y[s_idx])
    lo = np.maximum(table[o, 7] - 0.5 * table[o, 8], 0.0)
    hi = table[o, 7] + 0.5 * table[o, 8]
    edge_z = SHADOW_EDGE_M
    in_el = (np.clip((z_los - lo) / edge_z + 0.5, 0.0, 1.0)
             * np.clip((hi - z_los) / edge_z + 0.5, 0.0, 1.0))
    np.multiply.at(out, s_idx, 1.0 - in_az * in_el)
    return out


def _target_table(scenes: Iterable[Scene]) -> np.ndarray:
    """(targets, 10) rows of scene index, x, y, vx, vy, rcs_dbsm, width_m, z_m, height_m,
    depth_m (targets built without validation fall back to the class defaults)."""
    rows = [(i, t.x, t.y, t.vx, t.vy, t.rcs_dbsm, t.width_m, t.z_m, t.height_m, t.depth_m)
            for i, sc in enumerate(scenes) for t in sc.targets]
    return np.array(rows, dtype=float).reshape(-1, 10)


def _layout(table: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Which table row each scatterer comes from, its lateral offset (m) on the rear face,
    its depth (m) behind the face, and whether it is the target's dominant scatterer.

    A target ``width_m`` wide is ceil(width / 0.5 m) + 1 points evenly spread
    from -width / 2 to +width / 2 (a point target is one point at offset 0),
    repeated in ceil(depth / 0.5 m) + 1 rows evenly from 0 to ``depth_m``; an
    extended target adds its dominant scatterer at the face centre.
    """
    width, depth = table[:, 6], table[:, 9]
    extended = (width > 0.0) | (depth > 0.0)
    n_lat = np.where(width > 0.0, np.ceil(width / SCATTERER_SPACING_M) + 1, 1).astype(np.int64)
    n_dep = np.where(depth > 0.0, np.ceil(depth / DEPTH_SPACING_M) + 1, 1).astype(np.int64)
    grid = n_lat * n_dep
    count = grid + extended  # an extended target's dominant scatterer comes last
    row = np.repeat(np.arange(table.shape[0]), count)
    q = np.arange(row.size) - np.repeat(np.cumsum(count) - count, count)
    dominant = q == grid[row]
    q_dep, q_lat = np.divmod(np.where(dominant, 0, q), n_lat[row])
    span = np.where(n_lat > 1, width / np.maximum(n_lat - 1, 1), 0.0)
    step = np.where(n_dep > 1, depth / np.maximum(n_dep - 1, 1), 0.0)
    offset = np.where(dominant, 0.0, -width[row] / 2.0 + q_lat * span[row])
    return row, offset, q_dep * step[row], dominant


def _rcs_share(table: np.ndarray, row: np.ndarray, dominant: np.ndarray) -> np.ndarray:
    """Each scatterer's share of its target's RCS: the dominant one's, or an equal part
    of the rest (a point target's one scatterer holds it all)."""
    extended = (table[:, 6] > 0.0) | (table[:, 9] > 0.0)
    n_grid = np.bincount(row[~dominant], minlength=table.shape[0])
    rest = np.where(extended, 1.0 - DOMINANT_RCS_FRACTION, 1.0)
    return np.where(dominant, DOMINANT_RCS_FRACTION, rest[row] / n_grid[row])


def _scatterers(table: np.ndarray):
    """Row, x, y, vx, vy, RCS (m^2, ``_rcs_share``) and fluctuation flag of every
    scatterer of a target table."""
    row, offset, depth, dominant = _layout(table)
    x0, y0 = table[row, 1], table[row, 2]
    # Offsets run across the line of sight, i.e. perpendicular to the bearing; depth along it.
    az0 = np.arctan2(y0, x0)
    rcs = 10.0 ** (table[row, 5] / 10.0) * _rcs_share(table, row, dominant)
    c, s = np.cos(az0), np.sin(az0)
    x, y = x0 - offset * s + depth * c, y0 + offset * c + depth * s
    extended = (table[:, 6] > 0.0) | (table[:, 9] > 0.0)
    return row, x, y, table[row, 3], table[row, 4], rcs, extended[row] & ~dominant
