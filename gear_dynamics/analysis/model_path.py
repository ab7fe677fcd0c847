"""Model parameters by their path in the model file: ``meshes[0].phase.frequency``.

A path walks the model's YAML data: ``.key`` into a mapping, ``[i]`` into a list by
index, ``[name]`` into a list of named sections by their ``name`` (``drives[motor].value``,
``meshes[first].damping.ratio``, ``loads[road_load].C1``). Setting a value on the data
and compiling it again (``parse_model`` + ``compile_model``) means every number a model
file holds can be swept, with the model's own validation of the result.

    data = model_data("gear_pair")
    model = compiled_with(data, "gear_pair", {"meshes[0].phase.frequency": 1.2})
"""
from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gear_dynamics.errors import ConfigError

if TYPE_CHECKING:
    from gear_dynamics.model.compiled import CompiledModel

# A model file's YAML data (load_yaml, parse_model): its values are whatever YAML holds, so a node
# reached by a path is Any, checked by _step as it is walked
ModelData = dict[str, Any]
PathPart = str | int | tuple[str, str]      # .key, [index], [name] (("name", the name))

_TOKEN = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[([^\]]+)\]")


def parse_path(path: str, source: str = "<parameter>") -> list[PathPart]:
    """``'drives[motor].value'`` -> ``['drives', ('name', 'motor'), 'value']`` (ints for indices)."""
    parts: list[PathPart] = []
    pos = 0
    if not isinstance(path, str) or not path:
        raise ConfigError(source, "parameter", path, "a path such as meshes[0].phase.frequency")
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        if not m or (pos == 0 and path.startswith(".")):
            raise ConfigError(source, "parameter", path,
                              "a path of .key, [index] and [name] parts, e.g. drives[motor].value")
        key, sel = m.group(1), m.group(2)
        if key is not None:
            parts.append(key)
        elif sel.strip().lstrip("-").isdigit():
            parts.append(int(sel))
        else:
            parts.append(("name", sel.strip()))
        pos = m.end()
    return parts


def _join(done: str, part: PathPart) -> str:
    if isinstance(part, str):
        return f"{done}.{part}" if done else part
    return f"{done}[{part if isinstance(part, int) else part[1]}]"


def _step(node: Any, part: PathPart, path: str, done: str, source: str) -> Any:
    """The YAML node ``part`` of ``node`` (ConfigError naming ``path`` where it is not there)."""
    where = done or "<model>"
    if isinstance(part, str):
        if not isinstance(node, dict) or part not in node:
            keys = sorted(node) if isinstance(node, dict) else type(node).__name__
            raise ConfigError(source, path, part, f"a key of {where} ({keys})")
        return node[part]
    if isinstance(part, int):
        if not isinstance(node, list) or not -len(node) <= part < len(node):
            n = len(node) if isinstance(node, list) else 0
            raise ConfigError(source, path, part, f"an index into {where} (a list of {n})")
        return node[part]
    name = part[1]
    if isinstance(node, list):
        for item in node:
            if isinstance(item, dict) and item.get("name") == name:
                return item
    names = [i.get("name") for i in node if isinstance(i, dict)] if isinstance(node, list) else []
    raise ConfigError(source, path, name, f"the name of an entry of {where} ({names})")


def get_value(data: ModelData, path: str, source: str = "<model>") -> Any:
    """The value at ``path`` in the model data (ConfigError naming the path if absent)."""
    node: Any = data
    done = ""
    for part in parse_path(path, source):
        node = _step(node, part, path, done, source)
        done = _join(done, part)
    return node


def _parent_of(data: ModelData, path: str, source: str) -> tuple[Any, Any, str]:
    """The node holding the leaf or section at ``path``, the path's last part, and the path walked to it."""
    parts = parse_path(path, source)
    parent: Any = data
    done = ""
    for part in parts[:-1]:
        parent = _step(parent, part, path, done, source)
        done = _join(done, part)
    return parent, parts[-1], done


def set_value(data: ModelData, path: str, value: object, source: str = "<model>") -> None:
    """Set the existing leaf at ``path`` in place (a number may only replace a number)."""
    parent, last, done = _parent_of(data, path, source)
    old = _step(parent, last, path, done, source)
    if isinstance(old, (dict, list)):
        raise ConfigError(source, path, value, "a path ending at a value, not a section")
    if isinstance(old, (int, float)) and not isinstance(old, bool):
        try:
            value = float(value)   # type: ignore[arg-type]  # any value: float() refusing it is the ConfigError
        except (TypeError, ValueError):
            raise ConfigError(source, path, value, "a number") from None
    if isinstance(last, tuple):
        raise ConfigError(source, path, value, "a path ending at a key or an index")
    parent[last] = value


def set_section(data: ModelData, path: str, section: object, source: str = "<model>") -> None:
    """Replace the existing section (mapping or list) at ``path`` in place by ``section``."""
    parent, last, done = _parent_of(data, path, source)
    old = _step(parent, last, path, done, source)
    if not isinstance(old, (dict, list)):
        raise ConfigError(source, path, old, "a path ending at a section, not a value")
    if isinstance(last, tuple):
        parent[parent.index(old)] = section
    else:
        parent[last] = section


def model_data(name_or_path: str | Path) -> tuple[ModelData, str]:
    """(YAML data, source) of a model file or a reference model name."""
    from gear_dynamics.io.config_loader import load_yaml
    from gear_dynamics.io.models import resolve_model_path
    path = resolve_model_path(name_or_path)
    if not path.exists():
        raise ConfigError(str(path), "model", str(name_or_path), "a model file or a reference model name")
    return load_yaml(path), str(path)


def with_values(data: ModelData, values: Mapping[str, object], source: str = "<model>") -> ModelData:
    """A deep copy of ``data`` with every ``path: value`` of ``values`` set."""
    out = copy.deepcopy(data)
    for path, value in values.items():
        set_value(out, path, value, source)
    return out


def compiled_with(data: ModelData, source: str, values: Mapping[str, object] | None = None) -> CompiledModel:
    """Compile the model data with ``values`` set (the model's own validation applies)."""
    from gear_dynamics.model import compile_model, parse_model
    return compile_model(parse_model(with_values(data, values or {}, source), source))


def parse_assignment(item: str, source: str = "--set") -> tuple[str, float | str]:
    """``'PATH=VALUE'`` -> (path, value): a number when it reads as one, else the text."""
    path, sep, text = item.partition("=")
    if not sep or not path:
        raise ConfigError(source, item, item, "PATH=VALUE, e.g. drives[motor].mode=speed")
    try:
        return path.strip(), float(text)
    except ValueError:
        return path.strip(), text.strip()
