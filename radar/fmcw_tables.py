"""Typed tables passed between the FMCW-DBF processing stages (radar.fmcw).

Each table is a frozen struct of equal-length arrays, one row per peak, group
or echo of the whole batch (rows of all frames together, sorted by frame), so
that every stage is a function of whole tables and the compiled kernels
(radar.fmcw_kernels) take their columns as plain arrays.

- ``PeakTable``: level peaks of the beam x beat maps (stage 4), in (frame,
  interval, bin, beam) order, as they lie in the beam-last maps.
- ``GroupTable``: groups of peaks in adjacent beams (stage 5) with their
  statistics, numbered by first peak in (frame, interval, beam, bin) order.
- ``GroupFit``: the refinement's result per group (stage 6-7: refined beat,
  angle and SNR of a single echo, whether it was split), NaN for groups the
  sidelobe guard dropped.
- ``EchoTable``: target candidates per interval (a group, or half of a split
  group), the input of pairing (stage 8).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cache

import numpy as np


@cache
def _column_names(cls: type) -> tuple[str, ...]:
    """A table class's column names, in field order (``dataclasses.fields`` once)."""
    return tuple(f.name for f in fields(cls))


class _Table:
    """Row selection shared by the tables: ``table.take(index)`` keeps those rows."""

    def take(self, index: np.ndarray):
        """A table of the rows ``index`` (an integer or boolean array)."""
        return type(self)(*[getattr(self, name)[index] for name in _column_names(type(self))])

    def __len__(self) -> int:
        return len(getattr(self, _column_names(type(self))[0]))


@dataclass(frozen=True)
class PeakTable(_Table):
    """Level peaks above the threshold (one row per peak)."""

    flat: np.ndarray  # int64: flat index into the (batch, 2, bins, beams) power maps
    frame: np.ndarray  # int64
    interval: np.ndarray  # int64: 0 up, 1 down
    beam: np.ndarray  # int64: beam index
    bin: np.ndarray  # int64: beat bin index (into FmcwDbfRadar.beat_hz)
    level: np.ndarray  # float32: power over the cell noise floor

    @classmethod
    def empty(cls) -> PeakTable:
        e = np.zeros(0, np.int64)
        return cls(e, e, e, e, e, np.zeros(0, np.float32))


@dataclass(frozen=True)
class GroupTable(_Table):
    """Groups of peaks of about equal beat in adjacent beams (one row per group)."""

    frame: np.ndarray  # int64
    interval: np.ndarray  # int64
    beam: np.ndarray  # int64: typical beam (the highest peak)
    bin: np.ndarray  # int64: the highest peak's bin
    level: np.ndarray  # float32: the highest peak's level
    jmin: np.ndarray  # int64: first and last beam of the group
    jmax: np.ndarray
    left_deg: np.ndarray  # float64: edges where the level fell edge_drop_db
    right_deg: np.ndarray
    width_deg: np.ndarray
    wide_left_deg: np.ndarray  # float64: edges of the split search window
    wide_right_deg: np.ndarray
    profile: np.ndarray  # float32 (G, beams): the power at the typical bin, all beams
    lp_bins: np.ndarray  # float32 (G, 3): power at bins -1, 0, +1 at the typical beam
    angle0_deg: np.ndarray  # float64: typical angle interpolated between beams
    sidelobe: np.ndarray  # bool: explained by a stronger group's sidelobes

    @property
    def n(self) -> int:
        return int(self.frame.size)


@dataclass(frozen=True)
class GroupFit(_Table):
    """Refinement of each group (NaN / False for groups the sidelobe guard dropped)."""

    nu: np.ndarray  # float64: beat in cycles per sample
    u: np.ndarray  # float64: sin(angle) of the single echo
    snr: np.ndarray  # float64: detection SNR of the single echo (power ratio)
    split: np.ndarray  # bool: split into two echoes
    sub_deg: np.ndarray  # float64: second typical angle of the power subtraction


@dataclass(frozen=True)
class EchoTable(_Table):
    """Target candidates of one interval (one row per echo)."""

    group: np.ndarray  # int64: row in the GroupTable
    frame: np.ndarray  # int64
    interval: np.ndarray  # int64
    nu: np.ndarray  # float64: beat in cycles per sample
    u: np.ndarray  # float64: sin(angle)
    snr: np.ndarray  # float64: detection SNR (power ratio)
    width_deg: np.ndarray  # float64
    split: np.ndarray  # bool: one of the two echoes of a split group
