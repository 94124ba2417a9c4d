"""Assertions for users' own tests of radar observations, in the spirit of numpy.testing.

    from radar import testing, make_radar, Scene, Target
    radar = make_radar("fmcw_dbf")
    scene = Scene([Target(x=40.0, y=0.0, vx=-8.0, vy=0.0, rcs_dbsm=10.0)])
    testing.assert_detects(radar, scene, rng, range_tol=0.5, rate_tol=0.5,
                           azimuth_tol=np.radians(0.5))

Detections are matched to the scene's targets one to one with
``scipy.optimize.linear_sum_assignment`` on tolerance-normalised errors; a
pair counts as a match only when every error is within its tolerance. A
radar that measures no angle reports NaN azimuth: the angle check is then
skipped. A failure raises AssertionError with a table of the matches (and
their errors), the missed targets (with the nearest detection's errors) and
the ghosts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from radar.detections import Detections
from radar.scene import Scene, Target

__all__ = [
    "Match",
    "MatchTable",
    "match_detections",
    "assert_detections_match",
    "assert_detects",
    "assert_no_ghosts",
]


@dataclass(frozen=True)
class Match:
    """One target matched to one detection, with the estimate's errors (estimate - truth)."""

    target: int
    detection: int
    range_error_m: float
    rate_error_mps: float
    azimuth_error_rad: float  # NaN when the detection has no angle


@dataclass(frozen=True)
class MatchTable:
    """The outcome of matching detections to targets."""

    targets: tuple[Target, ...]
    detections: Detections
    matches: tuple[Match, ...]
    missed: tuple[int, ...]  # expected target indices without a detection
    ghosts: tuple[int, ...]  # detection indices matched to no target
    range_tol: float
    rate_tol: float
    azimuth_tol: float

    @property
    def ok(self) -> bool:
        return not self.missed and not self.ghosts

    def errors(self) -> np.ndarray:
        """(n_matches, 3) array: range, rate and azimuth errors of the matches."""
        return np.array(
            [(m.range_error_m, m.rate_error_mps, m.azimuth_error_rad) for m in self.matches],
            dtype=float,
        ).reshape(-1, 3)

    def __str__(self) -> str:
        d = self.detections
        lines = [
            f"{len(self.matches)} matched, {len(self.missed)} missed, {len(self.ghosts)} ghost(s); "
            f"tolerances: range {self.range_tol:g} m, rate {self.rate_tol:g} m/s, "
            f"azimuth {math.degrees(self.azimuth_tol):g} deg",
        ]
        head = "  target  det   range_m  d_range  rate_mps   d_rate   az_deg    d_az  snr_db"
        if self.matches:
            lines += ["matches (estimate - truth):", head]
            for m in self.matches:
                t = self.targets[m.target]
                lines.append(
                    f"  {m.target:6d} {m.detection:4d} {t.range_m:9.3f} {m.range_error_m:+8.3f} "
                    f"{t.range_rate_mps:9.3f} {m.rate_error_mps:+8.3f} "
                    f"{math.degrees(t.azimuth_rad):8.2f} {_deg(m.azimuth_error_rad):>7} "
                    f"{d.snr_db[m.detection]:7.1f}"
                )
        if self.missed:
            lines += ["missed targets (errors of the nearest detection, if any):", head]
            for i in self.missed:
                t = self.targets[i]
                row = f"  {i:6d} "
                near = _nearest(t, d, self.range_tol, self.rate_tol, self.azimuth_tol)
                if near is None:
                    row += f"{'-':>4} {t.range_m:9.3f} {'':8} {t.range_rate_mps:9.3f} {'':8} "
                    row += f"{math.degrees(t.azimuth_rad):8.2f}"
                else:
                    j, er, ev, ea = near
                    row += (
                        f"{j:4d} {t.range_m:9.3f} {_flag(er, self.range_tol):>8} "
                        f"{t.range_rate_mps:9.3f} {_flag(ev, self.rate_tol):>8} "
                        f"{math.degrees(t.azimuth_rad):8.2f} "
                        f"{_flag(ea, self.azimuth_tol, deg=True):>7} {d.snr_db[j]:7.1f}"
                    )
                lines.append(row)
        if self.ghosts:
            lines += ["ghosts (detections matching no target):",
                      "     det   range_m  rate_mps   az_deg  snr_db"]
            for j in self.ghosts:
                lines.append(
                    f"  {j:6d} {d.range_m[j]:9.3f} {d.range_rate_mps[j]:9.3f} "
                    f"{_deg(d.azimuth_rad[j]):>8} {d.snr_db[j]:7.1f}"
                )
        return "\n".join(lines)


def _deg(rad: float) -> str:
    return "nan" if not math.isfinite(rad) else f"{math.degrees(rad):+.2f}"


def _flag(err: float, tol: float, deg: bool = False) -> str:
    """An error, with '!' when it exceeds its tolerance."""
    if not math.isfinite(err):
        return "nan"
    text = f"{math.degrees(err):+.2f}" if deg else f"{err:+.3f}"
    return text + ("!" if abs(err) > tol else "")


def _errors(target: Target, d: Detections) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    er = d.range_m - target.range_m
    ev = d.range_rate_mps - target.range_rate_mps
    ea = np.angle(np.exp(1j * (d.azimuth_rad - target.azimuth_rad)))  # NaN stays NaN
    return er, ev, ea


