"""The ``radarbrake`` command: one subcommand per module, imported only when it runs.

Add a subcommand with one line in ``COMMANDS``: its module provides
``add_arguments(parser)`` and ``run(args) -> int``. Only the chosen
subcommand's module is imported, so ``radarbrake radar`` does not pay for
torch and friends that a training command pulls in.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import tempfile
import typing
from pathlib import Path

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
    "convert-policy": (
        "train.convert_cmd",
        "convert an older pickled SB3 model to the plain-weights format (needs --trust-pickle)",
    ),
}

#: Exit codes: a usage error (bad or conflicting arguments), any other expected failure,
#: and an interruption (128 + SIGINT).
EXIT_USAGE = 2
EXIT_FAILURE = 1
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """Arguments that parse but do not make sense together (exit 2, like argparse's errors)."""


class Interrupted(Exception):
    """The command was interrupted (SIGINT) after saving what it could (exit 130)."""


def _integer(text: str, lowest: int, what: str) -> int:
    try:
        value = float(text) if "e" in text.lower() or "." in text else int(text)
        if isinstance(value, float):
            if not math.isfinite(value) or value != int(value):
                raise ValueError
            value = int(value)
    except (ValueError, OverflowError):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if value < lowest:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: a positive integer (``800000`` or ``8e5``), else a usage error."""
    return _integer(text, 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0 (a seed), else a usage error."""
    return _integer(text, 0, "an integer >= 0")


def prepare_out_dir(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Create ``path`` if needed and prove it writable *before* any work starts.

    A command that would run for minutes and then fail to write its results
    fails here instead, with an OSError naming the flag and the path.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise NotADirectoryError(f"{flag} {p} exists and is not a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise OSError(f"{flag} {p} is not a writable directory: {exc.strerror or exc}") from None
    return p


def _check_model(args: argparse.Namespace) -> None:
    """Load ``--model`` once up front, so a bad policy fails before the episodes run."""
    model = getattr(args, "model", None)
    if model is None or "learned" not in str(getattr(args, "controllers", "learned")):
        return
    from controller.learned import LearnedController

    LearnedController.load(model, trust_pickle=bool(getattr(args, "trust_pickle", False)))


def _one_line(exc: BaseException) -> str:
    text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return text or type(exc).__name__


def _expected(exc: BaseException) -> bool:
    """Failures that bad input or the file system cause (a bug still shows its traceback)."""
    if isinstance(exc, ValueError | OSError | OverflowError | UnicodeError):
        return True
    yaml = sys.modules.get("yaml")
    if yaml is not None and isinstance(exc, yaml.YAMLError):
        return True
    pickle = sys.modules.get("pickle")
    return pickle is not None and isinstance(exc, pickle.UnpicklingError)


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the problem and where to find help)."""

    def error(self, message: str) -> typing.NoReturn:
        text = " ".join(message.split("\n"))
        self.exit(EXIT_USAGE, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported to add its arguments."""
    parser = _Parser(
        prog="radarbrake", description="Signal-level radar and emergency-braking laboratory."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; every expected failure is one line on stderr.

    Returns 0 on success. Otherwise raises SystemExit: 2 for a usage error
    (argparse's own, or a ``UsageError``), 130 when interrupted, 1 for any
    other expected failure (bad values, missing or unwritable files,
    malformed YAML, a bad model file).
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in args_list if a in COMMANDS), None)
    parser = build_parser(command)
    args = parser.parse_args(args_list)  # SystemExit(2) with a usage line on bad arguments
    args.argv = args_list  # the command as given, for what a run records
    prefix = f"radarbrake {args.command}: error:"
    try:
        if getattr(args, "out", None) is not None:
            prepare_out_dir(args.out)
        _check_model(args)
        module = importlib.import_module(COMMANDS[args.command][0])
        return int(module.run(args) or 0)
    except UsageError as exc:
        print(f"{prefix} {_one_line(exc)}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE) from None
    except Interrupted as exc:
        print(f"radarbrake {args.command}: interrupted: {_one_line(exc)}", file=sys.stderr)
        raise SystemExit(EXIT_INTERRUPTED) from None
    except KeyboardInterrupt:
        print(f"radarbrake {args.command}: interrupted", file=sys.stderr)
        raise SystemExit(EXIT_INTERRUPTED) from None
    except Exception as exc:
        if not _expected(exc):
            raise
        print(f"{prefix} {_one_line(exc)}", file=sys.stderr)
        raise SystemExit(EXIT_FAILURE) from None


if __name__ == "__main__":
    # Run the importable module's main, so its exception classes are the ones that
    # subcommands raise (``python -m train.cli`` would otherwise have two copies).
    from train.cli import main as _main

    raise SystemExit(_main())
