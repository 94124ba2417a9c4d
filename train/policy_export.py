"""Write a policy in the plain-weights format (``controller.policy_io``), crash-safe.

``save_policy_dir`` writes ``policy.pt`` and ``vecnormalize.json`` (each
atomically), then ``metadata.json`` last, with the digests of the other two:
a reader sees either the previous complete policy or the new one, never a
mixture. ``convert_pickled`` turns an older pickled model (SB3 ``.zip`` and a
VecNormalize ``.pkl``) into this format; it unpickles, so it runs only on
files the caller trusts.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controller import policy_io
from train.atomic_io import atomic_write_bytes, atomic_write_json


def save_policy_dir(
    out_dir: str | Path,
    model: Any,
    stats: Mapping[str, Any],
    algo: str,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``model``'s policy, the VecNormalize ``stats`` (``policy_io.stats_to_json``) and
    ``metadata`` to ``out_dir``; returns the metadata path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    record = policy_io.policy_record(model, algo)
    weights = policy_io.state_dict_bytes(model.policy)
    stats_text = json.dumps(dict(stats), indent=2) + "\n"
    atomic_write_bytes(out / policy_io.WEIGHTS_FILE, weights)
    atomic_write_bytes(out / policy_io.STATS_FILE, stats_text.encode())
    meta = {
        **dict(metadata or {}),
        "format": policy_io.FORMAT,
        "algo": algo,
        "policy": record,
        "files": {
            policy_io.WEIGHTS_FILE: policy_io.sha256_bytes(weights),
            policy_io.STATS_FILE: policy_io.sha256_bytes(stats_text.encode()),
        },
    }
    path = out / policy_io.METADATA_FILE
    atomic_write_json(path, meta, indent=2, default=str)
    return path


def convert_pickled(
    model_path: str | Path,
    vecnormalize_path: str | Path,
    out_dir: str | Path,
    algo: str | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Convert a pickled SB3 model and its VecNormalize .pkl to the plain format.

    This unpickles both files (so only for files you trust) and warns that it does.
    """
    import pickle

    from controller.learned import detect_algo

    algo = algo or detect_algo(model_path)
    if algo not in policy_io.ALGOS:
        raise ValueError(
            f"convert: cannot tell the algorithm of {model_path}; pass algo (ppo or sac)"
        )
    warnings.warn(
        f"unpickling {model_path} and {vecnormalize_path} to convert them: pickled files "
        "can run arbitrary code; do this only for files you trust",
        stacklevel=2,
    )
    from stable_baselines3 import PPO, SAC

    model = {"ppo": PPO, "sac": SAC}[algo].load(str(model_path), device="cpu")
    with open(vecnormalize_path, "rb") as f:
        venv = pickle.load(f)
    return save_policy_dir(out_dir, model, policy_io.stats_to_json(venv), algo, metadata)
