"""``radarbrake benchmark``: the side-by-side benchmark from the shell."""

from __future__ import annotations

import argparse
from pathlib import Path

from env.scenarios import SUITE_NAMES
from train.benchmark import BACKENDS, DEFAULT_SEEDS
from train.cli import positive_int


def add_common_arguments(
    parser: argparse.ArgumentParser, *, suite: str, controllers: str, out: str
) -> None:
    from radar import radar_names

    parser.add_argument(
        "--suite",
        default=suite,
        help=f"{', '.join(SUITE_NAMES)}, a comma-separated list of them, or scenario names "
        f"(default {suite})",
    )
    parser.add_argument(
        "--controllers",
        default=controllers,
        help=f"comma-separated: stopping_distance, ttc, learned, oracle (default {controllers})",
    )
    parser.add_argument(
        "--radar",
        default="fmcw_dbf",
        choices=radar_names(),
        help="radar front end (default fmcw_dbf)",
    )
    parser.add_argument(
        "--seeds",
        type=positive_int,
        default=DEFAULT_SEEDS,
        help=f"seeds per scenario and controller (default {DEFAULT_SEEDS})",
    )
    parser.add_argument(
        "--workers", type=positive_int, default=None, help="worker processes (default: every core)"
    )
    parser.add_argument(
        "--model",
        default=None,
        help="policy directory or .zip for 'learned' (default train/models/)",
    )
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="allow a --model in the old pickled SB3 format (it can run code on load; "
        "`radarbrake convert-policy` converts it)",
    )
    parser.add_argument(
        "--backend",
        default="process",
        choices=BACKENDS,
        help="process: a local worker pool (default); ray: each episode a Ray task "
        "(needs the [ray] extra)",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        help="with --backend ray: the address of a running Ray cluster (default: start a "
        "local Ray with --workers CPUs)",
    )
    parser.add_argument(
        "--faults", default=None, metavar="PRESET[,PRESET]",
        help="radar fault presets to run, each over the whole grid (radar.FAULT_PRESETS: "
             "none, dropout30, blockage12, interferer1, ...); default: a healthy radar")
    parser.add_argument("--out", default=out, help=f"output directory (default {out})")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(
        parser, suite="all", controllers="stopping_distance,ttc,learned,oracle", out="benchmark_out"
    )


def run_from_args(args: argparse.Namespace) -> int:
    """Run the benchmark the arguments describe, print the table, say where the files are."""
    from train.benchmark import run_benchmark

    out_path = Path(args.out)
    if out_path.exists() and not out_path.is_dir():
        raise SystemExit(f"radarbrake: error: --out {args.out} exists and is not a directory")

    controllers: list[str | tuple[str, dict]] = []
    for name in (c.strip() for c in args.controllers.split(",") if c.strip()):
        if name == "learned" and args.model is not None:
            controllers.append(("learned", {"path": args.model,
                                            "trust_pickle": bool(args.trust_pickle)}))
        else:
            controllers.append(name)
    try:
        run_benchmark(
            args.suite,
            controllers,
            radar=args.radar,
            seeds=args.seeds,
            out_dir=args.out,
            n_workers=args.workers,
            progress=not args.no_progress,
            backend=args.backend,
            ray_address=args.ray_address,
            faults=args.faults,
        )
    except ValueError as err:
        raise SystemExit(f"radarbrake: error: {err}") from None
    out = Path(args.out)
    print((out / "benchmark.md").read_text())
    print(f"wrote {out / 'benchmark.json'}, {out / 'benchmark.md'} and the plots in {out}/")
    return 0


def run(args: argparse.Namespace) -> int:
    return run_from_args(args)
