"""The ``radarbrake`` command: one subcommand per module, imported only when it runs.

Add a subcommand with one line in ``COMMANDS``: its module provides
``add_arguments(parser)`` and ``run(args) -> int``. Only the chosen
subcommand's module is imported, so ``radarbrake radar`` does not pay for
torch and friends that a training command pulls in.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "radar": (
        "train.radar_demo",
        "simulate a multi-target scene through the FMCW-DBF radar, "
        "print detections against truth and write PNGs",
    ),
    "train": ("train.train", "train a brake policy with stable-baselines3 (PPO or SAC)"),
    "benchmark": (
        "train.benchmark_cmd",
        "run controllers over a scenario suite, score, tabulate and plot",
    ),
    "baseline": ("train.baseline_cmd", "the patent's stopping-distance rule alone, quickly"),
    "demo": (
        "train.demo",
        "what `make demo` runs: the radar demo, then the benchmark of every "
        "controller on the default suites",
    ),
}


def positive_int(text: str) -> int:
    """argparse type: a positive integer (``800000`` or ``8e5``), else a usage error."""
    try:
        value = int(float(text)) if "e" in text.lower() else int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported to add its arguments."""
    parser = argparse.ArgumentParser(
        prog="radarbrake", description="Signal-level radar and emergency-braking laboratory."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in args_list if a in COMMANDS), None)
    args = build_parser(command).parse_args(args_list)
    module = importlib.import_module(COMMANDS[args.command][0])
    return int(module.run(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
