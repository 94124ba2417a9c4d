"""`radarbrake radar --out DIR`: a multi-target scene through the FMCW-DBF radar.

The scene (ego at 20 m/s): a car ahead at 60 m driving 6 m/s slower, a fixed
roadside post at 55 m to the right (closing at the ego's speed, so its beat
is below the car's in the up interval and above it in the down interval),
and two cars abreast 2 m apart at 45 m in the lanes to the left, driving
with the ego (one wide group that has to be split). The demo prints a
detection-versus-truth table for pairing by angle (the patent) and by
beat-frequency order (the method it improves on) and writes the beam x beat
maps and bird's-eye views as PNGs.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from radar import FmcwDbfConfig, FmcwDbfRadar, Scene, Target, plots, testing

EGO_SPEED_MPS = 20.0


def demo_scene() -> Scene:
    return Scene([
        Target(x=60.0, y=0.0, vx=-6.0, vy=0.0, rcs_dbsm=10.0, width_m=1.8),  # car ahead
        Target(x=55.0, y=-4.5, vx=-EGO_SPEED_MPS, vy=0.0, rcs_dbsm=10.0),  # roadside post
        Target(x=45.0, y=4.5, vx=0.0, vy=0.0, rcs_dbsm=10.0),  # two cars abreast
        Target(x=45.0, y=2.5, vx=0.0, vy=0.0, rcs_dbsm=10.0),
    ])


def _save_png(fig, path: Path) -> Path:
    """Write ``fig`` as PNG atomically (a kill mid-write leaves the previous file)."""
    import matplotlib.pyplot as plt

    from train.atomic_io import atomic_write_with

    atomic_write_with(path, lambda f: fig.savefig(f, format="png"))
    plt.close(fig)
    return path


NAMES = ("car ahead", "roadside post", "car abreast (left)", "car abreast (right)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from train.cli import non_negative_int

    parser.add_argument("--out", required=True, type=Path, help="directory for the PNGs")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="noise seed (default 0)")


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    scene = demo_scene()
    print("truth:")
    print("   #  what                  range_m  rate_mps  az_deg")
    for i, (t, name) in enumerate(zip(scene.targets, NAMES, strict=True)):
        print(f"  T{i}  {name:20s} {t.range_m:8.2f} {t.range_rate_mps:9.2f} "
              f"{math.degrees(t.azimuth_rad):7.2f}")
    written = []
    for pairing in ("angle", "frequency_order"):
        radar = FmcwDbfRadar(FmcwDbfConfig(pairing=pairing))
        rng = np.random.default_rng(args.seed)
        signal = radar.synthesize(scene, rng)
        dets, inter = radar.process(signal, return_intermediate=True)
        table = testing.match_detections(scene, dets, range_tol=0.5, rate_tol=0.5,
                                         azimuth_tol=math.radians(1.0))
        print(f"\npairing = {pairing!r}: {len(dets)} detections")
        print(dets.as_table())
        print(table)
        if pairing == "angle":
            fig = plots.beam_beat_maps(inter, "FMCW-DBF beam x beat maps (patent Figs. 3A/3B)")
            written.append(_save_png(fig, out / "beam_beat_maps.png"))
        written.append(_save_png(plots.detections_over_truth(
            scene, dets, radar.config.fov_half_angle_deg, radar.config.max_range_m,
            f"pairing by {pairing.replace('_', ' ')}"), out / f"birdseye_{pairing}.png"))
    print("\nwrote " + ", ".join(str(p) for p in written))
    return 0
