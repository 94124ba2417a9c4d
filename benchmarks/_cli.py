"""The command line a benchmark module gets when run on its own (``python -m benchmarks.NAME``)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any


def run_seeded_from_command_line(name: str, doc: str, run: Callable[..., Any],
                                 quick_help: str) -> None:
    """Parse ``--quick`` and ``--seed`` and call ``run(quick=..., seed=...)``.

    Seed 0 is the benchmark's recorded seed set; any other seed draws fresh
    scenes and noise (the held-out check of a figure tuned on seed 0).
    """
    parser = argparse.ArgumentParser(prog=f"python -m benchmarks.{name}",
                                     description=doc.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument("--seed", type=int, default=0,
                        help="0: the recorded seed set; any other: fresh scenes and noise")
    args = parser.parse_args()
    run(quick=args.quick, seed=args.seed)
