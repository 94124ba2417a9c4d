"""Reading the training configs: YAML mappings into settings dataclasses, and the
checks of the family and fault-preset names that the DAgger and fine-tuning configs share."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def read_yaml_mapping(path: Path, what: str) -> dict[str, Any]:
    """The mapping in the YAML file ``path`` ({} for an empty file); ``what`` names the file
    in the error."""
    from env.scenario_io import safe_load_yaml

    data = safe_load_yaml(path.read_text(), str(path))
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{what} {str(path)!r} must hold a mapping, got {type(data).__name__}")
    return data


def load_yaml_dataclass(cls: type, path: Path, what: str, overrides: dict[str, Any]) -> Any:
    """``cls(**mapping)`` from the YAML file ``path``, its keys checked against ``cls``'s
    fields, with the ``overrides`` that are not None applied (CLI flags left unset keep
    the file's value)."""
    if not path.is_file():
        raise ValueError(f"{what} {str(path)!r} does not exist")
    data = read_yaml_mapping(path, what)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(str(k) for k in set(data) - known)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {path}; valid keys: {sorted(known)}")
    data.update({k: v for k, v in overrides.items() if v is not None})
    return cls(**data)


def check_family_names(owner: str, train_families: Sequence[str],
                       held_out_families: Sequence[str], fault_presets: Sequence[str]) -> None:
    """The family and fault-preset names of a training config: known, at least one
    trained on, and none both trained on and held out."""
    from env.scenarios import FAMILIES, SAMPLED_FAMILIES
    from radar.faults import FAULT_PRESETS

    if not train_families:
        raise ValueError(f"{owner}.train_families must name at least one family")
    for f in train_families:
        if f not in SAMPLED_FAMILIES:
            raise ValueError(f"{owner}.train_families: {f!r} is not one of "
                             f"{', '.join(SAMPLED_FAMILIES)} (the sampled families)")
    for f in fault_presets:
        if f not in FAULT_PRESETS:
            raise ValueError(f"{owner}.fault_presets: unknown preset {f!r}; known: "
                             f"{', '.join(FAULT_PRESETS)}")
    for f in held_out_families:
        if f not in FAMILIES:
            raise ValueError(f"{owner}.held_out_families: unknown family {f!r}")
    both = sorted(set(train_families) & set(held_out_families))
    if both:
        raise ValueError(f"{owner}: {both} are both trained on and held out")
