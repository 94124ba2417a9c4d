"""Scene, Target and Detections: geometry and validation at the edge."""

import math

import numpy as np
import pytest

from radar.detections import Detections
from radar.scene import Scene, Target


def test_target_geometry_follows_the_frame_convention():
    t = Target(x=30.0, y=4.0, vx=-10.0, vy=0.0, rcs_dbsm=10.0)
    assert t.range_m == pytest.approx(math.hypot(30, 4))
    assert t.azimuth_rad > 0  # left is positive
    assert t.range_rate_mps == pytest.approx(-10.0 * 30 / math.hypot(30, 4))  # closing < 0


def test_wide_target_spreads_rcs_over_scatterers_across_the_line_of_sight():
    t = Target(x=50.0, y=0.0, vx=0.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8)
    sc = Scene([t]).scatterers()
    assert len(sc) == 6  # five across the face, then the dominant one at its centre
    assert sc.rcs_m2.sum() == pytest.approx(10.0)
    assert sc.rcs_m2[-1] == pytest.approx(5.0) and sc.y[-1] == 0.0
    assert np.allclose(sc.x, 50.0) and sc.y.min() == pytest.approx(-0.9)


@pytest.mark.parametrize(
    "field, kwargs",
    [
        ("x", dict(x=float("nan"))),
        ("vy", dict(vy=float("inf"))),
        ("width_m", dict(width_m=-1.0)),
        ("rcs_dbsm", dict(rcs_dbsm=100.0)),
        ("y", dict(y="left")),
    ],
)
def test_bad_targets_name_the_field(field, kwargs):
    base = dict(x=10.0, y=0.0, vx=0.0, vy=0.0, rcs_dbsm=0.0)
    base.update(kwargs)
    with pytest.raises(ValueError, match=field):
        Target(**base)


def test_scene_rejects_non_targets():
    with pytest.raises(ValueError, match=r"targets\[1\]"):
        Scene([Target(10, 0, 0, 0, 0), (10, 0, 0, 0, 0)])


def test_detections_check_lengths_and_select():
    d = Detections([1.0, 2.0], [0.0, -1.0], [np.nan, 0.1], [20.0, 30.0])
    assert len(d) == 2 and len(d.select(d.has_azimuth)) == 1
    with pytest.raises(ValueError, match="equal lengths"):
        Detections([1.0], [0.0, 1.0], [0.0], [1.0])
