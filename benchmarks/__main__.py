"""Run every benchmark module (or the named ones) and save the figures.

Each module in this package exposes ``run(quick: bool = False) -> dict`` that
prints its own table (and takes ``out_dir``, for its plots, if it writes any).
The collected figures go to ``bench_out/results.json``.

    python -m benchmarks                 # all, full size
    python -m benchmarks --quick         # all, small sizes
    python -m benchmarks fmcw_accuracy   # one
    python -m benchmarks radar_traffic --seed 1   # fresh scenes and noise (held-out check)
    python -m benchmarks env_soak        # 100,000 random-action env steps, no NaN/exception
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import pkgutil
import time
from pathlib import Path

import benchmarks
from train.atomic_io import atomic_write_text


def available() -> list[str]:
    return sorted(
        m.name for m in pkgutil.iter_modules(benchmarks.__path__) if not m.name.startswith("_")
    )


def _parameters(name: str) -> set[str]:
    """The keyword parameters of benchmark ``name``'s ``run``."""
    return set(inspect.signature(importlib.import_module(f"benchmarks.{name}").run).parameters)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "names", nargs="*", help=f"benchmarks to run (default all): {', '.join(available())}"
    )
    parser.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    parser.add_argument("--out", default="bench_out", help="directory for results.json and plots")
    parser.add_argument("--seed", type=int, default=0,
                        help="for benchmarks that take one: 0 is the recorded seed set, any "
                             "other draws fresh scenes and noise")
    args = parser.parse_args(argv)
    names = args.names or available()
    unknown = sorted(set(names) - set(available()))
    if unknown:
        parser.error(f"unknown benchmark(s) {', '.join(unknown)}; valid: {', '.join(available())}")
    if args.seed != 0:
        unseeded = [n for n in names if "seed" not in _parameters(n)]
        if unseeded:
            parser.error(f"--seed: {', '.join(unseeded)} take no seed; seeded: "
                         f"{', '.join(n for n in available() if 'seed' in _parameters(n))}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, object] = {}
    for name in names:
        print(f"\n=== {name} ===", flush=True)
        start = time.perf_counter()
        module = importlib.import_module(f"benchmarks.{name}")
        params = inspect.signature(module.run).parameters
        kwargs: dict[str, object] = {"out_dir": out} if "out_dir" in params else {}
        if "seed" in params:
            kwargs["seed"] = args.seed
        results[name] = module.run(quick=args.quick, **kwargs)
        print(f"({name}: {time.perf_counter() - start:.1f} s)", flush=True)
    path = out / "results.json"
    atomic_write_text(path, json.dumps(results, indent=2, default=float))
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
