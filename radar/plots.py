"""Figures of the FMCW-DBF chain: beam x beat maps (the patent's Figs. 3A/3B) and a bird's eye.

Figures are built on matplotlib's object API with the Agg canvas (no pyplot,
no global backend state), so they render the same headless, in tests and CI.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle

from radar.detections import Detections
from radar.fmcw import FmcwIntermediate
from radar.scene import Scene

_GROUP_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
                  "tab:pink", "tab:olive", "tab:cyan")


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def beam_beat_maps(inter: FmcwIntermediate, title: str = "") -> Figure:
    """Up and down interval maps: level peaks as dots sized by level, groups outlined.

    Axes: scanning (beam) angle against beat frequency, as in the patent. The
    faint background is the beam-formed power; each group's members share a
    colour and a box; a star marks the typical angle (highest peak), crosses
    the refined echo angles (two for a split group), and the number beside an
    echo is the detection (pair) it went into.
    """
    fig = _new_figure(11.0, 5.2)
    axes = fig.subplots(1, 2, sharey=True)
    ang = inter.beam_angles_deg
    beat_khz = inter.beat_hz / 1e3
    step = ang[1] - ang[0] if ang.size > 1 else 1.0
    bin_khz = beat_khz[1] - beat_khz[0] if beat_khz.size > 1 else 1.0
    pair_of: dict[int, int] = {}
    for p, (a, b) in enumerate(inter.pairs):
        pair_of[a] = p
        pair_of[b] = p
    for ax, name, power, peaks in (
        (axes[0], "up", inter.power_db_up, inter.peaks_up),
        (axes[1], "down", inter.power_db_down, inter.peaks_down),
    ):
        extent = (ang[0] - step / 2, ang[-1] + step / 2,
                  beat_khz[0] - bin_khz / 2, beat_khz[-1] + bin_khz / 2)
        ax.imshow(np.clip(power.T, 0.0, None), origin="lower", aspect="auto", extent=extent,
                  cmap="Greys", alpha=0.35, vmin=0.0, vmax=max(float(power.max()), 1.0))
        if len(peaks):
            size = 4.0 + 6.0 * np.clip(peaks[:, 2] - inter.threshold_db, 0.0, None)
            ax.scatter(ang[peaks[:, 0].astype(int)], beat_khz[peaks[:, 1].astype(int)], s=size,
                       c="0.45", edgecolors="none", zorder=2, label="level peak")
        colour = 0
        for gi, g in enumerate(inter.groups):
            if g.interval != name:
                continue
            c = "0.6" if g.sidelobe else _GROUP_COLOURS[colour % len(_GROUP_COLOURS)]
            colour += 0 if g.sidelobe else 1
            size = 4.0 + 6.0 * np.clip(g.levels_db - inter.threshold_db, 0.0, None)
            ax.scatter(ang[g.beams], beat_khz[g.bins], s=size, c=c, edgecolors="none", zorder=3)
            x0, x1 = ang[g.beams].min() - step / 2, ang[g.beams].max() + step / 2
            y0, y1 = beat_khz[g.bins].min() - bin_khz / 2, beat_khz[g.bins].max() + bin_khz / 2
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec=c, lw=1.2,
                                   ls=":" if g.sidelobe else "-", zorder=4))
            ax.plot(g.typical_angle_deg, beat_khz[g.bins[np.argmax(g.levels_db)]], marker="*",
                    ms=11, color=c, mec="k", mew=0.5, zorder=5)
            label = f"{g.width_deg:.1f} deg" + (" split" if g.split else "")
            label += " sidelobe" if g.sidelobe else ""
            ax.annotate(label, (x1, y1), fontsize=7, color=c, xytext=(2, 2),
                        textcoords="offset points")
            for ei, e in enumerate(inter.echoes):
                if e.group != gi:
                    continue
                ax.plot(e.angle_deg, e.beat_hz / 1e3, marker="x", ms=8, color="k", zorder=6)
                if ei in pair_of:
                    ax.annotate(f"#{pair_of[ei]}", (e.angle_deg, e.beat_hz / 1e3), fontsize=8,
                                xytext=(4, -10), textcoords="offset points", weight="bold")
        ax.set_title(f"{name} interval")
        ax.set_xlabel("beam (scanning) angle [deg]")
        ax.set_xlim(extent[0], extent[1])
        visible = [beat_khz[g.bins] for g in inter.groups]
        if visible:
            lo = min(v.min() for v in visible) - 5.0
            hi = max(v.max() for v in visible) + 5.0
            ax.set_ylim(max(lo, extent[2]), min(hi, extent[3]))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("beat frequency [kHz]")
    fig.suptitle(title or "level peaks (dot size ~ level), groups, typical angles (*), echoes (x)")
    fig.tight_layout()
    return fig


def detections_over_truth(
    scene: Scene, detections: Detections, fov_half_angle_deg: float = 10.0,
    max_range_m: float = 110.0, title: str = "",
) -> Figure:
    """Bird's eye view, forward up and left on the left: truth against detections."""
    fig = _new_figure(5.5, 7.0)
    ax = fig.subplots()
    half = math.radians(fov_half_angle_deg)
    wedge = [(0.0, 0.0), (max_range_m * math.sin(half), max_range_m * math.cos(half)),
             (-max_range_m * math.sin(half), max_range_m * math.cos(half))]
    ax.add_patch(Polygon(wedge, closed=True, fc="0.93", ec="0.7", zorder=0, label="field of view"))
    for i, t in enumerate(scene.targets):
        w = max(t.width_m, 0.3)
        ax.add_patch(Rectangle((t.y - w / 2, t.x - 0.5), w, 1.0, fc="tab:green", alpha=0.5,
                               ec="tab:green", zorder=2, label="truth" if i == 0 else None))
        ax.annotate(f"T{i}", (t.y, t.x), xytext=(6, 4), textcoords="offset points", fontsize=8,
                    color="tab:green")
    if len(detections):
        ok = detections.has_azimuth
        x = detections.x_m[ok]
        y = detections.y_m[ok]
        ax.scatter(y, x, marker="x", s=50, c="tab:red", zorder=3, label="detection")
        # Range rate as a radial arrow (1 s of motion).
        az = detections.azimuth_rad[ok]
        rr = detections.range_rate_mps[ok]
        ax.quiver(y, x, rr * np.sin(az), rr * np.cos(az), angles="xy", scale_units="xy",
                  scale=1.0, color="tab:red", width=0.004, zorder=3)
        for j in range(int(ok.sum())):
            ax.annotate(f"#{j}", (y[j], x[j]), xytext=(-16, 4), textcoords="offset points",
                        fontsize=8, color="tab:red")
    ax.set_xlim(max_range_m * math.sin(half) * 1.1, -max_range_m * math.sin(half) * 1.1)
    ax.set_ylim(-2.0, max_range_m * 1.02)
    ax.set_xlabel("y, lateral [m] (left +, shown on the left)")
    ax.set_ylabel("x, forward [m]")
    ax.set_title(title or "detections (x, arrow = 1 s of range rate) over truth")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def save(fig: Figure, path: str | Path) -> Path:
    """Write a figure as PNG and return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out
