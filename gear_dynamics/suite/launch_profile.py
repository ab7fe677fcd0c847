"""Launch profiles: which nodes a live run starts, with which parameters, and timed actions.

A profile is a YAML file (``config/profiles/NAME.yaml``, or a path)::

    description: rig simulator -> CAN -> the suite, recorded
    duration: 20.0                      # s, default for `gear-dynamics up` (0: until Ctrl-C)
    nodes:                              # started in this order
      - executable: gear_model          # module gear_dynamics.nodes.<executable>
        name: gear_model                # ROS node name (default: the executable)
        params_file: gear_model.yaml    # relative to config/ (optional)
        params: {drive_mode: speed}     # overrides (optional)
        wait: graph                     # graph (default): up once it is in the ROS graph;
                                        # log:TEXT: once its log contains TEXT; none
        barrier: false                  # true: nodes after it start only once it is up (e.g. the
                                        # rig simulator, whose pty the bridge opens); otherwise all
                                        # start together and are waited for afterwards
        enabled: true                   # false: skipped (e.g. live_view)
    actions:                            # service calls at times from the start
      - {at: 12.0, service: /delay_controller/enable, type: std_srvs/srv/SetBool, request: {data: true}}

Parameter values may use ``{run_dir}`` (the run's folder) and ``{domain}`` (ROS_DOMAIN_ID).
"""
from __future__ import annotations

import importlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from gear_dynamics.errors import ConfigError
from gear_dynamics.flags import SOURCE

CONFIG_DIR = Path(__file__).resolve().parent.parent.parent / "config"


def config_dir() -> Path:
    """config/ of the work tree, else share/gear_dynamics/config of the install."""
    if (CONFIG_DIR / "profiles").is_dir():
        return CONFIG_DIR
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("gear_dynamics")) / "config"
    except Exception:  # noqa: BLE001 - any lookup failure means: not installed either
        return CONFIG_DIR


@dataclass(frozen=True)
class NodeEntry:
    executable: str
    name: str
    params_file: str = ""
    params: dict = field(default_factory=dict)
    wait: str = "graph"
    enabled: bool = True
    barrier: bool = False


@dataclass(frozen=True)
class Action:
    at: float
    service: str
    type: str
    request: dict


@dataclass(frozen=True)
class LaunchProfile:
    name: str
    source: str
    description: str
    duration: float
    nodes: tuple
    actions: tuple


def profile_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    return config_dir() / "profiles" / f"{name_or_path}.yaml"


def available_profiles() -> list[str]:
    return sorted(p.stem for p in (config_dir() / "profiles").glob("*.yaml"))


def load_profile(name_or_path: str) -> LaunchProfile:
    from gear_dynamics.io.config_loader import load_yaml
    path = profile_path(name_or_path)
    if not path.is_file():
        raise ConfigError("--profile", "profile", name_or_path,
                          "a profile name (" + ", ".join(available_profiles()) + ") or a YAML path")
    data = load_yaml(path)
    src = str(path)
    if not isinstance(data, dict):
        raise ConfigError(src, "(top level)", type(data).__name__, "a mapping with nodes, actions, duration")
    unknown = set(data) - {"description", "duration", "nodes", "actions"}
    if unknown:
        raise ConfigError(src, sorted(unknown)[0], data[sorted(unknown)[0]],
                          "one of the keys description, duration, nodes, actions")
    nodes = _node_entries(src, data.get("nodes"))
    actions = _actions(src, data.get("actions"))
    duration = _time(src, "duration", data.get("duration", 0.0))
    check_action_times(src, actions, duration)
    return LaunchProfile(path.stem, src, str(data.get("description", "")), duration, tuple(nodes),
                         tuple(sorted(actions, key=lambda a: a.at)))


