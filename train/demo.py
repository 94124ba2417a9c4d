"""``radarbrake demo`` (what ``make demo`` runs): the radar demo, then the benchmark.

1. The radar demo (``radarbrake radar``): a multi-target scene through the
   FMCW-DBF radar, detections against truth, the beam x beat maps.
2. The side-by-side benchmark (``radarbrake benchmark``) on the default suites
   (Euro NCAP, FMVSS 127, false activation) with the shipped policy and every
   baseline, one seed: prints the table and writes benchmark.json/.md and the plots.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from train.cli import positive_int

DEMO_SUITE = "euroncap,fmvss127,false_activation"
DEMO_CONTROLLERS = "stopping_distance,ttc,learned,oracle"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", default="demo_out", type=Path, help="output directory (default demo_out)"
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="benchmark worker processes (default: every core)",
    )
    parser.add_argument(
        "--suite", default=DEMO_SUITE, help=f"benchmark suite (default {DEMO_SUITE})"
    )
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    from train import benchmark_cmd, radar_demo

    print("== 1. radar: one multi-target scene through the FMCW-DBF radar ==")
    radar_demo.run(argparse.Namespace(out=args.out / "radar", seed=0))
    print("\n== 2. benchmark: every controller on the default suites ==")
    bench_args = argparse.Namespace(
        suite=args.suite,
        controllers=DEMO_CONTROLLERS,
        radar="fmcw_dbf",
        seeds=1,
        workers=args.workers,
        model=None,
        out=str(args.out / "benchmark"),
        no_progress=args.no_progress,
    )
    return benchmark_cmd.run_from_args(bench_args)
