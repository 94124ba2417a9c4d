"""``radarbrake baseline``: the patent's rule-based controller alone, quickly."""

from __future__ import annotations

import argparse

from train.benchmark_cmd import add_common_arguments, run_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(
        parser, suite="euroncap", controllers="stopping_distance", out="baseline_out"
    )


def run(args: argparse.Namespace) -> int:
    return run_from_args(args)
