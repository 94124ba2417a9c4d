"""Field-declared bounds (radar.validation.validate_fields), the configs that use them and
the CW radars' shared config."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.latch import LatchConfig
from controller.oracle import OracleConfig
from controller.persistence import PersistenceConfig
from controller.stopping_distance import StoppingDistanceConfig
from controller.ttc import TtcAebConfig
from radar.cw_config import CwRadarConfig
from radar.dual2f import DualAntennaConfig
from radar.faults import Interferer, RadarFaults
from radar.mfcw import MfcwConfig
from radar.validation import (
    CHECK,
    bounded,
    flag,
    integer,
    nested,
    one_of,
    optional_bounded,
    positive,
    validate_fields,
)


@dataclasses.dataclass(frozen=True)
class _Demo:
    gain_db: float = bounded(0.0, -10.0, 10.0, hi_open=True)
    count: int = integer(2, 1, 4)
    width_m: float = positive(1.0)
    mode: str = one_of("a", ("a", "b"))

    def __post_init__(self) -> None:
        validate_fields(self)


@pytest.mark.parametrize("kwargs, message", [
    ({"gain_db": 10.0}, r"_Demo\.gain_db must be in \[-10, 10\), got 10\.0"),
    ({"gain_db": math.nan}, r"_Demo\.gain_db must be finite"),
    ({"gain_db": "3"}, r"_Demo\.gain_db must be a real number"),
    ({"count": 2.0}, r"_Demo\.count must be an integer"),
    ({"count": True}, r"_Demo\.count must be an integer"),
    ({"count": 5}, r"_Demo\.count must be in \[1, 4\]"),
    ({"width_m": 0.0}, r"_Demo\.width_m must be in \(0, inf\]"),
    ({"mode": "c"}, r"_Demo\.mode must be one of 'a', 'b', got 'c'"),
])
def test_a_declared_bound_rejects_a_bad_value_naming_owner_field_and_range(kwargs, message):
    with pytest.raises(ValueError, match=message):
        _Demo(**kwargs)


def test_checked_values_are_stored_normalised():
    demo = _Demo(gain_db=np.float32(2.5), count=np.int64(3), width_m=2)
    assert type(demo.gain_db) is float and demo.gain_db == 2.5
    assert type(demo.count) is int and demo.count == 3
    assert type(demo.width_m) is float


def test_the_cw_configs_share_one_declaration_of_their_common_fields():
    shared = {f.name for f in dataclasses.fields(CwRadarConfig)}
    assert {"dwell_s", "noise_figure_db", "interference_mitigation"} <= shared
    for cls in (MfcwConfig, DualAntennaConfig):
        assert issubclass(cls, CwRadarConfig)
        own = {f.name: f for f in dataclasses.fields(cls)}
        assert shared <= set(own)
        # Every shared field carries its bound (a redeclared one repeats it).
        assert all(CHECK in own[name].metadata for name in shared)
    assert MfcwConfig().carrier_hz == 76.5e9 and DualAntennaConfig().carrier_hz == 76.1e9
    assert MfcwConfig().noise_floor_dbm == pytest.approx(CwRadarConfig().noise_floor_dbm)


@pytest.mark.parametrize("cls", [MfcwConfig, DualAntennaConfig])
def test_a_shared_field_is_checked_in_each_cw_config_under_its_own_name(cls):
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.noise_figure_db must be in"):
        cls(noise_figure_db=-1.0)
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.interference_mitigation"):
        cls(interference_mitigation="bogus")
    with pytest.raises(TypeError):  # keyword-only: a positional value cannot land on a wrong field
        cls(3)


@dataclasses.dataclass(frozen=True)
class _Inner:
    n: int = integer(1, 1, 3)

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclasses.dataclass(frozen=True)
class _Outer:
    limit: float | None = optional_bounded(0.0, 5.0, lo_open=True)
    enabled: bool = flag(True)
    inner: _Inner = nested(_Inner)

    def __post_init__(self) -> None:
        validate_fields(self)


@pytest.mark.parametrize("kwargs, message", [
    ({"limit": 0.0}, r"_Outer\.limit must be in \(0, 5\], got 0\.0"),
    ({"limit": "2"}, r"_Outer\.limit must be a real number"),
    ({"enabled": 1}, r"_Outer\.enabled must be a bool, got 1"),
    ({"enabled": "false"}, r"_Outer\.enabled must be a bool, got 'false'"),
    ({"inner": {"n": 2}}, r"_Outer\.inner must be a _Inner, got \{'n': 2\}"),
])
def test_optional_flag_and_nested_fields_reject_bad_values(kwargs, message):
    with pytest.raises(ValueError, match=message):
        _Outer(**kwargs)


def test_optional_field_accepts_none_and_nested_default_is_a_fresh_instance():
    a, b = _Outer(), _Outer(limit=np.float64(2.0), enabled=np.bool_(False))
    assert a.limit is None and type(b.limit) is float and b.enabled is False
    assert a.inner == _Inner() and a.inner is not b.inner


@pytest.mark.parametrize("make, message", [
    (lambda: StoppingDistanceConfig(margin_m=-1.0), r"StoppingDistanceConfig\.margin_m"),
    (lambda: StoppingDistanceConfig(brake_decel_mps2=0.0),
     r"StoppingDistanceConfig\.brake_decel_mps2 must be in \(0, 30\]"),
    (lambda: StoppingDistanceConfig(include_brake_delay="yes"),
     r"StoppingDistanceConfig\.include_brake_delay must be a bool"),
    (lambda: StoppingDistanceConfig(latch=None),
     r"StoppingDistanceConfig\.latch must be a LatchConfig"),
    (lambda: TtcAebConfig(pb1_share=0.6, pb2_share=0.5),
     r"TtcAebConfig\.pb2_share must be in \[0\.6, 1\]"),
    (lambda: TtcAebConfig(accel_smoothing=0.0), r"TtcAebConfig\.accel_smoothing"),
    (lambda: LatchConfig(release_cycles=0), r"LatchConfig\.release_cycles must be in \[1, 1000\]"),
    (lambda: PersistenceConfig(m=3, n=2), r"PersistenceConfig\.m must be in \[1, 2\]"),
    (lambda: OracleConfig(max_rollout_s=0.1), r"OracleConfig\.max_rollout_s"),
    (lambda: Interferer(chirp_s=60e-6, period_s=50e-6), r"Interferer\.period_s must be in"),
    (lambda: RadarFaults(multipath_ghost=1), r"RadarFaults\.multipath_ghost must be a bool"),
    (lambda: RadarFaults(noise_burst_prob=1.5), r"RadarFaults\.noise_burst_prob"),
    (lambda: RadarFaults(guardrail_y_m=0.5), r"RadarFaults\.guardrail_y_m must be at least 1 m"),
])
def test_controller_and_fault_settings_name_the_bad_field(make, message):
    with pytest.raises(ValueError, match=message):
        make()
