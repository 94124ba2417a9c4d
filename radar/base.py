"""The shape every radar front end shares: synthesize, process, observe.

A subclass writes the batch path once (``_synthesize_batch`` and
``_process_batch``); the single-scene calls here are that path with a batch of
one, never a second implementation.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from radar.detections import Detections
from radar.faults import FaultInjector, RadarFaults, mirrored_scene
from radar.noise import complex_noise
from radar.scene import Scene
from radar.validation import (
    bounded,
    optional_bounded,
    positive,
    require_generator,
    validate_fields,
)


@dataclass(frozen=True)
class MeasurementNoise:
    """One detection's measurement errors as a radar declares them (one sigma), for a tracker.

    Each error is a floor plus a signal-to-noise part that grows as R^2 (the
    SNR falls as R^-4, and a sigma as 1 / sqrt(SNR)), stated for a 10 dBsm
    car at 100 m: sigma(R)^2 = floor^2 + (sigma_at_100m * (R / 100 m)^2)^2.
    ``azimuth_sigma_deg`` None: the radar measures no angle (NaN azimuth), so
    tracks are range-only. ``extent_sigma_m``: lateral spread of a car's
    detections about its centre line (the face resolved, or glint);
    ``max_lateral_innovation_m``: the farthest a detection of one car lies from
    its centre laterally (the tracker's bound on a lateral innovation);
    ``half_field_of_view_deg``: the view's half angle, which clips the face of a
    car close ahead (the tracker's near-range face model, ``radar.ekf.face_view``).
    """

    range_sigma_m: float = bounded(0.1, 0.0, 50.0, lo_open=True)
    range_sigma_at_100m_m: float = bounded(0.0, 0.0, 50.0)
    range_rate_sigma_mps: float = bounded(0.1, 0.0, 50.0, lo_open=True)
    azimuth_sigma_deg: float | None = optional_bounded(0.0, 30.0, default=0.15, lo_open=True)
    azimuth_sigma_at_100m_deg: float = bounded(0.0, 0.0, 30.0)
    extent_sigma_m: float = bounded(0.7, 0.0, 10.0)
    max_lateral_innovation_m: float = positive(2.5)
    half_field_of_view_deg: float = bounded(10.0, 0.0, 89.0, lo_open=True, hi_open=True)

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def measures_azimuth(self) -> bool:
        return self.azimuth_sigma_deg is not None


class RadarFrontEnd(ABC):
    """Base class of FmcwDbfRadar, MfcwRadar and DualAntennaRadar."""

    #: Dimensions of one frame's raw signal (without the batch axis).
    signal_ndim: int
    #: Axis of the receive channels within one frame (None: no array), for per-channel blockage.
    channel_axis: int | None = None
    #: The faults this radar suffers (``radar.faults``); a radar sets them with ``_init_faults``.
    faults: RadarFaults = RadarFaults()
    _injector: FaultInjector | None = None
    #: True when ``_synthesize_batch`` also takes a sequence of generators, one per scene.
    per_scene_generators: bool = False

    @property
    @abstractmethod
    def cycle_time_s(self) -> float:
        """Air time of one radar cycle (the measurement's duration)."""

    @property
    @abstractmethod
    def half_field_of_view_rad(self) -> float:
        """Half-angle of the beam: where a detection can come from. For a detection
        without a measured azimuth it is all the radar says about the direction."""

    @abstractmethod
    def _synthesize_batch(self, scenes: Sequence[Scene], rng: np.random.Generator) -> np.ndarray:
        """Raw complex64 signals of shape (batch, *frame_shape)."""

    @abstractmethod
    def _process_batch(
        self, signals: np.ndarray, return_intermediate: bool
    ) -> list[Detections] | tuple[list[Detections], list[Any]]:
        """Detections per frame (and the intermediate products if asked)."""

    @property
    def sample_noise_power(self) -> float | None:
        """Receiver noise power per complex sample, in the signal's own units (None: unstated,
        so blockage and noise bursts cannot be modelled)."""
        return None

    def _interference(self, n_frames: int, rng: np.random.Generator) -> np.ndarray:
        """The interferers' contribution to ``n_frames`` raw frames (``faults.interferers``)."""
        raise ValueError(f"{type(self).__name__} does not model mutual interference")

    def _init_faults(self, faults: RadarFaults | None) -> None:
        """Adopt ``faults`` (None: a healthy radar); called from each radar's ``__init__``."""
        faults = RadarFaults() if faults is None else faults
        if not isinstance(faults, RadarFaults):
            raise ValueError(f"faults must be a radar.RadarFaults, got {type(faults).__name__}")
        if (not isinstance(faults.blockage_db, float) and self.channel_axis is None):
            raise ValueError(f"{type(self).__name__} has no receive array: RadarFaults.blockage_db "
                             "must be one number, not per channel")
        if ((faults.blockage_db != 0.0 or faults.noise_burst_prob > 0.0)
                and self.sample_noise_power is None):
            raise ValueError(f"{type(self).__name__} states no sample_noise_power, so it cannot "
                             "model RadarFaults.blockage_db or noise_burst_prob")
        if faults.interferers and type(self)._interference is RadarFrontEnd._interference:
            raise ValueError(f"{type(self).__name__} does not model mutual interference: "
                             "RadarFaults.interferers must be empty for it")
        self.faults = faults
        self._injector = None if faults.healthy else FaultInjector(faults)

    @property
    def keeps_state(self) -> bool:
        """True when a cycle's output depends on earlier cycles (so instances are not shared)."""
        return type(self).reset is not RadarFrontEnd.reset or self.faults.has_memory

    def reset(self) -> None:
        """Forget state kept across cycles (the fault process's memory; a subclass adds its own)."""
        if self._injector is not None:
            self._injector.reset()

    def measurement_noise(self) -> MeasurementNoise:
        """The errors of one detection, for the tracker (``TrackerConfig.for_radar``).

        The default is the FMCW-DBF radar's (a good 77 GHz FMCW radar); a radar
        whose accuracy differs overrides it with its own measured figures. The
        field of view is always this radar's own.
        """
        return MeasurementNoise(half_field_of_view_deg=math.degrees(self.half_field_of_view_rad))

    def synthesize(self, scene: Scene | Sequence[Scene], rng: np.random.Generator) -> np.ndarray:
        """Raw signal for one scene, or a batch (leading axis) for a sequence of scenes.

        Parameters
        ----------
        scene : Scene or sequence of Scene
            The targets in the ego frame; a sequence gives a batch.
        rng : numpy.random.Generator
            All randomness (receiver noise, scatterer phases, faults): the same
            seed gives the same samples.

        Returns
        -------
        numpy.ndarray
            complex64 samples, ``(*frame_shape)`` for one scene or
            ``(len(scene), *frame_shape)`` for a sequence, with this radar's faults.

        Examples
        --------
        >>> import numpy as np
        >>> from radar import FmcwDbfRadar, Scene, Target
        >>> radar = FmcwDbfRadar()
        >>> car = Target(x=40.0, y=1.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0)
        >>> signal = radar.synthesize(Scene([car]), np.random.default_rng(0))
        >>> signal.shape, signal.dtype  # (up/down sweep, channel, sample)
        ((2, 8, 128), dtype('complex64'))
        """
        require_generator(rng)
        if isinstance(scene, Scene):
            return self._synthesize_with_faults([_check_scene(scene, "scene")], rng)[0][0]
        scenes = [_check_scene(s, f"scenes[{i}]") for i, s in enumerate(scene)]
        return self._synthesize_with_faults(scenes, rng)[0]

    def _synthesize_with_faults(
        self, scenes: list[Scene], rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Raw signals with this cycle's faults, each where it happens; and the dropped flags.

        Order of the physics: guardrail images join the scene; echoes and
        interference reach the radome together, where a blockage attenuates
        both; then the receiver adds its noise (raised in a noise-burst cycle);
        a frozen buffer finally repeats the previous cycle's samples.
        """
        inj = self._injector
        if inj is None:
            return self._synthesize_batch(scenes, rng), None
        f = self.faults
        cycle = inj.draw(len(scenes), rng)
        if f.multipath_ghost:
            scenes = [mirrored_scene(s, f.guardrail_y_m, f.multipath_loss_db) for s in scenes]
        signals = self._synthesize_batch(scenes, rng)
        if f.interferers:
            signals += self._interference(len(scenes), rng).astype(np.complex64, copy=False)
        if f.blockage_db != 0.0:
            # Echoes (and interference) through the dirty radome lose X dB; the
            # receiver noise behind it does not: scale all, then top the noise up.
            gain = self._blockage_gain(signals.ndim)
            live = np.any(signals != 0, axis=-1, keepdims=True)  # rows not transmitted stay 0
            signals *= gain
            signals += (complex_noise(rng, signals.shape, self.sample_noise_power)
                        * (np.sqrt(1 - gain**2) * live))
        extra = (cycle.noise_gain**2 - 1.0) * self.sample_noise_power  # per frame
        burst = np.flatnonzero(extra > 0.0)
        if burst.size:
            live = np.any(signals[burst] != 0, axis=-1, keepdims=True)
            signals[burst] += complex_noise(rng, signals[burst].shape, 1.0) * (np.sqrt(
                extra[burst]).reshape((-1,) + (1,) * (signals.ndim - 1)) * live)
        return inj.freeze(signals, cycle), cycle.dropped

    def _synthesize_per_scene(
        self, scenes: list[Scene], gens: list[np.random.Generator]
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """``_synthesize_with_faults`` with one generator per scene: a healthy radar whose
        ``_synthesize_batch`` takes a generator per scene does it in one call, any other
        frame by frame."""
        if self._injector is None and self.per_scene_generators:
            return self._synthesize_batch(scenes, gens), None
        parts = [self._synthesize_with_faults([s], g) for s, g in zip(scenes, gens, strict=True)]
        signals = np.concatenate([p[0] for p in parts])
        if all(p[1] is None for p in parts):
            return signals, None
        return signals, np.concatenate([np.zeros(1, bool) if p[1] is None else p[1]
                                        for p in parts])

    def _blockage_gain(self, ndim: int) -> np.ndarray:
        """Amplitude factor of the blockage, broadcastable over a batch of frames."""
        b = self.faults.blockage_db
        if isinstance(b, float):
            return np.float32(10.0 ** (-b / 20.0))
        n_ch = self._channel_count()
        shape = [1] * ndim
        shape[1 + self.channel_axis] = n_ch
        return self.faults.channel_gain(n_ch).reshape(shape)

    def _channel_count(self) -> int:
        return int(self.config.n_channels)

    def process(self, signal: np.ndarray, return_intermediate: bool = False):
        """Detections from a raw signal; a leading batch axis gives a list of them.

        Parameters
        ----------
        signal : numpy.ndarray
            Complex samples as ``synthesize`` makes them, one frame or a batch.
        return_intermediate : bool
            Also return the DSP's intermediate products (maps, peaks, groups, ...).

        Returns
        -------
        Detections or list of Detections
            One frame's detections (range, range rate, azimuth, SNR), or one per
            frame of a batch; with ``return_intermediate`` a pair
            ``(detections, intermediate)``.

        Raises
        ------
        ValueError
            The signal has the wrong shape, is not complex or holds NaN / inf.

        Examples
        --------
        >>> import numpy as np
        >>> from radar import FmcwDbfRadar, Scene, Target
        >>> radar = FmcwDbfRadar()
        >>> car = Target(x=40.0, y=1.0, vx=-5.0, vy=0.0, rcs_dbsm=10.0)
        >>> det = radar.process(radar.synthesize(Scene([car]), np.random.default_rng(0)))
        >>> len(det), round(float(det.range_m[0]), 1), round(float(det.range_rate_mps[0]), 1)
        (1, 40.0, -5.0)
        >>> round(float(np.degrees(det.azimuth_rad[0])), 1)  # atan(1 / 40) = 1.43 deg
        1.4
        """
        arr = np.asarray(signal)
        if arr.ndim not in (self.signal_ndim, self.signal_ndim + 1):
            raise ValueError(
                f"signal must have {self.signal_ndim} dimensions (or {self.signal_ndim + 1} "
                f"with a batch axis), got shape {arr.shape}"
            )
        if not np.iscomplexobj(arr):
            raise ValueError(f"signal must be complex, got dtype {arr.dtype}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("signal contains non-finite samples")
        single = arr.ndim == self.signal_ndim
        batch = arr[None] if single else arr
        out = self._process_batch(batch.astype(np.complex64, copy=False), return_intermediate)
        if return_intermediate:
            dets, inter = out
            return (dets[0], inter[0]) if single else (dets, inter)
        return out[0] if single else out

    def observe_batch(self, scenes: Sequence[Scene],
                      rng: np.random.Generator | Sequence[np.random.Generator]
                      ) -> list[Detections]:
        """Synthesize and process many scenes in one vectorised call.

        Parameters
        ----------
        scenes : sequence of Scene
            One scene per frame.
        rng : numpy.random.Generator or sequence of them
            One generator for the batch, or one per scene.

        Returns
        -------
        list of Detections
            One per scene, in order.

        Examples
        --------
        >>> import numpy as np
        >>> from radar import FmcwDbfRadar, Scene, Target
        >>> radar = FmcwDbfRadar()
        >>> near, far = (Scene([Target(x=r, y=0.0, vx=0.0, vy=0.0, rcs_dbsm=10.0)])
        ...              for r in (20, 60))
        >>> [round(float(d.range_m[0])) for d in radar.observe_batch([near, far],
        ...                                                         np.random.default_rng(1))]
        [20, 60]

        The same as ``process(synthesize(scenes, rng))`` (the radar's own
        complex64 signal is not re-validated on the way), except that a cycle
        lost to ``faults.dropout_prob`` gives no detections (the one
        fault that is not at signal level); its frame is still synthesised, so
        the random stream does not depend on which cycles drop. ``rng`` may
        be one Generator per scene: each frame's randomness then comes from
        its own generator, as in ``observe(scene, generator)`` (one processing
        call for all).
        """
        scenes = _check_scenes(scenes)
        gens = None
        if not isinstance(rng, np.random.Generator):
            if not isinstance(rng, Sequence):
                require_generator(rng)  # raises, naming what a generator is
            gens = list(rng)
            for i, g in enumerate(gens):
                if not isinstance(g, np.random.Generator):
                    require_generator(g, f"rng[{i}]")  # raises, naming the entry
            if len(gens) != len(scenes):
                raise ValueError(f"observe_batch needs one generator per scene ({len(scenes)}), "
                                 f"got {len(gens)}")
        if not scenes:
            return []
        return self._observe_checked(scenes, rng, gens)

    def _observe_checked(self, scenes: list[Scene], rng: np.random.Generator,
                         gens: list[np.random.Generator] | None) -> list[Detections]:
        """``observe_batch`` of validated scenes (``gens``: one generator per scene, or None
        for ``rng`` alone)."""
        if gens is None:
            signals, dropped = self._synthesize_with_faults(scenes, rng)
        else:
            signals, dropped = self._synthesize_per_scene(scenes, gens)
        dets = self._process_batch(signals, False)
        if dropped is not None:
            for i in np.flatnonzero(dropped):
                dets[i] = Detections.empty()
        return dets

    def observe(self, scene: Scene, rng: np.random.Generator) -> Detections:
        """One scene: the batch path with a batch of one."""
        scenes = [_check_scene(scene, "scene")]
        if isinstance(rng, np.random.Generator):
            return self._observe_checked(scenes, rng, None)[0]
        return self.observe_batch(scenes, rng)[0]


def _check_scenes(scenes: Sequence[Scene]) -> list[Scene]:
    """``scenes`` as a list, each checked to be a Scene (named by its index if not)."""
    out = list(scenes)
    for i, s in enumerate(out):
        if not isinstance(s, Scene):
            _check_scene(s, f"scenes[{i}]")
    return out


def _check_scene(scene: object, name: str) -> Scene:
    if not isinstance(scene, Scene):
        raise ValueError(f"{name} must be a radar.Scene, got {type(scene).__name__}")
    return scene
