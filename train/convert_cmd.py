"""``radarbrake convert-policy``: turn an older pickled SB3 model into plain weights.

The source is a directory holding an SB3 ``.zip`` and its VecNormalize
``.pkl`` (and optionally the run's ``metadata.json``, which is carried over),
or the ``.zip`` itself. Both files are unpickled once, so the command insists
on ``--trust-pickle``; the output (``policy.pt``, ``vecnormalize.json``,
``metadata.json``, see ``controller.policy_io``) never needs unpickling again.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

from train.cli import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", help="pickled model: a directory or the .zip itself")
    parser.add_argument("--out", required=True, help="output directory for the plain policy")
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="required: the source is unpickled, which can run arbitrary code",
    )
    parser.add_argument("--algo", choices=("ppo", "sac"), default=None, help="if not detectable")


def run(args: argparse.Namespace) -> int:
    from controller import policy_io
    from controller.learned import resolve_files
    from train.policy_export import convert_pickled

    if not args.trust_pickle:
        raise UsageError(
            "convert-policy unpickles the source, which can run arbitrary code: "
            "pass --trust-pickle if you trust where it came from"
        )
    src = Path(args.source)
    if not src.exists():
        raise FileNotFoundError(f"convert-policy: {src} does not exist")
    model, stats, meta = resolve_files(src)
    if stats is None:
        raise ValueError(f"convert-policy: no VecNormalize .pkl found beside {model}")
    digests = {p.name: policy_io.sha256_file(p) for p in (model, stats)}
    metadata = {k: v for k, v in meta.items() if k not in ("model", "vecnormalize", "format")}
    metadata["converted_from"] = {"files": digests, "by": "radarbrake convert-policy"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the flag above is the user's informed consent
        path = convert_pickled(model, stats, args.out, algo=args.algo, metadata=metadata)
    print(f"wrote {Path(args.out) / policy_io.WEIGHTS_FILE}, "
          f"{Path(args.out) / policy_io.STATS_FILE} and {path}")
    print(json.dumps({"converted_from": metadata["converted_from"]}, indent=2))
    return 0
