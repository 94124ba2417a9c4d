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
from numba import njit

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
    """The scatterers of every scene of a batch in one compiled pass (no per-target Python).

    The same points as each ``Scene.scatterers()`` (one layout, ``_scatterer_kernel``),
    in scene order, with slant range, range rate, azimuth and elevation from a
    radar ``mount_height_m`` above the road, and each scatterer's RCS times its
    occlusion transmission squared (``shadow_transmission``).
    """
    return BatchScatterers(*_batch_kernel(_target_table(scenes), float(mount_height_m)))


@njit(cache=True)
def _batch_kernel(table: np.ndarray, mount_height_m: float):
    """``batch_scatterers``' fields in one compiled call: layout, geometry, shadows."""
    row, x, y, vx, vy, rcs, fluct, _ = _scatterer_kernel(table)
    r, rate, az, elev = _radar_geometry(table, row, x, y, vx, vy, mount_height_m)
    shadow = _shadow_kernel(table, row, x, y, mount_height_m)
    frame = np.empty(row.size, np.int64)
    for j in range(row.size):
        rcs[j] = rcs[j] * (shadow[j] * shadow[j])
        frame[j] = np.int64(table[row[j], 0])
    return frame, r, rate, az, rcs, elev, fluct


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
    edge half its amplitude. Shadows of several occluders multiply (in
    occluder order). Point targets (no width) shadow nothing; diffraction and
    multipath under a car are not modelled. ``table`` is ``_target_table``'s
    (rows of one scene contiguous), ``row`` each scatterer's row in it.
    """
    return _shadow_kernel(np.ascontiguousarray(table, dtype=np.float64),
                          np.ascontiguousarray(row, dtype=np.int64),
                          np.ascontiguousarray(x, dtype=np.float64),
                          np.ascontiguousarray(y, dtype=np.float64), float(mount_height_m))


def _target_table(scenes: Iterable[Scene]) -> np.ndarray:
    """(targets, 10) rows of scene index, x, y, vx, vy, rcs_dbsm, width_m, z_m, height_m,
    depth_m (targets built without validation fall back to the class defaults)."""
    rows = [(i, t.x, t.y, t.vx, t.vy, t.rcs_dbsm, t.width_m, t.z_m, t.height_m, t.depth_m)
            for i, sc in enumerate(scenes) for t in sc.targets]
    return np.array(rows, dtype=float).reshape(-1, 10)


def _layout(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which table row each scatterer comes from and its lateral offset (m) on the rear face
    (``_scatterer_kernel``)."""
    out = _scatterer_kernel(table)
    return out[0], out[7]


def _scatterers(table: np.ndarray):
    """Row, x, y, vx, vy, RCS (m^2) and fluctuation flag of every scatterer of a target
    table (``_scatterer_kernel``)."""
    return _scatterer_kernel(table)[:7]


