"""Scenario YAML: a schema-checked loader and the dumper.

``load_scenarios`` reads a ``.yaml``/``.yml`` file or YAML text. The document
is a list, a mapping with one ``scenarios`` list, or one scenario mapping.
Each entry is:

- a full spec (``name``, ``ego_speed_kph``, ``agents`` and optionally every
  other ``Scenario`` field), which is taken as written: if a dumped library
  scenario was edited so that its fields no longer follow from its
  ``family``/``params``, it loads as a custom scenario (``family`` "" and no
  ``params``), so nothing downstream rebuilds it and drops the edits;
- ``{family: CCRs, params: {...}}`` or ``{name: <library name>, params: {...}}``;
- ``{suite: <suite name>}`` for a whole suite.

Every failure is a ValueError that names the entry and the key
(``scenarios[2].agents[0].x_m: must be a number, got 'far'``): malformed YAML
(with its line), a duplicate key, an unknown or missing field, a value of the
wrong type, a path that is not ``.yaml``/``.yml`` or does not exist.
"""

from __future__ import annotations

import math
import re
import typing
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, fields
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import yaml

from env.traffic import BEHAVIOURS, Agent
from radar.faults import RadarFaults

if typing.TYPE_CHECKING:
    from env.scenarios import Scenario

YAML_SUFFIXES = (".yaml", ".yml")
_UnionType = type(int | None)


# --------------------------------------------------------------------------- YAML


#: libyaml's parser when PyYAML has it (the same safe constructors, several times faster).
_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_SafeDumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


class _UniqueKeyLoader(_SafeLoader):
    """PyYAML's SafeLoader, except that a key given twice in one mapping is an error."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        self.flatten_mapping(node)
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None, None, f"unhashable key {key!r}", key_node.start_mark
                ) from None
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (first at line {seen[key] + 1})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _UniqueKeyLoader.construct_mapping
)


def safe_load_yaml(text: str, source: str = "<text>") -> Any:
    """``yaml.safe_load`` with duplicate keys refused; any failure is one ValueError line."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"malformed YAML in {source}{where}: {problem}") from None
    except RecursionError:
        raise ValueError(f"malformed YAML in {source}: nested too deeply") from None


# --------------------------------------------------------------------------- the schema


def _type_name(tp: Any) -> str:
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, str(tp)
    )


def _check_scalar(path: str, value: Any, tp: Any) -> None:
    """``value`` fits the annotation ``tp`` (float, int, bool, str, or X | None)."""
    options = typing.get_args(tp) if typing.get_origin(tp) in (typing.Union, _UnionType) else (tp,)
    if value is None:
        if type(None) in options:
            return
        raise ValueError(f"{path}: must be {_type_name(options[0])}, got null")
    for option in options:
        if option is bool and isinstance(value, bool):
            return
        if option is str and isinstance(value, str):
            return
        if option is int and isinstance(value, Integral) and not isinstance(value, bool):
            return
        if option is float and isinstance(value, Real) and not isinstance(value, bool):
            try:
                finite = math.isfinite(float(value))
            except OverflowError:
                finite = False
            if not finite:
                raise ValueError(f"{path}: must be a finite number, got {value!r}")
            return
    raise ValueError(f"{path}: must be {_type_name(options[0])}, got {value!r}")



def _check_fields(
    path: str, d: Any, cls: type, special: Mapping[str, Any], what: str
) -> None:
    """Unknown keys, missing required keys and scalar types of a dataclass's mapping."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{path}: {what} must be a mapping, got {d!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in fields(cls)]
    for key in d:
        if not isinstance(key, str):
            raise ValueError(f"{path}: keys must be strings, got {key!r}")
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise ValueError(f"{path}: {what} has no field(s) {unknown}; fields: {sorted(names)}")
    for f in fields(cls):
        if f.name not in d:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ValueError(f"{path}: {what} needs the field {f.name!r}")
            continue
        key_path = f"{path}.{f.name}"
        if f.name in special:
            special[f.name](key_path, d[f.name])
        else:
            _check_scalar(key_path, d[f.name], hints[f.name])


def _check_number_map(path: str, value: Any) -> None:
    if value is None:
        return
    if not isinstance(value, Mapping):
        raise ValueError(f"{path}: must map names to numbers, got {value!r}")
    for k, v in value.items():
        if not isinstance(k, str):
            raise ValueError(f"{path}: keys must be strings, got {k!r}")
        if k == "name":
            raise ValueError(f"{path}.name: 'name' is the scenario's own key, not a parameter")
        _check_scalar(f"{path}.{k}" if k.isidentifier() else f"{path}[{k!r}]", v, float)


def _check_behaviour(path: str, b: Any) -> None:
    if not isinstance(b, Mapping) or "type" not in b:
        raise ValueError(f"{path}: must be a mapping with a 'type', got {b!r}")
    kind = b["type"]
    if not isinstance(kind, str) or kind not in BEHAVIOURS:
        raise ValueError(f"{path}.type: must be one of {sorted(BEHAVIOURS)}, got {kind!r}")
    _check_fields(path, {k: v for k, v in b.items() if k != "type"}, BEHAVIOURS[kind],
                  {}, f"behaviour {kind!r}")


def _check_agents(path: str, agents: Any) -> None:
    if not isinstance(agents, list):
        raise ValueError(f"{path}: must be a list of agents, got {agents!r}")
    for i, a in enumerate(agents):
        _check_fields(f"{path}[{i}]", a, Agent, {"behaviour": _check_behaviour}, "an agent")


def _check_faults(path: str, value: Any) -> None:
    if value is None:
        return
    try:
        RadarFaults.from_dict(value)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: {exc}") from None


def _scenarios():
    """env.scenarios, imported on use: it re-exports this module's functions."""
    from env import scenarios

    return scenarios


