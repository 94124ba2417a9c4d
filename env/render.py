"""Bird's-eye view of one environment step: truth, detections and tracks (matplotlib Agg)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from env.scenarios import Scenario
from env.traffic import LANE_WIDTH_M, Traffic
from env.vehicle import EgoVehicle
from radar.detections import Detections
from radar.tracking import Tracks


def birds_eye(
    fig: Figure,
    traffic: Traffic,
    ego: EgoVehicle,
    scenario: Scenario,
    dets: Detections,
    tracks: Tracks,
    max_range_m: float,
    time_s: float,
) -> np.ndarray:
    """Draw the ego-frame picture into ``fig`` and return it as an (H, W, 3) uint8 array.

    Grey boxes: the agents' true footprints; green: the ego; blue dots:
    detections (range-only ones as ticks on the centre line); red triangles:
    confirmed tracks with their relative velocity over 1 s, hollow: tentative.
    """
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.clear()
    ax = fig.add_axes((0.06, 0.15, 0.92, 0.72))
    x_lo, x_hi = -scenario.ego_length_m - 5.0, max_range_m + 10.0
    for edge in (-1.5, -0.5, 0.5, 1.5):
        ax.axhline(edge * LANE_WIDTH_M, color="0.75", lw=0.8, ls="--" if abs(edge) < 1 else "-")
    ego_x = ego.position_m
    ax.add_patch(Rectangle((-scenario.ego_length_m, -scenario.ego_width_m / 2),
                           scenario.ego_length_m, scenario.ego_width_m, color="tab:green"))
    for i in range(len(traffic)):
        rx = traffic.x[i] - ego_x
        if rx + traffic.length[i] < x_lo or rx > x_hi:
            continue
        ax.add_patch(Rectangle((rx, traffic.y[i] - traffic.width[i] / 2), traffic.length[i],
                               traffic.width[i], facecolor="0.6", edgecolor="0.3", lw=0.5))
    if len(dets):
        az = dets.has_azimuth
        ax.plot(dets.x_m[az], dets.y_m[az], ".", color="tab:blue", ms=4, zorder=5)
        if (~az).any():
            ax.plot(dets.range_m[~az], np.zeros(int((~az).sum())), "|", color="tab:blue", ms=10,
                    zorder=5)
    if len(tracks):
        conf = tracks.confirmed
        ax.plot(tracks.x[conf], tracks.y[conf], "^", color="tab:red", ms=7)
        ax.plot(tracks.x[~conf], tracks.y[~conf], "^", mfc="none", color="tab:red", ms=7)
        for i in np.flatnonzero(conf):
            ax.annotate("", (tracks.x[i] + tracks.vx[i], tracks.y[i] + tracks.vy[i]),
                        (tracks.x[i], tracks.y[i]),
                        arrowprops=dict(arrowstyle="->", color="tab:red", lw=0.8))
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(-2.2 * LANE_WIDTH_M, 2.2 * LANE_WIDTH_M)
    ax.set_xlabel("x ahead of the radar (m)")
    ax.set_ylabel("y (m)")
    gap = "-"
    lead = traffic.lead(ego_x, ego.speed_mps, scenario.ego_length_m, scenario.ego_width_m)
    if lead.present:
        gap = f"{lead.gap_m:.1f} m"
    ttc = f"{lead.ttc_s:.2f} s" if math.isfinite(lead.ttc_s) else "-"
    fig.suptitle(
        f"{scenario.name}  t={time_s:.2f} s  v={ego.speed_mps * 3.6:.1f} km/h  "
        f"decel={ego.decel_mps2:.1f} m/s²  gap={gap}  TTC={ttc}",
        fontsize=9,
    )
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