def _node_entries(src: str, raw_nodes) -> list[NodeEntry]:
    """The profile's ``nodes``, each checked (and, when enabled, its executable and parameters)."""
    nodes = []
    names: set[str] = set()
    for i, raw in enumerate(raw_nodes or []):
        key = f"nodes[{i}]"
        entry = _node_entry(src, key, raw)
        if entry.name in names:
            raise ConfigError(src, f"{key}.name", entry.name, "a node name not used twice")
        names.add(entry.name)
        if entry.params_file and not (config_dir() / entry.params_file).is_file():
            raise ConfigError(src, f"{key}.params_file", entry.params_file, f"a file in {config_dir()}")
        if entry.enabled:
            check_node_entry(src, key, entry)
        nodes.append(entry)
    if not nodes:
        raise ConfigError(src, "nodes", raw_nodes, "at least one node")
    return nodes


def _node_entry(src: str, key: str, raw) -> NodeEntry:
    """One ``nodes`` item as a NodeEntry: its keys known, its flags booleans, its wait a known kind."""
    if not isinstance(raw, dict) or "executable" not in raw:
        raise ConfigError(src, key, raw, "a mapping with an executable")
    extra = set(raw) - {"executable", "name", "params_file", "params", "wait", "enabled", "barrier"}
    if extra:
        raise ConfigError(src, f"{key}.{sorted(extra)[0]}", raw[sorted(extra)[0]],
                          "one of executable, name, params_file, params, wait, enabled, barrier")
    for flag in ("enabled", "barrier"):
        if not isinstance(raw.get(flag, False), bool):
            raise ConfigError(src, f"{key}.{flag}", raw[flag], "true or false (YAML booleans, not strings)")
    entry = NodeEntry(str(raw["executable"]), str(raw.get("name", raw["executable"])),
                      str(raw.get("params_file", "")), dict(raw.get("params") or {}),
                      str(raw.get("wait", "graph")), bool(raw.get("enabled", True)),
                      bool(raw.get("barrier", False)))
    if not (entry.wait in ("graph", "none") or entry.wait.startswith("log:")):
        raise ConfigError(src, f"{key}.wait", entry.wait, "graph, none or log:TEXT")
    return entry


def _actions(src: str, raw_actions) -> list[Action]:
    """The profile's ``actions``, each checked (its service type and request)."""
    actions = []
    for i, raw in enumerate(raw_actions or []):
        key = f"actions[{i}]"
        if not isinstance(raw, dict) or not {"at", "service", "type"} <= set(raw):
            raise ConfigError(src, key, raw, "a mapping with at, service, type (and request)")
        action = Action(_time(src, f"{key}.at", raw["at"]), str(raw["service"]), str(raw["type"]),
                        dict(raw.get("request") or {}))
        check_action(src, key, action)
        actions.append(action)
    return actions


# -- checks of a profile, all made before the first process starts --------------------------------
PLACEHOLDERS = ("run_dir", "domain")        # the {NAME}s a parameter value may use
_EXECUTABLE = re.compile(r"^[a-z][a-z0-9_]*$")