@njit(cache=True)
def _scatterer_kernel(table: np.ndarray):
    """Every scatterer of a target table: row, x, y, vx, vy, RCS (m^2), fluctuating, offset.

    Layout: a target ``width_m`` wide is ceil(width / 0.5 m) + 1 points evenly
    spread from -width / 2 to +width / 2 across the line of sight (a point
    target is one point at offset 0), repeated in ceil(depth / 0.5 m) + 1 rows
    evenly from 0 to ``depth_m`` along it; an extended target adds its
    dominant scatterer at the face centre, last. RCS: the dominant one holds
    ``DOMINANT_RCS_FRACTION`` of the target's, the grid shares the rest
    equally (a point target's one scatterer holds it all). The grid of an
    extended target fluctuates (a random phase per cycle); the dominant
    scatterer and a point target do not.
    """
    n_t = table.shape[0]
    n_lat = np.ones(n_t, np.int64)
    n_dep = np.ones(n_t, np.int64)
    total = 0
    for i in range(n_t):
        width, depth = table[i, 6], table[i, 9]
        if width > 0.0:
            n_lat[i] = np.int64(math.ceil(width / SCATTERER_SPACING_M)) + 1
        if depth > 0.0:
            n_dep[i] = np.int64(math.ceil(depth / DEPTH_SPACING_M)) + 1
        total += n_lat[i] * n_dep[i] + (1 if (width > 0.0 or depth > 0.0) else 0)
    row = np.empty(total, np.int64)
    x = np.empty(total)
    y = np.empty(total)
    vx = np.empty(total)
    vy = np.empty(total)
    rcs = np.empty(total)
    fluct = np.empty(total, np.bool_)
    offset = np.empty(total)
    j = 0
    for i in range(n_t):
        x0, y0, width, depth = table[i, 1], table[i, 2], table[i, 6], table[i, 9]
        extended = width > 0.0 or depth > 0.0
        grid = n_lat[i] * n_dep[i]
        span = width / (n_lat[i] - 1) if n_lat[i] > 1 else 0.0
        step = depth / (n_dep[i] - 1) if n_dep[i] > 1 else 0.0
        sigma = 10.0 ** (table[i, 5] / 10.0)
        rest = (1.0 - DOMINANT_RCS_FRACTION) if extended else 1.0
        az0 = math.atan2(y0, x0)
        c, s = math.cos(az0), math.sin(az0)
        for q in range(grid + (1 if extended else 0)):
            dominant = q == grid
            if dominant:
                off, dep = 0.0, 0.0
                share = DOMINANT_RCS_FRACTION
            else:
                off = -width / 2.0 + (q % n_lat[i]) * span
                dep = (q // n_lat[i]) * step
                share = rest / grid
            row[j] = i
            # Offsets run across the line of sight (perpendicular to the bearing), depth along it.
            x[j] = x0 - off * s + dep * c
            y[j] = y0 + off * c + dep * s
            vx[j] = table[i, 3]
            vy[j] = table[i, 4]
            rcs[j] = sigma * share
            fluct[j] = extended and not dominant
            offset[j] = off
            j += 1
    return row, x, y, vx, vy, rcs, fluct, offset


@njit(cache=True)
def _radar_geometry(table, row, x, y, vx, vy, mount_height_m):
    """Slant range, range rate, azimuth and elevation of each scatterer from the mount."""
    n = row.size
    r = np.empty(n)
    rate = np.empty(n)
    az = np.empty(n)
    elev = np.empty(n)
    for j in range(n):
        dz = table[row[j], 7] - mount_height_m
        ground = math.hypot(x[j], y[j])
        r[j] = math.hypot(ground, dz)
        rate[j] = (x[j] * vx[j] + y[j] * vy[j]) / r[j]
        az[j] = math.atan2(y[j], x[j])
        elev[j] = math.atan2(dz, ground)
    return r, rate, az, elev


@njit(cache=True)
def _shadow_kernel(table, row, x, y, mount_height_m):
    """``shadow_transmission``'s loop: each scatterer against each occluder of its scene."""
    n_t = table.shape[0]
    out = np.ones(row.size)
    # Rows of one scene are contiguous: [first[f], last[f]) for the scene of each row.
    start = np.empty(n_t, np.int64)
    stop = np.empty(n_t, np.int64)
    i = 0
    while i < n_t:
        k = i
        while k < n_t and table[k, 0] == table[i, 0]:
            k += 1
        for m in range(i, k):
            start[m] = i
            stop[m] = k
        i = k
    for j in range(row.size):
        rj = row[j]
        r_s = math.hypot(x[j], y[j])
        az_s = math.atan2(y[j], x[j])
        z_s = table[rj, 7]
        for o in range(start[rj], stop[rj]):
            if o == rj or not table[o, 6] > 0.0:
                continue
            r_o = math.hypot(table[o, 1], table[o, 2])
            if not r_s > r_o + 0.5:
                continue
            edge = SHADOW_EDGE_M / r_o
            # Azimuth: half width of the face, seen from the radar, against the offset.
            d = az_s - math.atan2(table[o, 2], table[o, 1])
            az_off = abs(math.atan2(math.sin(d), math.cos(d)))
            half_az = 0.5 * table[o, 6] / r_o
            in_az = min(max((half_az - az_off) / edge + 0.5, 0.0), 1.0)
            # Elevation: the line of sight at the occluder's range, against its body.
            z_los = mount_height_m + (z_s - mount_height_m) * r_o / r_s
            lo = max(table[o, 7] - 0.5 * table[o, 8], 0.0)
            hi = table[o, 7] + 0.5 * table[o, 8]
            in_el = (min(max((z_los - lo) / SHADOW_EDGE_M + 0.5, 0.0), 1.0)
                     * min(max((hi - z_los) / SHADOW_EDGE_M + 0.5, 0.0), 1.0))
            out[j] *= 1.0 - in_az * in_el
    return out
