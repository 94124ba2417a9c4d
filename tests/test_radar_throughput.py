"""benchmarks.radar_throughput's stage breakdown of the FMCW-DBF radar."""

import numpy as np

import radar
from benchmarks import radar_throughput
from radar import fmcw_kernels, fmcw_split


def test_stage_times_cover_the_stages_and_restore_them():
    rdr = radar.make_radar("fmcw_dbf")
    originals = (fmcw_kernels.fit_groups, fmcw_split.split_groups, fmcw_kernels.split_echoes)
    times = radar_throughput.fmcw_stage_times(rdr, radar_throughput.env_scene(), 2, 2)
    assert set(times) == {label for label, _, _ in radar_throughput.FMCW_STAGES} | {"total"}
    # The env scene's wide cars reach every stage, and the stages lie inside the total.
    assert all(t > 0.0 for t in times.values())
    assert sum(t for k, t in times.items() if k != "total") <= times["total"] * 1.001
    # The wrappers are gone: the module functions and the radar's methods are the originals.
    assert (fmcw_kernels.fit_groups, fmcw_split.split_groups,
            fmcw_kernels.split_echoes) == originals
    assert all(name not in vars(rdr) for _, owner, name in radar_throughput.FMCW_STAGES
               if owner == "radar")
    dets = rdr.observe(radar_throughput.env_scene(), np.random.default_rng(0))
    assert len(dets) > 0
