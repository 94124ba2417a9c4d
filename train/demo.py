"""``radarbrake demo`` (what ``make demo`` runs): the radar demo, then the benchmark.

1. The radar demo (``radarbrake radar``): a multi-target scene through the
   FMCW-DBF radar, detections against truth, the beam x beat maps.
2. The side-by-side benchmark (``radarbrake benchmark``) on the quick suite
   (``env.scenarios.QUICK_SCENARIOS``: a few of every kind, each failure the
   default suite finds at least once) with the shipped policy and every
   baseline, three seeds: prints the table and writes benchmark.json/.md and the plots.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from train.cli import positive_int

DEMO_SUITE = "quick"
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
    from train.benchmark import DEFAULT_SEEDS

    print("== 1. radar: one multi-target scene through the FMCW-DBF radar ==")
    radar_demo.run(argparse.Namespace(out=args.out / "radar", seed=0))
    print("\n== 2. benchmark: every controller on the quick suite, three seeds ==")
    bench_args = argparse.Namespace(
        suite=args.suite,
        controllers=DEMO_CONTROLLERS,
        radar="fmcw_dbf",
        seeds=DEFAULT_SEEDS,
        workers=args.workers,
        model=None,
        out=str(args.out / "benchmark"),
        no_progress=args.no_progress,
        backend="process",
        ray_address=None,
        faults=None,
    )
    return benchmark_cmd.run_from_args(bench_args)
