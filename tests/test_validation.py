"""Field-declared bounds (radar.validation.validate_fields) and the CW radars' shared config."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from radar.cw_config import CwRadarConfig
from radar.dual2f import DualAntennaConfig
from radar.mfcw import MfcwConfig
from radar.validation import CHECK, bounded, integer, one_of, positive, validate_fields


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
