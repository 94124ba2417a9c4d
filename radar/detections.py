"""Detections: what a radar front end reports for one cycle (struct of arrays)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

_FIELDS = ("range_m", "range_rate_mps", "azimuth_rad", "snr_db")


@dataclass(frozen=True)
class Detections:
    """Equal-length float arrays, one entry per detection.

    ``azimuth_rad`` is NaN for a radar that measures no angle (plain
    multi-frequency CW). ``snr_db`` is the detection SNR: peak power over the
    noise floor after the FFT (and the beam former, where there is one).
    """

    range_m: np.ndarray
    range_rate_mps: np.ndarray
    azimuth_rad: np.ndarray
    snr_db: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        sizes = set()
        for name in _FIELDS:
            arr = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            object.__setattr__(self, name, arr)
            sizes.add(arr.size)
        if len(sizes) > 1:
            lengths = {n: getattr(self, n).size for n in _FIELDS}
            raise ValueError(f"Detections arrays must have equal lengths, got {lengths}")

    @classmethod
    def of_arrays(cls, range_m: np.ndarray, range_rate_mps: np.ndarray,
                  azimuth_rad: np.ndarray, snr_db: np.ndarray,
                  extras: dict[str, np.ndarray] | None = None) -> Detections:
        """Detections from arrays a radar made itself: 1-D float64 of one length each,
        taken as they are (``__post_init__``'s conversion and check would return the
        same arrays, at a cost the radar pays every cycle). Anything else goes through
        the constructor."""
        out = object.__new__(cls)
        object.__setattr__(out, "range_m", range_m)
        object.__setattr__(out, "range_rate_mps", range_rate_mps)
        object.__setattr__(out, "azimuth_rad", azimuth_rad)
        object.__setattr__(out, "snr_db", snr_db)
        object.__setattr__(out, "extras", {} if extras is None else extras)
        return out

    @classmethod
    def empty(cls) -> Detections:
        z = np.zeros(0)
        return cls.of_arrays(z, z, z, z)

    def __len__(self) -> int:
        return int(self.range_m.size)

    @property
    def x_m(self) -> np.ndarray:
        """Forward position; for NaN azimuth this is the range itself."""
        az = np.nan_to_num(self.azimuth_rad, nan=0.0)
        return self.range_m * np.cos(az)

    @property
    def y_m(self) -> np.ndarray:
        """Lateral position, positive left; NaN when the radar measures no angle."""
        return self.range_m * np.sin(self.azimuth_rad)

    @property
    def has_azimuth(self) -> np.ndarray:
        return np.isfinite(self.azimuth_rad)

    def select(self, mask: np.ndarray) -> Detections:
        """The detections where ``mask`` (bool or index array) selects."""
        return Detections(
            self.range_m[mask],
            self.range_rate_mps[mask],
            self.azimuth_rad[mask],
            self.snr_db[mask],
            {k: np.asarray(v)[mask] for k, v in self.extras.items()},
        )

    def as_table(self) -> str:
        """A plain-text table, one row per detection."""
        rows = ["   #   range_m  rate_mps  az_deg  snr_db"]
        for i in range(len(self)):
            rows.append(
                f"{i:4d} {self.range_m[i]:9.3f} {self.range_rate_mps[i]:9.3f} "
                f"{np.degrees(self.azimuth_rad[i]):7.2f} {self.snr_db[i]:7.1f}"
            )
        return "\n".join(rows)