def _check_entry(path: str, entry: Any) -> None:
    """The schema of one document entry (see the module docstring)."""
    if not isinstance(entry, Mapping):
        raise ValueError(f"{path}: a scenario must be a mapping, got {entry!r}")
    for key in entry:
        if not isinstance(key, str):
            raise ValueError(f"{path}: keys must be strings, got {key!r}")
    if "suite" in entry:
        if set(entry) != {"suite"}:
            raise ValueError(f"{path}: a suite entry takes only 'suite', got {sorted(entry)}")
        if not isinstance(entry["suite"], str):
            raise ValueError(f"{path}.suite: must be a suite name, got {entry['suite']!r}")
        return
    if "agents" in entry:
        _check_fields(path, entry, _scenarios().Scenario,
                      {"agents": _check_agents, "params": _check_number_map,
                       "radar_faults": _check_faults}, "a scenario")
        return
    extra = sorted(set(entry) - {"family", "name", "params"})
    if extra:
        raise ValueError(
            f"{path}: a scenario without 'agents' takes family/name/params, got {extra}"
        )
    for key in ("family", "name"):
        if key in entry and not isinstance(entry[key], str):
            raise ValueError(f"{path}.{key}: must be a string, got {entry[key]!r}")
    if "family" not in entry and "name" not in entry:
        raise ValueError(f"{path}: a scenario needs 'agents', a 'family' or a library 'name'")
    _check_number_map(f"{path}.params", entry.get("params"))


# --------------------------------------------------------------------------- loading


def _follows_family(sc: Scenario) -> bool:
    """True when ``sc``'s fields are exactly what its family makes from its params."""
    family = _scenarios().FAMILIES.get(sc.family)
    if family is None:
        return True  # nothing can rebuild it, so nothing can drop edits
    try:
        rebuilt = family.make(name=sc.name, **sc.params_dict)
    except ValueError:
        return False
    skip = {"name", "description"}
    a, b = sc.to_dict(), rebuilt.to_dict()
    return all(a[k] == b[k] for k in a if k not in skip)


def _from_entry(entry: Mapping[str, Any]) -> list[Scenario]:
    lib = _scenarios()
    if "suite" in entry:
        return lib.suite(entry["suite"])
    if "agents" not in entry:
        params = dict(entry.get("params") or {})
        return [lib.get_scenario(entry.get("family", entry.get("name")), **params)]
    sc = lib.Scenario.from_dict(entry)
    if sc.family and not _follows_family(sc):
        # Edited after dumping: the explicit fields win, and the scenario stops
        # claiming a family that would rebuild it differently.
        from dataclasses import replace

        sc = replace(sc, family="", params=())
    return [sc]


def _looks_like_path(source: str) -> bool:
    if "\n" in source or re.search(r":(\s|$)|^\s*[-{\[]", source):
        return False
    return bool(re.search(r"\.[A-Za-z0-9]+$", source) or "/" in source or "\\" in source)


def read_yaml_file(path: str | Path) -> str:
    """The text of a ``.yaml``/``.yml`` file; other suffixes and missing files are errors."""
    p = Path(path)
    if p.suffix.lower() not in YAML_SUFFIXES:
        raise ValueError(f"scenario file {str(p)!r} must end in .yaml or .yml")
    if not p.is_file():
        raise ValueError(f"scenario file {str(p)!r} does not exist")
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"scenario file {str(p)!r} is not UTF-8 text: {exc.reason}") from None


def load_scenarios(source: str | Path) -> list[Scenario]:
    """Scenarios from a ``.yaml``/``.yml`` file (a Path, or a one-line path string) or YAML text.

    See the module docstring for the document's shape; every failure is a
    ValueError naming the entry and the key.
    """
    if isinstance(source, Path) or (isinstance(source, str) and _looks_like_path(source)):
        name = str(source)
        doc = safe_load_yaml(read_yaml_file(source), name)
    elif isinstance(source, str):
        name = "<text>"
        doc = safe_load_yaml(source, name)
    else:
        raise ValueError(f"load_scenarios takes a path or YAML text, got {type(source).__name__}")
    if doc is None:
        raise ValueError(f"{name}: the YAML document is empty")
    if isinstance(doc, Mapping) and "scenarios" in doc:
        extra = sorted(str(k) for k in doc if k != "scenarios")
        if extra:
            raise ValueError(f"{name}: next to 'scenarios' the document has unknown key(s) {extra}")
        doc = doc["scenarios"]
        if not isinstance(doc, list):
            raise ValueError(f"{name}: 'scenarios' must be a list, got {doc!r}")
    entries = doc if isinstance(doc, list) else [doc]
    if not entries:
        raise ValueError(f"{name}: the document lists no scenarios")
    out: list[Scenario] = []
    for i, entry in enumerate(entries):
        path = f"scenarios[{i}]"
        _check_entry(path, entry)
        try:
            out.extend(_from_entry(entry))
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None
    return out


def dump_scenarios(scenarios: Iterable[Scenario]) -> str:
    """YAML text of full specs (``load_scenarios`` reads it back to equal Scenarios)."""
    docs = [s.to_dict() for s in scenarios]
    return yaml.dump({"scenarios": docs}, Dumper=_SafeDumper, sort_keys=False)


__all__ = ["load_scenarios", "dump_scenarios", "safe_load_yaml", "read_yaml_file"]