def _time(src: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ConfigError(src, key, value, "a finite time >= 0 s")
    return float(value)


def node_module(src: str, key: str, executable: str):
    """The module gear_dynamics.nodes.<executable>, which must be a node (it has main())."""
    known = ", ".join(node_executables())
    if not _EXECUTABLE.match(executable) or executable not in node_executables():
        raise ConfigError(src, f"{key}.executable", executable, f"a node executable of the package: {known}")
    return importlib.import_module(f"gear_dynamics.nodes.{executable}")


def node_executables() -> list[str]:
    """The node modules of gear_dynamics/nodes/ (those with a main())."""
    import pkgutil

    import gear_dynamics.nodes as nodes
    names = []
    for info in pkgutil.iter_modules(nodes.__path__):
        if not info.name.startswith("_") and "def main(" in (Path(nodes.__path__[0]) / f"{info.name}.py").read_text():
            names.append(info.name)
    return sorted(names)


def check_node_entry(src: str, key: str, entry: NodeEntry) -> None:
    """The executable is a node of the package, every parameter (params and params_file) one it declares,
    and every {placeholder} one the launcher fills."""
    module = node_module(src, key, entry.executable)
    declared = getattr(module, "PARAMS", None)
    given = dict(_params_file_values(src, key, entry))
    given.update(entry.params)
    if declared is not None:
        _check_params(src, key, entry, {p.name: p for p in declared}, given)
    for name, value in entry.params.items():
        for text in (value if isinstance(value, list) else [value]):
            for ph in re.findall(r"\{([^{}]*)\}", text) if isinstance(text, str) else []:
                if ph not in PLACEHOLDERS:
                    raise ConfigError(src, f"{key}.params.{name}", value, "placeholders among "
                                      + ", ".join("{" + p + "}" for p in PLACEHOLDERS))


def _check_params(src: str, key: str, entry: NodeEntry, declared: dict, given: dict) -> None:
    """Each given parameter is declared by the node and has a value it accepts (its type and range, as
    the node checks them when it starts: a value the node would refuse is refused before any starts)."""
    from gear_dynamics.nodes.parameters import check_value
    names = set(declared) | {"use_sim_time"}
    for name, value in given.items():
        where = f"{key}.params.{name}" if name in entry.params else f"{key}.params_file {entry.params_file}: {name}"
        if name not in names:
            raise ConfigError(src, where, value, f"a parameter of {entry.executable}: " + ", ".join(sorted(names)))
        if name in declared and not (isinstance(value, str) and "{" in value):     # placeholders: filled later
            try:
                check_value(entry.name, declared[name], value)
            except ConfigError as err:
                raise ConfigError(src, where, value, err.expected) from None


def _params_file_values(src: str, key: str, entry: NodeEntry) -> dict:
    """The ros__parameters of the params file for this node (its name, or /**)."""
    if not entry.params_file:
        return {}
    from gear_dynamics.io.config_loader import load_yaml
    data = load_yaml(config_dir() / entry.params_file)
    out = {}
    for node_key in ("/**", entry.name, "/" + entry.name):
        section = data.get(node_key) if isinstance(data, dict) else None
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            out.update(section["ros__parameters"])
    return out


def check_action(src: str, key: str, action: Action) -> None:
    """The service type is an installed pkg/srv/Type and the request names only fields of its Request."""
    from gear_dynamics.io.ros_schema import interface_class
    srv = interface_class(action.type) if action.type.count("/") == 2 and action.type.split("/")[1] == "srv" else None
    if srv is None:
        raise ConfigError(src, f"{key}.type", action.type, "an installed service type pkg/srv/Type")
    if not action.service.startswith("/"):
        raise ConfigError(src, f"{key}.service", action.service, "an absolute service name (/node/name)")
    fields = srv.Request.get_fields_and_field_types()
    for name, value in action.request.items():
        if name not in fields:
            raise ConfigError(src, f"{key}.request.{name}", value,
                              f"a field of {action.type} requests: " + (", ".join(fields) or "(none)"))
        try:       # the message's own type checks (off by default: 'yes' for a boolean was sent as true)
            srv.Request(check_fields=True, **{name: value})
        except (AssertionError, TypeError, ValueError):
            raise ConfigError(src, f"{key}.request.{name}", value,
                              f"a value of the field's type {fields[name]} ({action.type})") from None


def check_action_times(src: str, actions: list, duration: float, flag: str = "") -> None:
    """Every action falls within the run (``duration`` 0: until Ctrl-C); one after its end never happens.
    ``flag`` names the command-line flag that set the duration, when one did."""
    late = [(i, a) for i, a in enumerate(actions) if duration > 0 and a.at > duration]
    if not late:
        return
    i, action = late[0]
    if flag:
        raise ConfigError(SOURCE, flag, duration, f"a run long enough for the actions of {src} (the last at "
                          f"{max(a.at for a in actions):g} s) or 0 (until Ctrl-C)")
    raise ConfigError(src, f"actions[{i}].at", action.at, f"a time within the run's duration {duration:g} s "
                      f"(the call on {action.service} would never be made)")
