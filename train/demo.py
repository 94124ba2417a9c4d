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

    print("== 1. radar: one multi-target scene through the FMCW-DBF radar ==")
    radar_demo.run(argparse.Namespace(out=args.out / "radar", seed=0))
    print("\n== 2. benchmark: every controller on the quick suite, three seeds ==")
    # The benchmark command's own parser fills every other option with its default.
    parser = argparse.ArgumentParser(prog="radarbrake demo")
    benchmark_cmd.add_arguments(parser)
    # "--flag=value": a value that starts with "-" (an --out of "-1") stays a value.
    bench_args = parser.parse_args(
        [f"--suite={args.suite}", f"--controllers={DEMO_CONTROLLERS}",
         f"--out={args.out / 'benchmark'}"]
        + ([] if args.workers is None else [f"--workers={args.workers}"])
        + (["--no-progress"] if args.no_progress else []))
    return benchmark_cmd.run_from_args(bench_args)
