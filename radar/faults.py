"""Radar faults: what degrades a real automotive radar, each where it physically happens.

``RadarFaults`` is a frozen, validated settings object that every radar takes
(``FmcwDbfRadar(config, faults=RadarFaults(...))``). ``FaultInjector`` draws
the faults of each cycle from the passed Generator and applies them:

- **Blockage** (dirt, snow, ice on the radome): a two-way loss on the echoes,
  optionally per receive channel, applied to the echo field before the
  receiver noise is added, so a blockage of X dB lowers the SNR by X dB.
- **Mutual interference**: other cars' FMCW radars (``Interferer``); their
  chirps cross the victim's IF band and leave broadband bursts in the samples
  (``radar.interference``). Their received power is one-way Friis from their
  range, so where they sit sets how strong they are.
- **Noise bursts**: a cycle whose receiver noise is raised by
  ``noise_burst_db`` (a supply or EMC transient).
- **Multipath ghost**: a guardrail at lateral offset ``guardrail_y_m`` mirrors
  every target (the image method): a second, weaker echo at the mirrored,
  longer path.
- **Frozen frame**: the sample buffer is not refreshed and the previous
  cycle's raw signal is delivered again.
- **Dropped cycles**: the one fault that is not at signal level. A cycle is
  lost (no detections reach the tracker) with ``dropout_prob``; a loss lasts
  ``dropout_burst_cycles`` cycles (a Gilbert-type burst).

A fault process with memory (bursts longer than one cycle, frozen frames)
keeps per-slot state, one slot per scene of a batch, cleared by ``reset``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from radar.scene import Scene, Target
from radar.validation import bounded, flag, integer, require_range, validate_fields


@dataclass(frozen=True)
class Interferer:
    """Another car's FMCW radar facing the ego (defaults: a typical 77 GHz long-range sensor).

    ``range_m`` and ``azimuth_deg`` place it in the ego frame; ``eirp_dbm`` is its
    transmit power plus antenna gain toward the victim. The chirp train sweeps
    ``sweep_width_hz`` from ``f_start_hz`` in ``chirp_s``, repeating every
    ``period_s``; its timing against the victim is unsynchronised, drawn
    afresh each cycle.
    """

    range_m: float = bounded(30.0, 1.0, 1000.0)
    azimuth_deg: float = bounded(0.0, -90.0, 90.0)
    eirp_dbm: float = bounded(40.0, -30.0, 60.0)
    f_start_hz: float = bounded(76.2e9, 1e9, 300e9)
    sweep_width_hz: float = bounded(600e6, 0.0, 10e9, lo_open=True)
    chirp_s: float = bounded(40e-6, 1e-7, 1e-1)
    period_s: float = bounded(50e-6, 1e-7, 1.0)

    def __post_init__(self) -> None:
        validate_fields(self)
        # A chirp ends before the next one starts.
        require_range("Interferer", "period_s", self.period_s, self.chirp_s, 1.0)

    @property
    def slope_hz_per_s(self) -> float:
        return self.sweep_width_hz / self.chirp_s

    def received_power_w(self, wavelength_m: float, rx_gain_dbi: float,
                         loss_db: float = 0.0) -> float:
        """One-way Friis: EIRP G_r lambda^2 / (4 pi R)^2."""
        eirp_w = 10.0 ** ((self.eirp_dbm - 30.0) / 10.0)
        gain = 10.0 ** ((rx_gain_dbi - loss_db) / 10.0)
        return eirp_w * gain * wavelength_m**2 / (4.0 * math.pi * self.range_m) ** 2


def _as_blockage(value: Any) -> float | tuple[float, ...]:
    if isinstance(value, list | tuple | np.ndarray):
        vals = tuple(require_range("RadarFaults", f"blockage_db[{i}]", v, 0.0, 60.0)
                     for i, v in enumerate(value))
        if not vals:
            raise ValueError("RadarFaults.blockage_db must be a number or a non-empty "
                             "per-channel sequence, got an empty sequence")
        return vals
    return require_range("RadarFaults", "blockage_db", value, 0.0, 60.0)


@dataclass(frozen=True)
class RadarFaults:
    """What goes wrong with the radar, per cycle; the defaults are a healthy radar."""

    dropout_prob: float = bounded(0.0, 0.0, 1.0, hi_open=True)
    dropout_burst_cycles: int = integer(1, 1, 1000)
    blockage_db: float | tuple[float, ...] = 0.0
    interferers: tuple[Interferer, ...] = ()
    multipath_ghost: bool = flag(False)
    guardrail_y_m: float = bounded(-4.5)
    multipath_loss_db: float = bounded(6.0, 0.0, 60.0)
    noise_burst_prob: float = bounded(0.0, 0.0, 1.0)
    noise_burst_db: float = bounded(15.0, 0.0, 60.0)
    frozen_frame_prob: float = bounded(0.0, 0.0, 1.0, hi_open=True)

    def __post_init__(self) -> None:
        o = "RadarFaults"
        validate_fields(self)
        object.__setattr__(self, "blockage_db", _as_blockage(self.blockage_db))
        if isinstance(self.interferers, Interferer):
            object.__setattr__(self, "interferers", (self.interferers,))
        if not isinstance(self.interferers, tuple | list) or not all(
                isinstance(i, Interferer) for i in self.interferers):
            raise ValueError(f"{o}.interferers must be a sequence of radar.Interferer, "
                             f"got {self.interferers!r}")
        object.__setattr__(self, "interferers", tuple(self.interferers))
        if len(self.interferers) > 16:
            raise ValueError(f"{o}.interferers must hold at most 16, got {len(self.interferers)}")
        if abs(self.guardrail_y_m) < 1.0:
            raise ValueError(f"{o}.guardrail_y_m must be at least 1 m from the ego's axis, "
                             f"got {self.guardrail_y_m!r}")

    @property
    def healthy(self) -> bool:
        return self == RadarFaults()

    @property
    def has_memory(self) -> bool:
        """True when a cycle's faults depend on earlier cycles (per-slot state)."""
        return self.frozen_frame_prob > 0.0 or (
            self.dropout_prob > 0.0 and self.dropout_burst_cycles > 1)

    def channel_gain(self, n_channels: int) -> np.ndarray:
        """Two-way amplitude factor per receive channel for the blockage."""
        b = self.blockage_db
        db = np.full(n_channels, b) if isinstance(b, float) else np.asarray(b, float)
        if db.size != n_channels:
            raise ValueError(f"RadarFaults.blockage_db has {db.size} channels, the radar "
                             f"has {n_channels}")
        return (10.0 ** (-db / 20.0)).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for YAML, JSON records): sequences as lists."""
        out = dataclasses.asdict(self)
        out["interferers"] = [dict(i) for i in out["interferers"]]
        if isinstance(out["blockage_db"], tuple):
            out["blockage_db"] = list(out["blockage_db"])
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RadarFaults:
        """The inverse of ``to_dict``; unknown keys are an error naming them."""
        if not isinstance(data, dict):
            raise ValueError(f"RadarFaults must be a mapping, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"RadarFaults has no field(s) {', '.join(unknown)}; "
                             f"known: {', '.join(sorted(known))}")
        kw = dict(data)
        if "interferers" in kw:
            items = kw["interferers"]
            if not isinstance(items, list | tuple):
                raise ValueError("RadarFaults.interferers must be a list of mappings")
            kw["interferers"] = tuple(i if isinstance(i, Interferer) else _interferer(i)
                                      for i in items)
        return cls(**kw)


def _interferer(data: Any) -> Interferer:
    if not isinstance(data, dict):
        raise ValueError(f"RadarFaults.interferers entries must be mappings, got {data!r}")
    known = {f.name for f in dataclasses.fields(Interferer)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"Interferer has no field(s) {', '.join(unknown)}")
    return Interferer(**data)


#: Named fault settings for ``radarbrake benchmark --faults`` and the robustness benchmark.
FAULT_PRESETS: dict[str, RadarFaults] = {
    "none": RadarFaults(),
    "dropout10": RadarFaults(dropout_prob=0.1),
    "dropout30": RadarFaults(dropout_prob=0.3),
    "dropout50": RadarFaults(dropout_prob=0.5),
    "dropout_burst": RadarFaults(dropout_prob=0.05, dropout_burst_cycles=6),
    "blockage6": RadarFaults(blockage_db=6.0),
    "blockage12": RadarFaults(blockage_db=12.0),
    "blockage20": RadarFaults(blockage_db=20.0),
    "interferer1": RadarFaults(interferers=(Interferer(),)),
    "interferer1_near": RadarFaults(interferers=(Interferer(range_m=10.0),)),
    "interferer3": RadarFaults(interferers=(
        Interferer(), Interferer(range_m=60.0, azimuth_deg=-5.0, f_start_hz=76.1e9,
                                 sweep_width_hz=400e6, chirp_s=25e-6, period_s=32e-6),
        Interferer(range_m=15.0, azimuth_deg=8.0, eirp_dbm=30.0, sweep_width_hz=800e6,
                   chirp_s=60e-6, period_s=70e-6))),
    "multipath": RadarFaults(multipath_ghost=True),
    "noise_burst": RadarFaults(noise_burst_prob=0.1),
    "frozen": RadarFaults(frozen_frame_prob=0.1),
}


def fault_preset(name: str) -> RadarFaults:
    """A preset by name; an unknown name is an error listing the known ones."""
    if name not in FAULT_PRESETS:
        raise ValueError(f"unknown radar fault preset {name!r}; known: "
                         f"{', '.join(FAULT_PRESETS)}")
    return FAULT_PRESETS[name]


def parse_fault_presets(spec: str) -> list[tuple[str, RadarFaults]]:
    """``"none,dropout30"`` -> [(name, RadarFaults), ...], in order, without repeats."""
    names = [s.strip() for s in str(spec).split(",") if s.strip()]
    if not names:
        raise ValueError("--faults needs at least one preset name")
    out: list[tuple[str, RadarFaults]] = []
    for n in names:
        if n not in (m for m, _ in out):
            out.append((n, fault_preset(n)))
    return out


def mirrored_scene(scene: Scene, guardrail_y_m: float, loss_db: float) -> Scene:
    """The scene plus each target's guardrail image (the image method, one bounce).

    The image of a target at (x, y) in a reflecting wall at y = g sits at
    (x, 2 g - y), moving with (vx, -vy); its echo is ``loss_db`` weaker. Targets
    on the far side of the wall have no image.
    """
    images = [
        Target(x=t.x, y=2.0 * guardrail_y_m - t.y, vx=t.vx, vy=-t.vy,
               rcs_dbsm=max(t.rcs_dbsm - loss_db, -60.0), width_m=t.width_m)
        for t in scene if (t.y - guardrail_y_m) * math.copysign(1.0, -guardrail_y_m) > 0.0
    ]
    return Scene([*scene, *images]) if images else scene


@dataclass
class CycleFaults:
    """The faults drawn for one cycle of a batch (one entry per slot)."""

    dropped: np.ndarray
    frozen: np.ndarray
    noise_gain: np.ndarray  # amplitude factor on the receiver noise


@dataclass
class FaultInjector:
    """Draws each cycle's faults for a batch of slots and keeps their memory."""

    faults: RadarFaults
    _burst_left: dict[int, int] = field(default_factory=dict)
    _last_signal: dict[int, np.ndarray] = field(default_factory=dict)

    def reset(self) -> None:
        self._burst_left.clear()
        self._last_signal.clear()

    def draw(self, n_slots: int, rng: np.random.Generator) -> CycleFaults:
        """One cycle's draws; the number of random draws depends only on the settings."""
        f = self.faults
        u = rng.random((3, n_slots))
        dropped = np.zeros(n_slots, bool)
        for i in range(n_slots):
            left = self._burst_left.get(i, 0)
            if left > 0:
                dropped[i] = True
                self._burst_left[i] = left - 1
            elif u[0, i] < f.dropout_prob:
                dropped[i] = True
                self._burst_left[i] = f.dropout_burst_cycles - 1
        frozen = (u[1] < f.frozen_frame_prob) & np.array(
            [i in self._last_signal for i in range(n_slots)], bool)
        burst = u[2] < f.noise_burst_prob
        noise_gain = np.where(burst, 10.0 ** (f.noise_burst_db / 20.0), 1.0).astype(np.float32)
        return CycleFaults(dropped=dropped, frozen=frozen, noise_gain=noise_gain)

    def freeze(self, signals: np.ndarray, cycle: CycleFaults) -> np.ndarray:
        """Deliver the previous raw signal for frozen slots; remember this cycle's."""
        if self.faults.frozen_frame_prob == 0.0:
            return signals
        for i in np.flatnonzero(cycle.frozen):
            signals[i] = self._last_signal[int(i)]
        for i in range(signals.shape[0]):
            self._last_signal[i] = signals[i].copy()
        return signals