def _nearest(target, d, range_tol, rate_tol, az_tol):
    if len(d) == 0:
        return None
    er, ev, ea = _errors(target, d)
    cost = (er / range_tol) ** 2 + (ev / rate_tol) ** 2 + np.nan_to_num(ea / az_tol) ** 2
    j = int(np.argmin(cost))
    return j, float(er[j]), float(ev[j]), float(ea[j])


def _targets(scene: Scene | Sequence[Target]) -> tuple[Target, ...]:
    targets = tuple(scene.targets) if isinstance(scene, Scene) else tuple(scene)
    for i, t in enumerate(targets):
        if not isinstance(t, Target):
            raise ValueError(f"targets[{i}] must be a radar.Target, got {type(t).__name__}")
    return targets


def match_detections(
    scene: Scene | Sequence[Target],
    detections: Detections,
    *,
    range_tol: float = 1.0,
    rate_tol: float = 1.0,
    azimuth_tol: float = math.radians(1.0),
    expected: Sequence[int] | None = None,
) -> MatchTable:
    """Match detections to targets one to one within the tolerances (azimuth in radians).

    ``expected`` lists the targets that must be detected (default all); a
    detection matched to an unexpected target is neither a miss nor a ghost.
    """
    for name, tol in (("range_tol", range_tol), ("rate_tol", rate_tol),
                      ("azimuth_tol", azimuth_tol)):
        if not (isinstance(tol, int | float) and math.isfinite(tol) and tol > 0):
            raise ValueError(f"{name} must be a positive finite number, got {tol!r}")
    if not isinstance(detections, Detections):
        raise ValueError(f"detections must be radar.Detections, got {type(detections).__name__}")
    targets = _targets(scene)
    exp = set(range(len(targets)) if expected is None else (int(i) for i in expected))
    bad = [i for i in exp if not 0 <= i < len(targets)]
    if bad:
        raise ValueError(f"expected holds target indices {bad} outside 0..{len(targets) - 1}")
    nt, nd = len(targets), len(detections)
    big = 1e12
    cost = np.full((nt, nd), big)
    errs = np.zeros((nt, nd, 3))
    for i, t in enumerate(targets):
        er, ev, ea = _errors(t, detections)
        errs[i] = np.column_stack([er, ev, ea]) if nd else errs[i]
        inside = (np.abs(er) <= range_tol) & (np.abs(ev) <= rate_tol)
        inside &= ~(np.abs(ea) > azimuth_tol)  # NaN azimuth: not checked
        norm = (er / range_tol) ** 2 + (ev / rate_tol) ** 2 + np.nan_to_num(ea / azimuth_tol) ** 2
        cost[i] = np.where(inside, norm, big)
    matches: list[Match] = []
    used_t: set[int] = set()
    used_d: set[int] = set()
    if nt and nd:
        rows, cols = linear_sum_assignment(cost)
        for r, c in zip(rows, cols, strict=True):
            if cost[r, c] < big:
                used_t.add(int(r))
                used_d.add(int(c))
                matches.append(Match(int(r), int(c), *(float(v) for v in errs[r, c])))
    matches.sort(key=lambda m: m.target)
    missed = tuple(sorted(i for i in exp if i not in used_t))
    ghosts = tuple(j for j in range(nd) if j not in used_d)
    return MatchTable(targets, detections, tuple(matches), missed, ghosts,
                      float(range_tol), float(rate_tol), float(azimuth_tol))


def assert_detections_match(
    scene: Scene | Sequence[Target],
    detections: Detections,
    *,
    range_tol: float = 1.0,
    rate_tol: float = 1.0,
    azimuth_tol: float = math.radians(1.0),
    expected: Sequence[int] | None = None,
    max_ghosts: int = 0,
    header: str = "",
) -> MatchTable:
    """Fail unless every expected target is detected within tolerance and ghosts <= max_ghosts."""
    table = match_detections(scene, detections, range_tol=range_tol, rate_tol=rate_tol,
                             azimuth_tol=azimuth_tol, expected=expected)
    if table.missed or len(table.ghosts) > max_ghosts:
        raise AssertionError((header + "\n" if header else "") + str(table))
    return table


def assert_detects(
    radar,
    scene: Scene,
    rng: np.random.Generator,
    *,
    range_tol: float = 1.0,
    rate_tol: float = 1.0,
    azimuth_tol: float = math.radians(1.0),
    expected: Sequence[int] | None = None,
    max_ghosts: int = 0,
) -> MatchTable:
    """Observe ``scene`` once with any RadarFrontEnd and check the detections against it."""
    detections = radar.observe(scene, rng)
    return assert_detections_match(
        scene, detections, range_tol=range_tol, rate_tol=rate_tol, azimuth_tol=azimuth_tol,
        expected=expected, max_ghosts=max_ghosts, header=f"{type(radar).__name__}:",
    )


def assert_no_ghosts(
    radar,
    scene: Scene,
    rng: np.random.Generator,
    *,
    range_tol: float = 1.0,
    rate_tol: float = 1.0,
    azimuth_tol: float = math.radians(1.0),
) -> MatchTable:
    """Fail if any detection matches no target of the scene (missed targets are allowed)."""
    detections = radar.observe(scene, rng)
    table = match_detections(scene, detections, range_tol=range_tol, rate_tol=rate_tol,
                             azimuth_tol=azimuth_tol, expected=())
    if table.ghosts:
        raise AssertionError(f"{type(radar).__name__}: ghost detections\n{table}")
    return table
