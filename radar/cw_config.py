"""The settings both CW radars share: carrier, dwell, link budget, detection.

``MfcwConfig`` (Hitachi, ``radar/mfcw.py``) and ``DualAntennaConfig`` (Nissan,
``radar/dual2f.py``) are both time-multiplexed CW radars on the Doppler chain of
``radar/cw_doppler.py``: the same sampling (``dwell_s`` per sample, ``n_samples``
per slot), the same link budget and the same detection and model-order tests.
Those fields, their bounds and the link budget they give live here once; each
radar's config adds its own frequency plan and redeclares a default where it
differs (a redeclared field keeps its bound only if it repeats it).

Every field is keyword-only: the two configs' field lists differ, and a
positional call would bind values to the wrong field silently.
"""

from __future__ import annotations

from dataclasses import dataclass

from radar.cw_doppler import LinkBudget
from radar.interference import MITIGATIONS
from radar.validation import bounded, integer, one_of, positive


@dataclass(frozen=True, kw_only=True)
class CwRadarConfig:
    """Shared CW radar settings (validated by ``radar.validation.validate_fields``).

    ``dwell_s`` is the sample interval, ``n_samples`` the samples per carrier slot;
    ``rcs_fluctuation_db`` and ``scatterer_jitter_m`` the target model's per-cycle
    RCS spread and scatterer position jitter; the link budget (``tx_power_dbm``,
    ``antenna_gain_dbi``, ``noise_figure_db``, ``system_loss_db``) sets the SNR;
    ``false_alarm_probability`` the Doppler-peak threshold,
    ``model_order_false_alarm`` and ``min_component_snr_db`` the same-speed
    solvers' model-order test; ``interference_mitigation`` one of
    ``radar.interference.MITIGATIONS``.
    """

    carrier_hz: float = bounded(76.5e9, 1e9, 300e9)
    dwell_s: float = positive(2e-6)
    n_samples: int = integer(512, 16, 65536)
    max_range_m: float = bounded(150.0, 1.0, 1000.0)
    max_speed_mps: float = bounded(60.0, 0.0, 300.0, lo_open=True)
    rcs_fluctuation_db: float = bounded(1.0, 0.0, 20.0)
    scatterer_jitter_m: float = bounded(1e-3, 0.0, 0.1)
    tx_power_dbm: float = bounded(10.0, -30.0, 40.0)
    antenna_gain_dbi: float = bounded(20.0, 0.0, 50.0)
    noise_figure_db: float = bounded(12.0, 0.0, 60.0)
    system_loss_db: float = bounded(7.0, 0.0, 60.0)
    false_alarm_probability: float = bounded(1e-6, 0.0, 0.1, lo_open=True)
    model_order_false_alarm: float = bounded(1e-3, 0.0, 0.5, lo_open=True)
    min_component_snr_db: float = bounded(12.0, -10.0, 60.0)
    interference_mitigation: str = one_of("interpolate", MITIGATIONS)

    @property
    def link(self) -> LinkBudget:
        """The link budget at this dwell (noise bandwidth 1 / dwell_s)."""
        return LinkBudget(self.tx_power_dbm, self.antenna_gain_dbi, self.noise_figure_db,
                          self.system_loss_db, 1.0 / self.dwell_s)

    @property
    def noise_floor_dbm(self) -> float:
        return self.link.noise_floor_dbm
